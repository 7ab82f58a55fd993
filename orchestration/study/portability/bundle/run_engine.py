#!/usr/bin/env python3
"""Run this bundle's system in a third-party co-simulation engine and write its results.

    python3 run_engine.py libcosim [--system SYSTEM.ssp | OspSystemStructure.xml] [--t-end S]
                                   [--record-interval S] [--out DIR]
    python3 run_engine.py ecos     [--system SYSTEM.ssp] [--t-end S] [--record-interval S]
                                   [--parameter-set NAME] [--out DIR]
    python3 run_engine.py fmpy-ssp [--system SYSTEM.ssp] [--t-end S] [--record-interval S]
                                   [--step S] [--out DIR]

libcosim is libcosimpy (the Open Simulation Platform's C++ engine), Ecos is ecospy
(needs the system library libtbb12). Both read the component step sizes from
``osp:StepSizeHint`` and the base step from ``osp:FixedStepAlgorithm``. fmpy-ssp is FMPy's
own SSP master (``fmpy.ssp.simulation.simulate_ssp``): one step size for every FMU (``--step``,
default the base step), time accumulated as ``time += step``, every connected value moved
after every step, and only the SSD's connectors recorded.

Writes ``DIR/results.csv`` (header ``time,Component.variable,...``: every Real output
of every FMU, one row per record interval, the same columns as ``triwheel run``)
and ``DIR/summary.json`` (engine, version, status, wall time, and for libcosim the
number of steps each FMU took, counted by libcosim's own time-series observer).
Exit code 0 if the run reached the stop time, 1 if the engine failed, 2 bad input.

Standalone: needs only the engine package, not triwheel.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
import zipfile
from importlib.metadata import version
from pathlib import Path
from xml.etree import ElementTree as ET

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "msmi": "http://opensimulationplatform.com/MSMI/OSPSystemStructure",
}
HERE = Path(__file__).resolve().parent


class BadInput(Exception):
    pass


#: The Python package each engine needs.
PACKAGES = {"libcosim": "libcosimpy", "ecos": "ecospy", "fmpy-ssp": "fmpy"}
#: Longest run [s] of simulated time, as in triwheel (24 h).
MAX_RUN_S = 86400.0


def seconds(text: str) -> float:
    """An option's time in seconds: a finite number (argparse names the option when it is not)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number of seconds")
    return value


def attribute(el, name: str, where) -> str:
    """The attribute ``name`` of the XML element ``el``, which the file must have."""
    value = el.get(name)
    if value is None:
        raise BadInput(f"{where}: <{el.tag.rpartition('}')[2]}> has no {name}")
    return value


def number(el, name: str, where, default: str | None = None) -> float:
    """A finite number from the attribute ``name`` of ``el``."""
    text = el.get(name, default)
    try:
        return seconds(text if text is not None else attribute(el, name, where))
    except argparse.ArgumentTypeError:
        raise BadInput(f"{where}: <{el.tag.rpartition('}')[2]}> {name}={text!r} is not a finite number") from None


def read_ssp(path: Path) -> dict:
    """Name, start/stop time, base step, components (name, FMU bytes reader, step) and parameter set names."""
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        comps = []
        for el in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
            hint = el.find("ssd:Annotations/ssc:Annotation/osp:StepSizeHint", NS)
            md = ET.fromstring(zipfile.ZipFile(zf.open(attribute(el, "source", path))).read("modelDescription.xml"))
            comps.append({"name": attribute(el, "name", path),
                          "step": number(hint, "value", path) if hint is not None else None,
                          "outputs": [v.get("name") for v in md.iter("ScalarVariable")
                                      if v.get("causality") == "output" and v.find("Real") is not None]})
        # parameter sets inline, and in the .ssv files the bindings name
        sets = {p.get("name", "") for p in root.iter(f"{{{NS['ssv']}}}ParameterSet")} - {""}
        for binding in root.iter(f"{{{NS['ssd']}}}ParameterBinding"):
            source = binding.get("source")
            if source:
                sets.add(ET.fromstring(zf.read(source)).get("name", ""))
    names = sorted(sets - {""})
    exp = root.find("ssd:DefaultExperiment", NS)
    algo = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    if algo is None:
        raise BadInput(f"{path}: no base step (osp:FixedStepAlgorithm baseStepSize); libcosim crashes without it")
    return {"name": root.get("name"), "start": number(exp, "startTime", path, "0") if exp is not None else 0.0,
            "stop": number(exp, "stopTime", path) if exp is not None and exp.get("stopTime") else None,
            "base_step": number(algo, "baseStepSize", path), "components": comps, "parameter_sets": names}


def read_osp(path: Path) -> dict:
    """The same facts from an OspSystemStructure.xml (outputs are taken from the engine)."""
    root = ET.parse(path).getroot()

    def num(tag, default=None):
        el = root.find(f"msmi:{tag}", NS)
        if el is None:
            return default
        try:
            return seconds(el.text or "")
        except argparse.ArgumentTypeError:
            raise BadInput(f"{path}: <{tag}> {el.text!r} is not a finite number") from None
    comps = [{"name": attribute(s, "name", path), "outputs": None,
              "step": number(s, "stepSize", path) if s.get("stepSize") else None}
             for s in root.findall("msmi:Simulators/msmi:Simulator", NS)]
    if num("BaseStepSize") is None:
        raise BadInput(f"{path}: no BaseStepSize")
    return {"name": path.stem, "start": num("StartTime", 0.0), "stop": num("EndTime"),
            "base_step": num("BaseStepSize"), "components": comps, "parameter_sets": []}


def ticks(value, base, what):
    if not (math.isfinite(value / base) and value > 0):
        raise BadInput(f"{what} {value!r} s is not a positive whole multiple of the base step {base!r} s")
    n = round(value / base)
    if n < 1 or abs(n * base - value) > 1e-9 * value:
        raise BadInput(f"{what} {value!r} s is not a positive whole multiple of the base step {base!r} s")
    return n


class Writer:
    """results.csv with shortest round-trip floats, like triwheel's recorder."""

    def __init__(self, path: Path, columns):
        self.file = path.open("w", newline="\n")
        self.file.write(",".join(["time"] + columns) + "\n")

    def row(self, t, values):
        self.file.write(str([float(t)] + [float(v) for v in values])[1:-1].replace(", ", ",") + "\n")

    def close(self):
        self.file.close()


def run_libcosim(system_path: Path, info: dict, K: int, every: int, writer_for) -> dict:
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    if system_path.suffix.lower() == ".xml":
        ex = CosimExecution.from_osp_config_file(str(system_path))
    else:
        ex = CosimExecution.from_ssp_file(str(system_path))
    # a time series of each recorded output: libcosim then reads only those at each step (its
    # last-value observer reads every variable of every FMU, parameters too, at every step: 1.6x
    # the time of the whole run here)
    series = CosimObserver.create_time_series(buffer_size=K + 2)
    ex.add_observer(series)
    index = {si.name.decode(): si.index for si in ex.slave_infos()}
    order = [c["name"] for c in info["components"]]
    refs, columns = {}, []
    for name in order:
        outs = [v for v in ex.slave_variables(index[name])
                if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value]
        refs[name] = [v.reference for v in outs]
        columns += [f"{name}.{v.name.decode()}" for v in outs]
        for ref in refs[name]:       # a sample each time that FMU completes a step
            series.start_time_series(index[name], ref, CosimVariableType.REAL)
    writer = writer_for(columns)
    h, t0 = info["base_step"], info["start"]
    status, error, k = "ok", None, 0
    wall0 = time.perf_counter()
    while k < K:
        if not ex.step(every):
            status, error = "failed", get_last_error_message() or "step failed"
            break
        k += every
    wall = time.perf_counter() - wall0
    reached = ex.status().current_time * 1e-9
    steps, samples = {}, {}
    try:
        for name in order:
            for ref in refs[name]:
                # from_step=1: libcosimpy trims samples whose step number is 0, so skip the initial sample
                _, numbers, values = series.time_series_real_samples(index[name], ref, from_step=1,
                                                                     sample_count=K + 1)
                samples[name, ref] = (list(numbers), list(values))
                steps[name] = len(numbers)
        at = {key: 0 for key in samples}
        held = {key: float("nan") for key in samples}
        for j in range(every, k + 1, every):       # the rows of the steps reached: each FMU's latest value
            for key, (numbers, values) in samples.items():
                while at[key] < len(numbers) and numbers[at[key]] <= j:
                    held[key] = values[at[key]]
                    at[key] += 1
            writer.row(t0 + j * h, [held[name, ref] for name in order for ref in refs[name]])
    finally:
        writer.close()
    return {"engine": "libcosim", "package": f"libcosimpy {version('libcosimpy')}", "status": status,
            "error": error, "t_reached_s": reached, "wall_time_s": wall, "steps": steps}


def run_ecos(system_path: Path, info: dict, K: int, every: int, writer_for, parameter_set) -> dict:
    from ecospy import EcosLib, EcosSimulation

    if system_path.suffix.lower() != ".ssp":
        raise BadInput("ecos: give the .ssp file (Ecos does not read OspSystemStructure.xml)")
    sets = info["parameter_sets"]
    if parameter_set is None and len(sets) == 1:
        parameter_set = sets[0]    # Ecos applies an inline parameter set only when it is named at init
    sim = EcosSimulation(info["base_step"], ssp_path=str(system_path))
    ids = [f"{c['name']}::{v}" for c in info["components"] for v in c["outputs"]]
    writer = writer_for([i.replace("::", ".") for i in ids])
    h, t0 = info["base_step"], info["start"]
    status, error, k = "ok", None, 0
    wall0 = time.perf_counter()
    try:
        if not sim.init(t0, parameter_set):
            raise RuntimeError(f"init failed: {EcosLib.get_last_error()}")
        while k < K:
            # step(n): n base steps; step_until(t) accumulates the time in floats and may stop one short
            sim.step(every)
            k += every
            values = [sim.get_real(i) for i in ids]
            writer.row(t0 + k * h, values)
            if not all(math.isfinite(v) for v in values):
                status, error = "failed", f"non-finite output at t = {t0 + k * h:.6g} s"
                break
        sim.terminate()
    except Exception as exc:  # noqa: BLE001 - the engine's message is the result
        status, error = "failed", str(exc)
    finally:
        writer.close()
    wall = time.perf_counter() - wall0
    reached = sim.get_time()
    sim.free()
    return {"engine": "ecos", "package": f"ecospy {version('ecospy')}",
            "status": status, "error": error, "t_reached_s": reached, "wall_time_s": wall,
            "parameter_set": parameter_set}


def run_fmpy_ssp(system_path: Path, info: dict, K: int, every: int, writer_for, step) -> dict:
    from fmpy.ssp.simulation import simulate_ssp

    if system_path.suffix.lower() != ".ssp":
        raise BadInput("fmpy-ssp: give the .ssp file")
    h, t0 = info["base_step"], info["start"]
    step = step or h
    n = ticks(step, h, "fmpy-ssp step")
    if every % n:
        raise BadInput(f"record interval {every * h!r} s is not a whole number of fmpy-ssp steps {step!r} s")
    status, error, rows = "ok", None, None
    wall0 = time.perf_counter()
    try:
        rows = simulate_ssp(str(system_path), start_time=t0, stop_time=t0 + K * h, step_size=step)
    except Exception as exc:  # noqa: BLE001 - the engine's message is the result
        status, error = "failed", f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - wall0
    reached = t0
    if rows is not None:
        names = [n for n in rows.dtype.names if n != "time" and rows[n].dtype.kind == "f"]
        outputs = {f"{c['name']}.{o}" for c in info["components"] for o in c["outputs"]}
        columns = [n for n in names if n in outputs]
        writer = writer_for(columns)
        # simulate_ssp labels the values after doStep(t, step) with t: they are the values at t + step;
        # its time is accumulated (time += step) and can take one step past the stop time: not written
        wanted = round(K * h / step)
        used = min(len(rows), wanted)
        for i in range(every // n - 1, used, every // n):
            writer.row(t0 + (i + 1) * step, [rows[c][i] for c in columns])
        writer.close()
        reached = t0 + used * step
        finite = used > 0 and all(math.isfinite(float(rows[c][used - 1])) for c in columns)
        if used < wanted or not finite:
            status = "failed"
            error = f"the run ended at t = {reached:.6g} s" + ("" if finite else " (non-finite values)")
    return {"engine": "fmpy-ssp", "package": f"fmpy {version('fmpy')}", "status": status, "error": error,
            "t_reached_s": reached, "wall_time_s": wall, "step_s": step,
            "steps_past_stop": max(0, len(rows) - round(K * h / step)) if rows is not None else 0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("engine", choices=tuple(PACKAGES))
    parser.add_argument("--system", type=Path, help="the .ssp (default: the one in this folder) or, for "
                        "libcosim, OspSystemStructure.xml")
    parser.add_argument("--t-end", type=seconds, help="stop time [s] (default: the system's)")
    parser.add_argument("--record-interval", type=seconds, default=0.01, help="seconds between rows (default 0.01)")
    parser.add_argument("--parameter-set", help="Ecos: the parameter set to apply (default: the only one in the file)")
    parser.add_argument("--step", type=seconds,
                        help="fmpy-ssp: the one step size of every FMU (default: the base step)")
    parser.add_argument("--out", type=Path, help="results directory (default: results-<engine>)")
    args = parser.parse_args(argv)
    try:
        package = PACKAGES[args.engine]
        if importlib.util.find_spec(package) is None:
            raise BadInput(f"{args.engine} needs the Python package {package} in this Python "
                           f"({sys.executable}): pip install {package}")
        path = args.system
        if path is None:
            found = sorted(HERE.glob("*.ssp"))
            if len(found) != 1:
                raise BadInput(f"{HERE}: expected one .ssp file, found {len(found)}; pass --system")
            path = found[0]
        if not path.is_file():
            raise BadInput(f"{path}: not found")
        try:
            info = read_osp(path) if path.suffix.lower() == ".xml" else read_ssp(path)
        except (zipfile.BadZipFile, ET.ParseError, KeyError, OSError, RecursionError) as exc:
            raise BadInput(f"{path}: not a readable system file ({type(exc).__name__}: {exc})") from None
        if not info["base_step"] > 0:
            raise BadInput(f"{path}: base step {info['base_step']!r} s must be > 0")
        t_end = args.t_end if args.t_end is not None else info["stop"]
        if t_end is None or not info["start"] < t_end <= info["start"] + MAX_RUN_S:
            raise BadInput(f"stop time {t_end!r} s must be > the start time {info['start']!r} s and at most "
                           f"{MAX_RUN_S:g} s after it")
        K = ticks(t_end - info["start"], info["base_step"], "run length")
        every = ticks(args.record_interval, info["base_step"], "record interval")
        if K % every:
            raise BadInput(f"run length {t_end - info['start']!r} s is not a whole number of record intervals")
        out = args.out or Path(f"results-{args.engine}")
        out.mkdir(parents=True, exist_ok=True)

        def writer_for(columns):
            return Writer(out / "results.csv", columns)
        if args.engine == "libcosim":
            summary = run_libcosim(path, info, K, every, writer_for)
        elif args.engine == "ecos":
            summary = run_ecos(path, info, K, every, writer_for, args.parameter_set)
        else:
            summary = run_fmpy_ssp(path, info, K, every, writer_for, args.step)
    except BadInput as exc:
        print(f"run_engine: error: {exc}", file=sys.stderr)
        return 2
    summary.update({"system": str(path), "t_end_s": t_end, "base_step_s": info["base_step"],
                    "step_sizes_s": {c["name"]: c["step"] for c in info["components"]}})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: summary[k] for k in ("engine", "status", "error", "t_reached_s", "wall_time_s")}))
    return 0 if summary["status"] == "ok" else 1


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # Skip interpreter teardown: pythonfmu 0.7.0's library destructor can write into freed memory at
    # process exit when no host calls its finalizePythonInterpreter (docs/fmus.md); results are on disk.
    os._exit(code)

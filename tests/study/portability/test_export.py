"""triwheel export: the bundle's SSP and OspSystemStructure.xml say what the engines need, and read back."""

import re
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fmpy.ssp.ssd import read_ssd

from triwheel.core.osp import OSP_NS
from triwheel.core.ssp import NS, read_system
from triwheel.study.cli.main import main
from triwheel.study.portability.export import export_bundle

from ...system_packages import require
from .conftest import run_engine

pytestmark = pytest.mark.fmu


def test_ssp_reads_back_as_the_exported_system(soft_bundle):
    system, connectors = read_system(soft_bundle.ssp)
    original = soft_bundle.system
    assert [c.name for c in system.components] == [c.name for c in original.components]
    # step sizes and parameters are written with repr: the round trip is exact
    assert [c.step_size for c in system.components] == [0.1, 0.01, 0.001]
    assert system.base_step == 0.001 and system.stop_time == 45.0
    assert system.component("DynamicController").parameters == {"K_s2": 5.0}
    assert system.connections == original.connections
    for conn in system.connections:     # every connected variable is declared, typed, with its unit
        kind, vtype, unit = connectors[conn.start_component][conn.start_variable]
        assert (kind, vtype) == ("output", "Real") and connectors[conn.end_component][conn.end_variable] == (
            "input", "Real", unit)
    with zipfile.ZipFile(soft_bundle.ssp) as zf:
        names = set(zf.namelist())
        ssd = zf.read("SystemStructure.ssd").decode()
    assert {f"resources/{p.name}" for p in soft_bundle.fmus.values()} <= names
    # libcosim and Ecos match prefixes literally: all four declared on the root element
    root_tag = re.search(r"<ssd:SystemStructureDescription[^>]*>", ssd).group(0)
    for prefix in ("ssd", "ssc", "ssv", "osp"):
        assert f'xmlns:{prefix}="{NS[prefix]}"' in root_tag
    assert '<osp:FixedStepAlgorithm baseStepSize="0.001"' in ssd
    # the parameter is a Real (an int 5 would be written as ssv:Integer, which the FMU rejects)
    assert re.search(r'<ssv:ParameterSet version="1.0" name="parameters">\s*<ssv:Parameters>\s*'
                     r'<ssv:Parameter name="K_s2">\s*<ssv:Real value="5.0"', ssd)


def test_ssd_of_the_default_bundle_suits_omsimulator_too(fmu_dir, tmp_path):
    """At the base step (the default export) no component carries an annotation (OMSimulator's command
    line refuses any), the system carries OMSimulator's fixed-step master at the base step beside the
    OSP algorithm, and the file reads back with every component at the base step."""
    from triwheel.study.section_v.scenario import section_v_system, with_built_fmus
    bundle = export_bundle(with_built_fmus(section_v_system(), fmu_dir), tmp_path / "bundle")
    with zipfile.ZipFile(bundle.ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    assert root.findall(".//ssd:Component/ssd:Annotations", NS) == []
    master = root.find("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/oms:Annotations/"
                       "oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert master is not None and master.get("stepSize") == "0.001" and master.get("description") == "oms-ma"
    assert root.find("ssd:DefaultExperiment", NS).get("stopTime") == "45.0"
    system, _ = read_system(bundle.ssp)
    assert [c.step_size for c in system.components] == [0.001] * 3 and system.base_step == 0.001
    readme = bundle.readme.read_text()
    assert "## The communication step: 0.001 s" in readme and "I_m / K_s2 = 9 ms" in readme


def test_each_fmu_documents_the_communication_step(fmu_dir):
    for model in ("Plant", "DynamicController", "KinematicCompensator"):
        with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as zf:
            page = zf.read("documentation/index.html").decode()
        assert "Communicate every 1 ms" in page and "I_m / K_s2 = 9 ms" in page and "10 ms or more" in page


def test_osp_system_structure_has_the_same_system(soft_bundle):
    root = ET.parse(soft_bundle.osp).getroot()
    ns = {"o": OSP_NS}
    assert root.tag == f"{{{OSP_NS}}}OspSystemStructure" and root.get("version") == "0.1"
    assert float(root.find("o:BaseStepSize", ns).text) == 0.001
    sims = {s.get("name"): s for s in root.findall("o:Simulators/o:Simulator", ns)}
    assert {n: float(s.get("stepSize")) for n, s in sims.items()} == {
        "KinematicCompensator": 0.1, "DynamicController": 0.01, "Plant": 0.001}
    for sim in sims.values():
        assert (soft_bundle.out_dir / sim.get("source")).is_file()
    init = sims["DynamicController"].find("o:InitialValues/o:InitialValue", ns)
    assert init.get("variable") == "K_s2" and init.find("o:Real", ns).get("value") == "5.0"
    pairs = [tuple((v.get("simulator"), v.get("name"), v.get("causality")) for v in vc.findall("o:Variable", ns))
             for vc in root.findall("o:Connections/o:VariableConnection", ns)]
    expected = [((c.start_component, c.start_variable, "output"), (c.end_component, c.end_variable, "input"))
                for c in soft_bundle.system.connections]
    assert pairs == expected
    readme = soft_bundle.readme.read_text()
    for needle in ("libcosim", "Ecos", "simulate_fmu", "output_interval", "LD_PRELOAD", soft_bundle.ssp.name):
        assert needle in readme
    assert "$" not in readme.replace("$(", "")      # every template placeholder was filled


def test_export_command(section_v_fmus, fmu_dir, tmp_path, capsys):
    out = tmp_path / "bundle"
    assert main(["export", "--out", str(out), "--fmu-dir", str(fmu_dir), "--set", "DynamicController.K_s2=5"]) == 0
    system, _ = read_system(out / "SectionV.ssp")
    assert system.component("DynamicController").parameters == {"K_s2": 5.0}
    assert sorted(p.name for p in (out / "fmus").iterdir()) == ["DynamicController.fmu", "KinematicCompensator.fmu",
                                                              "Plant.fmu"]
    assert main(["export", "--out", str(tmp_path / "b2"), "--fmu-dir", str(fmu_dir), "--set",
                 "DynamicController.K_s9=5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # one line, no traceback (lines before it can only be "triwheel: built ..." if the sources changed)
    assert err[-1].startswith("triwheel: error: --set 'DynamicController.K_s9=5': DynamicController has no "
                              "parameter 'K_s9'")
    assert not any("Traceback" in line for line in err)


def test_export_rejects_an_unknown_parameter_binding(section_v_fmus, fmu_dir, tmp_path):
    from triwheel.core.errors import BadSystemError
    system = section_v_fmus.with_parameters({"Plant": {"no_such": 1.0}})
    with pytest.raises(BadSystemError, match="Plant: its FMU has no parameter 'no_such'"):
        export_bundle(system, tmp_path)


def test_the_ssd_declares_units_and_validates_against_the_ssp_schema(section_v_fmus, fmu_dir, tmp_path):
    bundle = export_bundle(section_v_fmus, tmp_path)
    ssd = read_ssd(str(bundle.ssp), validate=True)           # fmpy checks it against the SSP 1.0 XSD
    units = {u.name: u for u in ssd.units}
    assert units["N.m"].kg == 1 and units["N.m"].m == 2 and units["N.m"].s == -2
    with zipfile.ZipFile(bundle.ssp) as zf:
        text = zf.read("SystemStructure.ssd").decode()
    assert re.search(r'<ssd:Connector name="tau1" kind="output">\s*<ssc:Real unit="N.m"', text)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_parameters_in_ssv_files_act_as_the_inline_ones(section_v_fmus, fmu_dir, tmp_path, engine):
    if engine == "ecos":
        require("libtbb12")
    system = section_v_fmus.with_parameters({"DynamicController": {"K_s2": 5.0}})
    csv = {}
    for files in (False, True):
        bundle = export_bundle(system, tmp_path / f"files-{files}", parameter_files=files)
        proc, summary = run_engine(bundle, engine, tmp_path / f"run-{files}", "--t-end", "1")
        assert proc.returncode == 0 and summary["status"] == "ok", proc.stderr[-1000:]
        csv[files] = (tmp_path / f"run-{files}" / "results.csv").read_bytes()
    with zipfile.ZipFile(bundle.ssp) as zf:
        assert "resources/DynamicController.ssv" in zf.namelist()
    assert csv[True] == csv[False]
    # and the binding acts: with the paper's K_s2 the same second differs
    paper = export_bundle(section_v_fmus, tmp_path / "paper")
    run_engine(paper, engine, tmp_path / "run-paper", "--t-end", "1")
    assert (tmp_path / "run-paper" / "results.csv").read_bytes() != csv[True]


def test_the_bundle_readme_holds_no_path_of_the_exporting_machine(section_v_fmus, fmu_dir, tmp_path):
    import sys
    bundle = export_bundle(section_v_fmus, tmp_path / "bundle")
    text = bundle.readme.read_text()
    for local in (str(tmp_path), sys.prefix, sys.executable, str(fmu_dir)):
        assert local not in text
    assert "python3 host_env.py" in text and (bundle.out_dir / "host_env.py").is_file()


@pytest.mark.parametrize("options, expected", [
    (["--t-end", "inf"], "argument --t-end: 'inf': expected a finite number of seconds"),
    (["--t-end", "nan"], "argument --t-end: 'nan': expected a finite number of seconds"),
    (["--record-interval=-inf"], "argument --record-interval: '-inf': expected a finite number of seconds"),
    (["--step", "1e999"], "argument --step: '1e999': expected a finite number of seconds"),
    (["--t-end", "1e300"], "stop time 1e+300 s must be > the start time 0.0 s and at most 86400 s after it"),
    (["--t-end", "0"], "stop time 0.0 s must be > the start time 0.0 s"),
    (["--record-interval", "1e-300"], "record interval 1e-300 s is not a positive whole multiple of the base step"),
    (["--system", "SystemStructure.ssd"], "SystemStructure.ssd: not found"),
])
def test_run_engine_refuses_bad_options_before_writing(soft_bundle, tmp_path, options, expected):
    proc, summary = run_engine(soft_bundle, "fmpy-ssp", tmp_path / "out", *options, timeout=60)
    assert proc.returncode == 2 and expected in proc.stderr and "Traceback" not in proc.stderr
    assert summary is None and not (tmp_path / "out").exists()


def test_run_engine_refuses_a_damaged_system_file(soft_bundle, tmp_path):
    damaged = tmp_path / "damaged.ssp"
    damaged.write_bytes(soft_bundle.ssp.read_bytes()[:1000])
    proc, _ = run_engine(soft_bundle, "fmpy-ssp", tmp_path / "out", "--system", str(damaged), timeout=60)
    assert proc.returncode == 2 and "damaged.ssp: not a readable system file (BadZipFile" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_run_engine_names_a_missing_engine_package(soft_bundle, tmp_path):
    proc = subprocess.run([sys.executable, "-I", "-S", str(soft_bundle.runner), "fmpy-ssp", "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "fmpy-ssp needs the Python package fmpy in this Python" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_export_with_its_defaults_in_an_empty_folder(fmu_dir, tmp_path, monkeypatch, capsys):
    """The first command of the third-party path, as a new user types it: no option at all."""
    monkeypatch.chdir(tmp_path)
    assert main(["export", "-q"]) == 0
    out = capsys.readouterr().out
    (bundle,) = (tmp_path / "results").iterdir()
    assert bundle.name.startswith("bundle-SectionV-") and f"bundle {Path('results') / bundle.name}:" in out
    names = sorted(p.relative_to(bundle).as_posix() for p in bundle.rglob("*") if p.is_file())
    assert {"SectionV.ssp", "OspSystemStructure.xml", "run_engine.py", "host_env.py", "README.md",
            "fmus/Plant.fmu", "fmus/DynamicController.fmu", "fmus/KinematicCompensator.fmu"} <= set(names)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]         # nothing written beside it

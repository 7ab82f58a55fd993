"""What a built FMU says of itself to a tool user holding only the ``.fmu``.

Added to each FMU after pythonfmu built it (from its finished model description, so the page and
the model description cannot disagree): ``documentation/index.html`` (what the FMU is, its
variables with units, what it needs, the communication step to take, how to read its log),
``resources/requirements.txt`` (what pythonfmu's ``deploy`` installs) and the model description's
``generationDateAndTime``.
"""

import os
import re
from datetime import datetime, timezone
from html import escape
from pathlib import Path
from xml.etree import ElementTree as ET

from .requirements import NEEDS, PACKAGES_MIN, PYTHON_MIN

#: The communication step every FMU is documented for: the plant's step (Section V's base step) [s].
COMMUNICATION_STEP = 1e-3
#: The torque delay from which the Section V loop diverges, measured (docs/coupling.md): one
#: controller period [s].
DIVERGING_DELAY = 1e-2
#: What each FMU is, in the hierarchy of the paper's Fig. 3.
ROLES = {
    "KinematicCompensator": "the kinematic level: the cubic B-spline motion planner and the fuzzy compensator "
                            "(eqs. 33-35, Table I), sampling the measured posture every 100 ms and giving the "
                            "corrected references to the dynamic controller",
    "DynamicController": "the dynamic level: the adaptive sliding-mode controller (eqs. 37-40), sampling every "
                         "10 ms and giving the wheel torques to the plant",
    "Plant": "the robot: reduced Appell dynamics (eq. 31/36) and nonholonomic kinematics (eq. 32), integrated "
             "with an internal step of 1 ms, giving the posture and the wheel rates",
}


def steering_time_constant(plant_values: dict | None = None, controller_values: dict | None = None) -> float:
    """I_m / K_s2 [s]: the time constant of the steering loop the controller's torque closes (I_m of
    the plant, K_s2 of the controller, from their parameter values; default: the defaults)."""
    from ..components.configure import parameters
    from ..components.controller import ControllerParameters
    from ..components.plant import PlantParameters
    plant = parameters("Plant", dict(plant_values or {}))
    controller = parameters("DynamicController", dict(controller_values or {}))
    assert isinstance(plant, PlantParameters) and isinstance(controller, ControllerParameters)
    return plant.robot.I_m / controller.K_s[1]


def requirements_txt(model: str) -> str:
    """``resources/requirements.txt``: the packages the FMU imports, at the versions it is tested with."""
    return "".join(f"{name}>={'.'.join(map(str, PACKAGES_MIN[name]))}\n" for name in NEEDS[model])


def generation_date(sources) -> datetime:
    """When the FMU was generated, reproducibly: ``SOURCE_DATE_EPOCH`` if set (the reproducible-builds
    convention), else the newest modification time of the sources it packages."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "")
    stamp = int(epoch) if epoch.isdigit() else int(max(Path(p).stat().st_mtime for p in sources))
    return datetime.fromtimestamp(stamp, tz=timezone.utc)


def _variable_rows(root: ET.Element) -> dict:
    """{causality: [(name, type, unit, start, description)]} of the model description's variables."""
    rows: dict = {"input": [], "output": [], "parameter": []}
    for v in root.iter("ScalarVariable"):
        typed = next(iter(v))
        rows.setdefault(v.get("causality", "local"), []).append(
            (v.get("name", ""), typed.tag, typed.get("unit", ""), typed.get("start", ""), v.get("description", "")))
    return rows


def index_html(model: str, model_description: bytes) -> str:
    """The FMU's ``documentation/index.html``."""
    root = ET.fromstring(model_description)
    experiment = root.find("DefaultExperiment")
    step = float(experiment.get("stepSize", "0")) if experiment is not None else 0.0
    tau = steering_time_constant()
    tables = []
    for causality, rows in _variable_rows(root).items():
        if not rows:
            continue
        body = "\n".join(f"<tr><td><code>{escape(n)}</code></td><td>{t}</td><td>{escape(u)}</td>"
                         f"<td>{escape(s)}</td><td>{escape(d)}</td></tr>" for n, t, u, s, d in rows)
        tables.append(f"<h3>{causality}s ({len(rows)})</h3>\n<table>\n<tr><th>name</th><th>type</th><th>unit</th>"
                      f"<th>start</th><th>description</th></tr>\n{body}\n</table>")
    python = ".".join(map(str, PYTHON_MIN))
    packages = " and ".join(f"{name} &gt;= {'.'.join(map(str, PACKAGES_MIN[name]))}" for name in NEEDS[model])
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{escape(model)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left;font-size:90%}}</style></head><body>
<h1>{escape(model)}: a triwheel FMU</h1>
<p>{escape(root.get("description", ""))}.</p>
<p>One level of the hierarchical tracking controller of a tri-wheeled robot (Tsai, Wang and Chang):
{escape(ROLES[model])}. An FMI 2.0 co-simulation FMU, generated by {escape(root.get("generationTool", ""))}.
The three FMUs (KinematicCompensator, DynamicController, Plant) are meant to be coupled as triwheel's
exported system does (<code>triwheel export</code> writes it as SSP).</p>

<h2>Communicate every {COMMUNICATION_STEP * 1e3:g} ms</h2>
<p>Couple the three FMUs with a communication step of {COMMUNICATION_STEP * 1e3:g} ms
({COMMUNICATION_STEP!r} s), whatever this FMU's own sampling period (its
<code>DefaultExperiment stepSize</code>, {step:g} s): an FMU that samples slower still samples at its own
period (its <code>sample_period</code> parameter) and holds its outputs in between.</p>
<p>Why: in a master that moves values only between steps (libcosim, Ecos, FMPy's SSP master, OMSimulator,
an FMU container), the controller's torque reaches the plant one communication step late. The steering loop
that torque closes has the time constant I_m / K_s2 = {tau * 1e3:.3g} ms with the default parameters, and a
torque delay of {DIVERGING_DELAY * 1e3:g} ms or more makes the loop diverge within a second; so does a tool
that takes the largest <code>DefaultExperiment</code> step of the three FMUs (100 ms) as its communication step.
At {COMMUNICATION_STEP * 1e3:g} ms the loop tracks.</p>

<h2>Variables</h2>
<p>SI units (angles in rad); each variable's unit is its <code>unit</code> attribute.</p>
{chr(10).join(tables)}

<h2>Requirements</h2>
<p>The FMU runs Python code: in a Python host, in that Python (Python &gt;= {python} with {packages},
listed in <code>resources/requirements.txt</code>, which <code>pythonfmu deploy</code> installs); in a C/C++
host, in the libpython the FMU finds itself, or in the interpreter a standalone FMU carries.</p>

<h2>Reading its log</h2>
<p>A call the FMU refuses returns <code>fmi2Error</code> and logs why under the category
<code>logStatusError</code>, with logging off too: a wrong value reference or type, a parameter out of its
range at <code>fmi2ExitInitializationMode</code> (named, with the value and what was expected), a state that
diverges in <code>fmi2DoStep</code> (the time and the values), a step longer than one step may be, or what this
Python lacks at <code>fmi2Instantiate</code>. With <code>fmi2SetDebugLogging</code> on, the categories
<code>logStatusWarning</code>, <code>logStatusDiscard</code>, <code>logStatusFatal</code> and <code>logAll</code>
choose what else is logged. Messages are passed to the host's logger as data (<code>"%s"</code>), so a
<code>%</code> in a message is printed, never read as a format.</p>
</body></html>
"""


def add_to(entries: dict[str, bytes], model: str, sources) -> None:
    """Add the documentation, the requirements and the generation date to a built FMU's entries
    ({name: bytes}, which the build then writes in order)."""
    date = generation_date(sources).strftime("%Y-%m-%dT%H:%M:%SZ")
    md = entries["modelDescription.xml"].decode("utf-8")
    md = re.sub(r'\s+generationDateAndTime="[^"]*"', "", md)
    md = md.replace("<fmiModelDescription ", f'<fmiModelDescription generationDateAndTime="{date}" ', 1)
    entries["modelDescription.xml"] = md.encode("utf-8")
    entries["documentation/index.html"] = index_html(model, entries["modelDescription.xml"]).encode("utf-8")
    entries["resources/requirements.txt"] = requirements_txt(model).encode("utf-8")

"""The default exported bundle, with the paper's gains, tracks the path in third-party masters.

Each FMU of the default bundle communicates at the base step (1 ms) and samples at its own
period, so libcosim's fixed-step algorithm and FMPy's single-rate SSP master add one
millisecond of delay, well inside the steering loop's 9 ms time constant. Over the 45 s of
Section V each engine must stay on the path: final position error and second-half RMS each
below 10 cm (triwheel's own sampled master: 0.3 cm and 1.9 cm). These runs take 20-60 s each:
marked slow (CI runs them).
"""

import pytest

from triwheel.components.configure import BUILDERS
from triwheel.core.ssp import read_system
from triwheel.study.portability.compare import score
from triwheel.study.portability.export import export_bundle
from triwheel.study.section_v.scenario import section_v_system, with_built_fmus

from ...system_packages import require
from .conftest import load_csv, run_engine

pytestmark = [pytest.mark.fmu, pytest.mark.slow]
#: The bound on the final and the second-half RMS position error [m] that each engine must meet.
ON_THE_PATH = 0.10
T_END = 45.0


@pytest.fixture(scope="module")
def default_bundle(fmu_dir, tmp_path_factory):
    return export_bundle(with_built_fmus(section_v_system(), fmu_dir), tmp_path_factory.mktemp("default-bundle"))


def test_the_default_bundle_communicates_at_the_base_step(default_bundle):
    system, _ = read_system(default_bundle.ssp)
    assert {c.name: c.step_size for c in system.components} == {
        "KinematicCompensator": 0.001, "DynamicController": 0.001, "Plant": 0.001}
    assert all(not c.parameters for c in system.components)           # the paper's gains: no bindings


@pytest.mark.parametrize("engine", ["libcosim", "ecos", "fmpy-ssp"])
def test_an_engine_tracks_the_path_with_the_paper_gains(default_bundle, engine, tmp_path):
    if engine == "ecos":
        require("libtbb12")
    proc, summary = run_engine(default_bundle, engine, tmp_path / engine, "--t-end", str(T_END), timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert summary["status"] == "ok" and summary["t_reached_s"] == pytest.approx(T_END, abs=1e-6)
    compensator = BUILDERS["KinematicCompensator"]({})
    scored = score(load_csv(tmp_path / engine / "results.csv"), compensator.planner,
                   compensator.params.sample_period, 0.0, T_END)
    assert scored["position_error_final_m"] < ON_THE_PATH
    assert scored["position_error_rms_second_half_m"] < ON_THE_PATH

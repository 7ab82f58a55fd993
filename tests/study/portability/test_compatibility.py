"""The compatibility information: reference files in the FMI cross-check format, the validation band, the command."""

import json

import numpy as np
import pytest
from fmpy.util import read_csv, read_ref_opt_file, write_csv

from . import compatibility

pytestmark = pytest.mark.fmu
#: The reference run's length: the command's (5 s: 50 compensator samples). The compensator's outputs
#: that depend directly on its inputs differ between the coupled run and a replay of its inputs (read
#: after the step, evaluated at the new sample with the previous inputs): within the band over 5 s,
#: not over a run of a few samples, whose band is narrower in time than one sample.
T_SHORT = compatibility.T_END


@pytest.fixture(scope="module")
def references(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("compat")
    return out, compatibility.reference_files(fmu_dir, out, t_end=T_SHORT)


def test_each_fmu_has_its_reference_files_in_the_cross_check_format(references):
    out, facts = references
    assert set(facts) == set(compatibility.MODELS)
    for model, f in facts.items():
        opt = read_ref_opt_file(str(out / model / f"{model}_ref.opt"))
        assert opt["StartTime"] == 0.0 and opt["StopTime"] == T_SHORT and opt["StepSize"] == f["step"]
        inputs = read_csv(str(out / model / f"{model}_in.csv"))
        ref = read_csv(str(out / model / f"{model}_ref.csv"))
        assert list(inputs.dtype.names) == ["time", *f["inputs"]] and list(ref.dtype.names) == ["time", *f["outputs"]]
        # a row at each of the FMU's communication points, from 0 to the stop time
        assert len(ref) == len(inputs) == round(T_SHORT / f["step"]) + 1
        assert ref["time"][-1] == pytest.approx(T_SHORT, abs=1e-12)
    plant_in = read_csv(str(out / "Plant" / "Plant_in.csv"))
    assert np.any(plant_in["tau1"] != 0.0)                              # the controller's torques, recorded


def test_fmpy_replaying_the_inputs_passes_the_band_and_a_changed_result_fails(references, fmu_dir, tmp_path):
    out, facts = references
    for model in ("Plant", "KinematicCompensator"):
        ref = out / model
        result = compatibility.fmpy_alone(fmu_dir / f"{model}.fmu", model, facts[model], ref, tmp_path / model)
        assert compatibility.check(result, ref / f"{model}_ref.csv", T_SHORT)["status"] == "passed", model
    # the band is 10 % of a signal's range: an output 1.5 times as large leaves it
    data = read_csv(str(tmp_path / "Plant" / "Plant_out.csv"))
    data["theta"] = data["theta"] * 1.5
    write_csv(str(tmp_path / "changed.csv"), data)
    checked = compatibility.check(tmp_path / "changed.csv", out / "Plant" / "Plant_ref.csv", T_SHORT)
    assert checked["status"] == "failed" and checked["outside"] > 0


def test_the_table_goes_between_its_lines_in_a_document(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text(f"# t\n\n{compatibility.TABLE_START}\nold\n{compatibility.TABLE_END}\n\nafter\n")
    rows = [{"fmu": "Plant", "importer": "x", "version": "1", "kind": "ordinary", "status": "passed",
             "outside": 0.0, "signals": 7}]
    compatibility.insert_table(doc, compatibility.table(rows))
    text = doc.read_text()
    assert "old" not in text and "| Plant | x | 1 | ordinary | passed | 0 of 7 signals |" in text
    assert text.endswith("\n\nafter\n")


@pytest.mark.slow
def test_the_command_regenerates_everything_with_the_engines_here(tmp_path):
    """Without --hosts: FMPy (each FMU alone), libcosim, Ecos and the project's C host on the system.
    FMPy's SSP master starts the loop without exchanging values first: its trajectory leaves the band."""
    assert compatibility.main(["--out", str(tmp_path / "c")]) in (0, 1)
    results = json.loads((tmp_path / "c" / "results.json").read_text())
    status = {(r["fmu"], r["importer"], r["kind"]): r["status"] for r in results["rows"]}
    for model in compatibility.MODELS:
        assert status[model, "FMPy simulate_fmu", "ordinary"] == "passed"
    system = "SectionV (system)"
    assert status[system, "libcosim", "ordinary"] == status[system, "Ecos", "ordinary"] == "passed"
    assert status[system, "triwheel's C host (fmi_host.c, jacobi)", "ordinary"] == "passed"
    assert "| Plant | FMPy simulate_fmu |" in (tmp_path / "c" / "compatibility.md").read_text()

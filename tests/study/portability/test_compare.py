"""triwheel compare: every engine scored the same way, each engine's folder owned by this compare."""

import json
import subprocess
import sys

import pytest

from triwheel.study.cli.main import main
from triwheel.study.portability import compare as compare_module

pytestmark = pytest.mark.fmu

#: Short enough for the default test run, long enough for 5 compensator samples.
T_END = "0.5"


def _rows(out):
    return {r["engine"]: r for r in json.loads((out / "compare.json").read_text())["rows"]}


def test_compare_into_a_relative_folder_scores_each_engine(fmu_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(["compare", "--fmu-dir", str(fmu_dir), "--engines", "sampled,fmpy-ssp", "--t-end", T_END,
                 "--out", "cmp", "-v"])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err
    rows = _rows(tmp_path / "cmp")
    assert rows["sampled"]["status"] == "ok" and rows["fmpy-ssp"]["status"] == "ok", rows
    # the same FMUs on the same path; fmpy-ssp adds one base step (1 ms) of delay in each loop, which
    # moves the 10 m start-up error by 0.3 % at 0.5 s (measured): a bound of 1 % catches a wrong scoring
    # (another instant, another path) without flagging that delay
    a, b = rows["sampled"]["position_error_final_m"], rows["fmpy-ssp"]["position_error_final_m"]
    assert abs(a - b) <= 0.01 * a
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 0
    table = (tmp_path / "cmp" / "compare.md").read_text().splitlines()
    assert len({line.count("|") for line in table}) == 1                   # every row has every cell


def test_an_engine_killed_in_a_second_compare_does_not_show_the_first_result(fmu_dir, tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    args = ["compare", "--fmu-dir", str(fmu_dir), "--engines", "fmpy-ssp", "--t-end", T_END, "--out", str(out), "-q"]
    assert main(args) == 0 and _rows(out)["fmpy-ssp"]["status"] == "ok"
    real = subprocess.Popen

    def killed_engine(cmd, **kwargs):          # the engine dies before it writes anything
        return real([sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGKILL)"], **kwargs)
    monkeypatch.setattr(compare_module.subprocess, "Popen", killed_engine)
    assert main(args + ["--overwrite"]) == 1
    row = _rows(out)["fmpy-ssp"]
    assert row["status"] == "failed" and row["error"].startswith("fmpy-ssp ended without a result")
    assert not (out / "fmpy-ssp" / "summary.json").exists()

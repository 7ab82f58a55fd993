"""The triwheel CLI, end to end through main([...])."""

import json

import pytest

from triwheel.study.cli.main import main


def test_run_in_process_short(tmp_path, capsys):
    code = main(["run", "--in-process", "--t-end", "2", "--out", str(tmp_path), "--no-progress",
                 "--set", "DynamicController.K_s1=12", "--noise", "--seed", "3"])
    assert code == 0
    params = json.loads((tmp_path / "parameters.json").read_text())
    assert params["DynamicController"]["K_s1"] == 12.0
    assert params["KinematicCompensator"]["noise"] is True and params["KinematicCompensator"]["seed"] == 3
    assert json.loads((tmp_path / "summary.json").read_text())["t_reached_s"] == pytest.approx(2.0)
    captured = capsys.readouterr()
    assert "position error final" in captured.out and "has no effect" not in captured.err


def test_seed_without_noise_is_warned_about(tmp_path, capsys):
    code = main(["run", "--in-process", "--t-end", "0.5", "--out", str(tmp_path), "--no-progress", "--seed", "3"])
    assert code == 0
    assert "warning: --seed 3 has no effect: sensor noise is off (add --noise)" in capsys.readouterr().err


@pytest.mark.parametrize("argv,message", [
    (["--t-end", "0"], "--t-end 0.0: must be > 0.0"),
    (["--t-end", "-3"], "must be >"),
    (["--set", "Plant.nope=1"], "Plant has no parameter 'nope'"),
    (["--set", "Nobody.a=1"], "no component 'Nobody'"),
    (["--set", "Plant.m_p=heavy"], "'heavy' is not a Real"),
    (["--set", "Plant.m_p=nan"], "'nan' is not finite"),
    (["--set", "Plant.m_p"], "expected component.parameter=value"),
    (["--set", "Plant.m_p=-5"], "m_p = -5.0 must be > 0"),
    (["--set", "DynamicController.Gamma2=0"], r"component DynamicController: parameter Gamma2 = 0.0 must be > 0"),
    (["--set", "KinematicCompensator.rule_file=/nonexistent.toml"], "cannot read the rule file"),
    (["--seed", "-1"], r"--seed -1: must be in \[0, 2147483647\]"),
    (["--coupling", "magic"], "invalid choice"),
])
def test_bad_input_exits_2_with_a_message(tmp_path, capsys, argv, message):
    code = main(["run", "--in-process", "--out", str(tmp_path / "out"), "--no-progress", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert message.replace("\\", "") in err or __import__("re").search(message, err), err
    assert "Traceback" not in err


def test_unwritable_output_directory(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = main(["run", "--in-process", "--t-end", "1", "--out", str(blocker / "sub"), "--no-progress"])
    assert code == 2 and "cannot be created: Not a directory" in capsys.readouterr().err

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


def test_version_is_the_package_metadata(capsys):
    from importlib.metadata import version

    import triwheel
    with pytest.raises(SystemExit) as info:
        _parse(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"triwheel {triwheel.__version__}"
    assert triwheel.__version__ == version("triwheel")


def _parse(argv):
    from triwheel.study.cli.main import build_parser
    return build_parser().parse_args(argv)


def test_python_m_triwheel_is_the_command_and_help_loads_no_heavy_library():
    import subprocess
    import sys
    code = ("import runpy, sys; sys.argv = ['triwheel', '--help']\n"
            "try:\n    runpy.run_module('triwheel', run_name='__main__')\n"
            "except SystemExit as exc:\n    code = exc.code\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules}\n"
            "               & {'numpy', 'scipy', 'matplotlib', 'dask', 'fmpy'})\n"
            "print('HEAVY', heavy, 'CODE', code)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "usage: triwheel" in proc.stdout and "exit codes:" in proc.stdout
    assert "HEAVY [] CODE 0" in proc.stdout, proc.stdout[-500:] + proc.stderr[-500:]
    proc = subprocess.run([sys.executable, "-m", "triwheel", "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("triwheel ")


def test_errors_go_to_stderr_and_the_result_to_stdout(tmp_path, capsys):
    assert main(["run", "--in-process", "--t-end", "-1", "--out", str(tmp_path / "r")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("triwheel: error: --t-end -1.0")

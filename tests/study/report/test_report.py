"""``triwheel report``: its per-run metrics, its in-process task, its rule files, the checks' falsifiers,
and (slow) the whole command on a tiny setting.

The end-to-end test runs the plan with 6 held-out seeds and 2 s runs through a 2-worker
LocalCluster (about 400 runs, a minute): marked slow. Its numbers mean nothing for the paper
(2 s of 45); it checks that every part is there, computed from the runs, and that the FMUs and
the in-process runs agree bit for bit.
"""

import base64
import json
import re

import numpy as np
import pytest

from triwheel.components import dynamics
from triwheel.components.fuzzy import FuzzyEngine, load_rule_base
from triwheel.study.cli.main import main
from triwheel.study.report import checks as report_checks
from triwheel.study.report.analysis import run_metrics
from triwheel.study.report.html import SECTIONS
from triwheel.study.report.plan import PlannedRun
from triwheel.study.report.rules import dumps, max_compensation, rule_text, write_variants
from triwheel.study.report.runs import execute_in_process, make_task
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import ROLES, section_v_system

PNG = b"\x89PNG\r\n\x1a\n"


def _series(x, y, xd, yd, theta=None, theta_d=None):
    n = len(x)
    t = np.arange(n) * 0.1
    zero = np.zeros(n)
    return {"time": t, ROLES["x"]: np.asarray(x, float), ROLES["y"]: np.asarray(y, float),
            ROLES["theta"]: zero if theta is None else theta, ROLES["phi"]: zero,
            ROLES["x_d"]: np.asarray(xd, float), ROLES["y_d"]: np.asarray(yd, float),
            ROLES["theta_d"]: zero if theta_d is None else theta_d, ROLES["phi_d"]: zero, ROLES["t_sample"]: t}


def test_error_drift_tells_a_shifted_path_from_a_scaled_one():
    s = np.linspace(0.0, 2 * np.pi, 451)
    xd, yd = 10 * np.cos(s), 10 * np.sin(s)                    # a circle of 10 m
    summary = {"status": "ok", "position_error_rms_second_half_m": 1.0}
    shifted = run_metrics(summary, _series(xd + 3.0, yd - 4.0, xd, yd), 0.0, 45.0)
    scaled = run_metrics(summary, _series(1.5 * xd, 1.5 * yd, xd, yd), 0.0, 45.0)
    assert shifted["error_drift"] < 1e-12 and shifted["error_mean_second_half_m"] == pytest.approx(5.0)
    assert scaled["error_drift"] == pytest.approx(0.5, rel=1e-9)      # |1 - s| for a copy scaled by s
    # a heading that swings +-10 deg about the path: standard deviation 10 / sqrt(2)
    theta = np.radians(10.0) * np.sin(np.linspace(0, 40 * np.pi, 451))
    swing = run_metrics(summary, _series(xd, yd, xd, yd, theta=theta), 0.0, 45.0)
    assert swing["heading_error_std_second_half_deg"] == pytest.approx(10 / np.sqrt(2), rel=0.02)


def test_in_process_task_equals_a_plain_run_and_reads_its_rule_files(tmp_path):
    run = PlannedRun("x", "ablation", {"KinematicCompensator.noise": True, "KinematicCompensator.seed": 200_000},
                     rules={"omega_rule_file": "no_line_of_sight"}, series=True, labels={"seed": 200_000})
    texts = {"no_line_of_sight": (write_variants(tmp_path, rule_text())["no_line_of_sight"]).read_text()}
    out = execute_in_process(make_task(0, run, 2.0), texts)
    system = section_v_system().with_parameters({"KinematicCompensator": {
        "noise": True, "seed": 200_000, "omega_rule_file": str(tmp_path / "rules_no_line_of_sight.toml")}})
    plain = run_system(system, None, t_end=2.0, in_process=True, record_interval=0.1, keep_results=True,
                       figures=False)
    assert out["metrics"]["position_error_rms_second_half_m"] == plain.summary["position_error_rms_second_half_m"]
    assert np.array_equal(out["series"][ROLES["x"]], plain.results[ROLES["x"]])
    # the rule file acted: without it the run differs
    base = run_system(section_v_system().with_parameters({"KinematicCompensator": {"noise": True, "seed": 200_000}}),
                      None, t_end=2.0, in_process=True, record_interval=0.1, figures=False)
    assert base.summary["position_error_rms_second_half_m"] != plain.summary["position_error_rms_second_half_m"]


def test_checks_pass_on_the_model_and_fail_on_their_falsifiers(monkeypatch):
    assert report_checks.lemma1()["passed"] and report_checks.lemma2()["passed"]
    assert report_checks.lyapunov(n=50)["passed"]
    assert not report_checks.lemma2(mutant=True)["passed"]
    assert not report_checks.lyapunov(n=50, gamma_direct=True)["passed"]
    assert not report_checks.lemma1(Theta=(2.3, 1.6, 0.7, -0.001))["passed"]       # Theta_4 < 0: indefinite
    real_acc = dynamics.acceleration
    # a plant 10 % heavier in its acceleration than in its M: V_dot no longer equals -s'K_s s
    monkeypatch.setattr(dynamics, "acceleration", lambda phi, u1, u2, t1, t2, th, eta:
                        real_acc(phi, u1, u2, t1, t2, tuple(1.1 * v for v in th), eta))
    assert not report_checks.lyapunov(n=50)["passed"]


def test_ablation_rule_files(tmp_path):
    import tomllib
    text = rule_text()
    assert tomllib.loads(dumps(tomllib.loads(text))) == tomllib.loads(text)     # the writer round-trips
    paths = write_variants(tmp_path, text)
    assert max_compensation(paths["no_compensator"]) == 0.0                      # Delta u = 0 exactly
    rng = np.random.default_rng(7)
    no_los, no_heading = (FuzzyEngine(load_rule_base(paths[n])) for n in ("no_line_of_sight", "no_heading_error"))
    for _ in range(50):                  # the removed input has no effect: the same bits for any value of it
        th1, th2, a1, a2 = rng.uniform(-np.pi, np.pi, 4)
        d = rng.uniform(0, 30)
        assert no_los.infer(th1, a1, d) == no_los.infer(th1, a2, d)
        assert no_heading.infer(th1, a1, d) == no_heading.infer(th2, a1, d)
    # ... while the rule file in use depends on both
    full = FuzzyEngine(load_rule_base())
    assert full.infer(0.0, 1.5, 5.0) != full.infer(0.0, -1.5, 5.0)
    assert full.infer(0.5, 0.2, 5.0) != full.infer(-0.5, 0.2, 5.0)


def test_bad_seeds_is_a_usage_error(tmp_path, capsys):
    assert main(["report", "--seeds", "5", "--out", str(tmp_path)]) == 2
    assert "--seeds 5: must be a whole number from 6" in capsys.readouterr().err


@pytest.fixture(scope="module")
def small_report(tmp_path_factory, fmu_dir):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out), "--seeds", "6", "--t-end", "2", "--workers", "2",
                 "--fmu-dir", str(fmu_dir), "--no-progress"]) == 0
    return out


@pytest.mark.fmu
@pytest.mark.slow
def test_report_writes_every_section_with_embedded_figures(small_report):
    page = (small_report / "report.html").read_text()
    for sid in SECTIONS:
        assert f'<section id="{sid}">' in page, sid
    numbers = json.loads((small_report / "report.json").read_text())
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) == len(numbers["figures"]) >= 17
    assert all(base64.b64decode(i)[:8] == PNG for i in images)
    assert "src=\"http" not in page and "href=" not in page  # self-contained: nothing to fetch
    for name in ("rules_no_compensator.toml", "rules_no_line_of_sight.toml", "rules_no_heading_error.toml"):
        load_rule_base(small_report / name)
    assert len(json.loads((small_report / "runs.json").read_text())) == numbers["settings"]["runs"]


@pytest.mark.fmu
@pytest.mark.slow
def test_report_json_holds_the_schema_and_the_fmus_agree_with_the_oracle(small_report):
    numbers = json.loads((small_report / "report.json").read_text())
    h = numbers["heldout"]
    assert {"n", "median_cm", "p95_cm", "worst_cm", "median_ci95_cm"} <= set(h) and h["n"] == 6
    assert h["first_seed"] == 200_000 and h["median_ci95_cm"][0] <= h["median_cm"] <= h["median_ci95_cm"][1]
    for c in numbers["claims"]:
        assert {"id", "source", "quote", "test", "holds", "falsifier", "falsifier_holds"} <= set(c)
        assert c["source"] in ("paper", "check") and isinstance(c["holds"], bool)
    assert set(numbers["baselines"]) == {"proportional", "kanayama"}
    assert all(b["paired_rms"]["n"] == 6 for b in numbers["baselines"].values())
    claims = {c["id"]: c for c in numbers["claims"]}
    # bit for bit through the FMUs and in process; a 1e-9 change of a plant mass is seen
    assert claims["fmu_equals_in_process"]["holds"] and not claims["fmu_equals_in_process"]["falsifier_holds"]
    # 2 s of 45: still metres from the path, so the convergence claim must fail here
    assert not claims["errors_to_zero"]["holds"]
    assert claims["lemma1"]["shown"] and claims["lemma2"]["shown"] and claims["lyapunov"]["shown"]
    # the 0.5 x mass cell with K_s2 = 10 diverges (I_m = 0.045 < T K_s2 / 2 = 0.05), 1.0 x runs to the end
    cells = {(c["mass_factor"], c["K_s2"]): c for c in numbers["stability"]["cells"]}
    assert cells[(0.5, 10.0)]["status"] == "failed" and cells[(1.0, 10.0)]["status"] == "ok"

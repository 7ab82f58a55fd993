"""``triwheel report`` on a tiny setting, its claims, its checks and its ablation rule files.

The end-to-end test runs a reduced plan through the FMUs on a 2-worker LocalCluster (2 s runs,
one noisy seed per ablation variant, 2 Monte-Carlo runs, 2 stability cells, 1 radius run:
21 runs, about a minute): marked slow. Its numbers mean nothing for the paper (2 s of 45);
the test checks that every part is there and computed from the runs.
"""

import base64
import copy
import json
import re

import numpy as np
import pytest

from triwheel.components import dynamics
from triwheel.components.fuzzy import FuzzyEngine, load_rule_base
from triwheel.study.cli.main import main
from triwheel.study.report import checks as report_checks
from triwheel.study.report import make as report
from triwheel.study.report import plan as report_plan
from triwheel.study.report.claims import NOISY_MEDIAN_M, NOISY_P95_M, evaluate
from triwheel.study.report.html import SECTIONS
from triwheel.study.report.rules import dumps, max_compensation, rule_text, write_variants
from triwheel.study.section_v.figures import noise_text
from triwheel.study.section_v.metrics import tracking_errors
from triwheel.study.section_v.scenario import ROLES

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def small_report(tmp_path_factory, fmu_dir):
    mp = pytest.MonkeyPatch()
    mp.setattr(report_plan, "ABLATION_SEEDS", 1)
    mp.setattr(report_plan, "STABILITY_MASS_FACTORS", (0.5, 1.0))
    mp.setattr(report_plan, "STABILITY_K_S2", (10.0,))
    mp.setattr(report_plan, "RADIUS_FACTORS", (1.1,))
    out = tmp_path_factory.mktemp("report")
    try:
        assert main(["report", "--out", str(out), "--seeds", "2", "--t-end", "2", "--workers", "2",
                     "--fmu-dir", str(fmu_dir), "--no-progress"]) == 0
    finally:
        mp.undo()
    return out


@pytest.mark.fmu
@pytest.mark.slow
def test_report_writes_every_section_with_embedded_figures(small_report):
    page = (small_report / "report.html").read_text()
    for sid in SECTIONS:
        assert f'<section id="{sid}">' in page, sid
    numbers = json.loads((small_report / "report.json").read_text())
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) == len(numbers["figures"]) == 10       # Fig. 5 (2), 6, 7 (2), internals, 4 more
    assert all(base64.b64decode(i)[:8] == PNG for i in images)
    assert "src=\"http" not in page and "href=" not in page  # self-contained: nothing to fetch
    for rel in numbers["figures"].values():
        assert (small_report / rel).read_bytes()[:8] == PNG
    for name in ("rules_no_compensator.toml", "rules_no_line_of_sight.toml"):
        load_rule_base(small_report / name)                  # the ablation rule files are there and load


@pytest.mark.fmu
@pytest.mark.slow
def test_report_json_holds_computed_numbers_and_claims(small_report):
    numbers = json.loads((small_report / "report.json").read_text())
    plan = report_plan.make_plan(2)                          # the unpatched plan has more runs
    assert numbers["settings"]["runs"] == 8 * 2 + 2 + 2 + 1   # 8 variants x (clean + 1 seed), MC, grid, radius
    assert len(numbers["runs"]) == numbers["settings"]["runs"] < len(plan)
    # every noisy run of the report uses an evaluation seed (the tuning seeds are 1-100)
    assert min(numbers["montecarlo"]["seeds"] + numbers["settings"]["ablation_seeds"]) > 10_000
    ids = [c["id"] for c in numbers["claims"]]
    assert {"errors_to_zero", "noise", "multirate", "line_of_sight", "no_compensator", "theta_hat",
            "lemma1", "lemma2", "lyapunov"} <= set(ids)
    assert all(isinstance(c["passed"], bool) and c["shown"] and c["threshold"] for c in numbers["claims"])
    # the baseline ran at the paper's rates: 2 s = 20, 200, 2000 steps
    assert numbers["runs"]["ablation/baseline/clean"]["steps"] == {"KinematicCompensator": 20,
                                                                   "DynamicController": 200, "Plant": 2000}
    # 2 s of 45: still 9 m or more from the path, so the convergence claim must fail here
    claims = {c["id"]: c for c in numbers["claims"]}
    assert numbers["runs"]["ablation/baseline/clean"]["position_error_final_m"] > 5.0
    assert not claims["errors_to_zero"]["passed"]
    assert claims["lemma1"]["passed"] and claims["lemma2"]["passed"] and claims["lyapunov"]["passed"]
    assert numbers["checks"]["no_compensator_zero"] == 0.0     # Delta u = 0 exactly
    # the Monte-Carlo bands come from the runs' series: 2 s at the 10 Hz samples = 21 points
    bands = numbers["montecarlo"]["bands"]
    assert bands["runs"] == 2 and len(bands["time"]) == 21
    assert all(lo <= mid <= hi for lo, mid, hi in zip(bands["p5"], bands["p50"], bands["p95"], strict=True))
    # the 0.5 x mass cell with K_s2 = 10 diverges (I_m = 0.045 < T K_s2 / 2 = 0.05), 1.0 x runs to the end
    cells = {c["mass_factor"]: c for c in numbers["stability"]["cells"]}
    assert not cells[0.5]["stable"] and cells[0.5]["status"] == "failed" and cells[1.0]["status"] == "ok"


@pytest.mark.fmu
@pytest.mark.slow
def test_claims_follow_their_inputs(small_report):
    numbers = json.loads((small_report / "report.json").read_text())
    good = copy.deepcopy(numbers)
    good["montecarlo"].update(failed=0, rms_m={"median": 0.5 * NOISY_MEDIAN_M, "p95": 0.5 * NOISY_P95_M, "max": 0.1})
    bad = copy.deepcopy(good)
    bad["montecarlo"]["rms_m"]["p95"] = 2 * NOISY_P95_M                # one number past its threshold
    by_id = lambda n: {c["id"]: c["passed"] for c in evaluate(n)}      # noqa: E731
    assert by_id(good)["noise"] and not by_id(bad)["noise"]
    # the same flip for the line-of-sight claim: without LOS 3 x worse passes, equal fails
    ab = good["ablation"]
    ab["baseline"]["clean"]["position_error_rms_second_half_m"], ab["baseline"]["noisy_median_rms_m"] = 0.02, 0.08
    ab["no_line_of_sight"]["clean"].update(status="ok", position_error_rms_second_half_m=0.06)
    ab["no_line_of_sight"]["noisy_median_rms_m"] = 0.24
    assert by_id(good)["line_of_sight"]
    ab["no_line_of_sight"]["clean"]["position_error_rms_second_half_m"] = 0.02
    assert not by_id(good)["line_of_sight"]


def test_lemma_and_lyapunov_checks_fail_on_a_broken_model(monkeypatch):
    assert report_checks.lemma1()["passed"] and report_checks.lemma2()["passed"]
    assert report_checks.lyapunov(n=50)["passed"]
    real_m, real_acc = dynamics.mass_matrix, dynamics.acceleration
    # M with a negative entry: not positive definite (Lemma 1) and Mdot - 2C no longer skew (Lemma 2)
    monkeypatch.setattr(dynamics, "mass_matrix",
                        lambda phi, th, eta: tuple(tuple(-v for v in row) for row in real_m(phi, th, eta)))
    assert not report_checks.lemma1()["passed"] and not report_checks.lemma2()["passed"]
    monkeypatch.setattr(dynamics, "mass_matrix", real_m)
    # a plant 10 % heavier in its acceleration than in its M: V_dot no longer equals -s'K_s s
    monkeypatch.setattr(dynamics, "acceleration", lambda phi, u1, u2, t1, t2, th, eta:
                        real_acc(phi, u1, u2, t1, t2, tuple(1.1 * v for v in th), eta))
    assert not report_checks.lyapunov(n=50)["passed"]


def test_ablation_rule_files(tmp_path):
    text = rule_text()
    import tomllib
    assert tomllib.loads(dumps(tomllib.loads(text))) == tomllib.loads(text)     # the writer round-trips
    paths = write_variants(tmp_path, text)
    assert max_compensation(paths["no_compensator"]) == 0.0                      # Delta u = 0 exactly
    engine = FuzzyEngine(load_rule_base(paths["no_line_of_sight"]))
    rng = np.random.default_rng(7)
    for _ in range(50):                 # the line-of-sight angle has no effect: same bits for any angle
        th, d = rng.uniform(-np.pi, np.pi), rng.uniform(0, 30)
        a1, a2 = rng.uniform(-np.pi, np.pi, 2)
        assert engine.infer(th, a1, d) == engine.infer(th, a2, d)
    # ... while the rule file in use does depend on it
    full = FuzzyEngine(load_rule_base())
    assert full.infer(0.0, 1.5, 5.0) != full.infer(0.0, -1.5, 5.0)


def test_plan_uses_evaluation_seeds_and_nested_mass_draws():
    small, large = report_plan.make_plan(5), report_plan.make_plan(50)
    seeds = [r.settings.get("KinematicCompensator.seed") for r in large]
    assert min(s for s in seeds if s is not None) == report_plan.FIRST_EVALUATION_SEED > 100
    mc = lambda plan: [r.labels["mass_factor"] for r in plan if r.group == "montecarlo"]   # noqa: E731
    assert mc(large)[:5] == mc(small)                       # --seeds N: the first N of any larger N
    assert all(0.7 <= m <= 1.3 for m in mc(large))
    with pytest.raises(ValueError):
        report_plan.make_plan(0)


def test_run_figures_follow_eq35_and_name_the_noise(section_v_clean):
    table = np.genfromtxt(section_v_clean.out_dir / "results.csv", delimiter=",", names=True, deletechars="")
    err = tracking_errors({n: table[n] for n in table.dtype.names}, ROLES)
    assert err["x"][0] == -10.0         # x_rd(0) - x_r(0) = 0 - 10 m: desired minus actual, eq. (35)
    assert noise_text({"noise": False}) == "no noise"
    assert noise_text({"noise": True, "sigma_position": 0.1, "sigma_heading": np.radians(5.0), "seed": 10003}) \
        == "noise 10 cm / 5 deg, seed 10003"


def test_bad_seeds_is_a_usage_error(tmp_path):
    assert main(["report", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert report.claims_text([{"id": "x", "passed": False, "shown": "1 cm"}]).startswith("FAIL  x  1 cm")

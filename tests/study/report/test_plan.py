"""The report's plan: held-out seeds disjoint from every tuning seed, the same seeds for every
variant, the FMUs only where they must be."""

from triwheel.study.report import plan as report_plan
from triwheel.study.report.candidates import CANDIDATES


def _noisy_seeds(plan):
    return {r.labels["seed"] for r in plan if r.labels.get("seed") is not None}


def test_heldout_seeds_are_disjoint_from_every_tuning_seed():
    plan = report_plan.make_plan(report_plan.MAX_SEEDS)
    used = _noisy_seeds(plan)
    assert min(used) == report_plan.HELDOUT_FIRST_SEED
    for what, (first, last) in report_plan.TUNING_SEEDS.items():
        assert not used & set(range(first, last + 1)), what
    # the seeds of tests/study/section_v/test_statistics.py and the old report's (10001 on) are not held out either
    assert min(used) > 10_001 + report_plan.MAX_SEEDS
    # every noisy run sets its seed from the labels
    for r in plan:
        if r.labels.get("seed") is not None:
            assert r.settings["KinematicCompensator.seed"] == r.labels["seed"]
            assert r.settings["KinematicCompensator.noise"] is True


def test_every_variant_runs_the_first_heldout_seeds_and_the_laws_all_of_them():
    plan = report_plan.make_plan(20, candidates=["uniform-d15"])
    few = set(report_plan.heldout_seeds(report_plan.VARIANT_SEEDS))
    for group in ("ablation", "adaptation", "sensitivity"):
        by_variant = {}
        for r in plan:
            if r.group == group and r.labels["seed"] is not None:
                by_variant.setdefault(tuple(sorted((k, str(v)) for k, v in r.labels.items() if k != "seed")),
                                      set()).add(r.labels["seed"])
        assert by_variant and all(seeds == few for seeds in by_variant.values()), group
    for law in report_plan.LAWS:
        seeds = {r.labels["seed"] for r in plan if r.group == "heldout" and r.labels["law"] == law}
        assert seeds == {None, *report_plan.heldout_seeds(20)}
    # --seeds N: the first N of any larger N
    assert _noisy_seeds(report_plan.make_plan(6)) < _noisy_seeds(report_plan.make_plan(50))


def test_the_fmus_run_the_figures_and_the_multirate_falsifier_and_have_twins():
    plan = report_plan.make_plan(10)
    fmu = [r for r in plan if r.engine == "fmu"]
    assert [r.key for r in fmu] == ["fmu/clean", f"fmu/seed{report_plan.HELDOUT_FIRST_SEED}", "fmu/controller_50hz"]
    twins = {r.key.split("/")[1]: r for r in plan if r.group == "oracle"}
    for r in fmu[:2]:
        twin = twins[r.key.split("/")[1]]
        assert (twin.settings, twin.record_interval, twin.series) == (r.settings, r.record_interval, r.series)
    assert all(r.engine == "in_process" for r in plan if r.group != "fmu")


def test_plan_names_the_paper_settings_it_varies():
    plan = report_plan.make_plan(10, candidates=[n for n in CANDIDATES if n != "uniform"])
    keys = {r.key for r in plan}
    assert len(keys) == len(plan)                                   # one key per run
    # the adaptation cells: 5 plants x 2 gains x 2 estimates, less the held-out runs' cell
    cells = {(r.labels["plant"], r.labels["gain"], r.labels["estimate"]) for r in plan if r.group == "adaptation"}
    assert len(cells) == len(report_plan.PLANTS) * 2 * 2 - 1 and ("nominal", "paper", "adaptive") not in cells
    frozen = next(r for r in plan if r.group == "adaptation" and r.labels["estimate"] == "frozen")
    assert all(frozen.settings[f"DynamicController.Gamma{i}"] == report_plan.FROZEN_GAMMA for i in range(1, 5))
    tf = [r for r in plan if r.labels.get("sensitivity") == "t_f"]
    assert all(r.t_end == r.settings["KinematicCompensator.duration"] for r in tf)   # the whole path is run
    members = {r.labels["value"] for r in plan if r.labels.get("sensitivity") == "membership functions"}
    assert members == set(CANDIDATES) - {"uniform"}

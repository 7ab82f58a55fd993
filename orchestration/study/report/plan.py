"""The runs of ``triwheel report``: which co-simulations, with which settings, on which engine.

Every run is the Section V system with a few settings, named as the sweep axes are
(``sweeps.spec.build_system``: ``controller_rate_hz`` sets step size and sample period,
``plant_mass_scale`` the plant's masses only, ``Component.parameter`` one parameter).

Engines. The statistics run the components in process: an in-process run is bit for bit the
FMU run (the oracle; the report checks it on its own FMU runs), at a fraction of the cost. The
FMUs on Dask run what must be shown through them: the clean Section V run and one noisy run
(Fig. 6 and 7, compared bit for bit with their in-process twins) and the multi-rate falsifier.

Seeds. Every noisy run uses a held-out seed, HELDOUT_FIRST_SEED + k: disjoint from every seed
anything was tuned or checked on (:data:`TUNING_SEEDS`). The held-out statistics use the first
``--seeds`` of them; ablations and sensitivities the first :data:`VARIANT_SEEDS`, so each
variant is compared seed by seed with the same runs of the paper's controller.
"""

from dataclasses import dataclass, field
from typing import Any

from ..section_v.scenario import COMPENSATOR, CONTROLLER, PLANT

#: First held-out noise seed. Seeds 200 000 - 209 999 (MAX_SEEDS) were never used for a choice.
HELDOUT_FIRST_SEED = 200_000
#: Seeds something was chosen or checked on, (first, last): none of them is a held-out seed.
TUNING_SEEDS = {"membership functions, chosen on": (1, 100), "membership functions, checked on": (10_101, 10_200),
                "baseline gains, chosen on": (1, 20)}
#: Default number of held-out seeds (``--seeds``) per law.
DEFAULT_SEEDS = 200
#: The most held-out seeds a report runs.
MAX_SEEDS = 10_000
#: Noisy runs per ablation, adaptation cell and sensitivity value: the first held-out seeds.
VARIANT_SEEDS = 10
#: The kinematic laws compared on the held-out seeds: the paper's fuzzy one and the two baselines.
LAWS = ("fuzzy", "proportional", "kanayama")

#: Adaptation frozen: Gamma is an inverse gain (Theta_hat_dot = -Gamma^-1 Delta^T s), so this
#: keeps Theta_hat at Theta_hat(0) to within 1e-12 of its rate.
FROZEN_GAMMA = 1e12
#: The reduced switching gain: K_s1 a tenth of the paper's 10 N.m.s (the spin loop, which the
#: unknown inertias load; K_s2 stays, the steering loop's stability bound is I_m > T K_s2 / 2).
REDUCED_K_S1 = 1.0
#: Plant conditions of the adaptation study: name -> settings (the controller keeps Theta_hat(0)).
#: Payloads sit on the platform: m_p = 20 kg + payload.
PLATFORM_MASS_KG = 20.0
PLANTS = {"nominal": {}, "mass x 0.8": {"plant_mass_scale": 0.8}, "mass x 1.2": {"plant_mass_scale": 1.2},
          "payload +20 kg": {f"{PLANT}.m_p": PLATFORM_MASS_KG + 20.0},
          "payload +40 kg": {f"{PLANT}.m_p": PLATFORM_MASS_KG + 40.0}}
REDUCED_GAIN = f"K_s1 = {REDUCED_K_S1:g}"
GAINS = {"paper": {}, REDUCED_GAIN: {f"{CONTROLLER}.K_s1": REDUCED_K_S1}}
ESTIMATES = {"adaptive": {}, "frozen": {f"{CONTROLLER}.Gamma{i}": FROZEN_GAMMA for i in range(1, 5)}}

#: Ablations of the kinematic level: name -> (settings, rule files {parameter: rule variant}).
ABLATIONS: dict[str, tuple[dict[str, Any], dict[str, str]]] = {
    "no line of sight in Delta omega": ({}, {"omega_rule_file": "no_line_of_sight"}),
    "line of sight only": ({}, {"rule_file": "no_heading_error"}),
    "no line of sight at all": ({}, {"rule_file": "no_line_of_sight"}),
    "compensator off": ({}, {"rule_file": "no_compensator"}),
}
#: Ablations whose noisy runs equal the clean one (the measurement is never used): clean only.
CLEAN_ONLY = ("compensator off",)

#: Sensitivities: name -> {value label: (settings, rule files, t_end or None, coupling)}; the paper's
#: setting of each is the held-out fuzzy runs.
T_F_VALUES_S = (40.0, 50.0, 55.0, 60.0)
CONTROLLER_PERIODS_MS = (5, 15, 20)
COMPENSATOR_PERIODS_MS = (50, 200, 500, 1000)
TORQUE_LIMITS_NM = (10.0, 20.0, 50.0, 100.0)
#: The steering gain with which one sample of delay is tried again (half the paper's).
DELAY_K_S2 = 5.0


def sensitivities(candidates=None) -> dict:
    """The sensitivity variants (``candidates``: the membership-function readings other than the shipped one)."""
    out: dict[str, dict] = {
        "t_f": {f"{t:g} s": ({f"{COMPENSATOR}.duration": t}, {}, t, "sampled") for t in T_F_VALUES_S},
        "noise reading": {"uniform": ({f"{COMPENSATOR}.distribution": "uniform"}, {}, None, "sampled")},
        "controller rate": {f"{1000 / ms:.4g} Hz": ({"controller_rate_hz": 1000 / ms}, {}, None, "sampled")
                            for ms in CONTROLLER_PERIODS_MS},
        "compensator rate": {f"{1000 / ms:.4g} Hz": ({"compensator_rate_hz": 1000 / ms}, {}, None, "sampled")
                             for ms in COMPENSATOR_PERIODS_MS},
        "delay": {"one sample (jacobi)": ({}, {}, None, "jacobi"),
                  f"one sample, K_s2 = {DELAY_K_S2:g}": ({f"{CONTROLLER}.K_s2": DELAY_K_S2}, {}, None, "jacobi")},
        "torque limit": {f"{t:g} N.m": ({f"{CONTROLLER}.tau_max1": t, f"{CONTROLLER}.tau_max2": t}, {}, None,
                                        "sampled") for t in TORQUE_LIMITS_NM},
    }
    t_f = T_F_VALUES_S[-1]
    out["t_f, baselines"] = {f"{law}, {t_f:g} s": ({**law_settings(law), f"{COMPENSATOR}.duration": t_f}, {}, t_f,
                                                    "sampled") for law in LAWS[1:]}
    out["membership functions"] = {name: ({}, {"rule_file": f"candidate:{name}"}, None, "sampled")
                                   for name in (candidates or ())}
    return out


#: Stability grid: plant-mass factor x steering gain K_s2 (controller at 100 Hz, no noise).
#: The 10 ms steering loop's single-loop estimate (I_m s2_dot = -K_s2 s2, held over T) is
#: unstable below I_m = T K_s2 / 2: factor 0.28, 0.56, 1.11 for K_s2 = 5, 10, 20 N.m.s.
STABILITY_MASS_FACTORS = (0.3, 0.5, 0.7, 1.0, 1.3)
STABILITY_K_S2 = (5.0, 10.0, 20.0)
#: Wheel-radius mismatch: the plant's a is the nominal one times these factors (no noise).
RADIUS_FACTORS = (0.9, 0.95, 1.05, 1.1)
#: The oracle's falsifier: the plant's platform mass off by this relative amount must change the bits.
ORACLE_PERTURBATION = 1e-9

#: Recording interval of most runs: the compensator's period (its samples are all the metrics use).
COARSE_INTERVAL = 0.1
#: Recording interval of the detailed runs and the torque-limit runs: the controller's period.
DETAIL_INTERVAL = 0.01


@dataclass(frozen=True)
class PlannedRun:
    """One co-simulation of the report.

    ``rules``: {compensator parameter: rule variant} (``rules.RULE_VARIANTS`` or
    ``candidate:<name>``); ``series``: send back the columns the figures need (else the metrics
    only); ``t_end`` None: the report's stop time.
    """

    key: str
    group: str
    settings: dict
    engine: str = "in_process"          # or "fmu"
    rules: dict = field(default_factory=dict)
    t_end: float | None = None
    coupling: str = "sampled"
    record_interval: float = COARSE_INTERVAL
    series: bool = False
    labels: dict = field(default_factory=dict)


def noise(seed: int) -> dict:
    """Settings of a noisy run (10 cm, 5 deg: the compensator's defaults) with this seed."""
    return {f"{COMPENSATOR}.noise": True, f"{COMPENSATOR}.seed": int(seed)}


def heldout_seeds(n: int) -> list[int]:
    return [HELDOUT_FIRST_SEED + i for i in range(n)]


def law_settings(law: str) -> dict:
    return {} if law == "fuzzy" else {f"{COMPENSATOR}.law": law}


def _with_seeds(plan, prefix, group, settings, seeds, labels, series_clean=False, **kw) -> None:
    """The clean run (seed None; its series sent back if ``series_clean``) and one run per seed of one variant."""
    for seed in [None, *seeds]:
        s = dict(settings) if seed is None else {**settings, **noise(seed)}
        plan.append(PlannedRun(f"{prefix}/{'clean' if seed is None else f'seed{seed}'}", group, s,
                               labels={**labels, "seed": seed}, series=series_clean and seed is None, **kw))


def make_plan(seeds: int = DEFAULT_SEEDS, nominal_a: float = 0.3, candidates=()) -> list[PlannedRun]:
    """Every run of the report, in a fixed order (the results do not depend on it)."""
    if seeds < 1:
        raise ValueError(f"--seeds {seeds}: must be >= 1")
    held = heldout_seeds(seeds)
    few = held[:VARIANT_SEEDS]
    plan: list[PlannedRun] = []
    # through the FMUs: Fig. 6 and 7 (the detail runs), the multi-rate falsifier; their in-process twins
    for engine, group in (("fmu", "fmu"), ("in_process", "oracle")):
        plan.append(PlannedRun(f"{group}/clean", group, {}, engine, labels={"seed": None},
                               record_interval=DETAIL_INTERVAL, series=True))
        plan.append(PlannedRun(f"{group}/seed{held[0]}", group, noise(held[0]), engine, labels={"seed": held[0]},
                               record_interval=DETAIL_INTERVAL, series=True))
    plan.append(PlannedRun("fmu/controller_50hz", "fmu", {"controller_rate_hz": 50.0}, "fmu",
                           labels={"seed": None, "variant": "controller 50 Hz"}))
    plan.append(PlannedRun("oracle/perturbed", "oracle",
                           {f"{PLANT}.m_p": PLATFORM_MASS_KG * (1.0 + ORACLE_PERTURBATION)},
                           labels={"seed": None, "variant": "perturbed"}, record_interval=DETAIL_INTERVAL,
                           series=True))
    for law in LAWS:
        _with_seeds(plan, f"heldout/{law}", "heldout", law_settings(law), held, {"law": law}, series_clean=True)
    for name, (settings, rules) in ABLATIONS.items():
        _with_seeds(plan, f"ablation/{name}", "ablation", settings, [] if name in CLEAN_ONLY else few,
                    {"variant": name}, series_clean=True, rules=rules)
    for plant, ps in PLANTS.items():
        for gain, gs in GAINS.items():
            for est, es in ESTIMATES.items():
                if (plant, gain, est) == ("nominal", "paper", "adaptive"):
                    continue                    # the held-out fuzzy runs
                _with_seeds(plan, f"adaptation/{plant}/{gain}/{est}", "adaptation", {**ps, **gs, **es}, few,
                            {"plant": plant, "gain": gain, "estimate": est})
    for name, values in sensitivities(candidates).items():
        for value, (settings, rules, t_end, coupling) in values.items():
            interval = DETAIL_INTERVAL if name == "torque limit" else COARSE_INTERVAL
            _with_seeds(plan, f"sensitivity/{name}/{value}", "sensitivity", settings, few,
                        {"sensitivity": name, "value": value}, rules=rules, t_end=t_end, coupling=coupling,
                        record_interval=interval)
    for factor in RADIUS_FACTORS:
        plan.append(PlannedRun(f"radius/{factor:g}", "radius", {f"{PLANT}.a": nominal_a * factor},
                               labels={"radius_factor": factor, "seed": None}))
    # last: the diverging runs of the grid are short and fill the workers' gaps at the end
    for factor in STABILITY_MASS_FACTORS:
        for k in STABILITY_K_S2:
            plan.append(PlannedRun(f"stability/mass{factor:g}/K_s2_{k:g}", "stability",
                                   {"plant_mass_scale": factor, f"{CONTROLLER}.K_s2": k},
                                   labels={"mass_factor": factor, "K_s2": k, "seed": None}))
    return plan


def summary_of(plan) -> dict[str, Any]:
    """Runs per group (the group "fmu" runs through the FMUs, every other in process)."""
    out: dict[str, Any] = {}
    for r in plan:
        out[r.group] = out.get(r.group, 0) + 1
    return out

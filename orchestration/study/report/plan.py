"""The runs of ``triwheel report``: which co-simulations, with which settings, and what comes back.

Every run is the Section V system with a few settings, named as the sweep axes are
(``sweep_spec.build_system``: ``controller_rate_hz`` sets step size and sample period,
``plant_mass_scale`` the plant's masses only, ``Component.parameter`` one parameter).
Noisy runs use evaluation seeds from :data:`FIRST_EVALUATION_SEED` on: seeds 1-100 are the
tuning set of the membership functions, so no number of the report comes from them.
"""

from dataclasses import dataclass, field

from ..section_v.scenario import COMPENSATOR, CONTROLLER, PLANT, ROLES

#: First noise seed of the report's runs; seeds up to 100 tuned the membership functions.
FIRST_EVALUATION_SEED = 10_001
#: Default number of Monte-Carlo runs (``--seeds``): a median and a 95th percentile that mean
#: something, and the whole report within 5 minutes on 2 cores.
DEFAULT_SEEDS = 20
#: Noisy runs per ablation variant: the first evaluation seeds (fewer when --seeds is smaller).
ABLATION_SEEDS = 3
#: Plant-mass factor of the Monte-Carlo runs: U(0.7, 1.3), as the shipped montecarlo sweep;
#: drawn from this seed, so N runs are the first N of any larger --seeds.
MASS_LOW, MASS_HIGH, MASS_DRAW_SEED = 0.7, 1.3, 2024
#: Stability grid: plant-mass factor x steering gain K_s2 (controller at 100 Hz, no noise).
#: The 10 ms steering loop's single-loop estimate (I_m s2_dot = -K_s2 s2, held over T) is
#: unstable below I_m = T K_s2 / 2: factor 0.28, 0.56, 1.11 for K_s2 = 5, 10, 20.
STABILITY_MASS_FACTORS = (0.3, 0.5, 0.7, 1.0, 1.3)
STABILITY_K_S2 = (5.0, 10.0, 20.0)
#: Wheel-radius mismatch: the plant's a is the nominal one (the controller's and the
#: compensator's) times these factors (no noise).
RADIUS_FACTORS = (0.9, 0.95, 1.05, 1.1)
#: Adaptation frozen: Gamma is an inverse gain (Theta_hat_dot = -Gamma^-1 Delta^T s), so this
#: keeps Theta_hat at Theta_hat(0) to within 1e-12 of its rate.
FROZEN_GAMMA = 1e12

#: Ablation variants: name -> (settings, rule file or None). The baseline is Section V
#: (compensator 10 Hz, controller 100 Hz, plant 1 kHz).
VARIANTS = {
    "baseline": ({}, None),
    "no_compensator": ({}, "no_compensator"),
    "no_line_of_sight": ({}, "no_line_of_sight"),
    "frozen_adaptation": ({f"{CONTROLLER}.Gamma{i}": FROZEN_GAMMA for i in range(1, 5)}, None),
    "controller_50hz": ({"controller_rate_hz": 50.0}, None),
    "controller_200hz": ({"controller_rate_hz": 200.0}, None),
    "compensator_1hz": ({"compensator_rate_hz": 1.0}, None),
    "compensator_5hz": ({"compensator_rate_hz": 5.0}, None),
}

#: Columns every run sends back: what the tracking errors need (at the compensator's samples).
TRACKING_COLUMNS = ("time",) + tuple(ROLES[k] for k in ("x", "y", "theta", "phi", "x_d", "y_d", "theta_d",
                                                         "phi_d", "t_sample"))
#: ... and the two runs the figures show in full: estimates, sliding variable, torques, measurement.
DETAIL_COLUMNS = TRACKING_COLUMNS + ROLES["theta_hat"] + (f"{CONTROLLER}.s1", f"{CONTROLLER}.s2") \
    + ROLES["tau"] + (f"{COMPENSATOR}.x_m", f"{COMPENSATOR}.y_m")
#: Recording interval of most runs: the compensator's period (its samples are all the metrics use).
COARSE_INTERVAL = 0.1
#: Recording interval of the detailed runs: the controller's period (torque peaks, s).
DETAIL_INTERVAL = 0.01


@dataclass(frozen=True)
class PlannedRun:
    """One co-simulation of the report: a key, its group, sweep settings and what to send back."""

    key: str
    group: str                      # "ablation", "montecarlo", "stability", "radius"
    settings: dict
    rule: str | None = None         # name of an ablation rule file, or None: the rule file in use
    record_interval: float = COARSE_INTERVAL
    series: tuple = TRACKING_COLUMNS
    labels: dict = field(default_factory=dict)   # what the analysis groups by (variant, seed, ...)


def noise(seed):
    """Settings of a noisy run (10 cm, 5 deg: the compensator's defaults) with this seed."""
    return {f"{COMPENSATOR}.noise": True, f"{COMPENSATOR}.seed": int(seed)}


def evaluation_seeds(n):
    return [FIRST_EVALUATION_SEED + i for i in range(n)]


def mass_factors(n):
    """The Monte-Carlo plant-mass factors: the first n draws of U(MASS_LOW, MASS_HIGH)."""
    import numpy as np
    return [float(v) for v in np.random.default_rng(MASS_DRAW_SEED).uniform(MASS_LOW, MASS_HIGH, n)]


def make_plan(seeds: int = DEFAULT_SEEDS, nominal_a: float = 0.3) -> list:
    """Every run of the report, in a fixed order (the order of the results does not depend on it)."""
    if seeds < 1:
        raise ValueError(f"--seeds {seeds}: must be >= 1")
    plan = []
    ablation_seeds = evaluation_seeds(min(ABLATION_SEEDS, seeds))
    for name, (settings, rule) in VARIANTS.items():
        detail = name == "baseline"
        plan.append(PlannedRun(f"ablation/{name}/clean", "ablation", dict(settings), rule,
                               DETAIL_INTERVAL if detail else COARSE_INTERVAL,
                               DETAIL_COLUMNS if detail else TRACKING_COLUMNS,
                               {"variant": name, "noise": False, "seed": None}))
        for i, seed in enumerate(ablation_seeds):
            detail = name == "baseline" and i == 0
            plan.append(PlannedRun(f"ablation/{name}/seed{seed}", "ablation", {**settings, **noise(seed)}, rule,
                                   DETAIL_INTERVAL if detail else COARSE_INTERVAL,
                                   DETAIL_COLUMNS if detail else TRACKING_COLUMNS,
                                   {"variant": name, "noise": True, "seed": seed}))
    for seed, factor in zip(evaluation_seeds(seeds), mass_factors(seeds), strict=True):
        plan.append(PlannedRun(f"montecarlo/seed{seed}", "montecarlo", {**noise(seed), "plant_mass_scale": factor},
                               labels={"seed": seed, "mass_factor": factor}))
    for factor in RADIUS_FACTORS:
        plan.append(PlannedRun(f"radius/{factor:g}", "radius", {f"{PLANT}.a": nominal_a * factor},
                               labels={"radius_factor": factor}))
    # last: the diverging runs of the grid are short and fill the workers' gaps at the end
    for factor in STABILITY_MASS_FACTORS:
        for k in STABILITY_K_S2:
            plan.append(PlannedRun(f"stability/mass{factor:g}/K_s2_{k:g}", "stability",
                                   {"plant_mass_scale": factor, f"{CONTROLLER}.K_s2": k}, series=(),
                                   labels={"mass_factor": factor, "K_s2": k}))
    return plan

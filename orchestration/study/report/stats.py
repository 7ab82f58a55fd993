"""Statistics of ``triwheel report``: a sample's median, 95th percentile, worst and a 95 % interval of
its median; paired comparisons of two variants run on the same seeds (Wilcoxon signed-rank, scipy).

The interval of the median is the distribution-free one from order statistics: the ranks l and
n + 1 - l with P(l <= B <= n - l) >= 95 % for B ~ Binomial(n, 1/2) (the count of values below the
true median), so it holds whatever the distribution of the errors. It needs n >= 6.
"""

import math
from typing import Any

import numpy as np

#: Coverage of the interval of the median.
CONFIDENCE = 0.95
#: Significance level of the paired tests the claims use: two-sided p below it.
ALPHA = 0.01


def _finite(values) -> np.ndarray:
    """The values as floats, None (a failed run) as infinity."""
    return np.asarray([np.inf if v is None else v for v in values], dtype=float)


def median_interval(values) -> list[float] | None:
    """[low, high]: the 95 % distribution-free interval of the median (None if n < 6)."""
    from scipy.stats import binom
    a = np.sort(_finite(values))
    n = a.size
    # the largest l with P(B < l) <= 2.5 %: the interval [a_(l), a_(n+1-l)] (1-based) has coverage >= 95 %
    l_rank = int(binom.ppf((1.0 - CONFIDENCE) / 2.0, n, 0.5))
    if l_rank < 1 or binom.cdf(l_rank - 1, n, 0.5) > (1.0 - CONFIDENCE) / 2.0:
        l_rank -= 1
    if l_rank < 1:
        return None
    return [float(a[l_rank - 1]), float(a[n - l_rank])]


def percentile(values, q: float) -> float:
    """The q-th percentile, numpy's linear interpolation; infinite once it reaches a failed (infinite) value."""
    a = np.sort(_finite(values))
    pos = q / 100.0 * (a.size - 1)
    if math.isinf(a[math.ceil(pos)]):
        return math.inf
    return float(np.percentile(a, q))


def describe(values) -> dict[str, Any] | None:
    """n, median, its 95 % interval, 95th percentile, worst, best of a sample (None counts as infinite:
    a failed run is the worst); None for an empty sample."""
    a = _finite(values)
    if a.size == 0:
        return None
    return {"n": int(a.size), "median": float(np.median(a)), "median_ci95": median_interval(a),
            "p95": percentile(a, 95), "worst": float(a.max()), "best": float(a.min()),
            "failed": int(np.sum(~np.isfinite(a)))}


def paired(a, b, names=("a", "b")) -> dict[str, Any] | None:
    """a against b, value by value (same seeds): how often a < b, the median of a - b and the
    two-sided Wilcoxon signed-rank p-value (None when fewer than 6 pairs or all differences are 0)."""
    from scipy.stats import wilcoxon
    x, y = _finite(a), _finite(b)
    if x.size != y.size:
        raise ValueError(f"paired: {x.size} values against {y.size}")
    keep = np.isfinite(x) & np.isfinite(y)
    d = x[keep] - y[keep]
    out: dict[str, Any] = {"n": int(x.size), "compared": int(d.size), "names": list(names),
                           f"{names[0]}_lower": int(np.sum(x < y)), f"{names[1]}_lower": int(np.sum(y < x)),
                           "ties": int(np.sum(x == y)), "median_difference": float(np.median(d)) if d.size else None,
                           "p_value": None}
    if d.size >= 6 and np.any(d != 0.0):
        out["p_value"] = float(wilcoxon(x[keep], y[keep]).pvalue)
    return out


def significant_lower(comparison: dict | None) -> bool:
    """True if the first of a paired comparison is lower on most pairs with p < ALPHA."""
    if not comparison or comparison["p_value"] is None:
        return False
    first, second = comparison["names"]
    return comparison[f"{first}_lower"] > comparison[f"{second}_lower"] and comparison["p_value"] < ALPHA


def finite_or_none(v) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)

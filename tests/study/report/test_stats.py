"""The report's statistics: the interval of the median, the description of a sample, paired tests."""

import math

import numpy as np
import pytest
from scipy.stats import binom, wilcoxon

from triwheel.study.report.stats import ALPHA, describe, median_interval, paired, significant_lower


def test_interval_of_the_median_is_the_order_statistics_one():
    # n = 10: ranks 2 and 9 (P(B <= 1) = 1.1 % <= 2.5 % < P(B <= 2) = 5.5 %), coverage 97.9 %
    assert median_interval(range(1, 11)) == [2.0, 9.0]
    assert median_interval(list(range(1, 6))) is None                 # n = 5: no interval reaches 95 %
    v = np.random.default_rng(1).normal(size=200)
    lo, hi = median_interval(v)
    low_rank = int(np.sum(v < lo)) + 1                               # 1-based rank of the low end
    assert 1 - 2 * binom.cdf(low_rank - 1, 200, 0.5) >= 0.95 > 1 - 2 * binom.cdf(low_rank, 200, 0.5)
    assert lo < np.median(v) < hi and int(np.sum(v > hi)) == low_rank - 1      # symmetric ranks


def test_interval_covers_the_true_median_about_95_percent_of_the_time():
    # 2000 samples of 30 from an exponential (median ln 2): the share covering it is within 1.5 % of the exact
    # coverage (>= 95 %): a share of 2000 trials has a standard deviation of 0.44 %, so 1.5 % is 3.4 of them
    rng = np.random.default_rng(7)
    hits = sum(lo <= math.log(2) <= hi for lo, hi in (median_interval(rng.exponential(size=30)) for _ in range(2000)))
    exact = 1 - 2 * binom.cdf(int(binom.ppf(0.025, 30, 0.5)) - 1, 30, 0.5)
    assert exact >= 0.95 and abs(hits / 2000 - exact) < 0.015


def test_describe_counts_a_failed_run_as_the_worst():
    d = describe([0.05, 0.07, None, 0.06, 0.04, 0.08, 0.05])
    assert d["n"] == 7 and d["failed"] == 1 and math.isinf(d["worst"]) and d["median"] == 0.06
    assert describe([]) is None


def test_paired_comparison_is_wilcoxon_on_the_same_seeds():
    rng = np.random.default_rng(3)
    b = rng.uniform(0.05, 0.1, 40)
    a = b - rng.uniform(0.0, 0.02, 40)                              # a lower on every seed
    cmp = paired(a, b, ("a", "b"))
    assert cmp["a_lower"] == 40 and cmp["b_lower"] == 0
    assert cmp["p_value"] == wilcoxon(a, b).pvalue < ALPHA
    assert significant_lower(cmp)
    assert not significant_lower(paired(b, a, ("b", "a")))          # the other way round
    same = paired(b, b.copy(), ("a", "b"))
    assert same["p_value"] is None and not significant_lower(same)  # no difference: no test
    with pytest.raises(ValueError):
        paired([1.0, 2.0], [1.0])

"""Statistics helpers against closed forms and scipy's own tests."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from experiments.stats import mean_ci, paired, paired_table, t_quantile_975, wilcoxon_p


def test_t_quantile_is_students():
    assert t_quantile_975(1) == pytest.approx(12.7062047, rel=1e-7)
    assert t_quantile_975(9) == pytest.approx(2.2621572, rel=1e-7)
    assert t_quantile_975(10**7) == pytest.approx(1.959964, rel=1e-6)  # the normal limit


def test_mean_ci_hand_checked():
    # mean 2, sample std 1, n = 3: half width t(0.975, 2) / sqrt(3) = 4.302653 / 1.732051
    m, lo, hi = mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and hi - m == pytest.approx(4.3026527 / math.sqrt(3), rel=1e-7)
    assert m - lo == pytest.approx(hi - m)
    assert all(math.isnan(v) for v in mean_ci([]))
    assert mean_ci([5.0])[0] == 5.0 and math.isnan(mean_ci([5.0])[1])


def test_paired_interval_is_ttest_rel_and_counts_wins():
    rng = np.random.default_rng(3)
    a, b = rng.normal(1.0, 1.0, 12), rng.normal(0.5, 1.0, 12)
    res = paired(a, b)
    ci = stats.ttest_rel(a, b).confidence_interval(0.95)
    assert res["mean_diff"] == pytest.approx(np.mean(a - b))
    assert (res["ci_low"], res["ci_high"]) == pytest.approx((ci.low, ci.high), rel=1e-10)
    assert res["wins"] == int((a > b).sum()) and res["losses"] == int((a < b).sum())
    assert res["n"] == 12 and res["ties"] == 0
    assert res["wilcoxon_p"] == pytest.approx(stats.wilcoxon(a - b).pvalue)


def test_wilcoxon_exact_small_example():
    # five positive differences of distinct sizes: the exact two-sided p is 2 / 2^5
    assert wilcoxon_p([1.0, 2.0, 3.0, 4.0, 5.0]) == pytest.approx(2 / 32)
    # signs + - + + +, ranks 1..5 with rank 2 negative: W- = 2, P(W <= 2) = 3/32, two-sided 6/32
    assert wilcoxon_p([1.0, -2.0, 3.0, 4.0, 5.0]) == pytest.approx(6 / 32)


def test_paired_shift_has_zero_width_interval():
    a = np.array([0.3, -1.2, 4.0, 2.5, 0.0])
    res = paired(a + 0.25, a)
    assert res["mean_diff"] == pytest.approx(0.25)
    assert res["ci_high"] - res["ci_low"] == pytest.approx(0.0, abs=1e-12)
    assert res["wins"] == 5 and res["losses"] == 0


def test_paired_is_nan_safe():
    same = paired([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert same["mean_diff"] == 0 and same["ties"] == 3 and math.isnan(same["wilcoxon_p"])
    one = paired([1.0], [0.0])
    assert one["n"] == 1 and math.isnan(one["ci_low"]) and math.isnan(one["wilcoxon_p"])
    holes = paired([1.0, np.nan, 3.0, 4.0], [0.0, 1.0, np.nan, 3.0])
    assert holes["n"] == 2 and holes["mean_diff"] == 1.0
    with pytest.raises(ValueError, match="same shape"):
        paired([1.0, 2.0], [1.0])


def test_paired_table_pairs_on_the_unit_per_group():
    rng = np.random.default_rng(0)
    rows = []
    for group in ("g1", "g2"):
        for seed in range(6):
            base = rng.normal()
            for name, shift in (("base", 0.0), ("better", 1.0), ("worse", -0.5)):
                rows.append({"group": group, "seed": seed, "policy": name, "r": base + shift, "s": 2 * base})
    long = pd.DataFrame(rows).sample(frac=1.0, random_state=1)  # order must not matter
    table = paired_table(long, "seed", "policy", ["r", "s"], "base", by=["group"])
    assert len(table) == 2 * 2 * 2  # groups x other policies x metrics
    r = table[table.metric == "r"].set_index(["group", "policy"])
    assert r.loc[("g1", "better"), "mean_diff"] == pytest.approx(1.0)
    assert r.loc[("g2", "worse"), "mean_diff"] == pytest.approx(-0.5)
    assert (r.n == 6).all() and r.loc[("g1", "better"), "wins"] == 6
    assert (table[table.metric == "s"].mean_diff.abs() < 1e-12).all()
    assert paired_table(long, "seed", "policy", "r", "nobody").empty

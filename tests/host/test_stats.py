"""feedrig.stats against hand computations: the paired test where seeds are shared, exact
signed-rank and rank-sum p-values, effect sizes, bootstrap intervals (issue 24)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from feedrig.stats import (
    a12,
    a12_magnitude,
    cliffs_delta,
    compare_pair,
    compare_to_reference,
    discriminating_reach,
)

pytestmark = pytest.mark.unit


def test_a12_and_cliffs_delta_by_hand() -> None:
    # x = [1, 2, 3], y = [2, 2]: pairs (1,2)<, (1,2)<, (2,2)=, (2,2)=, (3,2)>, (3,2)> -> (2 + 0.5*2)/6
    assert a12([1, 2, 3], [2, 2]) == pytest.approx(0.5)
    assert a12([3, 4], [1, 2]) == 1.0 and a12([1, 2], [3, 4]) == 0.0
    # x = [1, 5], y = [2, 3, 4]: 1 beats none, 5 beats three -> 3/6
    assert a12([1, 5], [2, 3, 4]) == pytest.approx(0.5)
    assert a12([2, 5], [1, 3, 4]) == pytest.approx(4 / 6)
    assert cliffs_delta([2, 5], [1, 3, 4]) == pytest.approx(2 * 4 / 6 - 1)


@pytest.mark.parametrize("value, word", [(0.5, "negligible"), (0.559, "negligible"), (0.56, "small"),
                                         (0.44, "small"), (0.64, "medium"), (0.71, "large"), (0.0, "large")])
def test_a12_magnitude_thresholds(value: float, word: str) -> None:
    assert a12_magnitude(value) == word


def test_paired_all_better_gives_the_exact_signed_rank_p() -> None:
    # ten seeds, x better on every one, differences distinct: the exact null distribution puts
    # 1/2^10 on "all positive", so one-sided p = 1/1024 and two-sided 2/1024
    y = np.arange(10, dtype=np.float64)
    x = y + np.arange(1, 11) * 0.1
    r = compare_pair(x, y, paired=True, rng=np.random.default_rng(0), resamples=999)
    assert r.design == "paired" and r.test.startswith("wilcoxon")
    assert r.p_greater == pytest.approx(1 / 1024) and r.p_two_sided == pytest.approx(2 / 1024)
    assert r.p_less == pytest.approx(1.0)  # P(T+ >= 0) under the null
    assert r.mean_difference == pytest.approx(0.55) and r.median_difference == pytest.approx(0.55)
    lo, hi = r.mean_difference_ci
    assert 0.1 <= lo <= 0.55 <= hi <= 1.0


def test_paired_and_independent_disagree_where_pairing_matters() -> None:
    # seeds move both algorithms together (a large seed effect), x always a little better:
    # the paired test sees it, the independent one does not
    seed_effect = np.array([0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0])
    y = seed_effect
    x = seed_effect + np.array([0.1, 0.3, 0.2, 0.4, 0.15, 0.25, 0.35, 0.05])
    paired = compare_pair(x, y, paired=True, rng=np.random.default_rng(1), resamples=999)
    indep = compare_pair(x, y, paired=False, rng=np.random.default_rng(1), resamples=999)
    assert paired.p_greater == pytest.approx(1 / 256)
    assert indep.p_two_sided > 0.5
    assert indep.test.startswith("mann-whitney")


def test_rank_sum_exact_p_by_hand() -> None:
    # x = [4, 5, 6], y = [1, 2, 3]: U = 9, the most extreme of C(6,3) = 20 orderings
    r = compare_pair([4.0, 5.0, 6.0], [1.0, 2.0, 3.0], paired=False, rng=np.random.default_rng(0), resamples=999)
    assert r.statistic == 9.0
    assert r.p_greater == pytest.approx(1 / 20) and r.p_two_sided == pytest.approx(2 / 20)
    assert r.a12 == 1.0 and r.cliffs_delta == 1.0 and r.a12_magnitude == "large"


def test_no_difference_at_all() -> None:
    x = [0.5, 0.7, 0.9]
    for paired in (True, False):
        r = compare_pair(x, x, paired=paired, rng=np.random.default_rng(0), resamples=999)
        assert r.p_two_sided == 1.0 and r.a12 == 0.5 and r.cliffs_delta == 0.0
        assert r.mean_difference == 0.0
        if paired:
            assert r.mean_difference_ci == (0.0, 0.0) and r.median_difference_ci == (0.0, 0.0)


def test_bootstrap_is_deterministic_for_a_generator_seed() -> None:
    data = np.random.default_rng(123)
    y = data.normal(1.0, 0.2, 20)
    x = y + data.normal(0.2, 0.3, 20)
    a = compare_pair(x, y, paired=True, rng=np.random.default_rng(7), resamples=2000)
    b = compare_pair(x, y, paired=True, rng=np.random.default_rng(7), resamples=2000)
    c = compare_pair(x, y, paired=True, rng=np.random.default_rng(8), resamples=2000)
    assert a == b
    assert a.mean_difference_ci != c.mean_difference_ci
    lo, hi = a.mean_difference_ci
    assert lo < float(np.mean(x - y)) < hi


def test_compare_to_reference_pairs_by_seed_and_falls_back_to_independent() -> None:
    best = {"aga": [1.0, 2.0, 3.0, 4.0], "ga": [4.5, 1.5, 2.5, 3.5], "de": [9.0, 9.0, 9.0]}
    # ga ran the same seeds in another order: matched by seed, not by position
    seeds = {"aga": [0, 1, 2, 3], "ga": [3, 0, 1, 2], "de": [10, 11, 12]}
    out = compare_to_reference(best, seeds, "aga", np.random.default_rng(0), resamples=999)
    assert set(out) == {"ga", "de"}
    assert out["ga"]["design"] == "paired"
    # per seed: ga - aga = [1.5-1, 2.5-2, 3.5-3, 4.5-4] = 0.5 each
    assert out["ga"]["mean_difference"] == pytest.approx(0.5) and out["ga"]["median_difference_ci"] == [0.5, 0.5]
    assert out["de"]["design"] == "independent" and out["de"]["a12"] == 1.0
    with pytest.raises(ValueError, match="reference"):
        compare_to_reference(best, seeds, "cmaes", np.random.default_rng(0))


def test_discriminating_reach_splits_the_runs() -> None:
    best = {"a": [0.1, 0.2, 0.3], "b": [0.4, 0.5, 0.6]}
    r = discriminating_reach(best)
    assert r == pytest.approx(0.35)
    assert sum(v >= r for vals in best.values() for v in vals) == 3


def test_bad_input_names_the_field() -> None:
    with pytest.raises(ValueError, match="finite"):
        compare_pair([1.0, math.nan], [1.0, 2.0], paired=True, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="one value per shared seed"):
        compare_pair([1.0, 2.0], [1.0], paired=True, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="A12"):
        a12_magnitude(1.5)

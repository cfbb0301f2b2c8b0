"""Statistics for comparing optimisers over seeds, as a reviewer expects them.

``feedrig compare`` runs every algorithm on the same seeds.  The seed fixes the
first generation (the same initial sample for every algorithm), so the runs of
two algorithms on one seed are *paired* and the right rank test is Wilcoxon's
signed-rank test on the per-seed differences; an independent-samples test
(Mann-Whitney U) is right only where the seeds differ.  :func:`compare_pair`
picks the test from the seeds, and gives beside it:

* the two-sided p-value and the one-sided one for "``x`` is better than ``y``"
  (fitness is maximised, so better means larger);
* bootstrap confidence intervals of the difference of the means and of the
  medians (``x - y``; paired: resampled by seed, independent: each sample
  resampled on its own), percentile intervals from ``scipy.stats.bootstrap``
  with an explicit ``numpy.random.Generator`` so the same seed gives the same
  interval;
* effect sizes: Vargha and Delaney's A12 (the probability that a run of ``x``
  beats a run of ``y``, ties counted half) with their magnitude thresholds
  (negligible < 0.56 <= small < 0.64 <= medium < 0.71 <= large, on
  ``|A12 - 0.5| + 0.5``), and Cliff's delta (``2 A12 - 1``).

References: Wilcoxon (1945); Mann and Whitney (1947); Vargha and Delaney, "A
critique and improvement of the CL common language effect size statistics of
McGraw and Wong", J. Educ. Behav. Stat. 25 (2000) 101-132; Cliff (1993);
Arcuri and Briand, "A hitchhiker's guide to statistical tests for assessing
randomized algorithms in software engineering" (2014).

:func:`discriminating_reach` gives a reach threshold that splits the pooled
runs (their median), since a fixed threshold that every run meets says nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "A12_THRESHOLDS",
    "PairComparison",
    "a12",
    "a12_magnitude",
    "bootstrap_ci",
    "cliffs_delta",
    "compare_pair",
    "compare_to_reference",
    "discriminating_reach",
]

#: Vargha-Delaney magnitude thresholds on ``max(A12, 1 - A12)``: small, medium, large.
A12_THRESHOLDS = (0.56, 0.64, 0.71)

Design = Literal["paired", "independent"]


@dataclass(frozen=True)
class PairComparison:
    """``x`` against ``y`` (fitness: larger is better); differences are ``x - y``."""

    design: Design
    test: str
    n_x: int
    n_y: int
    statistic: float
    p_two_sided: float
    p_greater: float  # one-sided: x better than y
    p_less: float  # one-sided: x worse than y
    mean_difference: float
    median_difference: float
    mean_difference_ci: tuple[float, float]
    median_difference_ci: tuple[float, float]
    confidence_level: float
    bootstrap_resamples: int
    a12: float
    a12_magnitude: str
    cliffs_delta: float

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["mean_difference_ci"] = list(self.mean_difference_ci)
        d["median_difference_ci"] = list(self.median_difference_ci)
        return d


def _vec(name: str, v: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=np.float64).ravel()
    if a.size == 0:
        raise ValueError(f"{name}: needs at least one value")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: every value must be finite (got {a[~np.isfinite(a)][:3].tolist()})")
    return a


def a12(x: Sequence[float] | NDArray[np.float64], y: Sequence[float] | NDArray[np.float64]) -> float:
    """Vargha-Delaney A12: P(X > Y) + 0.5 P(X = Y) over all pairs of a run of ``x`` and one of ``y``."""
    xa, ya = _vec("x", x), _vec("y", y)
    gt = np.sum(xa[:, None] > ya[None, :])
    eq = np.sum(xa[:, None] == ya[None, :])
    return float((gt + 0.5 * eq) / (xa.size * ya.size))


def cliffs_delta(x: Sequence[float] | NDArray[np.float64], y: Sequence[float] | NDArray[np.float64]) -> float:
    """Cliff's delta, P(X > Y) - P(X < Y) = 2 A12 - 1, in [-1, 1]."""
    return 2.0 * a12(x, y) - 1.0


def a12_magnitude(value: float) -> str:
    """``negligible``, ``small``, ``medium`` or ``large`` by Vargha and Delaney's thresholds."""
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"A12: must be in [0, 1] (got {value})")
    m = max(value, 1.0 - value)
    small, medium, large = A12_THRESHOLDS
    return "large" if m >= large else "medium" if m >= medium else "small" if m >= small else "negligible"


def bootstrap_ci(x: NDArray[np.float64], y: NDArray[np.float64], statistic: Literal["mean", "median"],
                 paired: bool, rng: np.random.Generator, resamples: int = 9999,
                 confidence_level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat(x) - stat(y)`` (paired: of ``stat(x - y)``,
    resampling seeds). A sample without spread gives the point estimate as both ends."""
    from scipy.stats import bootstrap

    if not 0.0 < confidence_level < 1.0:
        raise ValueError(f"confidence_level: must be in (0, 1) (got {confidence_level})")
    if resamples < 100:
        raise ValueError(f"resamples: must be at least 100 (got {resamples})")
    f = np.mean if statistic == "mean" else np.median
    if paired:
        d = x - y
        if np.ptp(d) == 0.0:
            v = float(f(d))
            return (v, v)
        r = bootstrap((d,), lambda a, axis: f(a, axis=axis), n_resamples=resamples, vectorized=True,
                      confidence_level=confidence_level, method="percentile", rng=rng)
    else:
        if np.ptp(x) == 0.0 and np.ptp(y) == 0.0:
            v = float(f(x) - f(y))
            return (v, v)
        r = bootstrap((x, y), lambda a, b, axis: f(a, axis=axis) - f(b, axis=axis), n_resamples=resamples,
                      vectorized=True, confidence_level=confidence_level, method="percentile", rng=rng)
    lo, hi = float(r.confidence_interval.low), float(r.confidence_interval.high)
    return (lo, hi)


def compare_pair(x: Sequence[float] | NDArray[np.float64], y: Sequence[float] | NDArray[np.float64], *,
                 paired: bool, rng: np.random.Generator, resamples: int = 9999,
                 confidence_level: float = 0.95) -> PairComparison:
    """``x`` against ``y``: Wilcoxon signed-rank (``paired``, equal lengths, the i-th values share a
    seed) or Mann-Whitney U (independent), both tails, bootstrap intervals and effect sizes."""
    from scipy.stats import mannwhitneyu, wilcoxon

    xa, ya = _vec("x", x), _vec("y", y)
    if paired and xa.size != ya.size:
        raise ValueError(f"paired: x and y must have one value per shared seed (got {xa.size} and {ya.size})")
    if paired:
        d = xa - ya
        test = "wilcoxon signed-rank (paired by seed)"
        if np.all(d == 0.0):
            stat, p2, pg, pl = 0.0, 1.0, 1.0, 1.0
        else:
            # zero differences (a tie on a seed) are dropped, as Wilcoxon's test does ("wilcox")
            two = wilcoxon(xa, ya, zero_method="wilcox", alternative="two-sided")
            stat, p2 = float(two.statistic), float(two.pvalue)
            pg = float(wilcoxon(xa, ya, zero_method="wilcox", alternative="greater").pvalue)
            pl = float(wilcoxon(xa, ya, zero_method="wilcox", alternative="less").pvalue)
        mean_d, median_d = float(np.mean(d)), float(np.median(d))
    else:
        test = "mann-whitney u (independent)"
        if np.ptp(np.concatenate([xa, ya])) == 0.0:
            stat, p2, pg, pl = float(xa.size * ya.size) / 2.0, 1.0, 1.0, 1.0
        else:
            two = mannwhitneyu(xa, ya, alternative="two-sided")
            stat, p2 = float(two.statistic), float(two.pvalue)
            pg = float(mannwhitneyu(xa, ya, alternative="greater").pvalue)
            pl = float(mannwhitneyu(xa, ya, alternative="less").pvalue)
        mean_d = float(np.mean(xa) - np.mean(ya))
        median_d = float(np.median(xa) - np.median(ya))
    if xa.size < 2 or ya.size < 2:
        nan = (math.nan, math.nan)
        ci_mean = ci_median = nan
    else:
        ci_mean = bootstrap_ci(xa, ya, "mean", paired, rng, resamples, confidence_level)
        ci_median = bootstrap_ci(xa, ya, "median", paired, rng, resamples, confidence_level)
    e = a12(xa, ya)
    return PairComparison(design="paired" if paired else "independent", test=test, n_x=int(xa.size),
                          n_y=int(ya.size), statistic=stat, p_two_sided=p2, p_greater=pg, p_less=pl,
                          mean_difference=mean_d, median_difference=median_d, mean_difference_ci=ci_mean,
                          median_difference_ci=ci_median, confidence_level=confidence_level,
                          bootstrap_resamples=resamples, a12=e, a12_magnitude=a12_magnitude(e),
                          cliffs_delta=2.0 * e - 1.0)


def compare_to_reference(best: Mapping[str, Sequence[float]], seeds: Mapping[str, Sequence[int]],
                         reference: str, rng: np.random.Generator, resamples: int = 9999,
                         confidence_level: float = 0.95) -> dict[str, dict[str, Any]]:
    """Every algorithm but ``reference`` against it. The runs are paired when both algorithms ran
    exactly the same seeds (then matched seed by seed); otherwise they are independent samples."""
    if reference not in best:
        raise ValueError(f"reference: {reference!r} is not among the algorithms ({', '.join(best)})")
    ref = dict(zip(seeds[reference], best[reference]))
    out: dict[str, dict[str, Any]] = {}
    for name, vals in best.items():
        if name == reference:
            continue
        s = list(seeds[name])
        paired = sorted(s) == sorted(ref) and len(set(s)) == len(s)
        if paired:
            x = np.asarray(vals, dtype=np.float64)
            y = np.asarray([ref[k] for k in s], dtype=np.float64)
        else:
            x, y = np.asarray(vals, dtype=np.float64), np.asarray(best[reference], dtype=np.float64)
        out[name] = compare_pair(x, y, paired=paired, rng=rng, resamples=resamples,
                                 confidence_level=confidence_level).as_dict()
    return out


def discriminating_reach(best: Mapping[str, Sequence[float]]) -> float:
    """The median of every run's best fitness pooled over the algorithms: a reach threshold that
    about half the runs meet, so the counts of runs reaching it tell the algorithms apart."""
    pooled = np.concatenate([_vec(k, v) for k, v in best.items()]) if best else np.zeros(0)
    if pooled.size == 0:
        raise ValueError("best: needs at least one run")
    return float(np.median(pooled))

"""Ensemble statistics: means with bootstrap confidence intervals, and two ensembles compared (scipy.stats).

Confidence intervals are scipy's BCa bootstrap (percentile where BCa is undefined, e.g. for a sample whose
values are all equal), from a generator seeded by the caller, so they are reproducible. Two ensembles are
compared with the two-sided Mann-Whitney U test (a rank test: no assumption of normality, and the members of a
chaotic ensemble are not normal), its effect size, the rank-biserial correlation r = 2 U_A / (n_a n_b) - 1 (from
-1 to 1, positive when A's values tend to be larger), Welch's t-test beside it, and the ratio of the means with its
bootstrap interval.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 2000


def _interval(data: tuple, statistic, seed: int) -> tuple:
    """The bootstrap interval of ``statistic`` over the samples ``data`` (BCa, else percentile)."""
    from scipy import stats

    if all(np.ptp(d) == 0.0 for d in data):
        value = float(statistic(*data))
        return value, value
    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = stats.bootstrap(
                data,
                statistic,
                n_resamples=RESAMPLES,
                confidence_level=CONFIDENCE,
                method=method,
                vectorized=False,
                rng=np.random.default_rng(seed),
            )
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(low) and math.isfinite(high):
            return low, high
    return None, None


def describe(values, *, seed: int = 0) -> dict:
    """``{"n", "mean", "std", "min", "max", "ci_low", "ci_high"}`` of a sample (the CI of the mean, at
    :data:`CONFIDENCE`)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        value = float(x[0]) if x.size else None
        return {
            "n": int(x.size),
            "mean": value,
            "std": None,
            "min": value,
            "max": value,
            "ci_low": value,
            "ci_high": value,
        }
    low, high = _interval((x,), np.mean, seed)
    return {
        "n": int(x.size),
        "mean": float(np.mean(x)),
        "std": float(np.std(x, ddof=1)),
        "min": float(np.min(x)),
        "max": float(np.max(x)),
        "ci_low": low,
        "ci_high": high,
    }


def compare(a, b, *, seed: int = 0) -> dict:
    """Ensemble A against ensemble B: means, the ratio mean(A)/mean(B) with its bootstrap CI, the Mann-Whitney U
    p-value and rank-biserial effect size, and Welch's t-test p-value."""
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    out = {"n_a": int(a.size), "n_b": int(b.size), "mean_a": float(np.mean(a)), "mean_b": float(np.mean(b))}
    mean_b = out["mean_b"]
    out["ratio"] = out["mean_a"] / mean_b if mean_b != 0.0 else None
    low = high = None
    if mean_b != 0.0 and a.size > 1 and b.size > 1 and np.all(b > 0.0):
        low, high = _interval((a, b), lambda x, y: np.mean(x) / np.mean(y), seed)
    out["ratio_ci_low"], out["ratio_ci_high"] = low, high
    if a.size > 0 and b.size > 0 and np.ptp(np.concatenate([a, b])) > 0.0:
        u = stats.mannwhitneyu(a, b, alternative="two-sided")
        out["p_mannwhitney"] = float(u.pvalue)
        out["rank_biserial"] = float(2.0 * u.statistic / (a.size * b.size) - 1.0)
    else:  # every value the same: no difference to test
        out["p_mannwhitney"], out["rank_biserial"] = 1.0, 0.0
    welch = None
    if a.size > 1 and b.size > 1 and (np.ptp(a) > 0.0 or np.ptp(b) > 0.0):
        welch = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
    out["p_welch"] = welch
    return out

"""Uncertainty over repeated evaluations: mean, sample standard deviation and Student-t intervals.

With ``R`` outer repeats (grouped splits drawn with different seeds) a test metric has values
``m_1..m_R``.  The summary is the mean, the sample standard deviation ``s`` (ddof 1) and the
two-sided ``level`` confidence interval of the mean, ``mean ± t_{(1+level)/2, R-1} s / sqrt(R)``
(``scipy.stats.t``).  The interval treats the repeats as independent draws, which they are not
quite (the training parts of different splits overlap), so it is a little optimistic; see
docs/evaluation.md.

A paired comparison of two models evaluated on the *same* splits uses the per-repeat
differences ``d_r = a_r - b_r`` and the same interval on ``d``; the comparison is a **tie** when
that interval contains 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["SUMMARY_METRICS", "mean_ci", "summarise_repeats", "paired_difference"]

#: metrics summarised over repeats (keys of each repeat's test metrics)
SUMMARY_METRICS = ("accuracy", "balanced_accuracy", "macro_f1")


def mean_ci(values: Sequence[float], level: float = 0.95) -> dict:
    """``{"mean", "std", "ci": [low, high], "n"}`` of ``values``; std and ci are None for n < 2."""
    from scipy import stats

    if not 0.0 < level < 1.0:
        raise ValueError(f"confidence level must be in (0, 1), got {level!r}")
    x = np.asarray(list(values), dtype=np.float64)
    if x.size == 0:
        raise ValueError("mean_ci needs at least one value")
    if not np.isfinite(x).all():
        raise ValueError(f"mean_ci: values must be finite, got {x.tolist()}")
    mean = float(x.mean())
    if x.size < 2:
        return {"mean": mean, "std": None, "ci": None, "n": 1}
    std = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + level / 2.0, x.size - 1)) * std / np.sqrt(x.size)
    return {"mean": mean, "std": std, "ci": [mean - half, mean + half], "n": int(x.size)}


def summarise_repeats(repeats: list[dict], level: float = 0.95) -> dict:
    """The ``summary`` of metrics.json: ``<metric>_mean``, ``_std``, ``_ci95`` per metric."""
    tag = f"ci{round(level * 100):d}"
    out: dict = {"repeats": len(repeats), "ci_level": level}
    for metric in SUMMARY_METRICS:
        values = [r[metric] for r in repeats if r.get(metric) is not None]
        if not values:
            continue
        s = mean_ci(values, level)
        out[f"{metric}_mean"] = s["mean"]
        out[f"{metric}_std"] = s["std"]
        out[f"{metric}_{tag}"] = s["ci"]
    return out


def paired_difference(a: Sequence[float], b: Sequence[float], level: float = 0.95) -> dict:
    """Paired difference ``a - b`` over repeats: mean, ci and ``tie`` (ci contains 0).

    With one pair the interval is undefined and ``tie`` is None.
    """
    a = np.asarray(list(a), dtype=np.float64)
    b = np.asarray(list(b), dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired_difference: {a.size} values against {b.size}; pairs need equal counts")
    s = mean_ci(a - b, level)
    tie = None if s["ci"] is None else bool(s["ci"][0] <= 0.0 <= s["ci"][1])
    return {**s, "tie": tie}

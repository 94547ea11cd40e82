"""The monitor's pictures: each test unit's health indicator over time with its threshold, alarm
and failure (:func:`plot_trends`), and the RUL predictions with their intervals against the truth
inside the alpha-lambda cone (:func:`plot_rul`).  matplotlib (Agg); figures are returned, the
caller saves them."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["plot_trends", "plot_rul"]


def _grid(n: int):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    cols = min(4, max(1, n))
    rows = max(1, math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.6 * rows), squeeze=False, sharex=False)
    return fig, axes.ravel()


def plot_trends(units: Sequence[dict], threshold: float, title: str = "health indicator"):
    """One panel per unit: ``hi`` against ``time_h`` (log scale), the threshold, the baseline
    end, the initiation, the first detection and the failure.

    Parameters
    ----------
    units : sequence of dict
        Per unit: ``unit``, ``mode``, ``time_h``, ``hi`` (arrays), ``baseline_end_h``,
        ``initiation_h`` and ``failure_h`` (NaN/None when absent), ``detection_h`` (None: none).
    threshold : float
        The alarm threshold on ``hi``.
    title : str
        The figure's title.
    """
    fig, axes = _grid(len(units))
    for ax, u in zip(axes, units, strict=False):
        t, hi = np.asarray(u["time_h"]), np.asarray(u["hi"])
        ax.semilogy(t, np.maximum(hi, 1e-3), ".-", lw=0.8, ms=3, color="C0")
        ax.axhline(threshold, color="C3", lw=0.8, ls="--")
        ax.axvspan(0, u["baseline_end_h"], color="0.9", lw=0)
        for key, color, ls in (("initiation_h", "C1", ":"), ("detection_h", "C2", "-"), ("failure_h", "k", "-")):
            v = u.get(key)
            if v is not None and math.isfinite(v):
                ax.axvline(v, color=color, lw=1.0, ls=ls)
        ax.set_title(f"unit {u['unit']} ({u['mode'] or 'healthy'})", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes[len(units):]:
        ax.set_visible(False)
    fig.suptitle(f"{title}: threshold (red dashed), baseline (grey), initiation (orange dotted), "
                 "detection (green), failure (black)", fontsize=8)
    fig.supxlabel("time of operation [h]", fontsize=8)
    fig.tight_layout()
    return fig


def plot_rul(units: Sequence[dict], alpha: float = 0.2):
    """One panel per failed unit: the true RUL, the alpha cone about it, and the predicted RUL
    (median, 10-90 % band) at each prediction time.

    Parameters
    ----------
    units : sequence of dict
        Per unit: ``unit``, ``mode``, ``time_h``, ``rul_true_h``, ``rul_median_h``, ``rul_lo_h``,
        ``rul_hi_h`` (arrays over its prediction times).
    alpha : float
        The cone's half width as a share of the true RUL.
    """
    fig, axes = _grid(max(1, len(units)))
    for ax, u in zip(axes, units, strict=False):
        t, r = np.asarray(u["time_h"]), np.asarray(u["rul_true_h"])
        ax.plot(t, r, "k-", lw=1.0)
        ax.fill_between(t, (1 - alpha) * r, (1 + alpha) * r, color="0.85", lw=0)
        ax.fill_between(t, u["rul_lo_h"], u["rul_hi_h"], color="C0", alpha=0.3, lw=0)
        ax.plot(t, u["rul_median_h"], ".-", color="C0", lw=0.8, ms=3)
        ax.set_ylim(0, max(1e-3, 2.0 * float(np.max(r)) if r.size else 1.0))
        ax.set_title(f"unit {u['unit']} ({u['mode']})", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes[len(units):]:
        ax.set_visible(False)
    fig.suptitle(f"RUL: truth (black), alpha = {alpha:g} cone (grey), prediction median and 10-90 % (blue)",
                 fontsize=8)
    fig.supxlabel("time of operation [h]", fontsize=8)
    fig.supylabel("remaining life [h]", fontsize=8)
    fig.tight_layout()
    return fig

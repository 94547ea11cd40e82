"""Figures for run directories and TensorBoard (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_confusion", "plot_accuracy_vs"]


def plot_confusion(cm: np.ndarray, class_names: Sequence[str], title: str = "Confusion matrix (test)"):
    """Counts with row-normalised shading (rows: true class, columns: predicted class)."""
    cm = np.asarray(cm)
    rows = cm.sum(axis=1, keepdims=True)
    share = np.divide(cm, rows, out=np.zeros_like(cm, dtype=float), where=rows > 0)
    n = len(class_names)
    fig, ax = plt.subplots(figsize=(1.1 * n + 2.5, 1.0 * n + 2.0), dpi=100)
    ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(n), class_names, rotation=45, ha="right")
    ax.set_yticks(range(n), class_names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{cm[i, j]:d}", ha="center", va="center",
                    color="white" if share[i, j] > 0.5 else "black")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_accuracy_vs(table: Sequence[dict], x: str, series: str, y: str = "accuracy", title: str = ""):
    """Lines of ``y`` against ``x``, one per value of ``series`` (e.g. accuracy vs k per model),
    with the confidence interval as error bars where the rows hold ``{y}_ci_low``/``_ci_high``;
    integer ``x`` values (k, a feature count) get integer ticks only."""
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    keys = sorted({row[series] for row in table}, key=str)
    for key in keys:
        rows = sorted((r for r in table if r[series] == key), key=lambda r: r[x])
        xs, ys = [r[x] for r in rows], [r[y] for r in rows]
        lo = [r.get(f"{y}_ci_low") for r in rows]
        hi = [r.get(f"{y}_ci_high") for r in rows]
        if all(v is not None for v in lo + hi):
            err = [[v - a for v, a in zip(ys, lo, strict=True)], [b - v for v, b in zip(ys, hi, strict=True)]]
            ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=str(key))
        else:
            ax.plot(xs, ys, marker="o", label=str(key))
    if all(float(r[x]).is_integer() for r in table):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(x)
    ax.set_ylabel(f"test {y.replace('_', ' ')}")
    ax.grid(alpha=0.3)
    ax.legend(title=series, fontsize="small", loc="center left", bbox_to_anchor=(1.02, 0.5))
    if title:
        ax.set_title(title, fontsize="medium")
    fig.set_size_inches(6 + 0.04 * max(len(str(k)) for k in keys), 4)
    fig.subplots_adjust(right=0.6)
    return fig

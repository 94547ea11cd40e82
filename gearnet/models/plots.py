"""Figures: membership functions per input and the confusion matrix (matplotlib, no pyplot)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from gearnet.models.anfis.rules_text import collapsed_sets, mf_labels

__all__ = ["plot_membership_functions", "plot_confusion_matrix"]


def plot_membership_functions(layer, feature_names=None, feature_mean=None, feature_scale=None,
                              title: str | None = None, n_points: int = 400, to_units=None,
                              train_range=None, percentiles=None) -> Figure:
    """One panel per input with every Gaussian MF of that input, drawn in the features' own units:
    through ``to_units`` (the inverse of the feature scaling, model inputs ``[n, k]`` -> units;
    monotone, so a Gaussian of a non-linear scaling is drawn as the curve it really is), or else
    the affine ``feature_mean``/``feature_scale``.  ``train_range = (min, max)`` per input (in its
    units) is shaded, so the MFs can be read against the training data.  With ``train_range``, a
    set collapsed in feature units (:func:`gearnet.models.anfis.rules_text.collapsed_sets`; with
    ``percentiles``, the training percentiles of the inputs ``[101, n]`` in z units, also one
    covering < 1 % of the data) is drawn dashed in red, "COLLAPSED" in its legend and the panel's
    title."""
    n = layer.n_inputs
    c = layer.centres.detach().cpu().double().numpy()
    s = np.exp(layer.log_sigma.detach().cpu().double().numpy())
    mean = np.zeros(n) if feature_mean is None else np.asarray(feature_mean, float).reshape(-1)
    scale = np.ones(n) if feature_scale is None else np.asarray(feature_scale, float).reshape(-1)
    names = list(feature_names) if feature_names is not None else [f"x{i + 1}" for i in range(n)]
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3.2 * cols, 2.4 * rows), layout="constrained")
    for i in range(n):
        ax = fig.add_subplot(rows, cols, i + 1)
        m = layer.n_mfs[i]
        ci, si = c[i, :m], s[i, :m]
        lo, hi = (ci - 3 * si).min(), (ci + 3 * si).max()
        grid = np.linspace(lo, hi, n_points)
        if to_units is not None:
            Z = np.zeros((n_points, n))
            Z[:, i] = grid
            x = np.asarray(to_units(Z), dtype=np.float64)[:, i]
        else:
            x = grid * scale[i] + mean[i]
        labels = mf_labels(ci) if layer.rules == "grid" else [f"R{j + 1}" for j in range(m)]
        bad = np.zeros(m, dtype=bool)
        if train_range is not None:
            band = np.zeros((2 * m, n))
            band[:, i] = np.r_[ci - si, ci + si]
            ends = np.asarray(to_units(band), dtype=np.float64)[:, i] if to_units is not None \
                else band[:, i] * scale[i] + mean[i]
            cover = None
            if percentiles is not None:
                p = np.asarray(percentiles, dtype=np.float64)[:, i]
                levels = np.linspace(0.0, 1.0, 101)
                cover = (np.interp(ci + si, p, levels) - np.interp(ci - si, p, levels))[None, :]
            rng_i = (np.asarray([train_range[0][i]], float), np.asarray([train_range[1][i]], float))
            bad = collapsed_sets(ends[None, :m], ends[None, m:], rng_i, cover)[0]
        if train_range is not None:
            ax.axvspan(float(train_range[0][i]), float(train_range[1][i]), color="0.85", zorder=0,
                       label="training range")
        for j in range(m):
            mu = np.exp(-0.5 * ((grid - ci[j]) / si[j]) ** 2)
            if bad[j]:
                ax.plot(x, mu, "r--", label=f"{labels[j]} (COLLAPSED)")
            else:
                ax.plot(x, mu, label=labels[j])
        ax.set_xlabel(names[i])
        if bad.any():
            ax.set_title(f"COLLAPSED: {', '.join(labels[j] for j in np.flatnonzero(bad))}", fontsize=8, color="red")
        ax.set_ylim(0, 1.05)
        if i % cols == 0:
            ax.set_ylabel("membership")
        if m <= 7:
            ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def plot_confusion_matrix(cm, class_names=None) -> Figure:
    """A confusion matrix as a figure, each cell labelled with its count.

    Parameters
    ----------
    cm : array_like
        ``[k, k]`` counts, rows the true and columns the predicted class.
    class_names : sequence of str, optional
        The ``k`` class names (default: ``0 .. k-1``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not shown and not saved).
    """
    cm = np.asarray(cm)
    k = cm.shape[0]
    names = list(class_names) if class_names is not None else [str(i) for i in range(k)]
    fig = Figure(figsize=(1.0 + 0.6 * k, 0.8 + 0.6 * k), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(cm, cmap="Blues")
    for i in range(k):
        for j in range(k):
            ax.text(j, i, str(int(cm[i, j])), ha="center", va="center",
                    color="white" if cm[i, j] > cm.max() / 2 else "black")
    ax.set_xticks(range(k), names, rotation=45, ha="right")
    ax.set_yticks(range(k), names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    return fig

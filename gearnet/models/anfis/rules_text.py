"""Rule printout in words: "IF rms is high AND kurtosis is low THEN ...".

The layer sees the *scaled* features ``z`` (``features.scaling``).  MF centres and widths are
shown in the features' own units:

* for an affine scaling (``standard``, ``robust``: ``z = (x - center) / scale``, from
  ``scaling`` or else ``feature_mean``/``feature_scale``) as centre and sigma, and the consequents
  are rewritten in those units too: ``a . (x - m) / s + b = (a / s) . x + (b - a . m / s)``;
* for a non-linear one (``quantile``: each feature's training CDF; ``log``) through ``to_units``,
  the inverse of the scaling (``FeatureScaler.inverse_transform``, every map is monotone): the
  centre and the interval ``centre -+ 1 sigma`` mapped back, asymmetric in general.  The
  consequents then stay linear in ``z`` and are printed so (``z(rms)``).  Without ``to_units``
  the printout says that its values are in scaled units.

``train_range`` (the training minimum and maximum of each feature, in its units) adds a line
per input, so a centre can be read against the data.

Where the data lie (issue 35):

* with the training percentiles of the inputs (``feature_stats["percentiles"]``, z units) each
  set also says which quantiles of the training data its ``centre -+ 1 sigma`` covers
  (``covers q 0.52..1``): the maps are monotone, so a quantile in z is one in feature units;
* a set whose ``-+1 sigma`` range in feature units is a point (narrower than
  :data:`POINT_FRACTION` of the training range: typically beyond the training edge, where the
  quantile map clips both ends to the same extreme) or covers less than :data:`COLLAPSE_FRACTION`
  of the training data is flagged ``COLLAPSED``: no reader can place it;
* with ``rule_inputs`` (each rule's firing-weighted input covariance on the training data,
  :func:`gearnet.models.anfis.diagnostics.rule_input_moments`) every consequent term carries its
  share of the rule's output variance, ``[41 %]`` (:func:`~gearnet.models.anfis.diagnostics.variance_shares`:
  the shares of a consequent sum to 100 %; a negative one cancels the others).  The largest
  ``|coefficient|`` in z units closes the printout, against :data:`COEFFICIENT_BOUND_Z`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from gearnet.models.anfis.diagnostics import variance_shares

__all__ = ["COLLAPSE_FRACTION", "POINT_FRACTION", "COEFFICIENT_BOUND_Z", "mf_labels", "format_rules", "collapsed_sets"]

#: a membership set whose -+1 sigma range covers less than this share of the training data is
#: flagged as collapsed [-]
COLLAPSE_FRACTION = 0.01
#: ... and so is one whose range in feature units is narrower than this fraction of the feature's
#: training range (a point: both ends clipped to the same training extreme) [-]
POINT_FRACTION = 1e-6
#: the largest |consequent coefficient| in z units that a readable rule base has (docs/anfis.md
#: "Reading the consequents": the one-hot targets span 1 and z spans about 3.5 under the default
#: quantile scaling, so |a| = 20 already swings a score by 70 target ranges across the data:
#: only cancellation between terms produces it)
COEFFICIENT_BOUND_Z = 20.0

_LABELS = {
    1: ["any"],
    2: ["low", "high"],
    3: ["low", "medium", "high"],
    4: ["very low", "low", "high", "very high"],
    5: ["very low", "low", "medium", "high", "very high"],
    6: ["very low", "low", "rather low", "rather high", "high", "very high"],
    7: ["very low", "low", "rather low", "medium", "rather high", "high", "very high"],
}


def mf_labels(centres: np.ndarray) -> list[str]:
    """Linguistic labels for one input's MFs, ordered by centre."""
    m = len(centres)
    names = _LABELS.get(m, [f"level {k + 1}" for k in range(m)])
    order = np.argsort(centres, kind="stable")
    out = [""] * m
    for rank, j in enumerate(order):
        out[j] = names[rank]
    return out


def _arr(v, n: int, default: float) -> np.ndarray:
    if v is None:
        return np.full(n, default)
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.size != n:
        raise ValueError(f"feature standardisation: got {a.size} values for {n} inputs")
    return a


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _affine(payload: dict[str, Any], n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(center, scale)`` of an affine scaling, None for a non-linear one."""
    scaling = payload.get("scaling") or {}
    kind = scaling.get("kind", "standard")
    if kind == "log" and any(scaling.get("log_features") or []) or kind == "quantile":
        return None
    if scaling.get("center") is not None:
        return _arr(scaling.get("center"), n, 0.0), _arr(scaling.get("scale"), n, 1.0)
    return _arr(payload.get("feature_mean"), n, 0.0), _arr(payload.get("feature_scale"), n, 1.0)


def _mapped(to_units: Callable[[np.ndarray], np.ndarray], Z: np.ndarray) -> np.ndarray:
    """``to_units`` of ``Z [n_inputs, M]`` (one column per MF slot), back in the same layout."""
    return np.asarray(to_units(np.asarray(Z, dtype=np.float64).T), dtype=np.float64).T


def collapsed_sets(lo_u: np.ndarray, hi_u: np.ndarray, train_range: tuple[np.ndarray, np.ndarray],
                   coverage: np.ndarray | None = None) -> np.ndarray:
    """Which sets are collapsed: their ``-+1 sigma`` range ``lo_u..hi_u`` in feature units
    (``[n_inputs, M]``) is a point (narrower than :data:`POINT_FRACTION` of the feature's training
    range), or, with ``coverage`` (the share of the training data inside it, ``[n_inputs, M]``),
    it covers less than :data:`COLLAPSE_FRACTION` of the training data.

    Parameters
    ----------
    lo_u, hi_u : ndarray
        The ends of each set's ``centre -+ 1 sigma`` in feature units [n_inputs, M].
    train_range : tuple of ndarray
        The training minimum and maximum of each feature in its units [n_inputs].
    coverage : ndarray, optional
        The quantile span ``q(hi) - q(lo)`` of each set on the training data [-].

    Returns
    -------
    ndarray
        bool [n_inputs, M].

    Examples
    --------
    >>> import numpy as np
    >>> collapsed_sets(np.array([[28.4, 399.0]]), np.array([[31.3, 399.0]]), (np.array([28.4]), np.array([399.0])))
    array([[False,  True]])
    """
    lo, hi = (np.asarray(v, dtype=np.float64).reshape(-1) for v in train_range)
    width = np.asarray(hi_u, dtype=np.float64) - np.asarray(lo_u, dtype=np.float64)
    out = width <= POINT_FRACTION * (hi - lo)[:, None]
    if coverage is not None:
        out |= np.asarray(coverage, dtype=np.float64) < COLLAPSE_FRACTION
    return out


def _quantiles(payload: dict[str, Any], n: int) -> np.ndarray | None:
    """The training percentiles of the inputs [101, n] (z units), None when not stored."""
    stats = payload.get("feature_stats") or {}
    pct = stats.get("percentiles")
    if pct is None:
        return None
    pct = np.asarray(pct, dtype=np.float64)
    return pct if pct.ndim == 2 and pct.shape == (101, n) else None


def format_rules(payload: dict[str, Any], max_rules: int | None = None,
                 to_units: Callable[[np.ndarray], np.ndarray] | None = None,
                 train_range: tuple[np.ndarray, np.ndarray] | None = None) -> str:
    """Text of every rule of ``payload`` (a checkpoint's ``"gearnet"`` entry: ``{"anfis":
    layer.to_dict(), "feature_names", "feature_mean", "feature_scale", "scaling", "class_names",
    "output_mode", "class_codes", ...}``); ``to_units`` and ``train_range``: see the module
    docstring."""
    if "anfis" not in payload:
        raise ValueError("checkpoint: no 'anfis' entry under 'gearnet' (not a gearnet ANFIS checkpoint)")
    d = payload["anfis"]
    cfg, st = d["config"], d["state"]
    n = int(cfg["n_inputs"])
    names = list(payload.get("feature_names") or [f"x{i + 1}" for i in range(n)])
    if len(names) != n:
        raise ValueError(f"feature_names: got {len(names)} names for {n} inputs")
    c = np.asarray(st["centres"], dtype=np.float64)
    s = np.exp(np.asarray(st["log_sigma"], dtype=np.float64))
    rule_mf = np.asarray(st["rule_mf"])
    a = np.asarray(st["consequents"], dtype=np.float64)  # [O, R, n+1]
    affine = _affine(payload, n)
    kind = (payload.get("scaling") or {}).get("kind", "standard")
    if affine is not None:
        mean, scale = affine
        has_scaling = payload.get("scaling") is not None or payload.get("feature_scale") is not None
        units = "the features' units" if has_scaling else "layer units"
        c_u = c * scale[:, None] + mean[:, None]
        s_u = s * scale[:, None]
        lo_u = hi_u = None
        coef_u = a[..., :n] / scale
        bias_u = a[..., n] - (a[..., :n] * (mean / scale)).sum(-1)
        term = names
    else:
        coef_u, bias_u = a[..., :n], a[..., n]
        term = [f"z({nm})" for nm in names]
        if to_units is not None:
            units = f"the features' units (mapped back through features.scaling={kind}; -+1 sigma as a range)"
            c_u, lo_u, hi_u = _mapped(to_units, c), _mapped(to_units, c - s), _mapped(to_units, c + s)
        else:
            units = f"scaled units z (features.scaling={kind}), not the features' own"
            c_u, lo_u, hi_u = c, c - s, c + s
        s_u = None

    pct = _quantiles(payload, n)
    lo_band = c_u - s_u if s_u is not None else lo_u
    hi_band = c_u + s_u if s_u is not None else hi_u
    collapsed = None
    if train_range is not None and (s_u is not None or to_units is not None):
        valid = np.ones(c.shape, dtype=bool)
        if cfg["rules"] == "grid":  # padded MF slots of inputs with fewer MFs are no sets
            valid = np.arange(c.shape[1])[None, :] < np.asarray(cfg["n_mfs"]).reshape(-1, 1)
        coverage = None
        if pct is not None:
            levels = np.linspace(0.0, 1.0, 101)
            coverage = np.array([np.interp(c[i] + s[i], pct[:, i], levels) - np.interp(c[i] - s[i], pct[:, i], levels)
                                 for i in range(n)])
        collapsed = collapsed_sets(lo_band, hi_band, train_range, coverage) & valid

    def mf_text(i: int, j: int) -> str:
        if s_u is not None:
            text = f"centre {_fmt(c_u[i, j])}, sigma {_fmt(s_u[i, j])}"
        else:
            text = f"centre {_fmt(c_u[i, j])}, -+1 sigma {_fmt(lo_u[i, j])}..{_fmt(hi_u[i, j])}"
        if pct is not None:
            q_lo, q_hi = np.interp([c[i, j] - s[i, j], c[i, j] + s[i, j]], pct[:, i], np.linspace(0.0, 1.0, 101))
            text += f", covers q {q_lo:.2f}..{q_hi:.2f}"
        if collapsed is not None and collapsed[i, j]:
            text += (f"; COLLAPSED: -+1 sigma covers < {COLLAPSE_FRACTION:.0%} of the training data or is a point "
                     "in feature units")
        return text

    mode = payload.get("output_mode", "regression")
    class_names = payload.get("class_names")
    n_out = a.shape[0]
    if mode == "classification":
        out_names = list(class_names) if class_names and len(class_names) == n_out else [
            f"class {k}" for k in range(n_out)]
        out_names = [f"score({o})" for o in out_names]
    else:
        out_names = ["y"] if n_out == 1 else [f"y{k + 1}" for k in range(n_out)]
    lines = []
    grid = cfg["rules"] == "grid"
    n_rules = rule_mf.shape[0]
    lines.append(f"ANFIS: {n} inputs, {n_rules} rules ({cfg['rules']}), output mode {mode}; "
                 f"MF centres/widths (Gaussian sigma) in {units}")
    if affine is None:
        lines.append(f"consequents are linear in the scaled inputs z (features.scaling={kind}), as the layer "
                     "computes them")
    if train_range is not None:
        lo, hi = (np.asarray(v, dtype=np.float64).reshape(-1) for v in train_range)
        lines.append("training range: " + "; ".join(f"{names[i]} {_fmt(lo[i])}..{_fmt(hi[i])}" for i in range(n)))
    if grid:
        n_mfs = cfg["n_mfs"]
        labels = [mf_labels(c[i, : n_mfs[i]]) for i in range(n)]
        lines.append("membership functions:")
        for i in range(n):
            parts = [f"{labels[i][j]} ({mf_text(i, j)})" for j in np.argsort(c[i, : n_mfs[i]], kind="stable")]
            lines.append(f"  {names[i]}: " + "; ".join(parts))
    if mode == "regression" and payload.get("class_codes"):
        codes = payload["class_codes"]
        cn = class_names if class_names and len(class_names) == len(codes) else range(len(codes))
        lines.append("class codes: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in zip(cn, codes,
                                                                                strict=True))
                     + " (prediction: nearest code)")
    cov = None
    rule_inputs = payload.get("rule_inputs")
    if rule_inputs and rule_inputs.get("cov") is not None:
        cov = np.asarray(rule_inputs["cov"], dtype=np.float64)
        if cov.shape != (n_rules, n, n):
            raise ValueError(f"rule_inputs: covariance of shape {list(cov.shape)}; expected [{n_rules}, {n}, {n}]")
        lines.append("[p %] after a term: its share of the rule's output variance on the training data "
                     "(firing-weighted; the shares of a consequent sum to 100 %, a negative one cancels others)")
    lines.append("rules:")
    shown = n_rules if max_rules is None else min(n_rules, int(max_rules))
    for r in range(shown):
        if grid:
            conds = [f"{names[i]} is {labels[i][rule_mf[r, i]]}" for i in range(n)]
        else:
            conds = [f"{names[i]} is about ({mf_text(i, r)})" for i in range(n)]
        thens = []
        for o in range(n_out):
            share = None if cov is None else variance_shares(a[o, r, :n], cov[r])
            terms = " ".join(f"{'+' if coef_u[o, r, i] >= 0 else '-'} {_fmt(abs(coef_u[o, r, i]))}*{term[i]}"
                             + ("" if share is None else f" [{share[i]:.0%}]") for i in range(n))
            thens.append(f"{out_names[o]} = {_fmt(bias_u[o, r])} {terms}")
        lines.append(f"  R{r + 1}: IF " + " AND ".join(conds) + " THEN " + "; ".join(thens))
    if shown < n_rules:
        lines.append(f"  ... {n_rules - shown} more rules")
    if a.size:
        largest = float(np.abs(a[..., :n]).max())
        verdict = "within" if largest <= COEFFICIENT_BOUND_Z else "ABOVE"
        lines.append(f"largest |consequent coefficient| in z units: {_fmt(largest)} ({verdict} the bound "
                     f"{COEFFICIENT_BOUND_Z:g} of docs/anfis.md)")
    if collapsed is not None:
        lines.append(f"collapsed membership sets: {int(collapsed.sum())}" if collapsed.any()
                     else "every membership set has a nonzero range in feature units and covers "
                          f">= {COLLAPSE_FRACTION:.0%} of the training data")
    return "\n".join(lines)

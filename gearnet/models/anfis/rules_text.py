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
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["mf_labels", "format_rules"]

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

    def mf_text(i: int, j: int) -> str:
        if s_u is not None:
            return f"centre {_fmt(c_u[i, j])}, sigma {_fmt(s_u[i, j])}"
        return f"centre {_fmt(c_u[i, j])}, -+1 sigma {_fmt(lo_u[i, j])}..{_fmt(hi_u[i, j])}"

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
    lines.append("rules:")
    shown = n_rules if max_rules is None else min(n_rules, int(max_rules))
    for r in range(shown):
        if grid:
            conds = [f"{names[i]} is {labels[i][rule_mf[r, i]]}" for i in range(n)]
        elif s_u is not None:
            conds = [f"{names[i]} is about {_fmt(c_u[i, r])} (sigma {_fmt(s_u[i, r])})" for i in range(n)]
        else:
            conds = [f"{names[i]} is about {_fmt(c_u[i, r])} ({_fmt(lo_u[i, r])}..{_fmt(hi_u[i, r])})"
                     for i in range(n)]
        thens = []
        for o in range(n_out):
            terms = " ".join(f"{'+' if coef_u[o, r, i] >= 0 else '-'} {_fmt(abs(coef_u[o, r, i]))}*{term[i]}"
                             for i in range(n))
            thens.append(f"{out_names[o]} = {_fmt(bias_u[o, r])} {terms}")
        lines.append(f"  R{r + 1}: IF " + " AND ".join(conds) + " THEN " + "; ".join(thens))
    if shown < n_rules:
        lines.append(f"  ... {n_rules - shown} more rules")
    return "\n".join(lines)

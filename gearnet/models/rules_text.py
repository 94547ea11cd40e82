"""Rule printout in words: "IF rms is high AND kurtosis is low THEN ...".

MF centres and widths are shown in the features' units when the checkpoint metadata holds the
standardisation (``feature_mean``, ``feature_scale``: the layer sees ``(x - mean) / scale``), and the
consequents are rewritten in those units too: ``a . (x - m) / s + b = (a / s) . x + (b - a . m / s)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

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


def format_rules(payload: dict[str, Any], max_rules: int | None = None) -> str:
    """Text of every rule of ``payload`` (a checkpoint's ``"gearnet"`` entry: ``{"anfis":
    layer.to_dict(), "feature_names", "feature_mean", "feature_scale", "class_names",
    "output_mode", "class_codes", ...}``)."""
    if "anfis" not in payload:
        raise ValueError("checkpoint: no 'anfis' entry under 'gearnet' (not a gearnet ANFIS checkpoint)")
    d = payload["anfis"]
    cfg, st = d["config"], d["state"]
    n = int(cfg["n_inputs"])
    names = list(payload.get("feature_names") or [f"x{i + 1}" for i in range(n)])
    if len(names) != n:
        raise ValueError(f"feature_names: got {len(names)} names for {n} inputs")
    mean = _arr(payload.get("feature_mean"), n, 0.0)
    scale = _arr(payload.get("feature_scale"), n, 1.0)
    units = "features' units" if payload.get("feature_scale") is not None else "layer units"
    c = np.asarray(st["centres"], dtype=np.float64)
    s = np.exp(np.asarray(st["log_sigma"], dtype=np.float64))
    rule_mf = np.asarray(st["rule_mf"])
    a = np.asarray(st["consequents"], dtype=np.float64)  # [O, R, n+1]
    c_u = c * scale[:, None] + mean[:, None]
    s_u = s * scale[:, None]
    coef_u = a[..., :n] / scale
    bias_u = a[..., n] - (a[..., :n] * (mean / scale)).sum(-1)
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
    if grid:
        n_mfs = cfg["n_mfs"]
        labels = [mf_labels(c_u[i, : n_mfs[i]]) for i in range(n)]
        lines.append("membership functions:")
        for i in range(n):
            parts = [f"{labels[i][j]} (centre {_fmt(c_u[i, j])}, sigma {_fmt(s_u[i, j])})"
                     for j in np.argsort(c_u[i, : n_mfs[i]], kind="stable")]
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
        else:
            conds = [f"{names[i]} is about {_fmt(c_u[i, r])} (sigma {_fmt(s_u[i, r])})"
                     for i in range(n)]
        thens = []
        for o in range(n_out):
            terms = " ".join(f"{'+' if coef_u[o, r, i] >= 0 else '-'} {_fmt(abs(coef_u[o, r, i]))}*{names[i]}"
                             for i in range(n))
            thens.append(f"{out_names[o]} = {_fmt(bias_u[o, r])} {terms}")
        lines.append(f"  R{r + 1}: IF " + " AND ".join(conds) + " THEN " + "; ".join(thens))
    if shown < n_rules:
        lines.append(f"  ... {n_rules - shown} more rules")
    return "\n".join(lines)

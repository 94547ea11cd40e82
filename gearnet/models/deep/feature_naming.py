"""Naming learned features by what they track: "feature 2 ~ kurtosis (r = 0.93)".

A learned feature of ``model=cnn_anfis`` has no unit and no name.  :func:`name_features` gives it
the name of the known feature it correlates with most, in absolute value, over the training
windows: the Pearson correlation ``r = cov(f, g) / (std f std g)`` of the learned feature ``f``
with every candidate ``g`` (the 13 time-domain indicators and, where the sampling rate and the
shaft speed are known, the 8 TSA gear metrics, per channel).  The sign of ``r`` is kept: ``r =
-0.9`` means the feature falls as the candidate rises.  Candidates that are constant over the
training windows (no spread: ``r`` undefined) are left out.  The name is a reading aid, not an
identity: ``|r|`` says how much of the feature the candidate explains (``r^2`` of its variance).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "correlation_matrix", "name_features", "describe", "short_names", "format_feature_names",
    "format_signal_rules",
]

#: candidates listed per feature after the best one
TOP = 3
#: relative spread below which a column counts as constant
CONSTANT_RTOL = 1e-12


def correlation_matrix(learned: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Pearson ``r [k, m]`` between the columns of ``learned [n, k]`` and ``candidates [n, m]``;
    NaN where either column is constant."""
    a = np.asarray(learned, dtype=np.float64)
    b = np.asarray(candidates, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[0] != b.shape[0]:
        raise ValueError(f"learned {a.shape} and candidates {b.shape} must be [n, k] and [n, m] with the same n")
    if a.shape[0] < 3:
        raise ValueError(f"naming the learned features needs at least 3 training windows, got {a.shape[0]}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("naming the learned features: the features hold NaN or inf")
    da, db = a - a.mean(0), b - b.mean(0)
    sa, sb = np.sqrt((da * da).sum(0)), np.sqrt((db * db).sum(0))
    scale_a = np.maximum(np.abs(a).max(0), 1e-300)
    scale_b = np.maximum(np.abs(b).max(0), 1e-300)
    ok_a = sa > CONSTANT_RTOL * scale_a * np.sqrt(a.shape[0])
    ok_b = sb > CONSTANT_RTOL * scale_b * np.sqrt(b.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (da.T @ db) / np.outer(sa, sb)
    r[~ok_a, :] = np.nan
    r[:, ~ok_b] = np.nan
    return np.clip(r, -1.0, 1.0)


def name_features(learned: np.ndarray, candidates: np.ndarray, names: Sequence[str],
                  top: int = TOP) -> list[dict[str, Any]]:
    """One entry per learned feature: ``{"feature", "tracks", "r", "top": [[name, r], ...]}``
    (``tracks`` None when no candidate has a defined correlation)."""
    names = list(names)
    r = correlation_matrix(learned, candidates)
    if r.shape[1] != len(names):
        raise ValueError(f"{len(names)} candidate names for {r.shape[1]} candidate columns")
    out = []
    for j in range(r.shape[0]):
        row = r[j]
        valid = np.flatnonzero(np.isfinite(row))
        order = valid[np.argsort(-np.abs(row[valid]), kind="stable")]
        best = [[names[i], float(row[i])] for i in order[: max(1, int(top))]]
        out.append({"feature": f"feature {j + 1}", "tracks": best[0][0] if best else None,
                    "r": best[0][1] if best else None, "top": best})
    return out


def describe(entry: dict[str, Any]) -> str:
    """``"feature 2 ~ kurtosis (r = 0.93)"``."""
    if entry.get("tracks") is None:
        return f"{entry['feature']} ~ nothing (every candidate is constant)"
    return f"{entry['feature']} ~ {entry['tracks']} (r = {entry['r']:.2f})"


def short_names(entries: Sequence[dict[str, Any]]) -> list[str]:
    """Names for rule text and plots: ``"f2~kurtosis"``."""
    return [f"f{i + 1}~{e['tracks']}" if e.get("tracks") else f"f{i + 1}" for i, e in enumerate(entries)]


def format_feature_names(entries: Sequence[dict[str, Any]], source: str = "") -> str:
    """One line per learned feature, with the runners-up."""
    lines = [f"learned features, named by their correlation with the known features{source}:"]
    for e in entries:
        rest = ", ".join(f"{n} {r:+.2f}" for n, r in e.get("top", [])[1:])
        lines.append(f"  {describe(e)}" + (f"; then {rest}" if rest else ""))
    return "\n".join(lines)


def format_signal_rules(payload: dict[str, Any], max_rules: int | None = None) -> str:
    """The rules of a ``cnn_anfis`` checkpoint payload (``checkpoint["gearnet"]``): what each
    learned feature tracks, then the ANFIS rules over the features (normalised units: zero mean,
    unit variance over the training split)."""
    from gearnet.models.anfis.rules_text import format_rules

    net = payload.get("signal_model") or {}
    if net.get("arch") != "cnn_anfis":
        raise ValueError("rules exist for ANFIS heads only; "
                         f"this checkpoint holds a {net.get('arch', 'non-ANFIS')!r} model")
    state = net["state"]
    head = {"config": {**{k: net["config"][k] for k in ("rules",)},
                       "n_inputs": int(net["config"]["n_features"]),
                       "n_mfs": _head_mfs(net["config"]),
                       "n_rules": net["config"].get("n_rules")},
            "state": {k.removeprefix("head."): v for k, v in state.items() if k.startswith("head.")}}
    entries = payload.get("learned_features") or []
    names = list(payload.get("feature_names") or [f"feature {j + 1}" for j in range(head["config"]["n_inputs"])])
    text = format_rules({"anfis": head, "feature_names": names, "class_names": payload.get("class_names"),
                         "output_mode": "classification"}, max_rules=max_rules)
    text += ("\n(the ANFIS inputs are the learned features after batch normalisation: about mean 0 and "
             "standard deviation 1 over the training split, no physical unit)")
    source = payload.get("feature_naming")
    head_lines = format_feature_names(entries, f" ({source}, training split)" if source else "") if entries else \
        "learned features: not named (the checkpoint holds no naming)"
    return head_lines + "\n" + text


def _head_mfs(config: dict[str, Any]) -> list[int]:
    k = int(config["n_features"])
    if config.get("rules", "grid") != "grid":
        return [int(config.get("n_rules") or 1)] * k
    m = config.get("n_mfs", 2)
    return [int(v) for v in m] if isinstance(m, (list, tuple)) else [int(m)] * k

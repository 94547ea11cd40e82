"""Healthy statistics of a twin against its rig, per channel (``compare --twin STORE``).

For every channel of a simulated twin store that the recording has too (``a1`` ... ``a4``), the
healthy statistics of :mod:`gearnet.physics.twin.healthy_stats` - kurtosis, crest factor,
mesh-harmonic share, spectral centroid and the share above 2.5 mesh orders, each by the same
method on both sides (2048-sample windows, Welch with Hann windows, +-0.5 shaft orders about the
mesh harmonics up to fs/2.56) - of the twin's healthy runs (one value per run: the mean over its
windows) beside the rig's healthy recordings (one value per load).  The rig's shaft speed comes
from each recording (:func:`gearnet.physics.twin.calibration.estimate_speed`) at the twin's rate.  The
column "twin in rig range" says whether the twin's mean lies within the rig's range over loads.
"""

from __future__ import annotations

import pathlib

import numpy as np

from .healthy_stats import healthy_stats

__all__ = ["TWIN_START", "TWIN_END", "STATS", "twin_stats", "rig_stats", "format_twin_table"]

TWIN_START, TWIN_END = "<!-- twin-table:start -->", "<!-- twin-table:end -->"
#: (key, label, scale): the statistics of the table
STATS = (("kurtosis", "kurtosis", 1.0), ("crest", "crest factor", 1.0),
         ("mesh_share", "mesh-harmonic share (%)", 100.0), ("centroid", "spectral centroid (mesh orders)", 1.0),
         ("above", "power above 2.5 mesh orders (%)", 100.0))


def _stats(x: np.ndarray, fs_hz: float, shaft_hz: float, teeth: int) -> dict[str, float]:
    s = healthy_stats(x, fs_hz, shaft_hz, teeth)
    s["above"] = float(sum(s["bands"][3:]))
    return s


def twin_stats(store_path, channels=None) -> tuple[dict[str, dict[str, list[float]]], dict]:
    """``{channel: {stat: [one value per healthy run]}}`` of a twin store, and its facts."""
    import yaml

    from gearnet.store import SignalStore

    s = SignalStore(store_path)
    gen = yaml.safe_load(s.attrs.get("generator_yaml", "")) or {}
    teeth = int((gen.get("gear") or {}).get("teeth_pinion") or 19)
    healthy = s.class_names.index("healthy")
    runs = s.run_ids
    speed = s.meta("speed_rpm") / 60.0
    rows = np.flatnonzero(s.labels == healthy)
    x = s.read(rows).astype(float)
    out: dict[str, dict[str, list[float]]] = {}
    for ci, ch in enumerate(s.channel_names):
        if channels is not None and ch not in channels:
            continue
        per: dict[str, list[float]] = {k: [] for k, _, _ in STATS}
        for r in np.unique(runs[rows]):
            m = runs[rows] == r
            st = _stats(x[m, ci].reshape(-1), s.fs_hz, float(speed[rows][m].mean()), teeth)
            for k, _, _ in STATS:
                per[k].append(st[k])
        out[ch] = per
    return out, {"fs_hz": float(s.fs_hz), "teeth": teeth, "runs": int(np.unique(runs[rows]).size),
                 "store": str(store_path)}


def rig_stats(root, fs_hz: float, teeth: int) -> dict[str, dict[str, list[float]]] | None:
    """``{channel: {stat: [one value per healthy recording]}}`` of the rig (None without it)."""
    from gearnet.io.readers import read_recording

    from .calibration import estimate_speed

    root = pathlib.Path(root)
    files = sorted(root.glob("h30hz*.csv.gz")) if root.is_dir() else []
    if not files:
        return None
    out: dict[str, dict[str, list[float]]] = {}
    for f in files:
        rec = read_recording(f)
        x = np.asarray(rec.signals, dtype=float).T
        try:
            shaft = fs_hz / estimate_speed(x, mesh_order=teeth).period_samples
        except ValueError as exc:  # the estimate knows no file: name it
            raise ValueError(f"{f}: {exc}") from None
        for ci, ch in enumerate(rec.channel_names):
            st = _stats(x[ci], fs_hz, shaft, teeth)
            per = out.setdefault(ch, {k: [] for k, _, _ in STATS})
            for k, _, _ in STATS:
                per[k].append(st[k])
    return out


def format_twin_table(twin: dict, facts: dict, rig: dict | None, command: str) -> str:
    """The Markdown table of the twin's healthy statistics beside the rig's, with its caption.

    Parameters
    ----------
    twin, facts : dict
        What :func:`twin_stats` returns (the facts: ``runs``, ``store``, ``fs_hz`` [Hz]).
    rig : dict or None
        What :func:`rig_stats` returns; None leaves the rig's columns empty, with a note.
    command : str
        The command that produced the table, named in its caption.

    Returns
    -------
    str
        Caption and table (one row per channel and statistic), lines joined by newlines.
    """
    lines = [f"Produced by `{command}`: healthy statistics per channel, one method on both sides "
             f"(gearnet.physics.twin.healthy_stats: 2048-sample windows; mesh share within +-0.5 shaft "
             f"orders of the mesh harmonics up to fs/2.56). Twin: {facts['runs']} healthy runs of "
             f"{facts['store']} (mean, min-max over runs); rig: the healthy recordings of the "
             f"SpectraQuest set, one value per load (mean, min-max over loads), at the twin's rate "
             f"{facts['fs_hz']:.1f} Hz (inferred from the shaft period).", "",
             "| channel | statistic | twin mean | twin min-max | rig mean | rig min-max | twin in rig range |",
             "|---|---|---|---|---|---|---|"]
    for ch, per in twin.items():
        for key, label, sc in STATS:
            t = np.asarray(per[key]) * sc
            r = None if rig is None or ch not in rig else np.asarray(rig[ch][key]) * sc
            rig_txt = ("", "", "") if r is None else (
                f"{r.mean():.2f}", f"{r.min():.2f}-{r.max():.2f}",
                "yes" if r.min() <= t.mean() <= r.max() else "no")
            lines.append(f"| {ch} | {label} | {t.mean():.2f} | {t.min():.2f}-{t.max():.2f} | "
                         f"{rig_txt[0]} | {rig_txt[1]} | {rig_txt[2]} |")
    if rig is None:
        lines += ["", "SpectraQuest GFD recording not found: the rig's columns are empty."]
    return "\n".join(lines)

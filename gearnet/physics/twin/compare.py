"""The simulated-vs-rig comparison table of docs/physics.md (``gearnet twin compare``).

``gearnet twin compare [--write docs/physics.md] [--store PATH] [overrides ...]``

Per class of a simulated dataset (default: the default ``data=simulated`` dataset, generated into
a temporary file; ``--store`` reads an existing store instead): RMS, kurtosis and crest factor of
each segment, relative to the healthy class mean, as class mean ± within-class standard
deviation, and the absolute kurtosis.  Beside them the SpectraQuest GFD broken/healthy ratios
(``--sq-root``, default ``../shared/data/spectraquest-gfd`` next to the repository): the same
indicators on 2048-sample windows of every load x channel, the range over the 32 cases.  Then the
healthy class's own kurtosis and crest factor (a real gearbox's healthy statistics): the
simulated segments' mean, 5-95 % range and extremes beside the rig's healthy windows (the range
of the 16 load x channel means and the 5-95 % range of every window).  Without the recording
only the simulated part is printed.  ``--write FILE`` replaces the text between
``<!-- physics-table:start -->`` and ``<!-- physics-table:end -->`` in FILE (atomic).
"""

from __future__ import annotations

import pathlib

import numpy as np
import scipy.stats

__all__ = ["START", "END", "SQ_DEFAULT", "SQ_WINDOW", "indicators", "simulated_table", "spectraquest_ratios",
           "healthy_table", "format_table", "write_between_markers"]

REPO = pathlib.Path(__file__).resolve().parents[3]  # gearnet/physics/twin/compare.py -> the checkout
START, END = "<!-- physics-table:start -->", "<!-- physics-table:end -->"
SQ_DEFAULT = REPO.parent / "shared" / "data" / "spectraquest-gfd"
SQ_WINDOW = 2048


def indicators(x: np.ndarray) -> dict[str, np.ndarray]:
    """RMS, kurtosis (Pearson, scipy.stats) and crest factor of each row of ``x``."""
    x = np.asarray(x, dtype=float)
    rms = np.sqrt(np.mean(x**2, axis=-1))
    return {"rms": rms, "kurtosis": scipy.stats.kurtosis(x, axis=-1, fisher=False),
            "crest": np.max(np.abs(x), axis=-1) / rms}


def simulated_table(store_path) -> tuple[list[dict], dict]:
    """Per class of a simulated store: RMS, kurtosis and crest factor of its first channel
    relative to the healthy class mean (mean and within-class standard deviation over the
    segments), the absolute kurtosis, and the healthy segments' own kurtosis and crest factor.

    Parameters
    ----------
    store_path : str or path-like
        A simulated store with a ``healthy`` class.

    Returns
    -------
    tuple of (list of dict, dict)
        One row per class (``class``, ``n``, ``rms``, ``kurtosis``, ``crest``: ``(mean, std)``;
        ``kurtosis_abs``, ``rms_abs`` [m/s^2]) and the store's attributes.
    """
    from gearnet.store import SignalStore

    with SignalStore(store_path) as s:
        x = s.read(slice(0, len(s)))[:, 0]
        labels = s.labels
        class_names = list(s.class_names)
        attrs = dict(s.attrs)
    ind = indicators(x)
    h = labels == class_names.index("healthy")
    rows = []
    for i, name in enumerate(class_names):
        m = labels == i
        row = {"class": name, "n": int(m.sum())}
        for key, v in ind.items():
            rel = v[m] / v[h].mean()
            row[key] = (float(rel.mean()), float(rel.std(ddof=1)) if m.sum() > 1 else 0.0)
        row["kurtosis_abs"] = (float(ind["kurtosis"][m].mean()), float(ind["kurtosis"][m].std(ddof=1)))
        row["rms_abs"] = float(ind["rms"][m].mean())
        if name == "healthy":
            row["values"] = {k: ind[k][m] for k in ("kurtosis", "crest")}
        rows.append(row)
    return rows, attrs


def spectraquest_ratios(root: pathlib.Path) -> dict | None:
    """Broken/healthy ratios of the window means, per load x channel, from the recording."""
    from gearnet.io.readers import read_recording

    root = pathlib.Path(root)
    if not root.is_dir():
        return None
    ratios = {"rms": [], "kurtosis": [], "crest": []}
    kurt = {"healthy": [], "broken": []}
    healthy = {"kurtosis": [], "crest": [], "kurtosis_means": [], "crest_means": []}
    for hf in sorted(root.glob("h30hz*.csv.gz")):
        bf = root / ("b" + hf.name[1:])
        if not bf.exists():
            continue
        means = {}
        for tag, f in (("healthy", hf), ("broken", bf)):
            rec = read_recording(f)
            sig = np.asarray(rec.signals, dtype=float).T  # [channels, samples]
            n = sig.shape[-1] // SQ_WINDOW
            win = sig[:, : n * SQ_WINDOW].reshape(sig.shape[0], n, SQ_WINDOW)
            win = win - win.mean(axis=-1, keepdims=True)
            ind = indicators(win)
            means[tag] = {k: v.mean(axis=-1) for k, v in ind.items()}
            kurt[tag].extend(means[tag]["kurtosis"].tolist())
            if tag == "healthy":
                for k in ("kurtosis", "crest"):
                    healthy[k].extend(ind[k].ravel().tolist())
                    healthy[k + "_means"].extend(means[tag][k].tolist())
        for k in ratios:
            ratios[k].extend((means["broken"][k] / means["healthy"][k]).tolist())
    if not ratios["rms"]:
        return None
    out = {k: (float(np.min(v)), float(np.max(v))) for k, v in ratios.items()}
    out["kurtosis_abs"] = {k: (float(np.min(v)), float(np.max(v))) for k, v in kurt.items()}
    out["cases"] = len(ratios["rms"])
    out["healthy"] = {k: {"means": (float(np.min(healthy[k + "_means"])), float(np.max(healthy[k + "_means"]))),
                          "p5_p95": tuple(float(q) for q in np.percentile(healthy[k], [5, 95])),
                          "windows": len(healthy[k])} for k in ("kurtosis", "crest")}
    return out


def healthy_table(values: dict, sq: dict | None) -> list[str]:
    """The healthy class's kurtosis and crest factor beside the rig's healthy windows."""
    lines = ["Healthy statistics (absolute): the simulated healthy segments against the rig's healthy "
             "windows.", "",
             "| healthy indicator | simulated mean | simulated 5-95 % | simulated min-max | "
             "rig: load x channel means | rig: windows 5-95 % |", "|---|---|---|---|---|---|"]
    for key, name in (("kurtosis", "kurtosis"), ("crest", "crest factor")):
        v = np.asarray(values[key], dtype=float)
        p5, p95 = np.percentile(v, [5, 95])
        rig = ("", "") if sq is None else (
            f"{sq['healthy'][key]['means'][0]:.2f}-{sq['healthy'][key]['means'][1]:.2f}",
            f"{sq['healthy'][key]['p5_p95'][0]:.2f}-{sq['healthy'][key]['p5_p95'][1]:.2f}")
        lines.append(f"| {name} | {v.mean():.2f} | {p5:.2f}-{p95:.2f} | {v.min():.2f}-{v.max():.2f} | "
                     f"{rig[0]} | {rig[1]} |")
    return lines


def format_table(rows: list[dict], attrs: dict, sq: dict | None, command: str) -> str:
    """The markdown of the simulated-vs-rig comparison (docs/physics.md): the rows of
    :func:`simulated_table`, the healthy RMS and noise level, the rig's broken/healthy ratios
    ``sq`` (:func:`spectraquest_ratios`; None: a line saying the recording was not found) and the
    healthy statistics beside the rig's, under a first line naming ``command``."""
    f = lambda t: f"{t[0]:.3f} ± {t[1]:.3f}"  # noqa: E731
    lines = [f"Produced by `{command}`; mean ± within-class standard deviation over the segments,",
             "relative to the healthy class mean (kurtosis also absolute).", "",
             "| class | segments | RMS / healthy | kurtosis / healthy | crest factor / healthy | kurtosis |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['class']} | {r['n']} | {f(r['rms'])} | {f(r['kurtosis'])} | "
                     f"{f(r['crest'])} | {r['kurtosis_abs'][0]:.2f} ± {r['kurtosis_abs'][1]:.2f} |")
    h = next(r for r in rows if r["class"] == "healthy")
    noise = attrs.get("noise_rms_m_per_s2")
    lines.append("")
    lines.append(f"Healthy RMS {h['rms_abs']:.2f} m/s²; measurement noise "
                 + (f"{noise:.3f} m/s² rms (one level for every class)." if noise else "off."))
    if sq is None:
        lines += ["", "SpectraQuest GFD recording not found: rig ratios not computed."]
    else:
        lines += ["", f"SpectraQuest GFD, broken/healthy over {sq['cases']} load x channel cases "
                  f"(2048-sample windows, range min-max):", "",
                  "| indicator | broken / healthy (rig) | kurtosis healthy | kurtosis broken |",
                  "|---|---|---|---|",
                  f"| RMS | {sq['rms'][0]:.2f}-{sq['rms'][1]:.2f} | | |",
                  f"| kurtosis | {sq['kurtosis'][0]:.2f}-{sq['kurtosis'][1]:.2f} | "
                  f"{sq['kurtosis_abs']['healthy'][0]:.2f}-{sq['kurtosis_abs']['healthy'][1]:.2f} | "
                  f"{sq['kurtosis_abs']['broken'][0]:.2f}-{sq['kurtosis_abs']['broken'][1]:.2f} |",
                  f"| crest factor | {sq['crest'][0]:.2f}-{sq['crest'][1]:.2f} | | |"]
    if "values" in h:
        lines += [""] + healthy_table(h["values"], sq)
    return "\n".join(lines)


def write_between_markers(path: pathlib.Path, text: str, start: str = START, end: str = END) -> None:
    """Replace the text between the markers ``start`` and ``end`` of the document ``path`` by
    ``text`` (atomic; the document is rewritten in place, on purpose).

    Parameters
    ----------
    path : path
        A Markdown document holding both markers.
    text : str
        The new block.
    start, end : str
        The markers (default: the physics table's; the twin table has
        :data:`~gearnet.physics.twin.compare_twin.TWIN_START` / ``TWIN_END``).

    Raises
    ------
    ValueError
        A marker is missing.
    """
    path = pathlib.Path(path)
    doc = path.read_text()
    if start not in doc or end not in doc:
        raise ValueError(f"{path}: markers {start} / {end} not found; add them where the table goes")
    head, rest = doc.split(start, 1)
    _, tail = rest.split(end, 1)
    new = f"{head}{start}\n{text}\n{end}{tail}"
    from gearnet.utils.atomic import write_text

    write_text(path, new, overwrite=True)

"""The outputs of the detectability study (:mod:`gearnet.studies.detectability`), each written
atomically into the study's folder: ``detectability.csv`` / ``.md``, ``min_severity.csv`` /
``.md``, ``diagnosis.csv`` / ``.md`` and one ``<fault>.png`` per fault.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["snr_label", "display", "write_text", "save_figure", "write_outputs"]


def snr_label(snr: float | None) -> str:
    """An SNR as the tables show it: ``inf`` for noise-free, else ``%g``.

    Parameters
    ----------
    snr : float or None
        The SNR [dB]; None: noise-free.

    Returns
    -------
    str
    """
    return "inf" if snr is None else f"{float(snr):g}"


def display(param: str, value: float) -> str:
    """A severity as the tables show it: lengths (``*_m``) in mm.

    Parameters
    ----------
    param : str
        The fault parameter (``*_m``: a length [m]).
    value : float
        Its value [SI units].

    Returns
    -------
    str
    """
    return f"{value * 1e3:g} mm" if param.endswith("_m") else f"{value:g}"


def write_text(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, replacing the study's earlier file.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    text : str
        Its content.
    """
    from gearnet.utils import atomic

    atomic.write_text(path, text, overwrite=True)  # the study's own output folder: rewritten each run


def save_figure(fig, path: pathlib.Path) -> None:
    """Save ``fig`` to ``path`` atomically (110 dpi).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : pathlib.Path
        The file.
    """
    from gearnet.utils import atomic

    atomic.save_figure(fig, path, dpi=110)


def write_outputs(out_dir: pathlib.Path, results: Sequence[Any], minimal: Sequence[dict], diagnosis: Sequence[Any],
                  faults: Any, snrs: Sequence[float | None], sets: Sequence[str], threshold: float) -> None:
    """Write the study's tables and figures (module docstring) into ``out_dir``.

    Parameters
    ----------
    out_dir : pathlib.Path
        The study's folder.
    results : sequence of CellResult
        Every cell (fault, severity, SNR, set) with its accuracies.
    minimal : sequence of dict
        The smallest detected severities (:func:`gearnet.studies.detectability.min_severity`).
    diagnosis : sequence of DiagnosisResult
        The six-class diagnosis per set (empty: none).
    faults : mapping
        The severity grids (``study.faults``).
    snrs : sequence of float or None
        The SNR levels [dB].
    sets : sequence of str
        The feature sets.
    threshold : float
        Mean accuracy at which a severity counts as detected [-].
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    rows = ["fault,param,value,snr_db,feature_set,mean_accuracy,ci95_low,ci95_high,repeats"]
    md = ["| fault | severity | SNR (dB) | set | accuracy (mean, 95 % CI) |", "|---|---|---|---|---|"]
    for r in results:
        m, lo, hi = r.summary
        rows.append(f"{r.fault},{r.param},{r.value:g},{snr_label(r.snr_db)},{r.feature_set},{m:.4f},{lo:.4f},"
                    f"{hi:.4f},{len(r.accuracies)}")
        md.append(f"| {r.fault} | {r.param} = {display(r.param, r.value)} | {snr_label(r.snr_db)} | {r.feature_set} | "
                  f"{m:.3f} [{lo:.3f}, {hi:.3f}] |")
    write_text(out_dir / "detectability.csv", "\n".join(rows) + "\n")
    write_text(out_dir / "detectability.md", "\n".join(md) + "\n")

    rows = ["fault,param,snr_db,feature_set,min_severity,accuracy"]
    fault_names = list(dict.fromkeys(m["fault"] for m in minimal))
    header = "| fault (severity) | SNR (dB) | " + " | ".join(sets) + " |"
    md = [f"Smallest severity detected at >= {threshold:.0%} mean accuracy (— = none of the grid):", "",
          header, "|---|---|" + "---|" * len(sets)]
    for m in minimal:
        rows.append(f"{m['fault']},{m['param']},{snr_label(m['snr_db'])},{m['feature_set']},"
                    f"{'' if m['min_severity'] is None else format(m['min_severity'], 'g')},"
                    f"{'' if m['accuracy'] is None else format(m['accuracy'], '.4f')}")
    for fault in fault_names:
        for snr in snrs:
            cells = {m["feature_set"]: m for m in minimal if m["fault"] == fault and m["snr_db"] == snr}
            if not cells:
                continue
            param = next(iter(cells.values()))["param"]
            vals = [("—" if cells[s]["min_severity"] is None else display(param, cells[s]["min_severity"]))
                    if s in cells else "" for s in sets]
            md.append(f"| {fault} ({param}) | {snr_label(snr)} | " + " | ".join(vals) + " |")
    write_text(out_dir / "min_severity.csv", "\n".join(rows) + "\n")
    write_text(out_dir / "min_severity.md", "\n".join(md) + "\n")

    if diagnosis:
        rows = ["feature_set,snr_db,mean_accuracy,ci95_low,ci95_high,accuracies"]
        md = ["| set | SNR (dB) | six-class accuracy (mean, 95 % CI) | per split |", "|---|---|---|---|"]
        for d in diagnosis:
            rows.append(f"{d.feature_set},{snr_label(d.snr_db)},{d.mean:.4f},{d.ci_low:.4f},{d.ci_high:.4f},"
                        + " ".join(f"{a:.4f}" for a in d.accuracies))
            md.append(f"| {d.feature_set} | {snr_label(d.snr_db)} | {d.mean:.3f} [{d.ci_low:.3f}, {d.ci_high:.3f}] | "
                      + ", ".join(f"{a:.3f}" for a in d.accuracies) + " |")
        write_text(out_dir / "diagnosis.csv", "\n".join(rows) + "\n")
        write_text(out_dir / "diagnosis.md", "\n".join(md) + "\n")

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", ":", "-."]
    for fault in fault_names:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        param = None
        for i, snr in enumerate(snrs):
            for j, fset in enumerate(sets):
                cells = sorted((r for r in results if r.fault == fault and r.snr_db == snr and r.feature_set == fset),
                               key=lambda r: r.value)
                if not cells:
                    continue
                param = cells[0].param
                scale = 1e3 if param.endswith("_m") else 1.0
                xs = [c.value * scale for c in cells]
                s = np.array([c.summary for c in cells])
                ax.errorbar(xs, s[:, 0], yerr=[s[:, 0] - s[:, 1], s[:, 2] - s[:, 0]], color=colors[i % len(colors)],
                            linestyle=styles[j % len(styles)], marker="o", ms=3, capsize=2,
                            label=f"SNR {snr_label(snr)} dB, {fset}")
        ax.axhline(threshold, color="grey", lw=0.8)
        unit = " (mm)" if param and param.endswith("_m") else ""
        ax.set_xlabel(f"{fault}: {param}{unit}")
        ax.set_ylabel("detection accuracy (healthy vs fault)")
        ax.set_ylim(0.4, 1.02)
        ax.set_title(f"{fault}: mean and 95 % CI over repeated grouped splits")
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        save_figure(fig, out_dir / f"{fault}.png")
        plt.close(fig)

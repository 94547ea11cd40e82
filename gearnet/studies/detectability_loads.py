"""The detectability study's load axis: the whole study at each pinion torque of
``study.loads_nm``, and the smallest detected severity per fault, SNR, feature set and load.

A fault's signature is a change of the loaded geometry, and how much of the flank carries load,
and how far the teeth deflect, grows with the load; so does the spread that the gear sets' own
deviations add (docs/physics.md, "Operating load").  ``study.loads_nm`` (null: only
``data.load_nm``) runs :func:`~gearnet.studies.detectability.run_study` once per load, each into
``<out>/load_<T>nm/`` with every output of a single study, all on the same seed, splits, severity
grids and jitter (the load jitter is a share of each load), then writes into ``<out>``:

* ``min_severity_by_load.md`` / ``.csv`` - per fault and SNR, the smallest severity detected at
  ``study.detect_threshold`` for each load and feature set;
* ``diagnosis_by_load.md`` - the six-class diagnosis per load and set;
* ``summary.json`` and ``config.yaml``.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
from typing import Any

from gearnet.studies.detectability import DetectabilitySettings, run_study
from gearnet.studies.detectability_outputs import display, snr_label, write_text

__all__ = ["load_folder", "run_load_study", "min_severity_by_load"]


def load_folder(load_nm: float) -> str:
    """The sub-folder of one load: ``load_<T>nm`` with ``T`` as ``%g``.

    Examples
    --------
    >>> load_folder(69.6), load_folder(11.0)
    ('load_69.6nm', 'load_11nm')
    """
    return f"load_{float(load_nm):g}nm"


def min_severity_by_load(summaries: dict[float, dict], sets: list[str]) -> tuple[str, str]:
    """The Markdown and CSV tables of the smallest detected severities per load
    (``summaries``: load [N m] -> the ``summary.json`` of its study).

    Parameters
    ----------
    summaries : dict
        Load [N m] -> the summary :func:`~gearnet.studies.detectability.run_study` returns.
    sets : list of str
        The feature sets, in column order.

    Returns
    -------
    tuple of str
        ``(markdown, csv)``.
    """
    loads = list(summaries)
    keys: list[tuple[str, str, Any]] = []
    cell: dict[tuple, Any] = {}
    for load, summary in summaries.items():
        for m in summary["min_severity"]:
            key = (m["fault"], m["param"], m["snr_db"])
            if key not in keys:
                keys.append(key)
            cell[(*key, load, m["feature_set"])] = m["min_severity"]
    head = [f"{load:g} N·m {s}" for load in loads for s in sets]
    md = ["Smallest severity detected per load (— = none of the grid; columns: load and feature set):", "",
          "| fault (severity) | SNR (dB) | " + " | ".join(head) + " |", "|---|---|" + "---|" * len(head)]
    csv = ["fault,param,snr_db,load_nm,feature_set,min_severity"]
    for fault, param, snr in keys:
        vals = []
        for load in loads:
            for s in sets:
                v = cell.get((fault, param, snr, load, s))
                vals.append("—" if v is None else display(param, v))
                csv.append(f"{fault},{param},{snr_label(snr)},{load:g},{s},{'' if v is None else repr(float(v))}")
        md.append(f"| {fault} ({param}) | {snr_label(snr)} | " + " | ".join(vals) + " |")
    return "\n".join(md) + "\n", "\n".join(csv) + "\n"


def _diagnosis_by_load(summaries: dict[float, dict]) -> str:
    lines = ["| load (N·m) | set | SNR (dB) | six-class accuracy (mean, 95 % CI) |", "|---|---|---|---|"]
    for load, summary in summaries.items():
        for d in summary["diagnosis"]:
            lines.append(f"| {load:g} | {d['feature_set']} | {snr_label(d['snr_db'])} | "
                         f"{d['mean']:.3f} [{d['ci_low']:.3f}, {d['ci_high']:.3f}] |")
    return "\n".join(lines) + "\n"


def run_load_study(cfg: DetectabilitySettings, out_dir: pathlib.Path, loads_nm) -> dict:
    """Run the study at each load of ``loads_nm`` [N m] (module docstring).

    Parameters
    ----------
    cfg : DetectabilitySettings
        The study's settings; ``data.load_nm`` is replaced by each load in turn.
    out_dir : pathlib.Path
        The output folder.
    loads_nm : sequence of float
        Pinion torques [N m], each > 0 and distinct.

    Returns
    -------
    dict
        ``{"loads_nm", "per_load": {load: summary}, "wall_s", "out_dir"}`` (``summary.json``).

    Raises
    ------
    ValueError
        A load that is not a positive number or repeats, naming ``study.loads_nm``.
    """
    loads = [float(v) for v in loads_nm]
    if not loads or any(not v > 0 for v in loads) or len(set(loads)) != len(loads):
        raise ValueError(f"study.loads_nm = {list(loads_nm)!r}: expected distinct pinion torques > 0 N m")
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    from gearnet.physics.dataset.generator import settings_yaml

    write_text(out_dir / "config.yaml", settings_yaml(cfg.record))
    summaries = {}
    for load in loads:
        sub = dataclasses.replace(cfg, data={**cfg.data, "load_nm": load})
        summaries[load] = run_study(sub, out_dir / load_folder(load))
    sets = list(cfg.feature_sets)
    md, csv = min_severity_by_load(summaries, sets)
    write_text(out_dir / "min_severity_by_load.md", md)
    write_text(out_dir / "min_severity_by_load.csv", csv)
    if any(s["diagnosis"] for s in summaries.values()):
        write_text(out_dir / "diagnosis_by_load.md", _diagnosis_by_load(summaries))
    summary = {"loads_nm": loads, "per_load": {f"{k:g}": v for k, v in summaries.items()},
               "wall_s": sum(s["wall_s"] for s in summaries.values()), "out_dir": str(out_dir)}
    write_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=float))
    return summary

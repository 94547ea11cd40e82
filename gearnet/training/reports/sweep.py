"""Turn a sweep (a Hydra multirun folder of runs, each with ``metrics.json``) into tables and a plot.

The rows are keyed by ``model`` and ``k`` plus every other setting that varies across the runs
(the fields listed in :data:`KEY_FIELDS`).  Each run contributes its outer repeats
(``metrics["repeats"]``; a run without them counts as one repeat); the repeats of all runs with
the same key are pooled, and every cell shows ``mean ± half-width`` of the Student-t confidence
interval of the mean (:mod:`gearnet.training.reports.intervals`), with the repeat count.

For a sweep over models, :func:`pivot_by_model` gives one row per setting and one column per
model, and :func:`paired_by_model` the paired comparison of ANFIS with each baseline: the
per-repeat difference (ANFIS minus baseline) on identical test splits (same seed and same test
indices, checked by the split fingerprint of each repeat), its mean and CI, and **tie** where
the CI contains 0.  When the sweep holds ``cnn_anfis`` (docs/deep.md), the same comparison is
repeated with it as the reference: ``cnn_anfis`` minus every other model.

Signal models (``model=cnn_anfis``, ``model=cnn``) select no indicators: their ``k`` is shown as
``—`` and their cells join every row of the same other settings (``scaling`` and ``tuned`` aside,
see :data:`INDICATOR_ONLY`), so they sit beside the indicator models of any ``features.k``.
"""

from __future__ import annotations

import csv
import json
import pathlib
from collections import defaultdict

import numpy as np

from gearnet.training.reports.intervals import mean_ci, paired_difference

__all__ = ["KEY_FIELDS", "SIGNAL_FIELDS", "INDICATOR_ONLY", "VALUE_FIELDS", "collect_runs", "summarise",
           "format_cell", "format_difference", "to_markdown", "pivot_by_model", "paired_by_model", "plot_title",
           "write_report"]

KEY_FIELDS = ("task", "model", "k", "feature_set", "protocol", "data", "segment_samples", "channels", "scaling",
              "tuned", "class_weight", "input", "hybrid")
#: key fields of the signal models only (None for the indicator models): keys where they vary
#: among the signal runs
SIGNAL_FIELDS = ("input", "hybrid")
#: key fields a signal model's cell ignores when it joins the rows of the indicator models (it has
#: no feature scaling; untuned by default, it sits beside the tuned indicator models,
#: scripts/results.sh SIGNAL_TUNE)
INDICATOR_ONLY = ("scaling", "tuned")
VALUE_FIELDS = ("accuracy", "balanced_accuracy", "macro_f1")


def _sort_key(values) -> tuple:
    """Numbers sort numerically, everything else as text (None first)."""
    out = []
    for v in values:
        if v is None:
            out.append((0, 0.0, ""))
        elif isinstance(v, (int, float)):
            out.append((1, float(v), ""))
        else:
            out.append((2, 0.0, str(v)))
    return tuple(out)


def _repeats_of(m: dict) -> list[dict]:
    """Per-repeat test metrics of one run (a run written before repeats existed: one repeat)."""
    reps = m.get("repeats")
    if reps:
        return [{"seed": r.get("seed"), "split": r.get("test_split_sha1"), "best_params": r.get("best_params"),
                 **{f: r.get(f) for f in VALUE_FIELDS}} for r in reps]
    t = m["test"]
    return [{"seed": m.get("seed"), "split": None, "best_params": m.get("best_params"),
             **{f: t.get(f) for f in VALUE_FIELDS}}]


def _most_common_params(reps: list[dict]) -> str:
    """The tuned values chosen most often over the repeats, e.g. ``C=10, gamma=1 (4/5)``."""
    from collections import Counter

    chosen = [json.dumps(r["best_params"], sort_keys=True) for r in reps if r.get("best_params")]
    if not chosen:
        return ""
    text, count = Counter(chosen).most_common(1)[0]
    params = ", ".join(f"{k}={v}" for k, v in json.loads(text).items())
    return f"{params} ({count}/{len(reps)})"


def collect_runs(sweep_dir: str | pathlib.Path) -> list[dict]:
    """Every ``metrics.json`` under ``sweep_dir`` (any depth), flattened to one record per run."""
    sweep_dir = pathlib.Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"sweep folder {sweep_dir} does not exist")
    records = []
    for path in sorted(sweep_dir.rglob("metrics.json")):
        try:
            m = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is not valid JSON: {exc}") from exc
        if "test" not in m:
            raise ValueError(f"{path} has no 'test' entry: not a gearnet run's metrics.json")
        learned = m.get("input") is not None  # a signal model: windows in, no Fisher selection
        rec = {
            "run": str(path.parent.relative_to(sweep_dir)) or ".",
            "task": m.get("task"),
            "model": m.get("model"),
            "k": None if learned else len(m.get("selected_features", [])),
            "feature_set": m.get("feature_set", "paper"),  # runs before features.set existed: paper
            "learned": learned,
            "input": m.get("input"),
            "hybrid": m.get("hybrid"),
            "protocol": m.get("protocol"),
            "data": m.get("data"),
            "segment_samples": m.get("segment_samples"),
            "channels": ",".join(m.get("channels", [])),
            "scaling": m.get("scaling", "standard"),
            "tuned": bool(m.get("tuned", False)),
            "class_weight": str(m.get("class_weight")),
            "train_time_s": m.get("train_time_s", float("nan")),
            "features": " ".join(f["name"] for f in m.get("selected_features", [])),
            "repeats": _repeats_of(m),
        }
        for f in VALUE_FIELDS:
            rec[f] = m["test"].get(f)
        records.append(rec)
    if not records:
        raise ValueError(f"no metrics.json found under {sweep_dir}: is it a gearnet multirun folder?")
    return records


def summarise(records: list[dict], level: float = 0.95) -> tuple[list[str], list[dict]]:
    """Group by the key fields that vary (model and k always); pool the repeats of each group."""
    signal = [r for r in records if r.get("learned")]
    indicator = [r for r in records if not r.get("learned")] or records

    def varies(f: str) -> bool:  # the signal fields among the signal runs that have them, scaling among the others
        if f in SIGNAL_FIELDS:
            return len({str(r[f]) for r in signal if r[f] is not None}) > 1
        return len({str(r[f]) for r in (indicator if f in INDICATOR_ONLY else records)}) > 1

    keys = [f for f in KEY_FIELDS if f in ("model", "k") or varies(f)]
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in records:
        groups[tuple(r[f] for f in keys)].append(r)
    rows = []
    for key, members in sorted(groups.items(), key=lambda kv: _sort_key(kv[0])):
        row = dict(zip(keys, key, strict=True))
        reps = [rep for m in members for rep in m["repeats"]]
        for f in VALUE_FIELDS:
            vals = [rep[f] for rep in reps if rep.get(f) is not None]
            if not vals:
                continue
            s = mean_ci(vals, level)
            row[f] = s["mean"]
            row[f + "_std"] = s["std"]
            row[f + "_ci_low"], row[f + "_ci_high"] = s["ci"] if s["ci"] else (None, None)
        row["repeats"] = len(reps)
        row["runs"] = len(members)
        row["learned"] = any(m.get("learned") for m in members)
        row["best_params"] = _most_common_params(reps)
        row["train_time_s"] = float(np.nanmean([m["train_time_s"] for m in members]))
        feats = {m["features"] for m in members}
        row["features"] = members[0]["features"] if len(feats) == 1 else "(varies)"
        row["_reps"] = reps
        rows.append(row)
    return keys, rows


def format_cell(row: dict, value: str = "accuracy") -> str:
    """``mean ± half-width`` (CI of the mean), or the bare mean for a single repeat."""
    mean = row.get(value)
    if mean is None:
        return ""
    lo, hi = row.get(value + "_ci_low"), row.get(value + "_ci_high")
    if lo is None:
        return f"{mean:.3f}"
    return f"{mean:.3f} ± {(hi - lo) / 2:.3f}"


def format_difference(d: dict, reference: str = "ANFIS") -> str:
    """``+0.012 [-0.010, +0.034] tie`` (paired mean difference, its CI, tie if the CI holds 0)."""
    if d["ci"] is None:
        return f"{d['mean']:+.3f} (1 pair, no CI)"
    verdict = "tie" if d["tie"] else (f"{reference} better" if d["mean"] > 0 else f"{reference} worse")
    return f"{d['mean']:+.3f} [{d['ci'][0]:+.3f}, {d['ci'][1]:+.3f}] {verdict}"


def to_markdown(keys: list[str], rows: list[dict]) -> str:
    """The summary table of a sweep in markdown: one row per setting, its metrics and features.

    Parameters
    ----------
    keys : list of str
        The fields that vary (:func:`summarise`).
    rows : list of dict
        The summary rows.

    Returns
    -------
    str
    """
    cols = keys + ["accuracy", "balanced_accuracy", "macro_f1", "repeats", "train_time_s", "features"]
    if any(r.get("best_params") for r in rows):
        cols.append("best_params")
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    lines = []
    for r in rows:
        cells = []
        for c in cols:
            if c in VALUE_FIELDS:
                cells.append(format_cell(r, c))
            elif c == "train_time_s":
                cells.append(f"{r[c]:.2f}")
            elif c == "k" and r[c] is None:
                cells.append("—")
            else:
                cells.append(str(r[c]))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def _models(rows: list[dict]) -> list[str]:
    return sorted({str(r["model"]) for r in rows}, key=lambda m: (m != "anfis", m))


def pivot_by_model(keys: list[str], rows: list[dict], value: str = "accuracy") -> tuple[list[str], list[dict]]:
    """One row per setting (every key but ``model``), one cell ``mean ± CI`` per model; a signal
    model's cell joins every row of its other settings (it has no ``k``)."""
    setting_keys = [k for k in keys if k != "model"]
    # not the indicator models' keys
    other = [k for k in setting_keys if k not in ("k", *INDICATOR_ONLY, *SIGNAL_FIELDS)]
    table: dict[tuple, dict] = {}
    indicator_entries: list[dict] = []
    for r in sorted(rows, key=lambda r: bool(r.get("learned"))):  # indicator models first
        key = tuple(r[k] for k in setting_keys)
        targets = [e for e in indicator_entries if all(e[k] == r[k] for k in other)] if r.get("learned") else []
        if not targets:
            targets = [table.setdefault(key, dict(zip(setting_keys, key, strict=True)))]
            if not r.get("learned") and targets[0] not in indicator_entries:
                indicator_entries.append(targets[0])
        for entry in targets:
            entry[str(r["model"])] = format_cell(r, value)
            entry["_" + str(r["model"])] = r
    out = [table[k] for k in sorted(table, key=_sort_key)]
    return setting_keys + _models(rows), out


def paired_by_model(keys: list[str], rows: list[dict], value: str = "accuracy",
                    level: float = 0.95, reference: str = "anfis") -> tuple[list[str], list[dict]]:
    """Per setting, ``reference`` (ANFIS) minus each other model, paired over repeats with
    identical test splits.

    Each cell holds the result dict of :func:`paired_difference` (``mean``, ``ci``, ``tie``,
    ``n`` pairs) or is missing where no repeat pairs up.
    """
    cols, pivot = pivot_by_model(keys, rows, value)
    setting_keys = [k for k in keys if k != "model"]
    baselines = [m for m in _models(rows) if m != reference]
    out = []
    for entry in pivot:
        anfis = entry.get("_" + reference)
        if anfis is None:
            continue
        row = {k: entry[k] for k in setting_keys}
        a_by_split = {(rep["seed"], rep["split"]): rep[value] for rep in anfis["_reps"]}
        for b in baselines:
            base = entry.get("_" + b)
            if base is None:
                continue
            pairs = [(a_by_split[(rep["seed"], rep["split"])], rep[value]) for rep in base["_reps"]
                     if (rep["seed"], rep["split"]) in a_by_split and rep["split"] is not None]
            if pairs:
                a, bb = zip(*pairs, strict=True)
                row[b] = paired_difference(a, bb, level)
        out.append(row)
    return setting_keys + baselines, out


def _markdown_grid(cols: list[str], rows: list[dict], reference: str = "ANFIS") -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(format_difference(v, reference) if isinstance(v, dict) else f"{v:.4f}" if isinstance(v, float)
                         else "—" if v is None else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_title(records: list[dict], rows: list[dict], sweep_dir: pathlib.Path, pct: str) -> str:
    """What the report plot shows: task(s), data, repeats and the sweep folder's name."""
    def one(field: str) -> str:
        values = sorted({str(r.get(field)) for r in records})
        return values[0] if len(values) == 1 else "/".join(values)

    reps = sorted({r["repeats"] for r in rows})
    spread = (f"mean ± {pct} CI over {reps[0]} repeats" if reps == [reps[0]] and reps[0] > 1
              else "one split" if reps == [1] else f"{reps[0]}-{reps[-1]} repeats")
    return f"test accuracy vs k: {one('task')} on {one('data')}, {spread}\n(sweep {sweep_dir.name})"


def _csv_rows(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]


def write_report(sweep_dir: str | pathlib.Path, out_dir: str | pathlib.Path | None = None,
                 level: float = 0.95) -> dict:
    """Write ``report.md`` (tables ready for the README), ``report.csv`` (one row per setting and
    model, numeric) and ``report.png`` (accuracy vs k per model)."""
    from gearnet.training.plots import plot_accuracy_vs

    sweep_dir = pathlib.Path(sweep_dir)
    out_dir = pathlib.Path(out_dir) if out_dir else sweep_dir
    if out_dir.exists() and not out_dir.is_dir():  # was: "[Errno 17] File exists"
        raise NotADirectoryError(f"--out {out_dir} is a file: expected a folder for report.csv and report.png")
    out_dir.mkdir(parents=True, exist_ok=True)
    records = collect_runs(sweep_dir)
    keys, rows = summarise(records, level)
    pct = f"{round(level * 100):d} %"
    md = to_markdown(keys, rows)
    if len({r["model"] for r in rows}) > 1:
        parts = []
        for value in ("accuracy", "balanced_accuracy"):
            pcols, prows = pivot_by_model(keys, rows, value)
            parts.append(f"Test {value.replace('_', ' ')} by model (mean ± half-width of the {pct} CI over "
                         f"repeats):\n\n" + _markdown_grid(pcols, prows))
            dcols, drows = paired_by_model(keys, rows, value, level)
            if drows and any(isinstance(r.get(c), dict) for r in drows for c in dcols):
                parts.append(f"ANFIS minus each baseline, {value.replace('_', ' ')}, paired over repeats on identical "
                             f"test splits (mean [{pct} CI]; tie where the CI contains 0):\n\n"
                             + _markdown_grid(dcols, drows))
            if "cnn_anfis" in {str(r["model"]) for r in rows}:
                dcols, drows = paired_by_model(keys, rows, value, level, reference="cnn_anfis")
                if drows and any(isinstance(r.get(c), dict) for r in drows for c in dcols):
                    parts.append(f"cnn_anfis minus each other model, {value.replace('_', ' ')}, paired over repeats on "
                                 f"identical test splits (mean [{pct} CI]; tie where the CI contains 0):\n\n"
                                 + _markdown_grid(dcols, drows, "cnn_anfis"))
        md = "\n".join(parts) + "\nAll runs:\n\n" + md
    from gearnet.utils.atomic import atomic_text, save_figure, write_text

    write_text(out_dir / "report.md", md)
    flat = _csv_rows(rows)
    cols = list(flat[0].keys())
    for r in flat[1:]:
        cols += [c for c in r if c not in cols]
    with atomic_text(out_dir / "report.csv", overwrite=True, newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols)
        writer.writeheader()
        writer.writerows(flat)
    series_keys = [k for k in keys if k != "k"]
    for r in rows:
        r["series"] = " / ".join(str(r[k]) for k in series_keys)
    # a signal model (no k) is drawn flat over the feature counts of the indicator models
    ks = sorted({r["k"] for r in rows if r["k"] is not None}) or [0]
    plot_rows = [r for r in rows if r["k"] is not None] + [dict(r, k=k) for r in rows if r["k"] is None for k in ks]
    fig = plot_accuracy_vs(plot_rows, x="k", series="series", title=plot_title(records, rows, sweep_dir, pct))
    save_figure(fig, out_dir / "report.png")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return {"markdown": md, "rows": rows, "paths": [out_dir / n for n in ("report.md", "report.csv", "report.png")]}

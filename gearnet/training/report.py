"""Turn a sweep (a Hydra multirun folder of runs, each with ``metrics.json``) into one table and plot.

The rows are keyed by ``model`` and ``k`` plus every other setting that varies across the runs
(read from each run's metrics: ``overrides`` and the fields listed in :data:`KEY_FIELDS`); runs
with the same key (e.g. several seeds) are averaged and counted.
"""

from __future__ import annotations

import csv
import json
import pathlib
from collections import defaultdict

import numpy as np

KEY_FIELDS = ("task", "model", "k", "protocol", "data", "segment_samples", "channels")
VALUE_FIELDS = ("accuracy", "macro_f1", "train_time_s")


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
        rec = {
            "run": str(path.parent.relative_to(sweep_dir)) or ".",
            "task": m.get("task"),
            "model": m.get("model"),
            "k": len(m.get("selected_features", [])),
            "protocol": m.get("protocol"),
            "data": m.get("data"),
            "segment_samples": m.get("segment_samples"),
            "channels": ",".join(m.get("channels", [])),
            "accuracy": m["test"]["accuracy"],
            "macro_f1": m["test"]["macro_f1"],
            "train_time_s": m.get("train_time_s", float("nan")),
            "features": " ".join(f["name"] for f in m.get("selected_features", [])),
        }
        records.append(rec)
    if not records:
        raise ValueError(f"no metrics.json found under {sweep_dir}: is it a gearnet multirun folder?")
    return records


def summarise(records: list[dict]) -> tuple[list[str], list[dict]]:
    """Group by the key fields that vary (model and k always); mean of the values per group."""
    keys = [f for f in KEY_FIELDS if f in ("model", "k") or len({str(r[f]) for r in records}) > 1]
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in records:
        groups[tuple(r[f] for f in keys)].append(r)
    rows = []
    for key, members in sorted(groups.items(), key=lambda kv: _sort_key(kv[0])):
        row = dict(zip(keys, key, strict=True))
        for f in VALUE_FIELDS:
            vals = np.array([m[f] for m in members], dtype=float)
            row[f] = float(np.nanmean(vals))
            if len(members) > 1:
                row[f + "_std"] = float(np.nanstd(vals))
        row["runs"] = len(members)
        feats = {m["features"] for m in members}
        row["features"] = members[0]["features"] if len(feats) == 1 else "(varies)"
        rows.append(row)
    return keys, rows


def to_markdown(keys: list[str], rows: list[dict]) -> str:
    cols = keys + ["accuracy", "macro_f1", "train_time_s", "runs", "features"]
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    lines = []
    for r in rows:
        cells = []
        for c in cols:
            v = r[c]
            if c in ("accuracy", "macro_f1"):
                cells.append(f"{v:.4f}" + (f" ± {r[c + '_std']:.4f}" if c + "_std" in r else ""))
            elif c == "train_time_s":
                cells.append(f"{v:.2f}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def pivot_by_model(keys: list[str], rows: list[dict], value: str = "accuracy") -> tuple[list[str], list[dict]]:
    """One row per setting (every key but ``model``), one ``value`` column per model, plus the
    best baseline (every model but ANFIS) and ANFIS minus that best, where both are present."""
    setting_keys = [k for k in keys if k != "model"]
    models = sorted({r["model"] for r in rows}, key=lambda m: (m != "anfis", str(m)))
    table: dict[tuple, dict] = {}
    for r in rows:
        key = tuple(r[k] for k in setting_keys)
        table.setdefault(key, dict(zip(setting_keys, key, strict=True)))[str(r["model"])] = r[value]
    out = []
    for key in sorted(table, key=_sort_key):
        row = table[key]
        baselines = [row[m] for m in models if m != "anfis" and m in row]
        if "anfis" in row and baselines:
            row["best_baseline"] = max(baselines)
            row["anfis_minus_best"] = row["anfis"] - row["best_baseline"]
        out.append(row)
    cols = setting_keys + [str(m) for m in models]
    if any("best_baseline" in r for r in out):
        cols += ["best_baseline", "anfis_minus_best"]
    return cols, out


def _markdown_grid(cols: list[str], rows: list[dict]) -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(f"{v:+.4f}" if c == "anfis_minus_best" else f"{v:.4f}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(sweep_dir: str | pathlib.Path, out_dir: str | pathlib.Path | None = None) -> dict:
    """Write ``report.md``, ``report.csv`` and ``report.png`` (accuracy vs k per model)."""
    from gearnet.training.plots import plot_accuracy_vs

    sweep_dir = pathlib.Path(sweep_dir)
    out_dir = pathlib.Path(out_dir) if out_dir else sweep_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    records = collect_runs(sweep_dir)
    keys, rows = summarise(records)
    md = to_markdown(keys, rows)
    if len({r["model"] for r in rows}) > 1:
        pcols, prow = pivot_by_model(keys, rows)
        md = ("Test accuracy by model:\n\n" + _markdown_grid(pcols, prow)
              + "\nAll runs:\n\n" + md)
    from gearnet.atomic import atomic_text, save_figure, write_text

    write_text(out_dir / "report.md", md)
    cols = list(rows[0].keys())
    for r in rows[1:]:
        cols += [c for c in r if c not in cols]
    with atomic_text(out_dir / "report.csv", overwrite=True, newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols)
        writer.writeheader()
        writer.writerows(rows)
    series_keys = [k for k in keys if k != "k"]
    for r in rows:
        r["series"] = " / ".join(str(r[k]) for k in series_keys)
    fig = plot_accuracy_vs(rows, x="k", series="series", title=str(sweep_dir.name))
    save_figure(fig, out_dir / "report.png")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return {"markdown": md, "rows": rows, "paths": [out_dir / n for n in ("report.md", "report.csv", "report.png")]}

"""The run folder of ``task=monitor``: ``metrics.json``, the trend and RUL pictures (also in
TensorBoard), ``split.json``, ``monitor_units.csv`` (per test unit: mode, initiation, first
detection, failure, lead) and ``checkpoints/monitor.ckpt`` (what ``gearnet monitor`` needs: the
baseline length, the health indicator's standardisation and T^2, its threshold, the RUL prior),
each written atomically; and the two-line console summary."""

from __future__ import annotations

import io
import json
import math
import pathlib

import numpy as np

from gearnet.training.console import emit

__all__ = ["MONITOR_CHECKPOINT_KIND", "write_monitor_outputs", "monitor_console_lines", "monitor_table"]

MONITOR_CHECKPOINT_KIND = "gearnet-monitor"


def _fmt(v, spec=".3f") -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def monitor_console_lines(metrics: dict) -> list[str]:
    """What was measured against which reference, in two lines."""
    m, p = metrics["monitor"], metrics["population"]
    n = m["units_failed"]
    return [
        f"monitor (each unit against its own baseline): {m['units_alarmed_before_failure']}/{n} failed test units "
        f"alarmed before failure at {_fmt(m['false_alarm_rate'], '.4f')} false alarms per healthy inspection, "
        f"severity R2 {_fmt(m['severity_r2'])}, RUL alpha-lambda {_fmt(m['alpha_lambda'], '.2f')}",
        f"population classifier (reference, same test units): {p['units_alarmed_before_failure']}/{p['units_failed']} "
        f"alarmed at {_fmt(p['false_alarm_rate'], '.4f')} false alarms, severity R2 {_fmt(p['severity_r2'])}, "
        f"RUL alpha-lambda {_fmt(p['alpha_lambda'], '.2f')}",
    ]


def monitor_table(metrics: dict) -> str:
    """The results block's table (markdown): the monitor (its reported RUL method, then the other
    one) and the population reference, on the same test units."""
    head = ("| approach | false alarms per healthy inspection | failed units alarmed before failure | median lead (h) "
            "| severity at first alarm (median) | severity R² | severity RMSE | RUL method | units with a RUL "
            "| RUL RMSE (h) | α-λ (α 0.2, λ 0.5) | PHM08 score (mean) | prognostic horizon (h) |")
    rows = [head, "|" + "---|" * 13]
    mon = metrics["monitor"]
    reported = mon.get("rul_method", "bayes")
    sides = [("each unit against its own baseline", mon, reported, mon["rul_detail"])]
    for method, detail in sorted((mon.get("rul_by_method") or {}).items()):
        if method != reported and detail:
            sides.append((f"each unit against its own baseline, {method} RUL", mon, method, detail))
    sides.append(("population classifier", metrics["population"], "learned", metrics["population"]["rul_detail"]))
    for label, m, method, rul in sides:
        sev = ", ".join(f"{k} {v:.2f}" for k, v in m["severity_at_alarm"].items()) or "n/a"
        with_rul = rul.get("n_units_predicted", "n/a") if rul else "n/a"
        cells = [label, f"{_fmt(m['false_alarm_rate'], '.4f')} ({m['false_alarms']}/{m['healthy_inspections']})",
                 f"{m['units_alarmed_before_failure']}/{m['units_failed']}", _fmt(m["detection_lead_h"], ".2f"), sev,
                 _fmt(m["severity_r2"]), _fmt(m["severity_rmse"]), method, f"{with_rul}",
                 _fmt((rul or {}).get("rul_rmse_h"), ".2f"), _fmt((rul or {}).get("alpha_lambda"), ".2f"),
                 _fmt((rul or {}).get("phm08_score"), ".3f"), _fmt((rul or {}).get("prognostic_horizon_h"), ".2f")]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def _trend_units(d, art, baseline_inspections: int) -> list[dict]:
    units = []
    for u in art["test_units"]:
        i = np.flatnonzero(d.unit == u)
        ini = [t for t, s in zip(d.time_h[i], d.true_severity[i], strict=True) if s > 0]
        j = art["detections"].get(u)
        units.append({"unit": u, "mode": d.modes.get(u), "time_h": d.time_h[i], "hi": art["hi"][i],
                      "baseline_end_h": float(d.time_h[i][baseline_inspections - 1]),
                      "initiation_h": float(ini[0]) if ini else None,
                      "failure_h": None if d.censored[i[0]] else float(d.failure_h[i[0]]),
                      "detection_h": None if j is None else float(d.time_h[j])})
    return units


def _rul_units(d, art) -> list[dict]:
    draws = art["rul_draws"] or {}
    out = []
    for u in art["test_units"]:
        rows = [int(r) for r in np.flatnonzero(d.unit == u) if int(r) in draws]
        if not rows:
            continue
        q = np.stack([np.quantile(draws[r], [0.1, 0.5, 0.9]) for r in rows])
        out.append({"unit": u, "mode": d.modes.get(u), "time_h": d.time_h[rows], "rul_true_h": d.rul_h[rows],
                    "rul_lo_h": q[:, 0], "rul_median_h": q[:, 1], "rul_hi_h": q[:, 2]})
    return out


def write_monitor_outputs(out: pathlib.Path, d, metrics: dict, art: dict, baseline_inspections: int,
                          gear_dict: dict, logger_dir: pathlib.Path | None = None) -> None:
    """Write the run folder (module docstring) into ``out``."""
    import torch

    from gearnet.monitoring.plots import plot_rul, plot_trends
    from gearnet.utils.atomic import atomic_path, save_figure, write_text

    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "metrics.json", json.dumps(metrics, indent=2, default=float))
    write_text(out / "split.json", json.dumps(metrics["split"], indent=2))
    write_text(out / "monitor.md", monitor_table(metrics))
    rows = ["unit,mode,initiation_h,detection_h,failure_h,lead_h"]
    trend = _trend_units(d, art, baseline_inspections)
    for t in trend:
        lead = (t["failure_h"] - t["detection_h"]) if t["failure_h"] is not None and t["detection_h"] is not None \
            else None
        rows.append(",".join(str(v) if v is not None else "" for v in
                             (t["unit"], t["mode"] or "none", t["initiation_h"], t["detection_h"], t["failure_h"],
                              lead)))
    write_text(out / "monitor_units.csv", "\n".join(rows) + "\n")
    figs = {"trends": plot_trends(trend, art["threshold"], "Hotelling T2 against each unit's baseline"),
            "rul": plot_rul(_rul_units(d, art))}
    for name, fig in figs.items():
        save_figure(fig, out / f"{name}.png", dpi=110)
    if logger_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        w = SummaryWriter(str(logger_dir))
        for name, fig in figs.items():
            w.add_figure(f"monitor/{name}", fig)
        for side in ("monitor", "population"):
            for key in ("false_alarm_rate", "severity_r2", "alpha_lambda", "rul_rmse_h"):
                v = metrics[side].get(key)
                if v is not None:
                    w.add_scalar(f"{side}/{key}", float(v))
        w.close()
    import matplotlib.pyplot as plt

    for fig in figs.values():
        plt.close(fig)
    oc = art["oneclass"]
    payload = {"kind": MONITOR_CHECKPOINT_KIND, "feature_names": list(art["names"]),
               "baseline_inspections": int(baseline_inspections), "gear": gear_dict,
               "hi_columns": list(art["hi_columns"]), "center": oc.center.tolist(), "scale": oc.scale.tolist(),
               "hotelling": oc.model.to_dict(),
               "threshold": float(art["threshold"]), "phi": float(art["phi"]), "rul": art.get("rul_state"),
               "severity_model": None}
    if art.get("severity_estimator") is not None:  # the reported scikit-learn model (ANFIS reported: the forest)
        from gearnet.models.persist import dump_sklearn

        payload["severity_model"] = dump_sklearn(art["severity_estimator"])
    buf = io.BytesIO()
    torch.save(payload, buf)
    (out / "checkpoints").mkdir(exist_ok=True)
    with atomic_path(out / "checkpoints" / "monitor.ckpt") as tmp:
        pathlib.Path(tmp).write_bytes(buf.getvalue())
    emit(monitor_console_lines(metrics))

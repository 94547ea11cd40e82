"""``gearnet monitor STORE``: the daily job of a user with one gearbox - its recordings in time
order against its own healthy baseline, one JSON line per recording, and the trend plot.

The store holds the gearbox's recordings in time order (``gearnet import`` of its files, or one
unit of a history store: ``--unit``), with a once-per-revolution tachometer (the TSA against the
baseline needs the shaft's angle).  Its first ``--baseline`` recordings are the baseline; every
recording is referenced to it (:func:`gearnet.monitoring.baseline.baseline_referenced`,
conditioned on the store's load and speed where it has them).

* With ``--checkpoint RUN/checkpoints/monitor.ckpt`` (``task=monitor``): the run's health
  indicator (its T^2 on the referenced features), alarm threshold, severity regressor and RUL
  model (the exponential degradation of the estimated severity to 1, from the first alarm on).
* Without: a T^2 on three TSA-change metrics (energy, kurtosis and peak of the change against the
  baseline) fitted on this gearbox's own baseline alone, its threshold the phase-II F limit at
  ``--false-alarm-rate`` (Tracy, Young & Mason 1992: no other gearbox needed; it needs a
  baseline of at least 5 recordings and widens as the baseline shrinks); no severity or RUL.

Each JSON line: ``index``, ``source``, ``time_h`` (where the store has it), ``baseline``,
``health_indicator``, ``threshold``, ``alarm``, and with a checkpoint ``severity`` and, from the
first alarm on, ``rul_h`` (median) with ``rul_h_p10`` / ``rul_h_p90``.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    """Register ``gearnet monitor`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    p = subparsers.add_parser("monitor", help="trend one gearbox's recordings against its own healthy baseline",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("store", help="signal store of the gearbox's recordings in time order (with a tachometer)")
    p.add_argument("--unit", type=int, default=None, help="the unit (unit_id) to monitor in a store of several")
    p.add_argument("--baseline", type=int, default=10, help="the first recordings taken as the healthy baseline")
    p.add_argument("--checkpoint", default=None, help="a task=monitor run's checkpoints/monitor.ckpt")
    p.add_argument("--false-alarm-rate", type=float, default=0.01,
                   help="alarms per healthy recording without a checkpoint (phase-II F limit)")
    p.add_argument("--period-revolutions", type=int, default=None,
                   help="average the TSA over whole periods of this many revolutions: the pair's hunting-tooth "
                        "period z2/gcd(z1, z2) (default: from a simulated store's pair, else 1)")
    p.add_argument("--out", default=None, help="JSON lines file (default: standard output)")
    p.add_argument("--plot", default=None, help="write the trend plot here (PNG)")


def _rows(store, unit: int | None) -> np.ndarray:
    if unit is None:
        if store.has_field("unit_id") and len(set(store.meta("unit_id").tolist())) > 1:
            raise ValueError(f"{store.path} holds several units {sorted(set(store.meta('unit_id').tolist()))}: "
                             "choose one with --unit")
        return np.arange(len(store))
    rows = np.flatnonzero(store.meta("unit_id") == unit)
    if rows.size == 0:
        raise ValueError(f"--unit {unit}: {store.path} has no segment of that unit (units: "
                         f"{sorted(set(store.meta('unit_id').tolist()))})")
    return rows


def run(args) -> int:
    """Run ``gearnet monitor`` (module docstring).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        0.

    Raises
    ------
    ValueError
        A store without a tachometer, too few recordings for the baseline, an unknown unit, a
        checkpoint that is not a monitor checkpoint or whose features differ.
    """

    from gearnet.deploy.checkpoints import safe_load_checkpoint
    from gearnet.features.feature_sets import feature_names
    from gearnet.features.gear_metrics import GearSettings
    from gearnet.monitoring.baseline import baseline_referenced, inspection_features, referenced_names
    from gearnet.monitoring.oneclass import HotellingT2
    from gearnet.store import SignalStore
    from gearnet.utils.atomic import save_figure, write_text

    if not 0 < args.false_alarm_rate < 1:
        raise ValueError(f"--false-alarm-rate {args.false_alarm_rate!r}: expected a rate in (0, 1)")
    ckpt = None
    if args.checkpoint is not None:
        ckpt = safe_load_checkpoint(args.checkpoint)
        if not isinstance(ckpt, dict) or ckpt.get("kind") != "gearnet-monitor":
            raise ValueError(f"{args.checkpoint}: not a monitor checkpoint (expected checkpoints/monitor.ckpt "
                             "of a task=monitor run)")
    n_base = int(ckpt["baseline_inspections"]) if ckpt is not None else int(args.baseline)
    gear = GearSettings(**ckpt["gear"]) if ckpt is not None else GearSettings()
    with SignalStore(args.store) as store:
        if not store.has_field("tacho_s"):
            raise ValueError(f"{args.store}: no tachometer (tacho_s): the TSA against the baseline needs the "
                             "shaft's angle; import the recordings with their tachometer channel")
        rows = _rows(store, args.unit)
        if rows.size <= n_base:
            raise ValueError(f"{args.store}: {rows.size} recording(s); a baseline of {n_base} leaves none to monitor")
        period = 1
        if args.period_revolutions is not None:
            if args.period_revolutions < 1:
                raise ValueError(f"--period-revolutions {args.period_revolutions}: expected a whole number >= 1")
            period = int(args.period_revolutions)
        elif "generator_yaml" in store.attrs:
            from gearnet.physics.life.generator import store_hunting_revolutions

            period = store_hunting_revolutions(store)
        feats, tsa = inspection_features(store.read(rows)[:, 0], store.fs_hz, store.ragged("tacho_s", rows), gear,
                                         period_revolutions=period)
        cov = [store.meta(c)[rows] for c in ("load_nm", "speed_rpm") if np.isfinite(store.meta(c)[rows]).all()]
        source = store.meta("source")[rows]
        time_h = store.meta("time_h")[rows] if store.has_field("time_h") else None
    names = referenced_names(list(feature_names("all", gear)))
    ref = baseline_referenced(feats, tsa, n_base, gear, np.column_stack(cov) if cov else None)
    if ckpt is not None:
        if list(ckpt["feature_names"]) != names:
            raise ValueError(f"{args.checkpoint}: its features {ckpt['feature_names'][:3]}... differ from this "
                             f"store's {names[:3]}...")
        model = HotellingT2.from_dict(ckpt["hotelling"])
        cols = [names.index(c) for c in ckpt["hi_columns"]]  # the health indicator's features
        hi = model.score((ref[:, cols] - np.asarray(ckpt["center"])) / np.asarray(ckpt["scale"]))
        threshold = float(ckpt["threshold"])
    else:
        k = 3  # tsa_change, tsa_change_kurt, tsa_change_peak
        if n_base < k + 2:
            raise ValueError(f"--baseline {n_base}: a baseline of at least {k + 2} recordings is needed for the "
                             f"phase-II limit of a {k}-metric T^2 (without --checkpoint)")
        z = ref[:, :k]
        model = HotellingT2("none").fit(z[:n_base])
        hi = model.score(z)
        threshold = model.phase2_limit(args.false_alarm_rate)
    alarm = hi > threshold
    severity = rul = None
    if ckpt is not None and ckpt.get("severity_model") is not None:
        from gearnet.models.persist import load_sklearn

        severity = np.clip(load_sklearn(ckpt["severity_model"], str(args.checkpoint)).predict(ref), 0.0, 1.0)
    if severity is not None and ckpt.get("rul") is not None and time_h is not None:
        rul = _rul(ckpt["rul"], time_h, severity, alarm, n_base)
    lines = []
    for i in range(rows.size):
        rec = {"index": int(rows[i]), "source": str(source[i]), "baseline": bool(i < n_base),
               "health_indicator": float(hi[i]), "threshold": float(threshold), "alarm": bool(alarm[i])}
        if time_h is not None:
            rec["time_h"] = float(time_h[i])
        if severity is not None:
            rec["severity"] = float(severity[i])
        if rul is not None and i in rul:
            rec.update(rul[i])
        lines.append(json.dumps(rec))
    text = "\n".join(lines) + "\n"
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_text(pathlib.Path(args.out), text)
    if args.plot is not None:
        from gearnet.monitoring.plots import plot_trends

        t = time_h if time_h is not None else np.arange(rows.size, dtype=float)
        first = np.flatnonzero(alarm[n_base:])
        fig = plot_trends([{"unit": args.unit if args.unit is not None else 0, "mode": None, "time_h": t, "hi": hi,
                            "baseline_end_h": float(t[n_base - 1]), "initiation_h": None, "failure_h": None,
                            "detection_h": float(t[n_base + first[0]]) if first.size else None}],
                          threshold, "health indicator against this gearbox's baseline")
        save_figure(fig, args.plot, dpi=110)
        print(f"wrote {args.plot}", file=sys.stderr)
    n_alarm = int(alarm[n_base:].sum())
    print(f"{rows.size} recordings, baseline {n_base}: {n_alarm} alarm(s) above {threshold:.4g}"
          + ("" if ckpt is not None else f" (phase-II F limit at {args.false_alarm_rate:g})"), file=sys.stderr)
    return 0


def _rul(state: dict, time_h: np.ndarray, severity: np.ndarray, alarm: np.ndarray, n_base: int) -> dict:
    """RUL quantiles per recording from the first alarm on: the run's exponential model of the
    estimated severity, updated on this gearbox's points since its alarm."""
    from gearnet.monitoring.rul import ExponentialDegradation, track_rul_draws

    first = np.flatnonzero(alarm[n_base:])
    if not first.size:
        return {}
    j = n_base + int(first[0])
    prior = ExponentialDegradation(state["phi"], state["mean"], state["cov"], state["noise_var"],
                                   state.get("max_life_h"))
    out = {}
    draws = track_rul_draws(prior, time_h[j:] - time_h[j], severity[j:], float(state["level"]), rng=0)
    for i, d in zip(range(j, time_h.size), draws, strict=True):
        q = np.quantile(d, [0.1, 0.5, 0.9])
        out[i] = ({"rul_h": float(q[1]), "rul_h_p10": float(q[0]), "rul_h_p90": float(q[2])}
                  if np.isfinite(q).all() else {"rul_h": None, "rul_h_p10": None, "rul_h_p90": None})
    return out

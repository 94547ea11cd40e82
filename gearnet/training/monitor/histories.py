"""``task=monitor``: each unit of a history store (``data=histories``) monitored against its own
healthy baseline, beside today's population classifier on the same inspections.

Per inspection (one recording): the 13 indicators and 8 gear metrics (``features.set=all``) and
the pinion TSA by its tachometer.  The store's units are split by unit (whole units to the test
side, stratified by fault mode, ``data.test_fraction``): test units are never seen in training.
Then, for every unit, its first ``monitor.baseline_inspections`` are its baseline and every
inspection is referenced to it (:func:`gearnet.monitoring.baseline.baseline_referenced`).

* **Health indicator and alarm** - a Hotelling T^2 (:class:`gearnet.monitoring.oneclass.HotellingT2`,
  Ledoit-Wolf) on the referenced features of the training units' baseline records (healthy
  alone, leave-one-out referenced); the alarm threshold at ``monitor.false_alarm_rate`` per
  inspection from the training units' healthy inspections after their baselines
  (:func:`~gearnet.monitoring.oneclass.threshold_at_rate`).
* **Severity** - regressors of the true severity (0 healthy .. 1 at failure) on the referenced
  features, fitted on every training inspection: ``ANFISRegressor`` on the ``monitor.anfis_inputs``
  features most correlated with severity on the training units, SVR, k-NN and random forest on
  all of them (scikit-learn).
* **Remaining life** - at every inspection from the first alarm: (a) ``bayes``: the exponential
  degradation model (:class:`gearnet.monitoring.rul.ExponentialDegradation`) on the health
  indicator, its prior from the training units' post-alarm trends, updated on the unit's own
  post-alarm points, to the median health indicator of the training units' failures; (b)
  ``learned``: a random forest of the remaining life on the referenced features and the time
  since the first alarm, its trees' spread as the interval.  ``monitor.rul_method`` names the
  one reported as ``rul_*``; both are in ``metrics.json["monitor"]["rul_by_method"]``.
* **Population reference** - the same models on the *plain* features (no baseline), with the
  alarm from a healthy-vs-faulty classifier (``monitor.population_model``) trained on the
  training units' inspections: what the project did before, on the same test inspections.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from gearnet.features.feature_sets import feature_names
from gearnet.features.gear_metrics import GearSettings
from gearnet.monitoring.alarms import UnitTrack, alarm_summary, first_detection
from gearnet.monitoring.baseline import baseline_referenced, inspection_features, referenced_names
from gearnet.monitoring.oneclass import min_scores_for_rate, threshold_at_rate, threshold_wilson_hilferty
from gearnet.monitoring.prognostics import UnitPrediction, prognostic_summary
from gearnet.physics.life.generator import store_hunting_revolutions
from gearnet.training.monitor.models import (
    SEVERITY_MODELS,
    SEVERITY_OFFSET,
    bayes_rul,
    choose_severity,
    fit_severity,
    hi_columns,
    learned_draws,
    population_alarm,
)

__all__ = ["MonitorSettings", "HistoryData", "load_history_features", "split_units", "run_monitor",
           "SEVERITY_MODELS", "RUL_METHODS"]

RUL_METHODS = ("bayes", "learned")
POPULATION_MODELS = ("anfis", "rf", "svm", "knn")


@dataclass(frozen=True)
class MonitorSettings:
    """The ``monitor`` group of ``configs/task/monitor.yaml``.

    Parameters
    ----------
    baseline_inspections : int
        A unit's first inspections taken as its healthy baseline (>= 3).
    false_alarm_rate : float
        Target alarms per healthy inspection, in (0, 1).
    hi_features : int
        Referenced features of the health indicator's T^2: those that best separate the training
        units' healthy from their faulty inspections (Fisher score), at most this many.
    severity_model : str
        The severity regressor reported as ``severity_*`` (of :data:`SEVERITY_MODELS`), or
        ``auto``: the one with the best R^2 out of fold on the training units (3 folds by unit).
    anfis_inputs : int
        Inputs of the ANFIS severity regressor (the referenced features most correlated with
        severity on the training units).
    rul_method : str
        The remaining-life estimator reported as ``rul_*`` (of :data:`RUL_METHODS`).
    population_model : str
        The population classifier of the reference (of ``anfis``, ``rf``, ``svm``, ``knn``).
    rul_draws : int
        Draws of each RUL distribution.
    """

    baseline_inspections: int = 10
    false_alarm_rate: float = 0.01
    hi_features: int = 6
    severity_model: str = "auto"
    anfis_inputs: int = 4
    rul_method: str = "bayes"
    population_model: str = "anfis"
    rul_draws: int = 500

    @classmethod
    def from_mapping(cls, group: Mapping[str, Any] | None) -> MonitorSettings:
        """Validate the plain ``task.monitor`` group (missing keys take the defaults); a
        ``ValueError`` naming ``task.monitor.<key>``."""
        g = dict(group or {})
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(g) - set(names))
        if unknown:
            raise ValueError(f"task.monitor: unknown key(s) {unknown}; expected {names}")
        out = cls(**g)

        def bad(key, expected):
            return ValueError(f"task.monitor.{key}={getattr(out, key)!r}: expected {expected}")

        for key, lo in (("baseline_inspections", 5), ("anfis_inputs", 1), ("rul_draws", 10), ("hi_features", 1)):
            v = getattr(out, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise bad(key, f"an integer >= {lo}")
        r = out.false_alarm_rate
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 < r < 1:
            raise bad("false_alarm_rate", "a rate in (0, 1), e.g. 0.01")
        for key, options in (("severity_model", ("auto", *SEVERITY_MODELS)), ("rul_method", RUL_METHODS),
                             ("population_model", POPULATION_MODELS)):
            if getattr(out, key) not in options:
                raise bad(key, f"one of {list(options)}")
        return replace(out, false_alarm_rate=float(r))


@dataclass
class HistoryData:
    """Per inspection of a history store: plain features, TSA and truth (store order: units in
    turn, each in time order)."""

    features: np.ndarray
    feature_names: list[str]
    tsa: np.ndarray
    unit: np.ndarray
    time_h: np.ndarray
    true_severity: np.ndarray
    rul_h: np.ndarray
    failure_h: np.ndarray
    censored: np.ndarray
    fault: np.ndarray
    load_nm: np.ndarray
    speed_rpm: np.ndarray
    modes: dict
    """unit -> its fault mode (None: never initiates), from the store's ``histories_json``."""
    inspection_h: float


def load_history_features(path: str | pathlib.Path, gear: GearSettings | None = None,
                          min_revolutions: int = 10, batch: int = 16, progress: bool = False) -> HistoryData:
    """Read a history store and compute every inspection's plain features and its TSA over whole
    hunting-tooth periods (:func:`~gearnet.physics.life.generator.store_hunting_revolutions`).

    Raises
    ------
    ValueError
        A store that is not a history store (no ``time_h`` column), naming it.
    """
    from gearnet.store import SignalStore

    gear = GearSettings() if gear is None else gear
    with SignalStore(path) as store:
        if not store.has_field("time_h") or "histories_json" not in store.attrs:
            raise ValueError(f"{path}: not a history store (no time_h column or histories_json attribute); "
                             f"task=monitor needs data=histories (`gearnet simulate data=histories`)")
        n = len(store)
        names = list(feature_names("all", gear))
        period = store_hunting_revolutions(store)
        feats = np.empty((n, len(names)))
        tsa = np.empty((n, gear.samples_per_rev))
        from tqdm import tqdm

        bar = tqdm(total=n, unit="insp", desc="features (TSA over hunting periods)", disable=not progress)
        for s in range(0, n, batch):
            idx = np.arange(s, min(n, s + batch))
            feats[idx], tsa[idx] = inspection_features(store.read(idx)[:, 0], store.fs_hz, store.ragged("tacho_s", idx),
                                                       gear, min_revolutions, period)
            bar.update(idx.size)
        bar.close()
        modes = {int(u["unit"]): u["mode"] for u in json.loads(store.attrs["histories_json"])}
        return HistoryData(feats, names, tsa, store.meta("unit_id").astype(int), store.meta("time_h"),
                           store.meta("true_severity"), store.meta("rul_h"), store.meta("failure_h"),
                           store.meta("censored").astype(bool), np.asarray(store.meta("fault")),
                           store.meta("load_nm"), store.meta("speed_rpm"), modes, float(store.attrs["inspection_h"]))


def split_units(modes: Mapping[int, str | None], test_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """``(train units, test units)``: per fault mode (censored units as one more stratum), a
    share ``test_fraction`` of its units (at least one, and one left for training) to the test
    side, drawn with ``seed``."""
    if not 0 < test_fraction < 1:
        raise ValueError(f"data.test_fraction={test_fraction!r}: expected a share in (0, 1)")
    rng = np.random.default_rng(seed)
    train, test = [], []
    for mode in sorted({str(m) for m in modes.values()}):
        units = sorted(u for u, m in modes.items() if str(m) == mode)
        if len(units) < 2:
            raise ValueError(f"fault mode {mode!r} has {len(units)} unit(s): the unit split needs at least 2 "
                             f"per mode (data.units)")
        units = list(rng.permutation(units))
        k = min(len(units) - 1, max(1, int(round(test_fraction * len(units)))))
        test += [int(u) for u in units[:k]]
        train += [int(u) for u in units[k:]]
    return sorted(train), sorted(test)


# -- the pipeline -----------------------------------------------------------------------------------
def _index_in_unit(unit: np.ndarray) -> np.ndarray:
    """Each inspection's index within its unit (store order is time order per unit)."""
    out = np.empty(unit.size, dtype=int)
    for u in np.unique(unit):
        i = np.flatnonzero(unit == u)
        out[i] = np.arange(i.size)
    return out


def referenced_features(d: HistoryData, n_baseline: int, gear: GearSettings) -> tuple[np.ndarray, list[str]]:
    """Every inspection referenced to its own unit's baseline (:func:`baseline_referenced`)."""
    out = np.empty((d.unit.size, 5 + d.features.shape[1]))
    for u in np.unique(d.unit):
        i = np.flatnonzero(d.unit == u)
        if i.size < n_baseline + 1:
            raise ValueError(f"unit {u} has {i.size} inspection(s): task.monitor.baseline_inspections="
                             f"{n_baseline} leaves none to monitor; lower it or lengthen data.horizon_h")
        # the baseline conditioned on each inspection's operating point (load and speed)
        out[i] = baseline_referenced(d.features[i], d.tsa[i], n_baseline, gear,
                                     np.column_stack([d.load_nm[i], d.speed_rpm[i]]))
    return out, referenced_names(d.feature_names)


def _regression_scores(y: np.ndarray, pred: np.ndarray) -> dict:
    from sklearn.metrics import mean_squared_error, r2_score

    return {"r2": float(r2_score(y, pred)), "rmse": float(math.sqrt(mean_squared_error(y, pred)))}


@dataclass
class _Side:
    """One approach (monitor or population) on the test units: alarms and derived quantities."""

    alarm: np.ndarray
    severity: dict
    x: np.ndarray
    detection: dict  # unit -> index (global) of first detection


def _tracks(d: HistoryData, rows: np.ndarray, alarm: np.ndarray) -> list[UnitTrack]:
    """Test units' tracks over the monitored rows (``rows``: global indices, ``alarm`` per row)."""
    tracks = []
    for u in sorted(set(d.unit[rows].tolist())):
        k = np.flatnonzero(d.unit[rows] == u)
        i = rows[k]
        fail = float(d.failure_h[i[0]]) if not d.censored[i[0]] else math.nan
        tracks.append(UnitTrack(u, d.modes.get(u), d.time_h[i], alarm[k], d.true_severity[i] == 0,
                                d.true_severity[i], fail))
    return tracks


def _detections(d: HistoryData, rows: np.ndarray, tracks: list[UnitTrack]) -> dict:
    out = {}
    for t in tracks:
        k = first_detection(t)
        if k is not None:
            out[t.unit] = int(rows[d.unit[rows] == t.unit][k])
    return out


def _predictions(d: HistoryData, draws: dict, test_units: list[int]) -> list[UnitPrediction]:
    """Per failed test unit, its predictions (time order; none if never detected)."""
    out = []
    for u in test_units:
        i = np.flatnonzero(d.unit == u)
        if d.censored[i[0]]:
            continue
        rows = [r for r in i if int(r) in draws]
        if rows:
            out.append(UnitPrediction(d.time_h[rows], d.rul_h[rows], np.stack([draws[int(r)] for r in rows])))
        else:
            out.append(UnitPrediction(np.empty(0), np.empty(0), np.empty((0, 1))))
    return out


def _rul_summary(d, rul_draws, test_units) -> dict | None:
    """The prognostic metrics of one RUL method's draws on the failed test units (None: no method)."""
    if rul_draws is None:
        return None
    preds = _predictions(d, rul_draws, test_units)
    return {**prognostic_summary(preds), "n_units_predicted": sum(int(p.times_h.size > 0) for p in preds)}


def _side_metrics(d, test_rows, alarm, sev_pred, rul_draws, test_units) -> dict:
    """One approach's ``metrics.json`` block on the test units."""
    out = alarm_summary(_tracks(d, test_rows, alarm))
    sc = _regression_scores(d.true_severity[test_rows], sev_pred)
    out.update(severity_r2=sc["r2"], severity_rmse=sc["rmse"])
    prog = _rul_summary(d, rul_draws, test_units) or {}
    out.update(rul_rmse_h=prog.get("rul_rmse_h"), alpha_lambda=prog.get("alpha_lambda"),
               phm08_score=prog.get("phm08_score"), prognostic_horizon_h=prog.get("prognostic_horizon_h"),
               rul_detail=prog)
    return out


def evaluate_histories(d: HistoryData, st: MonitorSettings, gear: GearSettings, test_fraction: float,
                       seed: int) -> tuple[dict, dict]:
    """Fit and evaluate the monitor and the population reference (module docstring).

    Returns
    -------
    (metrics, artefacts) : tuple of dict
        ``metrics`` for ``metrics.json`` (``monitor``, ``population``, ``split``); ``artefacts``:
        the arrays the figures and the checkpoint need.
    """
    from gearnet.training.monitor.novelty import fit_oneclass

    train_u, test_u = split_units(d.modes, test_fraction, seed)
    R, names = referenced_features(d, st.baseline_inspections, gear)
    pos = _index_in_unit(d.unit)
    base = pos < st.baseline_inspections
    healthy = d.true_severity == 0
    in_tr, in_te = np.isin(d.unit, train_u), np.isin(d.unit, test_u)
    tr_rows, te_rows = np.flatnonzero(in_tr & ~base), np.flatnonzero(in_te & ~base)
    # health indicator: T^2 on the referenced features that best separate the training units'
    # healthy from their faulty inspections, fitted on the training units' baselines (healthy alone);
    # the threshold from their later healthy inspections
    from gearnet.features.fisher import fisher_scores

    y_tr = (~healthy[tr_rows]).astype(int)
    hi_cols = hi_columns(R, d, tr_rows, healthy, st.hi_features, fisher_scores)
    oc = fit_oneclass(R[in_tr & base][:, hi_cols], "ledoit_wolf")
    hi = oc.score(R[:, hi_cols])
    held = hi[in_tr & ~base & healthy]
    if held.size >= min_scores_for_rate(st.false_alarm_rate):
        threshold, rule = threshold_at_rate(held, st.false_alarm_rate), "split-conformal quantile"
    else:  # too few healthy inspections for the quantile at this rate: the parametric limit
        import logging

        logging.getLogger("gearnet.train").warning(
            "task.monitor: %d healthy training inspections after the baselines, fewer than the %d the empirical "
            "quantile needs at false_alarm_rate=%g; the threshold is the Wilson-Hilferty limit instead", held.size,
            min_scores_for_rate(st.false_alarm_rate), st.false_alarm_rate)
        threshold, rule = threshold_wilson_hilferty(held, st.false_alarm_rate), "wilson-hilferty"
    alarm = hi > threshold
    det_tr = _detections(d, tr_rows, _tracks(d, tr_rows, alarm[tr_rows]))
    det_te = _detections(d, te_rows, _tracks(d, te_rows, alarm[te_rows]))
    # severity on the referenced features (monitor) and the plain ones (population); the model
    # chosen out of fold on the training units, whose out-of-fold estimates feed the RUL prior
    fitted: dict = {}
    sev_model, oof = choose_severity(R, d, tr_rows, st, seed)
    sev_mon = fit_severity(R[tr_rows], d.true_severity[tr_rows], R[te_rows], st, seed, fitted)
    pop_model, _ = choose_severity(d.features, d, tr_rows, st, seed)
    sev_pop = fit_severity(d.features[tr_rows], d.true_severity[tr_rows], d.features[te_rows], st, seed)
    # remaining life: (a) the exponential model on the estimated severity (1 at failure), (b) learned
    sev_all = np.full(d.unit.size, np.nan)
    sev_all[tr_rows] = oof[sev_model]
    sev_all[te_rows] = sev_mon[sev_model]
    phi = -SEVERITY_OFFSET
    bayes, rul_state = bayes_rul(d, sev_all, tr_rows, te_rows, det_tr, det_te, st, seed, phi, level=1.0)
    learned = learned_draws(d, R, tr_rows, te_rows, det_tr, det_te, seed)
    by_method = {"bayes": bayes, "learned": learned}
    monitor = _side_metrics(d, te_rows, alarm[te_rows], sev_mon[sev_model], by_method[st.rul_method], test_u)
    monitor["rul_by_method"] = {m: _rul_summary(d, v, test_u) for m, v in by_method.items()}
    monitor["severity_model"] = sev_model
    monitor["rul_method"] = st.rul_method
    monitor["health_indicator_features"] = [names[i] for i in hi_cols]
    monitor["severity_by_model"] = {m: _regression_scores(d.true_severity[te_rows], p) for m, p in sev_mon.items()}
    monitor["threshold"] = float(threshold)
    monitor["threshold_rule"] = rule
    monitor["threshold_scores"] = int(held.size)
    monitor["health_indicator"] = "hotelling_t2"
    # population reference: classifier alarm, plain-feature severity and learned RUL
    pop_alarm_te, pop_alarm_tr = population_alarm(d.features[tr_rows], y_tr, [d.features[te_rows], d.features[tr_rows]],
                                                  st, seed)
    pdet_tr = _detections(d, tr_rows, _tracks(d, tr_rows, pop_alarm_tr))
    pdet_te = _detections(d, te_rows, _tracks(d, te_rows, pop_alarm_te))
    pop_learned = learned_draws(d, d.features, tr_rows, te_rows, pdet_tr, pdet_te, seed)
    population = _side_metrics(d, te_rows, pop_alarm_te, sev_pop[pop_model], pop_learned, test_u)
    population["severity_model"] = pop_model
    population["severity_by_model"] = {m: _regression_scores(d.true_severity[te_rows], p) for m, p in sev_pop.items()}
    population["classifier"] = st.population_model
    metrics = {"monitor": monitor, "population": population,
               "split": {"train_units": train_u, "test_units": test_u, "protocol": "unit",
                         "baseline_inspections": st.baseline_inspections,
                         "test_inspections_monitored": int(te_rows.size)},
               "features": names}
    art = {"R": R, "names": names, "hi_columns": [names[i] for i in hi_cols], "hi": hi, "threshold": threshold,
           "oneclass": oc, "test_rows": te_rows, "train_units": train_u, "test_units": test_u, "detections": det_te,
           "rul_draws": by_method[st.rul_method], "phi": phi, "rul_state": rul_state,
           "severity_estimator": fitted.get(sev_model, fitted.get("rf"))}
    return metrics, art


def run_monitor(store_path: str | pathlib.Path, st: MonitorSettings, test_fraction: float, seed: int,
                output_dir: str | pathlib.Path, gear: GearSettings | None = None, tensorboard: bool = True,
                progress: bool = True) -> dict:
    """``task=monitor`` end to end on a history store: features, fit, evaluation, run folder.

    Parameters
    ----------
    store_path : path
        A history store (``data=histories``).
    st : MonitorSettings
        The ``task.monitor`` settings.
    test_fraction : float
        Share of each fault mode's units tested (``data.test_fraction``).
    seed : int
        The split's and the models' seed.
    output_dir : path
        The run folder.
    gear : GearSettings, optional
        The TSA's settings (default: the pinion, 19 teeth, 2048 samples per revolution).
    tensorboard : bool
        Also write the figures and scalars to ``output_dir/tensorboard``.
    progress : bool
        Show a progress bar over the inspections' features (a few minutes for the default set).

    Returns
    -------
    dict
        The metrics written to ``metrics.json`` (``test.accuracy``: the share of failed test units
        alarmed before failure, what ``train.py`` returns to a sweeper).
    """
    import dataclasses

    from gearnet.training.monitor.outputs import write_monitor_outputs

    gear = GearSettings() if gear is None else gear
    out = pathlib.Path(output_dir)
    d = load_history_features(store_path, gear, progress=progress)
    metrics, art = evaluate_histories(d, st, gear, test_fraction, seed)
    m = metrics["monitor"]
    metrics = {"task": "monitor", "store": str(store_path), **metrics,
               "test": {"accuracy": (m["units_alarmed_before_failure"] / m["units_failed"]) if m["units_failed"]
                        else 0.0}}
    gear_dict = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(gear).items()
                 if k != "shafts"}
    write_monitor_outputs(out, d, metrics, art, st.baseline_inspections, gear_dict,
                          out / "tensorboard" if tensorboard else None)
    return metrics

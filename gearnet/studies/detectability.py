"""Fault-size detectability: accuracy of healthy-vs-fault detection against severity, SNR and feature set.

For every fault of ``study.faults`` and every severity of its grid, one noise-free simulated
store (classes healthy + that fault, ``data`` settings) is generated; then, for every SNR of
``study.snr_db``, white noise of one absolute level is added to every segment (``sigma^2 =
P / 10^(SNR/10)``, ``P`` the mean square of the cell's healthy segments, as the generator's
dataset-level ``data.noise_snr_db``), the features of every set are computed,
and ``study.repeats`` grouped splits (scikit-learn ``StratifiedGroupKFold``, one shuffle seed per
repeat, first fold as test; the same splits for every SNR and set) give the test
accuracy of: Fisher top-``k`` of the set on the training split -> standardisation -> classifier.
Each cell reports the mean and the t-based 95 % confidence interval of the mean over repeats
(clipped to [0, 1]).  The folds group by ``unit_id`` under ``data.protocol=unit`` (the default:
the test gears, each class's physical gear sets with their own manufacturing deviations, are
never seen in training), else by run.

The cells (one severity of one fault each) are tasks: with ``cluster.address`` they run on a
Dask cluster (:mod:`gearnet.utils.cluster`, docs/cluster.md), with results equal to those run here.

Outputs (``study.out_dir``): ``detectability.csv`` / ``.md`` (every cell), ``min_severity.csv`` /
``.md`` (smallest severity whose mean accuracy reaches ``detect_threshold``, per fault, SNR and
set), one ``<fault>.png`` per fault, ``diagnosis.csv`` / ``.md`` (six-class diagnosis, paired
sets), ``config.yaml`` (the resolved config; the study is reproducible from it) and
``summary.json``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import pathlib
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gearnet.studies.detectability_outputs import write_outputs, write_text

__all__ = ["CI_LEVEL", "DetectabilitySettings", "CellResult", "DiagnosisResult", "mean_ci", "grouped_splits",
           "add_measurement_noise", "fit_predict", "fit_score", "severity_params", "split_groups", "simulate_cell",
           "features_all", "set_columns", "run_study", "min_severity", "write_outputs"]

log = logging.getLogger("gearnet.detectability")

CI_LEVEL = 0.95


def _need(key: str, value: Any, ok: bool, expected: str) -> None:
    if not ok:
        raise ValueError(f"{key}={value!r}: expected {expected}")


def _int(key: str, value: Any, lo: int = 1) -> int:
    _need(key, value, isinstance(value, int) and not isinstance(value, bool) and value >= lo, f"an integer >= {lo}")
    return int(value)


def _snrs(key: str, values: Any) -> tuple[float | None, ...]:
    _need(key, values, isinstance(values, (list, tuple)) and len(values) > 0,
          "a list of SNRs in dB (null: noise-free), e.g. [null, 20]")
    for v in values:
        _need(key, values, v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)),
              "numbers (dB) or null only")
    return tuple(None if v is None else float(v) for v in values)


@dataclasses.dataclass(frozen=True)
class DetectabilitySettings:
    """The study's settings (``configs/detectability.yaml``), validated once.

    Parameters
    ----------
    data, physics : dict
        The plain ``data`` and ``physics`` groups of every cell's simulation.
    seed : int
        Seed of the simulations, the noise and the splits.
    snr_db : tuple of float or None
        SNR levels [dB]; None: noise-free.
    feature_sets : tuple of str
        Sets compared (``paper``, ``gear``, ``all``, ``cnn_anfis``).
    tacho : bool
        The TSA's angle from the simulated tachometer (else the stored speed).
    k : int
        Fisher top-k of each set.
    classifier : dict
        The classifier, as a Hydra ``_target_`` mapping.
    repeats, n_folds : int
        Repeated grouped splits, and the folds of each (the first is the test).
    detect_threshold : float
        Mean accuracy at which a severity counts as detected [-].
    faults : dict
        Severity grids: ``{fault: {param, values, fixed}}`` (values in SI units).
    gear : dict or None
        Gear-metric settings.
    diagnosis : dict
        The six-class diagnosis (``enabled``, ``snr_db``, ``feature_sets``, ``k``,
        ``segments_per_class``).
    learned : dict or None
        Settings of the learned set (``cnn_anfis``).
    progress : bool
        Show a progress bar.
    record : dict
        The whole resolved config (``config.yaml``: the study is reproducible from it).
    cluster : dict or None
        The ``cluster`` group: where the cells run (docs/cluster.md); None: here, one by one.
    loads_nm : tuple of float or None
        The load axis (``study.loads_nm``, pinion torques [N m]): the whole study at each
        (:mod:`gearnet.studies.detectability_loads`); None: at ``data.load_nm`` only.
    """

    data: dict[str, Any]
    physics: dict[str, Any]
    seed: int
    snr_db: tuple[float | None, ...]
    feature_sets: tuple[str, ...]
    tacho: bool
    k: int
    classifier: dict[str, Any]
    repeats: int
    n_folds: int
    detect_threshold: float
    faults: dict[str, Any]
    gear: dict[str, Any] | None
    diagnosis: dict[str, Any]
    learned: dict[str, Any] | None
    progress: bool
    record: dict[str, Any]
    loads_nm: tuple[float, ...] | None = None
    cluster: dict[str, Any] | None = None

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> DetectabilitySettings:
        """Validate the plain, resolved study config (``gearnet.config.plain(cfg)``).

        Parameters
        ----------
        cfg : mapping
            With ``data``, ``physics``, ``seed`` and ``study``.

        Returns
        -------
        DetectabilitySettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key.
        """
        st = dict(cfg.get("study") or {})
        faults = st.get("faults")
        _need("study.faults", faults, isinstance(faults, Mapping) and len(faults) > 0,
              "a mapping fault -> {param, values, fixed}")
        for fault, spec in faults.items():
            _need(f"study.faults.{fault}", spec, isinstance(spec, Mapping) and "param" in spec
                  and isinstance(spec.get("values"), (list, tuple)), "a mapping with 'param' and a list 'values'")
        threshold = st.get("detect_threshold", 0.9)
        _need("study.detect_threshold", threshold,
              isinstance(threshold, (int, float)) and not isinstance(threshold, bool) and 0 < threshold <= 1,
              "a number in (0, 1]")
        diagnosis = dict(st.get("diagnosis") or {})
        if diagnosis.get("enabled", True):
            diagnosis["snr_db"] = _snrs("study.diagnosis.snr_db", [diagnosis.get("snr_db")])[0]
            diagnosis["k"] = _int("study.diagnosis.k", diagnosis.get("k"))
            diagnosis["segments_per_class"] = _int("study.diagnosis.segments_per_class",
                                                   diagnosis.get("segments_per_class"))
            diagnosis["feature_sets"] = [str(v) for v in diagnosis.get("feature_sets") or []]
        classifier = st.get("classifier")
        _need("study.classifier", classifier, isinstance(classifier, Mapping) and "_target_" in classifier,
              "a mapping with a _target_ (e.g. sklearn.ensemble.RandomForestClassifier)")
        loads = st.get("loads_nm")
        _need("study.loads_nm", loads, loads is None or (isinstance(loads, (list, tuple)) and len(loads) > 0 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in loads)),
            "null or a list of pinion torques > 0 in N m")
        data = dict(cfg.get("data") or {})
        _need("data.fs_hz", data.get("fs_hz"), isinstance(data.get("fs_hz"), (int, float)), "a rate in Hz")
        return cls(data=data, physics=dict(cfg.get("physics") or {}), seed=_int("seed", cfg.get("seed"), lo=0),
                   snr_db=_snrs("study.snr_db", st.get("snr_db")),
                   feature_sets=tuple(str(v) for v in st.get("feature_sets") or ()),
                   tacho=bool(st.get("tacho", True)), k=_int("study.k", st.get("k")),
                   classifier=dict(classifier), repeats=_int("study.repeats", st.get("repeats")),
                   n_folds=_int("study.n_folds", st.get("n_folds"), lo=2), detect_threshold=float(threshold),
                   faults={str(k): dict(v) for k, v in faults.items()},
                   gear=None if st.get("gear") is None else dict(st["gear"]), diagnosis=diagnosis,
                   learned=None if st.get("learned") is None else dict(st["learned"]),
                   progress=bool(st.get("progress", True)), record=dict(cfg),
                   loads_nm=None if loads is None else tuple(float(v) for v in loads),
                   cluster=_cluster(cfg.get("cluster")))


# -- statistics ----------------------------------------------------------------------------------
def _cluster(cluster: Any) -> dict[str, Any] | None:
    """The ``cluster`` group, checked (:class:`gearnet.utils.cluster.ClusterSettings`)."""
    from gearnet.utils.cluster import ClusterSettings

    ClusterSettings.from_mapping(cluster)
    return None if cluster is None else dict(cluster)


def mean_ci(values: Sequence[float], level: float = CI_LEVEL,
            bounds: tuple[float, float] | None = None) -> tuple[float, float, float]:
    """Mean and the two-sided t confidence interval of the mean (``(mean, low, high)``);
    one value gives a zero-width interval.  ``bounds`` clips the interval (accuracies: (0, 1))."""
    from scipy import stats

    v = np.asarray(values, dtype=np.float64)
    m = float(v.mean())
    if v.size < 2 or float(v.std(ddof=1)) == 0.0:
        return m, m, m
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    lo, hi = m - half, m + half
    if bounds is not None:
        lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    return m, lo, hi


def grouped_splits(y: np.ndarray, groups: np.ndarray, repeats: int, n_folds: int, seed: int,
                   what: str = "runs") -> list[tuple[np.ndarray, np.ndarray]]:
    """``repeats`` (train, test) index pairs: the first fold of a shuffled StratifiedGroupKFold each
    (``what`` names the groups in the error)."""
    from sklearn.model_selection import StratifiedGroupKFold

    n_groups = min(np.unique(groups[y == c]).size for c in np.unique(y))
    if n_groups < n_folds:
        fix = ("raise data.units_per_class" if what == "units" else "raise data.segments_per_class")
        raise ValueError(f"study.n_folds = {n_folds} needs at least {n_folds} {what} per class, got "
                         f"{n_groups}: {fix} or lower study.n_folds")
    out = []
    for r in range(int(repeats)):
        cv = StratifiedGroupKFold(n_splits=int(n_folds), shuffle=True, random_state=int(seed) + r)
        out.append(next(iter(cv.split(np.zeros(y.size), y, groups))))
    return out


def add_measurement_noise(x: np.ndarray, reference: np.ndarray, snr_db: float | None, seed: int) -> np.ndarray:
    """``x [n, C, N]`` plus white noise of ONE absolute level for every segment (None: unchanged).

    ``sigma^2 = P_ref / 10^(SNR/10)`` with ``P_ref`` the mean square of the reference (healthy)
    segments ``x[reference]``: a sensor's noise floor does not grow with the fault's loudness, so
    every class gets the same noise (as the generator's dataset-level ``data.noise_snr_db``).
    """
    if snr_db is None:
        return x
    reference = np.asarray(reference, dtype=bool)
    if not reference.any():
        raise ValueError("add_measurement_noise: no reference (healthy) segment to set the noise level from")
    out = x.astype(np.float64, copy=True)
    power = float(np.mean(out[reference] ** 2))
    sigma = math.sqrt(power / 10.0 ** (float(snr_db) / 10.0))
    out += np.random.default_rng(seed).normal(0.0, sigma, out.shape)
    return out


def fit_predict(F: np.ndarray, y: np.ndarray, train: np.ndarray, test: np.ndarray, names: Sequence[str],
                k: int, classifier: Mapping[str, Any]) -> tuple[np.ndarray, tuple[str, ...]]:
    """Fisher top-k on the training rows -> standardisation -> classifier: the test rows'
    predicted labels and the names of the features selected."""
    from gearnet.features import Standardizer, rank_features, select_features
    from gearnet.utils.targets import build_from_target

    ranking = rank_features(F[train], y[train], names=names, channels=["y"])
    sel = select_features(ranking, k=min(int(k), len(names)))
    scaler = Standardizer().fit(sel.apply(F[train]))
    model = build_from_target(classifier, "study.classifier")
    model.fit(scaler.transform(sel.apply(F[train])), y[train])
    return model.predict(scaler.transform(sel.apply(F[test]))), tuple(np.asarray(names)[sel.indices])


def fit_score(F: np.ndarray, y: np.ndarray, train: np.ndarray, test: np.ndarray, names: Sequence[str],
              k: int, classifier: Mapping[str, Any]) -> float:
    """Test accuracy of :func:`fit_predict`."""
    pred, _ = fit_predict(F, y, train, test, names, k, classifier)
    return float(np.mean(pred == y[test]))


# -- simulation ------------------------------------------------------------------------------------
def severity_params(fault: str, spec: Mapping[str, Any], value) -> dict | None:
    """``make_fault`` parameters of one grid point (checked against the physics); None when the
    physics' fault has no such parameter -- ``broken.loss_fraction`` before partial breakage
    exists, where only 1.0 (the missing tooth, the default) maps to ``{}``."""
    from gearnet.physics.mesh.faults import make_fault

    param = str(spec["param"])
    params = {**dict(spec.get("fixed") or {}), param: value}
    try:
        make_fault(fault, **params)
    except ValueError as exc:
        if "has no parameter" not in str(exc):
            raise ValueError(f"study.faults.{fault}: {param}={value!r}: {exc}") from None
        if fault == "broken" and param == "loss_fraction" and float(value) == 1.0:
            return dict(spec.get("fixed") or {})
        return None
    return params


def split_groups(protocol: str | None, runs: np.ndarray, units: np.ndarray) -> tuple[np.ndarray, str]:
    """The groups the study's folds keep whole: units under ``data.protocol=unit``, else runs.

    Parameters
    ----------
    protocol : str or None
        ``data.protocol``.
    runs, units : ndarray
        Every segment's run and unit.

    Returns
    -------
    tuple
        ``(groups, "units" or "runs")``.
    """
    if protocol == "unit":
        return units, "units"
    return runs, "runs"


def simulate_cell(cfg: DetectabilitySettings, classes: Mapping[str, dict], segments_per_class: int,
                  workdir: pathlib.Path):
    """Noise-free signals of ``classes`` (``data`` settings): ``(x, y, runs, units, angle)``,
    ``angle`` the :class:`~gearnet.features.feature_sets.AngleReference` of the segments: the
    simulated tachometer with ``study.tacho`` (default), else the stored (realised) speed."""
    from gearnet.features.feature_sets import angle_reference
    from gearnet.physics.dataset.generator import generate_from_settings
    from gearnet.store import SignalStore

    data = {**cfg.data, "classes": {k: dict(v) for k, v in classes.items()},
            "segments_per_class": int(segments_per_class), "noise_snr_db": None}
    fd, name = tempfile.mkstemp(suffix=".h5", dir=workdir)
    os.close(fd)
    path = pathlib.Path(name)
    try:
        generate_from_settings(data, cfg.physics, cfg.seed, path, overwrite=True, progress=False)
        store = SignalStore(path)
        x = store.read(np.arange(store.n_segments)).astype(np.float64)
        y = np.asarray(store.labels, dtype=np.int64)
        runs = np.asarray(store.run_ids, dtype=np.int64)
        units = np.asarray(store.meta("unit_id"), dtype=np.int64)
        angle = angle_reference(store, tacho=cfg.tacho)
        store.close()
    finally:
        path.unlink(missing_ok=True)
    return x, y, runs, units, angle


def features_all(x: np.ndarray, fs_hz: float, angle, gear) -> np.ndarray:
    """The ``all`` set (13 indicators then 8 gear metrics) of ``x [n, 1, N]`` -> ``[n, 21]``;
    ``angle``: an :class:`~gearnet.features.feature_sets.AngleReference` (its tachometer pulses
    where it has them) or the shaft speeds (Hz)."""
    from gearnet.features.feature_sets import AngleReference, compute_feature_set

    if isinstance(angle, AngleReference):
        if angle.pulses is not None:
            return compute_feature_set(x, "all", None, gear, fs_hz=fs_hz, pulses=angle.pulses,
                                       pulses_per_rev=angle.pulses_per_rev)[:, 0, :]
        angle = angle.shaft_hz
    return compute_feature_set(x, "all", None, gear, fs_hz=fs_hz, shaft_hz=angle)[:, 0, :]


def set_columns(feature_set: str) -> tuple[list[int], tuple[str, ...]]:
    """The columns of one feature set within the ``all`` set's features.

    Parameters
    ----------
    feature_set : str
        ``paper``, ``gear`` or ``all``.

    Returns
    -------
    list of int
        Its columns in :func:`features_all`'s output.
    tuple of str
        Its feature names.
    """
    from gearnet.features.feature_sets import feature_names

    names = feature_names(feature_set)
    everything = feature_names("all")
    return [everything.index(n) for n in names], names


# -- the study -------------------------------------------------------------------------------------
@dataclasses.dataclass
class CellResult:
    """The accuracies of one cell of the study.

    Parameters
    ----------
    fault : str
        The fault.
    param : str
        Its severity parameter (``*_m``: a length [m]).
    value : float
        The severity [SI units].
    snr_db : float or None
        The SNR [dB]; None: noise-free.
    feature_set : str
        The feature set.
    accuracies : list of float
        Test accuracy per repeat [-].
    """

    fault: str
    param: str
    value: float
    snr_db: float | None
    feature_set: str
    accuracies: list[float]

    @property
    def summary(self) -> tuple[float, float, float]:
        """Mean accuracy and its 95 % t-interval over repeats, clipped to [0, 1] [-]."""
        return mean_ci(self.accuracies, bounds=(0.0, 1.0))


def run_study(cfg: DetectabilitySettings, out_dir: pathlib.Path) -> dict:
    """Run the whole study described by ``cfg`` and write its outputs (module docstring).

    Parameters
    ----------
    cfg : DetectabilitySettings
        The study's settings (``DetectabilitySettings.from_mapping(plain(cfg))``).
    out_dir : pathlib.Path
        The output folder.

    Returns
    -------
    dict
        The summary (``summary.json``): cells, skipped grid points, the smallest severities, the
        diagnosis, the wall time [s].

    Raises
    ------
    ValueError
        A setting the physics or the data cannot satisfy, naming the key.
    """
    from tqdm import tqdm

    from gearnet.features.feature_sets import check_feature_set
    from gearnet.features.gear_metrics import GearSettings
    from gearnet.physics.dataset.generator import settings_yaml

    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "config.yaml", settings_yaml(cfg.record))
    gear = GearSettings.from_mapping(cfg.gear)
    snrs = list(cfg.snr_db)
    from gearnet.studies.learned import LEARNED_SETS

    sets = [s if s in LEARNED_SETS else check_feature_set(s) for s in cfg.feature_sets]
    faults = cfg.faults
    classifier = cfg.classifier
    plan, skipped = [], []
    for fault, spec in faults.items():
        if fault == "healthy":
            raise ValueError("study.faults: 'healthy' is the reference class, not a fault to grade")
        for value in spec["values"]:
            params = severity_params(fault, spec, value)
            if params is None:
                skipped.append(f"{fault}.{spec['param']}={value}")
            else:
                plan.append((fault, spec, value, params))
    if skipped:
        log.warning("detectability: the physics has no %s; skipped %s (only the missing tooth, loss_fraction=1.0, "
                    "is run)", ", ".join(sorted({s.split("=")[0] for s in skipped})), skipped)
    t0 = time.perf_counter()
    results: list[CellResult] = []
    sources: set[str] = set()  # what located the TSA's angle (tachometer, stored_speed)
    from gearnet.utils.cluster import ClusterSettings, show_line, task_executor

    where = ClusterSettings.from_mapping(cfg.cluster)
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".sim-") as tmp, \
            task_executor(where, 1, len(plan), announce=show_line if cfg.progress else None) as executor:
        # a worker elsewhere simulates in a temporary folder of its own
        workdir = tmp if executor.kind == "serial" else None
        bar = tqdm(total=len(plan), desc="detectability", unit="severity", disable=not cfg.progress)
        cells = executor.map(_cell, [(cfg, fault, spec, value, params, sets, gear, workdir)
                                     for fault, spec, value, params in plan])
        for (fault, spec, value, _), (cell_results, source) in zip(plan, cells, strict=True):
            bar.set_postfix_str(f"{fault} {spec['param']}={value:g}")
            bar.update(1)
            sources.add(source)
            results.extend(cell_results)
        bar.close()
        diagnosis = _diagnosis(cfg, classifier, gear, pathlib.Path(tmp)) if cfg.diagnosis.get("enabled", True) else []
    wall = time.perf_counter() - t0
    minimal = min_severity(results, cfg.detect_threshold)
    write_outputs(out_dir, results, minimal, diagnosis, faults, snrs, sets, cfg.detect_threshold)
    summary = {"wall_s": wall, "cells": len(results), "skipped": skipped, "out_dir": str(out_dir),
               "speed_source": sorted(sources), "segment_s": float(cfg.data["segment_s"]),
               "min_severity": minimal, "diagnosis": [dataclasses.asdict(d) for d in diagnosis]}
    write_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=float))
    return summary


def _cell(args) -> tuple[list[CellResult], str]:
    """One severity of one fault (a task: here, or on a cluster's worker): its store simulated,
    then every SNR and feature set over the same splits; ``(results, angle source)``."""
    from gearnet.studies.learned import LEARNED_SETS, fit_score_learned

    cfg, fault, spec, value, params, sets, gear, workdir = args
    seed, fs = cfg.seed, float(cfg.data["fs_hz"])
    with tempfile.TemporaryDirectory(dir=workdir, prefix=".cell-") as tmp:
        x, y, runs, units, angle = simulate_cell(cfg, {"healthy": {}, fault: params},
                                                 int(cfg.data["segments_per_class"]), pathlib.Path(tmp))
    groups, what = split_groups(cfg.data.get("protocol"), runs, units)
    splits = grouped_splits(y, groups, cfg.repeats, cfg.n_folds, seed, what)
    results = []
    for j, snr in enumerate(cfg.snr_db):
        xn = add_measurement_noise(x, y == 0, snr, seed=seed * 1000 + j)
        F_all = features_all(xn, fs, angle, gear)
        for fset in sets:
            if fset in LEARNED_SETS:  # trained on the windows themselves (docs/deep.md)
                accs = [fit_score_learned(xn, y, tr, te, cfg.learned, seed + r) for r, (tr, te) in enumerate(splits)]
            else:
                cols, names = set_columns(fset)
                accs = [fit_score(F_all[:, cols], y, tr, te, names, cfg.k, cfg.classifier) for tr, te in splits]
            results.append(CellResult(fault, str(spec["param"]), float(value), snr, fset, accs))
    return results, angle.source


@dataclasses.dataclass
class DiagnosisResult:
    """The six-class diagnosis of one feature set.

    Parameters
    ----------
    feature_set : str
        The feature set.
    snr_db : float or None
        The SNR [dB]; None: noise-free.
    accuracies : list of float
        Test accuracy per split [-].
    mean, ci_low, ci_high : float
        Their mean and 95 % t-interval [-].
    """

    feature_set: str
    snr_db: float | None
    accuracies: list[float]
    mean: float
    ci_low: float
    ci_high: float


def _diagnosis(cfg: DetectabilitySettings, classifier, gear, workdir: pathlib.Path) -> list[DiagnosisResult]:
    """Six-class diagnosis at ``study.diagnosis.snr_db``, every set on the same splits and noise."""
    d = cfg.diagnosis
    classes = cfg.data.get("classes") or {}
    x, y, runs, units, angle = simulate_cell(cfg, {k: dict(v or {}) for k, v in classes.items()},
                                             d["segments_per_class"], workdir)
    snr = d["snr_db"]
    xn = add_measurement_noise(x, y == 0, snr, seed=cfg.seed * 1000 + 999)
    F_all = features_all(xn, float(cfg.data["fs_hz"]), angle, gear)
    groups, what = split_groups(cfg.data.get("protocol"), runs, units)
    splits = grouped_splits(y, groups, cfg.repeats, cfg.n_folds, cfg.seed, what)
    out = []
    from gearnet.studies.learned import LEARNED_SETS, fit_score_learned

    learned = cfg.learned
    for fset in d["feature_sets"]:
        if str(fset) in LEARNED_SETS:
            accs = [fit_score_learned(xn, y, tr, te, learned, cfg.seed + r) for r, (tr, te) in enumerate(splits)]
        else:
            cols, names = set_columns(str(fset))
            accs = [fit_score(F_all[:, cols], y, tr, te, names, d["k"], classifier) for tr, te in splits]
        m, lo, hi = mean_ci(accs, bounds=(0.0, 1.0))
        out.append(DiagnosisResult(str(fset), snr, accs, m, lo, hi))
    return out


def min_severity(results: Sequence[CellResult], threshold: float) -> list[dict]:
    """Smallest grid severity whose mean accuracy reaches ``threshold``, per fault, SNR and set
    (``None`` where no severity of the grid does)."""
    keys = []
    for r in results:
        key = (r.fault, r.snr_db, r.feature_set)
        if key not in keys:
            keys.append(key)
    out = []
    for fault, snr, fset in keys:
        cells = sorted((r for r in results if (r.fault, r.snr_db, r.feature_set) == (fault, snr, fset)),
                       key=lambda r: r.value)
        hit = next((r for r in cells if r.summary[0] >= threshold), None)
        out.append({"fault": fault, "param": cells[0].param, "snr_db": snr, "feature_set": fset,
                    "min_severity": None if hit is None else hit.value,
                    "accuracy": None if hit is None else hit.summary[0]})
    return out

"""Data side of an experiment: the store, the task's labels, the split and the selected features.

Order of operations (nothing sees the test split before the model is fitted), each step a
function of plain arguments or settings objects (:mod:`gearnet.training.prepare`):

1. the store (:func:`~gearnet.training.prepare.store.open_store`): the signal store named by
   ``data.path`` (generated or imported first if missing, never replaced by something else
   silently);
2. the task's label view (detection merges every fault class into "faulty");
3. the features of ``features.set`` per segment and channel (batched torch path): the 13
   indicators (``paper``), the 8 TSA gear metrics (``gear``) or both (``all``);
4. a split grouped by run / recording block (``data.protocol``) and its validation carve-out
   (:func:`~gearnet.training.prepare.steps.split_data`);
5. the Fisher ranking on the **training** split only and the top ``features.k`` (or
   ``features.names``), then scaling (``features.scaling``: standard, robust, quantile or log)
   fitted on the training split (:func:`~gearnet.training.prepare.steps.select_and_scale`).

:func:`prepare_data` chains them and returns everything, the run folder's records included
(``split.json``'s content, the Fisher ranking, the store's own settings); it writes nothing and
prints nothing: :func:`gearnet.training.experiment.run` writes the files.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gearnet.features.standardize import training_feature_stats
from gearnet.store import SignalStore
from gearnet.training.prepare import PrepareSettings, open_store, prepare_arrays
from gearnet.training.splits import GROUP_FIELD, LEAVE_OUT, Split
from gearnet.training.tasks import task_labels

__all__ = ["PreparedData", "prepare_data", "segment_conditions", "training_recordings_sha256", "inference_metadata"]


@dataclass
class PreparedData:
    """One repeat's data: the split, the scaled selected features of each side, and the records
    the run folder keeps (``split_record``, ``ranking``, ``store_config_yaml``).  Indices
    (``split``, ``fit_idx``, ``val_idx``) are store indices."""

    store_path: pathlib.Path
    class_names: list[str]
    split: Split
    fit_idx: np.ndarray
    val_idx: np.ndarray
    X_train: np.ndarray          # standardised selected features of the whole training split
    y_train: np.ndarray
    X_fit: np.ndarray            # training minus the validation carve-out (ANFIS fit)
    y_fit: np.ndarray
    X_val: np.ndarray
    y_val: np.ndarray
    X_test: np.ndarray
    y_test: np.ndarray
    channels: list[str]
    segment_samples: int
    fs_hz: float
    selected_names: list[str]
    selected_j: list[float]
    selected_jn: list[float]
    metadata: dict[str, Any]     # everything inference needs (stored in checkpoints)
    ranking_figure: Any = None
    n_dropped: int = 0
    seed: int = 0                # seed of this repeat's split and model
    # group of every training segment (inner CV): unit_id under protocol=unit, else run_id
    groups_train: np.ndarray | None = None
    split_record: dict[str, Any] = field(default_factory=dict)  # split.json
    ranking: Any = None          # the Fisher ranking of every candidate (fisher_ranking.csv)
    selection: Any = None        # the FeatureSelection made from it (its skipped candidates)
    # largest |Pearson r| between two selected features on the training split (unscaled)
    max_abs_correlation: float | None = None
    store_config_yaml: str | None = None  # the store's own settings (store_config.yaml)
    warnings: list[str] = field(default_factory=list)  # for the console (a thin test split)


def _loads(store: SignalStore) -> np.ndarray | None:
    for name in ("load_pct", "load_nm"):
        try:
            values = store.meta(name).astype(float)
        except KeyError:
            continue
        if np.isfinite(values).all():
            return values
    return None


def _units(store: SignalStore) -> np.ndarray | None:
    """The store's ``unit_id`` column, or None where it has none (or none is known)."""
    try:
        units = store.meta("unit_id").astype(np.int64)
    except KeyError:
        return None
    return None if units.size and (units < 0).all() else units


def segment_conditions(store: SignalStore) -> dict[str, np.ndarray]:
    """Every segment's input speed [Hz] (``speed_rpm / 60``), and, for recordings named as the
    PHM 2009 files are (``spur 1_30hz_High_1.zip``), its load name and acquisition number; a
    condition the store does not give is left out.

    Examples
    --------
    The PHM 2009 names (:func:`gearnet.io.phm2009.parse_name`) give all three.
    """
    out: dict[str, np.ndarray] = {}
    try:
        out["speed_hz"] = np.round(store.meta("speed_rpm").astype(float) / 60.0, 6)
    except KeyError:
        pass
    try:
        sources = [str(v) for v in store.meta("source").tolist()]
    except KeyError:
        return out
    from gearnet.io.phm2009 import parse_name

    try:
        named = [parse_name(pathlib.Path(src).name) for src in sources]
    except ValueError:
        return out
    out["load"] = np.asarray([r.load for r in named])
    out["acquisition"] = np.asarray([r.acquisition for r in named], dtype=np.int64)
    return out


def prepare_data(settings: PrepareSettings, seed: int | None = None, *, all_features: bool = False) -> PreparedData:
    """Store -> labels -> indicators -> split -> Fisher selection -> scaling, for one repeat.

    Parameters
    ----------
    settings : PrepareSettings
        The ``data``, ``features`` and ``task`` settings (``experiment.prepare_settings(cfg)``).
    seed : int, optional
        Draws the split and the validation carve-out (default ``settings.seed``); the outer
        repeats of :mod:`gearnet.training.experiment` pass ``seed + repeat``.
    all_features : bool
        Keep every candidate (channel x feature of ``features.set``) in a fixed-by-ranking order,
        plainly z-scored on the training split, instead of the top ``features.k`` /
        ``features.names`` with ``features.redundancy`` and ``features.scaling``: the one-class
        task (``task=novelty``), for which no class ranking may choose.

    Returns
    -------
    PreparedData
        With the run folder's records (the experiment writes them: ``split.json``,
        ``fisher_ranking.csv``, ``store_config.yaml``).

    Raises
    ------
    ValueError
        Settings that do not fit the data (``features.k`` beyond the candidates, a class
        missing from a side of the split, ...), naming the key.
    FileNotFoundError
        A missing store that is not to be made.
    """
    from gearnet.features import (
        IndicatorSettings,
        compute_split_features,
        feature_sets,
        plot_ranking,
    )
    from gearnet.features.selection import max_abs_correlation, resolve_channels

    data, feat, task = settings.data, settings.features, settings.task
    seed = int(settings.seed) if seed is None else int(seed)
    store_path = open_store(data)
    store = SignalStore(store_path)
    y_all, class_names = task_labels(
        task.name, store.class_names, store.labels, healthy_class=task.healthy_class,
        expected_classes=task.expected_classes, source=str(store_path),
    )
    indicator_settings = IndicatorSettings.from_mapping(feat.variants)
    channel_idx = resolve_channels(None if feat.channels is None else list(feat.channels), store.channel_names)
    channels = [store.channel_names[i] for i in channel_idx]
    feature_set, gear, angle_ref = feature_sets.setup_feature_set(
        feat.set, store, gear=feat.gear, shaft_hz=data.shaft_hz, speed_estimate=feat.speed_estimate,
        tacho=feat.tacho)
    set_names = feature_sets.feature_names(feature_set, gear)
    n_per = len(set_names)
    n_candidates = len(channels) * n_per
    k = feat.k
    if all_features:
        from dataclasses import replace

        k = n_candidates
        feat = replace(feat, k=k, names=None, redundancy="none", scaling="standard")
    if feat.names is None and (k is None or not 1 <= int(k) <= n_candidates):
        raise ValueError(
            f"features.k={k!r} is out of range: {len(channels)} channel(s) x {n_per} features "
            f"(features.set={feature_set}) give {n_candidates} candidates, so k must be in [1, {n_candidates}]"
        )

    # Indicators of every segment (each segment's own window only; nothing is fitted here).
    # Invalid (NaN/inf) segments are found before splitting, so both sides see the same policy.
    F_all, kept = compute_split_features(
        store, None, indicator_settings, batch_size=feat.batch_size, on_invalid=feat.on_invalid,
        cache=feat.cache, return_kept=True, feature_set=feature_set, gear=gear,
        shaft_hz=None if angle_ref is None or angle_ref.pulses is not None else angle_ref.shaft_hz,
        pulses=None if angle_ref is None else angle_ref.pulses,
        pulses_per_rev=1 if angle_ref is None else angle_ref.pulses_per_rev,
    )
    F_all = F_all[:, channel_idx, :]
    runs = store.run_ids[kept]
    loads = _loads(store)
    units = _units(store)
    units = None if units is None else units[kept]
    conditions = None
    if data.protocol in LEAVE_OUT:
        conditions = {k: v[kept] for k, v in segment_conditions(store).items()}
    arrays = prepare_arrays(
        F_all, y_all[kept], runs, names=set_names, channels=channels, class_names=class_names, k=k,
        chosen=feat.names, criterion=feat.criterion, scaling=feat.scaling, redundancy=feat.redundancy,
        max_correlation=feat.max_correlation, protocol=data.protocol,
        test_fraction=data.test_fraction, val_fraction=data.val_fraction, seed=seed,
        loads=None if loads is None else loads[kept], units=units,
        strata=np.asarray(store.labels)[kept],  # the store's classes: a gear set per fault
        test_loads=data.test_loads, load_threshold=data.load_threshold, conditions=conditions,
        held_out=data.held_out,
    )
    sp, sel = arrays.split, arrays.selected
    split = Split(kept[sp.split.train], kept[sp.split.test], sp.split.protocol)
    record = arrays.split_record(kept, group_field=GROUP_FIELD.get(data.protocol, "run_id"), seed=seed,
                                 store=str(store_path))
    if conditions:  # what each side holds: the test side's speeds, loads, acquisitions
        record["conditions"] = {side: {k: sorted({v.item() for v in c[getattr(sp.split, side)]})
                                       for k, c in conditions.items()} for side in ("train", "test")}
    if units is not None:
        record["units"] = {side: sorted({int(u) for u in units[getattr(sp.split, side)]})
                           for side in ("train", "test")}
    train_idx = kept[sp.split.train]
    metadata = inference_metadata(
        store, task=task.name, class_names=class_names, channels=channels, channel_idx=channel_idx,
        settings=indicator_settings, selection=sel.selection, scaler=sel.scaler, protocol=split.protocol,
        n_per=n_per, output_mode=task.output_mode if settings.anfis_output else "classification",
        class_codes=task.class_codes,
    )
    metadata.update(feature_sets.checkpoint_entries(feature_set, gear, angle_ref, train_idx))
    metadata["feature_stats"] = training_feature_stats(arrays.X["train"])  # for predict's domain guard
    # content hashes of the recordings behind the training split: predict --labels warns when it
    # is given one of them (its score would not be a test score)
    metadata["training_sha256"] = training_recordings_sha256(store, train_idx)
    metadata.update(recording_entries(store, train_idx))  # predict needs no flag for files like these
    flat = sel.selection.indices
    return PreparedData(
        store_path=store_path,
        class_names=class_names,
        split=split,
        fit_idx=kept[sp.fit],
        val_idx=kept[sp.val],
        X_train=arrays.X["train"], y_train=arrays.y["train"],
        X_fit=arrays.X["fit"], y_fit=arrays.y["fit"],
        X_val=arrays.X["val"], y_val=arrays.y["val"],
        X_test=arrays.X["test"], y_test=arrays.y["test"],
        channels=channels,
        segment_samples=int(store.segment_samples),
        fs_hz=float(store.fs_hz),
        selected_names=sel.selection.labels,
        selected_j=[float(sel.ranking.scores[i]) for i in flat],
        selected_jn=[float(sel.ranking.jn_percent[i]) for i in flat],
        metadata=metadata,
        ranking_figure=plot_ranking(sel.ranking),
        n_dropped=len(store) - kept.size,
        seed=seed,
        groups_train=sp.groups[sp.split.train],
        split_record=record,
        ranking=sel.ranking,
        selection=sel.selection,
        max_abs_correlation=max_abs_correlation(sel.selection.apply(F_all[sp.split.train])),
        store_config_yaml=store.attrs.get("config_yaml") or None,
        warnings=[sp.thin_warning] if sp.thin_warning else [],
    )


def recording_entries(store: SignalStore, train_idx: np.ndarray) -> dict[str, Any]:
    """What ``gearnet predict`` reads new files of the training store's kind with, without flags:
    ``recording`` (the import's ``column_names`` for files without a header, its tachometer column,
    pulses per revolution, threshold and pulse-jump limit, and for a published data set such as
    PHM 2009 its rate ``fs_hz``; empty for simulated stores) and
    ``training_speeds_hz`` (the distinct speeds of the training segments [Hz], from ``speed_rpm``:
    the domain guard's speeds; None where the store has none)."""
    import yaml

    try:
        imported = (yaml.safe_load(store.attrs.get("config_yaml") or "") or {})
    except yaml.YAMLError:
        imported = {}
    rec = {k: imported[k] for k in ("column_names", "tacho_column", "pulses_per_rev", "tacho_threshold",
                                    "max_pulse_jump") if isinstance(imported, dict) and imported.get(k) is not None}
    if "column_names" in rec:
        rec["column_names"] = [str(c) for c in rec["column_names"]]
    if "tacho_column" in rec:
        rec["tacho_column"] = str(rec["tacho_column"])
    if isinstance(imported, dict) and imported.get("dataset") and bool(store.attrs.get("fs_hz_known", 1)):
        rec["fs_hz"] = float(store.fs_hz)  # a published data set's rate: its files store none
    speeds = None
    try:
        hz = store.meta("speed_rpm").astype(float)[np.asarray(train_idx, dtype=np.int64)] / 60.0
        if hz.size and np.isfinite(hz).all() and (hz > 0).all():
            speeds = sorted({round(float(v), 6) for v in hz})
    except KeyError:
        pass
    return {"recording": rec, "training_speeds_hz": speeds}


def training_recordings_sha256(store: SignalStore, train_idx: np.ndarray) -> list[str]:
    """SHA-256 of every recording with a segment in ``train_idx``, from the store's import record
    (``config_yaml``'s ``file_sha256``, keyed by path; segments name their file in ``source``);
    empty for simulated stores and stores imported before the hashes were recorded."""
    import yaml

    try:
        recorded = (yaml.safe_load(store.attrs.get("config_yaml") or "") or {}).get("file_sha256") or {}
    except yaml.YAMLError:
        return []
    by_name = {pathlib.Path(str(k)).name: str(v) for k, v in recorded.items()}
    if not by_name or len(train_idx) == 0:
        return []
    sources = set(store.meta("source")[np.asarray(train_idx)].tolist())
    return sorted({by_name[s] for s in sources if s in by_name})


def inference_metadata(store: SignalStore, *, task: str, class_names, channels, channel_idx, settings, selection,
                       scaler, protocol: str, n_per: int = 13, output_mode: str = "classification",
                       class_codes: list | None = None) -> dict[str, Any]:
    """Everything inference needs, stored in the checkpoint of every model (ANFIS and the
    scikit-learn baselines alike): one place, so a new key reaches all four models.

    Only plain values (str, int, float, bool, None, lists, dicts): checkpoints load with
    ``torch.load(weights_only=True)``.

    Parameters
    ----------
    store : SignalStore
        The training store (its channels, rate, window length).
    task : str
        The task's name.
    class_names, channels, channel_idx
        The task's classes; the candidate channels, by name and by store index (the checkpoint
        keeps those the selected features read).
    settings : IndicatorSettings
        The indicators' variants.
    selection, scaler
        The Fisher selection and the fitted scaler.
    protocol : str
        The split protocol used.
    n_per : int
        Candidates per channel (13 paper, 8 gear, 21 all).
    output_mode : str
        ANFIS's output mode (``classification`` for the other models).
    class_codes : list, optional
        Codes per class for ``output_mode=regression``.

    Returns
    -------
    dict
    """
    # (channel, feature) pairs; n_per = candidates per channel (13 paper, 8 gear, 21 all)
    pairs = [(int(i // n_per), int(i % n_per)) for i in selection.indices]
    # only the channels the selected features read: predict then needs no other column (the
    # candidates' other channels, e.g. a twin's pinion signal, need not exist on the real machine)
    used = sorted({c for c, _ in pairs})
    mask = [[used.index(c), j] for c, j in pairs]
    channels, channel_idx = [list(channels)[u] for u in used], [list(channel_idx)[u] for u in used]
    return {
        "task": task,
        "class_names": list(class_names),
        "feature_names": selection.labels,
        "channels": list(channels),
        "channel_indices": [int(i) for i in channel_idx],
        "store_channels": list(store.channel_names),
        "indicator_settings": settings.to_dict(),
        "mask": mask,
        "feature_mean": scaler.center_.tolist(),
        "feature_scale": scaler.scale_.tolist(),
        "scaling": scaler.state_dict(),
        "fs_hz": float(store.fs_hz),
        "fs_hz_known": bool(store.attrs.get("fs_hz_known", True)),  # False: placeholder rate
        "segment_samples": int(store.segment_samples),
        "output_mode": output_mode,
        "class_codes": None if class_codes is None else list(class_codes),
        "protocol": protocol,
    }

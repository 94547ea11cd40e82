"""Data side of an experiment: the store, the task's labels, the split and the selected features.

Order of operations (nothing sees the test split before the model is fitted):

1. the signal store named by ``data.path`` (generated or imported first if missing, never
   replaced by something else silently);
2. the task's label view (detection merges every fault class into "faulty");
3. a split grouped by run / recording block (``data.protocol``), saved as ``split.json``;
4. the features of ``features.set`` per segment and channel (batched torch path): the 13
   indicators (``paper``), the 8 TSA gear metrics (``gear``) or both (``all``);
5. the Fisher ranking on the **training** split only, saved as ``fisher_ranking.csv``, and the
   top ``features.k`` (or ``features.names``);
6. scaling (``features.scaling``: standard, robust, quantile or log) fitted on the training split.
"""

from __future__ import annotations

import json
import logging
import pathlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from gearnet.features.standardize import training_feature_stats
from gearnet.store import SignalStore
from gearnet.training.splits import GROUP_FIELD, Split, make_split, split_groups, validation_split
from gearnet.training.tasks import task_labels

log = logging.getLogger("gearnet.train")


@dataclass
class PreparedData:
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
    groups_train: np.ndarray | None = None  # group of every training segment (inner CV): unit_id under protocol=unit, else run_id


def ensure_store(cfg: DictConfig) -> pathlib.Path:
    """Path of the store for ``cfg.data``, generating/importing it first when it is missing."""
    kind = cfg.data.get("kind", "simulated")
    if kind == "simulated":
        path = pathlib.Path(cfg.data.path)
        if path.exists():
            _check_simulated_store_matches(cfg, path, named=_path_named(cfg))
            return path
        command = f"gearnet simulate --out {path}" + "".join(f" {o}" for o in _data_overrides(cfg))
        if not cfg.data.get("generate_if_missing", True):
            raise FileNotFoundError(f"data.path {path} does not exist; generate it with:\n  {command}")
        from gearnet.physics.dataset.generator import generate_from_config

        log.info("data.path %s does not exist: generating it", path)
        print(f"[gearnet] {path} does not exist: generating the simulated dataset (same as `{command}`)")
        from gearnet.utils.interrupts import exit_on_termination

        with exit_on_termination():  # SIGTERM: the partial file is removed, workers stopped
            generate_from_config(cfg, path, progress=True)
        return path
    if kind == "spectraquest":
        from gearnet.io.spectraquest import ensure_store as sq_ensure

        return pathlib.Path(sq_ensure(cfg.data))
    if kind == "store":
        path = pathlib.Path(cfg.data.path)
        if not path.exists():
            raise FileNotFoundError(f"data.path {path} does not exist (data.kind=store never generates)")
        return path
    raise ValueError(f"data.kind {kind!r} is not supported; valid: ['simulated', 'spectraquest', 'store']")


# Generator settings that do not change the signals (same seed => bit-identical for any n_jobs).
_NOT_SIGNAL_SETTINGS = ("n_jobs", "batch_runs")


def _path_named(cfg: DictConfig) -> bool:
    """Whether ``data.path`` names a file (an override) rather than deriving it from ``data.name``."""
    raw = OmegaConf.to_container(cfg.data, resolve=False).get("path")
    return not (isinstance(raw, str) and "${data.name}" in raw)


def _check_simulated_store_matches(cfg: DictConfig, path: pathlib.Path, named: bool = False) -> None:
    """Refuse an existing simulated store made with other settings than ``cfg`` asks for.

    ``named``: the user named the file (``data.path=X``), so it is used as it is, with a warning;
    its own settings are recorded in the run folder (``store_config.yaml``, see prepare_data).
    Refused only when the path was derived from the config, i.e. the file was about to be generated.
    """
    import yaml

    from gearnet.physics.dataset.generator import GeneratorConfig

    data = OmegaConf.to_container(cfg.data, resolve=True)
    physics = OmegaConf.to_container(cfg.physics, resolve=True)
    wanted = yaml.safe_load(yaml.safe_dump(GeneratorConfig.from_config(data, physics, cfg.seed).resolved()))
    attrs = SignalStore(path, verify=False).attrs  # attributes only; prepare_data verifies
    stored = (yaml.safe_load(attrs.get("config_yaml", "")) or {}).get("generator")
    if stored is None and named:
        return
    if stored is None:
        raise ValueError(f"data.path {path} holds no generator settings (config_yaml); it was not "
                         "written by gearnet simulate: use data=store data.path=... to train on it as is")
    differ = sorted(k for k in set(wanted) | set(stored)
                    if k not in _NOT_SIGNAL_SETTINGS and wanted.get(k) != stored.get(k))
    if differ:
        details = "; ".join(f"{k}: file {stored.get(k)!r}, config {wanted.get(k)!r}" for k in differ[:6])
        if named:
            log.warning("data.path %s was generated with other settings (%s): training on it as it is; "
                        "its settings are in store_config.yaml", path, details)
            print(f"[gearnet] data.path {path} was generated with other settings than this run's config "
                  f"({details}); training on it as it is (its settings: store_config.yaml in the run folder)")
            return
        raise ValueError(
            f"data.path {path} was generated with other settings than this run asks for ({details}); "
            f"choose another file (e.g. data.name=...), regenerate it with `gearnet simulate --overwrite "
            f"--out {path} ...`, or train on it as is with data=store data.path={path}"
        )


def _data_overrides(cfg: DictConfig) -> list[str]:
    try:
        from hydra.core.hydra_config import HydraConfig

        return [o for o in HydraConfig.get().overrides.task if o.startswith(("data.", "data=", "physics.", "physics=", "seed="))]
    except Exception:
        return []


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


def prepare_data(cfg: DictConfig, out: pathlib.Path, seed: int | None = None) -> PreparedData:
    """Store -> labels -> split -> indicators -> Fisher selection -> scaling, for one repeat.

    ``seed`` draws the split and the validation carve-out (default ``cfg.seed``); the outer
    repeats of :mod:`gearnet.training.experiment` pass ``cfg.seed + repeat``.  ``split.json``
    and ``fisher_ranking.csv`` are written into ``out``.
    """
    from gearnet.features import (
        IndicatorSettings,
        compute_split_features,
        plot_ranking,
        rank_features,
        select_features,
    )
    from gearnet.features.selection import resolve_channels

    seed = int(cfg.seed) if seed is None else int(seed)
    out.mkdir(parents=True, exist_ok=True)
    store_path = ensure_store(cfg)
    store = SignalStore(store_path)
    if store.attrs.get("config_yaml"):  # what the data really is (issue 13: a named store is used as is)
        (out / "store_config.yaml").write_text(store.attrs["config_yaml"])
    y_all, class_names = task_labels(
        cfg.task.name, store.class_names, store.labels,
        healthy_class=cfg.task.get("healthy_class"),
        expected_classes=cfg.task.get("expected_classes"),
        source=str(store_path),
    )
    feat_cfg = cfg.features
    variants = OmegaConf.to_container(feat_cfg.get("variants"), resolve=True) if feat_cfg.get("variants") else {}
    settings = IndicatorSettings.from_mapping(variants)
    channel_idx = resolve_channels(
        OmegaConf.to_container(feat_cfg.channels) if OmegaConf.is_list(feat_cfg.get("channels")) else feat_cfg.get("channels"),
        store.channel_names,
    )
    channels = [store.channel_names[i] for i in channel_idx]
    from gearnet.features import feature_sets

    feature_set, gear, angle_ref = feature_sets.from_config(feat_cfg, store, cfg.data.get("shaft_hz"))
    set_names = feature_sets.feature_names(feature_set)
    n_per = len(set_names)
    n_candidates = len(channels) * n_per
    k = feat_cfg.get("k")
    if feat_cfg.get("names") is None and (k is None or not 1 <= int(k) <= n_candidates):
        raise ValueError(
            f"features.k={k!r} is out of range: {len(channels)} channel(s) x {n_per} features "
            f"(features.set={feature_set}) give {n_candidates} candidates, so k must be in [1, {n_candidates}]"
        )

    # Indicators of every segment (each segment's own window only; nothing is fitted here).
    # Invalid (NaN/inf) segments are found before splitting, so both sides see the same policy.
    F_all, kept = compute_split_features(
        store, None, settings, batch_size=int(feat_cfg.get("batch_size", 256)),
        on_invalid=feat_cfg.get("on_invalid", "raise"),
        cache=bool(feat_cfg.get("cache", True)), return_kept=True,
        feature_set=feature_set, gear=gear,
        shaft_hz=None if angle_ref is None or angle_ref.pulses is not None else angle_ref.shaft_hz,
        pulses=None if angle_ref is None else angle_ref.pulses,
        pulses_per_rev=1 if angle_ref is None else angle_ref.pulses_per_rev,
    )
    F_all = F_all[:, channel_idx, :]
    n_dropped = len(store) - kept.size
    y_valid = y_all[kept]
    runs = store.run_ids[kept]

    protocol = cfg.data.get("protocol", "stratified")
    loads = _loads(store)
    units = _units(store)
    units = None if units is None else units[kept]
    split_local = make_split(
        protocol, y_valid, runs, None if loads is None else loads[kept],
        test_fraction=float(cfg.data.get("test_fraction", 0.2)), seed=seed,
        test_loads=OmegaConf.to_container(cfg.data.test_loads) if cfg.data.get("test_loads") else None,
        load_threshold=cfg.data.get("load_threshold"), units=units,
        strata=np.asarray(store.labels)[kept],  # the store's classes: a gear set per fault
    )
    groups = split_groups(protocol, runs, units)  # validation carve-out and tuning folds
    fit_local, val_local = validation_split(
        y_valid, groups, split_local.train, float(cfg.data.get("val_fraction", 0.0)), seed
    )
    split = Split(kept[split_local.train], kept[split_local.test], split_local.protocol)
    from gearnet.training.console import thin_test_split

    thin = thin_test_split(y_valid, runs, split_local.test, class_names)
    if thin:
        import sys

        print(thin, file=sys.stderr)
    split_json = {**split.as_dict(), "validation": kept[val_local].tolist(),
                  "group_field": GROUP_FIELD.get(protocol, "run_id"), "seed": seed,
                  "store": str(store_path)}
    if units is not None:
        split_json["units"] = {side: sorted({int(u) for u in units[getattr(split_local, side)]})
                               for side in ("train", "test")}
    (out / "split.json").write_text(json.dumps(split_json))

    # Fisher ranking and selection on the training split only.
    F_train = F_all[split_local.train]
    y_train = y_valid[split_local.train]
    ranking = rank_features(F_train, y_train, names=set_names, channels=channels,
                            criterion=feat_cfg.get("criterion", "pairwise"))
    ranking.to_csv(out / "fisher_ranking.csv")
    names = feat_cfg.get("names")
    selection = select_features(
        ranking, k=None if names is not None else int(k),
        names=OmegaConf.to_container(names) if OmegaConf.is_list(names) else names,
    )
    from gearnet.features.standardize import FeatureScaler

    scaler = FeatureScaler(str(feat_cfg.get("scaling", "standard"))).fit(selection.apply(F_train), selection.labels)
    X = {side: scaler.transform(selection.apply(F_all[idx])) for side, idx in
         (("train", split_local.train), ("fit", fit_local), ("val", val_local), ("test", split_local.test))}
    flat = selection.indices
    selected_names = selection.labels
    metadata = inference_metadata(
        cfg, store, class_names=class_names, channels=channels, channel_idx=channel_idx,
        settings=settings, selection=selection, scaler=scaler, protocol=split.protocol, n_per=n_per,
    )
    metadata.update(feature_sets.checkpoint_entries(feature_set, gear, angle_ref, kept[split_local.train]))
    metadata["feature_stats"] = training_feature_stats(X["train"])  # for predict's domain guard
    # content hashes of the recordings behind the training split: predict --labels warns when it
    # is given one of them (its score would not be a test score)
    metadata["training_sha256"] = training_recordings_sha256(store, kept[split_local.train])
    return PreparedData(
        store_path=store_path,
        class_names=class_names,
        split=split,
        fit_idx=kept[fit_local],
        val_idx=kept[val_local],
        X_train=X["train"], y_train=y_train,
        X_fit=X["fit"], y_fit=y_valid[fit_local],
        X_val=X["val"], y_val=y_valid[val_local],
        X_test=X["test"], y_test=y_valid[split_local.test],
        channels=channels,
        segment_samples=int(store.segment_samples),
        fs_hz=float(store.fs_hz),
        selected_names=selected_names,
        selected_j=[float(ranking.scores[i]) for i in flat],
        selected_jn=[float(ranking.jn_percent[i]) for i in flat],
        metadata=metadata,
        ranking_figure=plot_ranking(ranking),
        n_dropped=n_dropped,
        seed=seed,
        groups_train=groups[split_local.train],
    )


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


def inference_metadata(cfg: DictConfig, store: SignalStore, *, class_names, channels, channel_idx,
                       settings, selection, scaler, protocol: str, n_per: int = 13) -> dict[str, Any]:
    """Everything inference needs, stored in the checkpoint of every model (ANFIS and the
    scikit-learn baselines alike): one place, so a new key reaches all four models.

    Only plain values (str, int, float, bool, None, lists, dicts): checkpoints load with
    ``torch.load(weights_only=True)``.
    """
    # (channel, feature) pairs; n_per = candidates per channel (13 paper, 8 gear, 21 all)
    mask = [[int(i // n_per), int(i % n_per)] for i in selection.indices]
    return {
        "task": cfg.task.name,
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
        "output_mode": cfg.task.get("output_mode", "classification") if cfg.model.kind == "anfis" else "classification",
        "class_codes": (OmegaConf.to_container(cfg.task.class_codes) if cfg.task.get("class_codes") else None),
        "protocol": protocol,
    }

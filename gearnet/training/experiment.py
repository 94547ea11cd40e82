"""One experiment, end to end: data → split → indicators → Fisher selection → model → run directory.

:func:`run` is what ``train.py`` calls.  It turns the config into settings objects once
(:func:`prepare_settings`), prepares each repeat's data (which writes nothing), fits the model of
``model.kind`` through the registry :data:`RUNNERS` (one :class:`Runner` per kind instead of
``if kind ==`` chains) and writes every file of the run folder (``output_dir``), each through
:mod:`gearnet.utils.atomic`: ``config_resolved.yaml``, ``store_config.yaml``, ``split.json``,
``fisher_ranking.csv``, ``metrics.json``, ``confusion_matrix.csv`` / ``.png``, ``tensorboard/``
and ``checkpoints/best.ckpt`` holding everything inference needs.  What it prints goes through
:mod:`gearnet.training.console`.
"""

from __future__ import annotations

import json
import logging
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from gearnet.training.config_checks import check_config
from gearnet.training.console import emit
from gearnet.training.data import PreparedData, prepare_data
from gearnet.training.fit_result import FitResult
from gearnet.training.prepare import PrepareSettings

__all__ = ["Runner", "RUNNERS", "MODEL_KINDS", "prepare_settings", "run", "fit_model", "make_estimator",
           "repeat_record", "fit_sklearn", "evaluate", "write_repeat_files", "write_outputs"]

log = logging.getLogger("gearnet.train")


def _no_check(cfg: DictConfig) -> None:
    return None


def _check_anfis(cfg: DictConfig) -> None:
    mode = cfg.task.get("output_mode", "classification")
    if mode not in ("classification", "regression"):
        raise ValueError(f"task.output_mode {mode!r}; valid: ['classification', 'regression']")


def _fit_anfis(cfg: DictConfig, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    from gearnet.training import tuning
    from gearnet.training.anfis_runner import fit_anfis
    from gearnet.training.log_noise import quiet_lightning

    record = None
    if cfg.model.get("tune"):
        record = tuning.tune(cfg, tuning.anfis_estimator(cfg, data.seed), data.X_train, data.y_train,
                             data.groups_train, data.seed)
        cfg = tuning.with_params(cfg, record["best_params"])
    with quiet_lightning():  # Lightning's advert and two notices that are not the user's business
        return _with_tuning(fit_anfis(cfg, data, out, logger), record)


def _fit_sklearn(cfg: DictConfig, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    from gearnet.training import tuning

    record = None
    estimator = make_estimator(cfg, data.seed)
    if cfg.model.get("tune"):
        record = tuning.tune(cfg, estimator, data.X_train, data.y_train, data.groups_train, data.seed)
        estimator.set_params(**record["best_params"])
    return _with_tuning(fit_sklearn(estimator, data), record)


def _fit_signal(cfg: DictConfig, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    from gearnet.training.deep.runner import fit_signal
    from gearnet.training.log_noise import quiet_lightning

    with quiet_lightning():  # cnn_anfis, cnn: windows in, tuned inside (docs/deep.md)
        return fit_signal(cfg, data, out, logger)


def _with_tuning(result: FitResult, record: dict | None) -> FitResult:
    if record is not None:
        result.extra["best_params"] = record["best_params"]
        result.extra["tuning"] = {k: v for k, v in record.items() if k != "best_params"}
    return result


def _anfis_hparams(cfg: DictConfig) -> dict[str, Any]:
    return {"n_mfs": int(cfg.model.n_mfs), "rules": str(cfg.model.rules), "learning": str(cfg.model.learning),
            "epochs": int(cfg.trainer.max_epochs)}


def _signal_hparams(cfg: DictConfig) -> dict[str, Any]:
    return {"input": str(cfg.model.input), "lr": float(cfg.model.lr), "hybrid": bool(cfg.model.get("hybrid", False)),
            "epochs": int(cfg.trainer.max_epochs)}


@dataclass(frozen=True)
class Runner:
    """What the experiment needs of one model kind (``model.kind``).

    Parameters
    ----------
    kind : str
        The ``model.kind`` it runs.
    fit : callable
        ``fit(cfg, data, out, logger) -> FitResult``: tuned (``model.tune``) and fitted on one
        repeat's data, predictions on its test split.
    learns_features : bool
        The model learns its features from the windows (no Fisher selection is reported; the
        inputs are z-scored windows).
    class_weights : bool
        The model may take ``model.class_weight``.
    anfis_output : bool
        The model's checkpoint records ``task.output_mode`` (ANFIS); the others classify.
    check : callable
        ``check(cfg)``: the kind's own setting checks (raise ValueError naming the key).
    hparams : callable or None
        ``hparams(cfg) -> dict``: the kind's hyper-parameters for TensorBoard.
    """

    kind: str
    fit: Callable[[DictConfig, PreparedData, pathlib.Path, Any], FitResult]
    learns_features: bool = False
    class_weights: bool = True
    anfis_output: bool = False
    check: Callable[[DictConfig], None] = _no_check
    hparams: Callable[[DictConfig], dict] | None = field(default=None)


#: the model kinds, one runner each
RUNNERS: dict[str, Runner] = {r.kind: r for r in (
    Runner("anfis", _fit_anfis, class_weights=False, anfis_output=True, check=_check_anfis, hparams=_anfis_hparams),
    Runner("sklearn", _fit_sklearn),
    Runner("signal", _fit_signal, learns_features=True, class_weights=False, hparams=_signal_hparams),
)}
MODEL_KINDS = tuple(RUNNERS)


def _runner(cfg: DictConfig) -> Runner:
    kind = cfg.model.get("kind")
    if kind not in RUNNERS:
        raise ValueError(f"model.kind {kind!r} is not supported; valid: {list(MODEL_KINDS)}")
    return RUNNERS[kind]


def _data_overrides() -> list[str]:
    """The command line's data/physics/seed overrides of this Hydra run (none outside one)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return [o for o in HydraConfig.get().overrides.task
                if o.startswith(("data.", "data=", "physics.", "physics=", "seed="))]
    except Exception:
        return []


def prepare_settings(cfg: DictConfig) -> PrepareSettings:
    """The data side's settings of ``cfg``: the one conversion of the config tree (run calls it
    first; tests and scripts that prepare data themselves call it too).

    Parameters
    ----------
    cfg : DictConfig
        A composed ``train`` config.

    Returns
    -------
    PrepareSettings

    Raises
    ------
    ValueError
        A setting of the wrong type or out of range, naming the key.
    """
    from gearnet.config import plain

    raw_path = OmegaConf.to_container(cfg.data, resolve=False).get("path")
    named = not (isinstance(raw_path, str) and "${data.name}" in raw_path)
    return PrepareSettings.from_mapping(plain(cfg), path_named=named, overrides=_data_overrides())


def _check_model_config(cfg: DictConfig) -> Runner:
    runner = _runner(cfg)
    kind = runner.kind
    # model.name labels the run (metrics, reports): it must be a model option of that kind
    from gearnet.config import CONFIG_DIR

    options = {p.stem: OmegaConf.load(p).get("kind") for p in sorted((CONFIG_DIR / "model").glob("*.yaml"))}
    name = cfg.model.get("name")
    if options.get(name) != kind:
        valid = sorted(n for n, k in options.items() if k == kind)
        raise ValueError(f"model.name {name!r} is not a model option of kind {kind!r}; valid: {valid} "
                         f"(switch models with model=NAME, e.g. model=svm)")
    if not runner.class_weights and cfg.model.get("class_weight") is not None:
        raise ValueError(f"model.class_weight={cfg.model.class_weight!r}: {cfg.model.name} takes no class weights "
                         "(ANFIS's least-squares step is unweighted); svm and rf do")
    runner.check(cfg)
    return runner


def run(cfg: DictConfig, output_dir: str | pathlib.Path) -> dict:
    """Run the experiment described by ``cfg``; returns the metrics written to ``metrics.json``.

    With ``evaluation.repeats = R > 1`` the whole chain (split, Fisher ranking, scaling, tuning,
    model) runs R times on splits drawn with seeds ``seed + r``; repeat 0 writes the run
    directory's files (checkpoint included), repeat ``r > 0`` its ``split.json`` and
    ``fisher_ranking.csv`` under ``repeats/<r>/``.  ``metrics.json`` keeps repeat 0's fields at
    the top level, every repeat's test metrics under ``repeats`` and their ``summary``.
    """
    from gearnet.training.reports.intervals import summarise_repeats
    from gearnet.utils.atomic import write_text

    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config_resolved.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    check_config(cfg)  # types and ranges of the settings, naming the key
    _check_model_config(cfg)
    settings = prepare_settings(cfg)
    evaluation = cfg.get("evaluation") or {}
    n_repeats = int(evaluation.get("repeats", 1))
    if n_repeats < 1:
        raise ValueError(f"evaluation.repeats must be an integer >= 1, got {evaluation.get('repeats')!r}")
    torch.set_num_threads(int(cfg.trainer.get("num_threads", 1)))

    import pytorch_lightning as pl

    metrics: dict = {}
    repeats: list[dict] = []
    logger = None
    first: tuple[PreparedData, FitResult] | None = None
    for r in range(n_repeats):
        seed = int(cfg.seed) + r
        pl.seed_everything(seed, workers=True, verbose=False)
        rep_out = out if r == 0 else out / "repeats" / str(r)
        data = prepare_data(settings, seed=seed)  # validates task/data/features before any training
        write_repeat_files(data, rep_out)
        emit(data.warnings, err=True)
        if r == 0:
            logger = _make_logger(cfg, out)
        result = fit_model(cfg, data, rep_out, logger if r == 0 else None)
        rep_metrics = evaluate(cfg, data, result)
        repeats.append(repeat_record(r, data, rep_metrics))
        if r == 0:
            metrics, first = rep_metrics, (data, result)
        log.info("repeat %d/%d (seed %d): test accuracy %.4f", r + 1, n_repeats, seed,
                 rep_metrics["test"]["accuracy"])
    metrics["repeats"] = repeats
    metrics["summary"] = summarise_repeats(repeats, float(evaluation.get("ci_level", 0.95)))
    estimator = first[1].extra.get("estimator_object")
    if estimator is not None:  # the baselines' checkpoint: same inference metadata as ANFIS's
        from gearnet.models.persist import write_sklearn_checkpoint

        write_sklearn_checkpoint(out / "checkpoints" / "best.ckpt", estimator, first[0].metadata)
        metrics["best_checkpoint"] = "checkpoints/best.ckpt"
    write_outputs(cfg, first[0], first[1], metrics, out, logger)
    return metrics


def fit_model(cfg: DictConfig, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    """Fit the configured model on one repeat's data (through its :class:`Runner`), after tuning
    it on the training split when ``model.tune`` is true.

    Parameters
    ----------
    cfg : DictConfig
        The run's config (the runners still read their ``model`` / ``trainer`` groups).
    data : PreparedData
        One repeat's data.
    out : pathlib.Path
        The repeat's folder (checkpoints).
    logger : TensorBoardLogger or None
        Repeat 0's logger.

    Returns
    -------
    FitResult
    """
    return _runner(cfg).fit(cfg, data, out, logger)


def make_estimator(cfg: DictConfig, seed: int):
    """The scikit-learn estimator of ``cfg.model`` with this repeat's seed."""
    from hydra.utils import instantiate

    estimator = instantiate(cfg.model.estimator)
    params = estimator.get_params()
    if "random_state" in params:
        estimator.set_params(random_state=int(seed))
    class_weight = cfg.model.get("class_weight")
    if class_weight is not None:
        if "class_weight" not in params:
            raise ValueError(f"model.class_weight={class_weight!r}: model {cfg.model.name!r} "
                             f"({type(estimator).__name__}) takes no class weights; svm and rf do")
        estimator.set_params(class_weight=class_weight)
    return estimator


def repeat_record(r: int, data: PreparedData, metrics: dict) -> dict:
    """One entry of ``metrics["repeats"]``: the repeat's seed, a fingerprint of its test split (so
    reports pair models only on identical splits) and its test metrics."""
    import hashlib

    test = metrics["test"]
    record = {
        "repeat": r,
        "seed": int(data.seed),
        "test_split_sha1": hashlib.sha1(np.asarray(data.split.test, dtype=np.int64).tobytes()).hexdigest(),
        "n_test": int(data.y_test.shape[0]),
        "accuracy": test["accuracy"],
        "balanced_accuracy": test["balanced_accuracy"],
        "macro_f1": test["macro_f1"],
        "confusion_matrix": test["confusion_matrix"],
        "selected_features": [f["name"] for f in metrics["selected_features"]],
    }
    if "best_params" in metrics:
        record["best_params"] = metrics["best_params"]
    return record


def fit_sklearn(estimator, data: PreparedData) -> FitResult:
    """Fit a scikit-learn baseline on exactly the selected, scaled training features."""
    t0 = time.perf_counter()
    estimator.fit(data.X_train, data.y_train)
    train_time = time.perf_counter() - t0
    return FitResult(y_pred=np.asarray(estimator.predict(data.X_test)), train_time_s=train_time,
                     extra={"estimator": repr(estimator), "estimator_object": estimator})


def evaluate(cfg: DictConfig, data: PreparedData, result: FitResult) -> dict:
    """Test metrics (scikit-learn) and the run's summary as written to ``metrics.json``."""
    from sklearn.metrics import accuracy_score, balanced_accuracy_score, confusion_matrix, f1_score

    from gearnet.training.console import summarise_test

    labels = list(range(len(data.class_names)))
    cm = confusion_matrix(data.y_test, result.y_pred, labels=labels)
    baseline = summarise_test(cm, data.class_names)
    return {
        "task": cfg.task.name,
        "model": cfg.model.name,
        "data": cfg.data.get("name", cfg.data.get("kind")),
        "protocol": data.split.protocol,
        "store": str(data.store_path),
        "class_names": data.class_names,
        "channels": data.channels,
        "segment_samples": data.segment_samples,
        "fs_hz": data.fs_hz,
        "feature_set": data.metadata.get("feature_set", "paper"),
        # what located the shaft angle of the TSA (gear/all sets): tachometer, given, stored_speed,
        # spectrum_estimate; null for the paper set
        "speed_source": data.metadata.get("speed_source"),
        "selected_features": [] if _runner(cfg).learns_features else [  # signal models learn theirs
            {"name": n, "jn_percent": jn, "j": j} for n, jn, j in zip(data.selected_names, data.selected_jn, data.selected_j, strict=True)
        ],
        "n_train": int(data.y_train.shape[0]),
        "n_test": int(data.y_test.shape[0]),
        "n_dropped_invalid": int(data.n_dropped),
        "test": {
            "accuracy": float(accuracy_score(data.y_test, result.y_pred)),
            "balanced_accuracy": float(balanced_accuracy_score(data.y_test, result.y_pred)),
            "macro_f1": float(f1_score(data.y_test, result.y_pred, labels=labels, average="macro", zero_division=0)),
            "majority_rate": float(np.bincount(data.y_test, minlength=len(labels)).max() / max(1, data.y_test.shape[0])),
            "majority_class": baseline["majority_class"],
            "chance_level": baseline["chance_level"],
            "recall": baseline["recall"],
            "confusion_matrix": cm.tolist(),
        },
        "train_time_s": float(result.train_time_s),
        "seed": int(cfg.seed),
        "repeat_seed": int(data.seed),
        "scaling": "input z-score" if _runner(cfg).learns_features else str(cfg.features.get("scaling", "standard")),
        "tuned": bool(cfg.model.get("tune", False)),
        "class_weight": cfg.model.get("class_weight"),
        **{k: v for k, v in result.extra.items() if k in ("best_checkpoint", "epochs_run", "val", "best_params", "tuning",
                                                          "input", "hybrid", "learned_features", "feature_naming")},
    }


def _make_logger(cfg: DictConfig, out: pathlib.Path):
    tb_cfg = cfg.get("logger", {}) or {}
    if not tb_cfg or "tensorboard" not in tb_cfg:
        return None
    from pytorch_lightning.loggers import TensorBoardLogger

    kwargs = OmegaConf.to_container(tb_cfg.tensorboard, resolve=True)
    kwargs["save_dir"] = str(out)
    return TensorBoardLogger(**kwargs)


def write_repeat_files(data: PreparedData, out: pathlib.Path) -> None:
    """Write one repeat's records into its folder, each atomically: ``store_config.yaml`` (what
    the data really is: a named store is used as it is), ``split.json`` and ``fisher_ranking.csv``.

    Parameters
    ----------
    data : PreparedData
        The repeat's data (:func:`gearnet.training.data.prepare_data`).
    out : pathlib.Path
        The run folder (repeat 0) or ``repeats/<r>/``.
    """
    from gearnet.utils.atomic import atomic_text, write_text

    out.mkdir(parents=True, exist_ok=True)
    if data.store_config_yaml:
        write_text(out / "store_config.yaml", data.store_config_yaml)
    write_text(out / "split.json", json.dumps(data.split_record))
    with atomic_text(out / "fisher_ranking.csv", overwrite=True, newline="") as fh:
        fh.write(data.ranking.csv_text())


def write_outputs(cfg, data: PreparedData, result: FitResult, metrics: dict, out: pathlib.Path, logger) -> None:
    """Write the run folder's results (``confusion_matrix.csv`` / ``.png``, ``metrics.json``, each
    atomically; TensorBoard's figures and hyper-parameters) and print the test block.

    Parameters
    ----------
    cfg : DictConfig
        The run's config.
    data : PreparedData
        Repeat 0's data.
    result : FitResult
        Repeat 0's fit.
    metrics : dict
        What :func:`run` returns.
    out : pathlib.Path
        The run folder.
    logger : TensorBoardLogger or None
    """
    import matplotlib.pyplot as plt

    from gearnet.training.plots import plot_confusion
    from gearnet.utils.atomic import save_figure, write_text

    runner = _runner(cfg)
    cm = np.asarray(metrics["test"]["confusion_matrix"])
    header = ",".join(["true\\pred"] + data.class_names)
    rows = [",".join([name] + [str(v) for v in row]) for name, row in zip(data.class_names, cm, strict=True)]
    write_text(out / "confusion_matrix.csv", "\n".join([header, *rows]) + "\n")
    fig_cm = plot_confusion(cm, data.class_names, title=f"{cfg.model.name} · {cfg.task.name} (test)")
    save_figure(fig_cm, out / "confusion_matrix.png")
    write_text(out / "metrics.json", json.dumps(metrics, indent=2))  # the run folder's own file

    if logger is not None:
        writer = logger.experiment
        writer.add_figure("test/confusion_matrix", fig_cm, global_step=0)
        if data.ranking_figure is not None and not runner.learns_features:
            writer.add_figure("features/fisher_ranking", data.ranking_figure, global_step=0)
        writer.add_scalar("test/acc", metrics["test"]["accuracy"], 0)
        writer.add_scalar("test/f1", metrics["test"]["macro_f1"], 0)
        if metrics["selected_features"]:  # the signal models select none
            writer.add_text("features/selected", ", ".join(
                f"{f['name']} ({f['jn_percent']:.2f} %)" for f in metrics["selected_features"]))
        hparams = {
            "task": cfg.task.name,
            "model": cfg.model.name,
            "k": len(metrics.get("learned_features") or []) if runner.learns_features else len(data.selected_names),
            "criterion": str(cfg.features.get("criterion", "pairwise")),
            "protocol": data.split.protocol,
            "seed": int(cfg.seed),
        }
        if runner.hparams is not None:
            hparams.update(runner.hparams(cfg))
        logger.log_hyperparams(hparams, {"hp/test_acc": metrics["test"]["accuracy"],
                                         "hp/test_f1": metrics["test"]["macro_f1"]})
        logger.finalize("success")
    plt.close("all")
    log.info("test accuracy %.4f, macro-F1 %.4f; run directory %s",
             metrics["test"]["accuracy"], metrics["test"]["macro_f1"], out)
    from gearnet.training.console import result_block

    title = f"{cfg.task.name}/{cfg.model.name}, features {_shown_features(cfg, data, metrics)} -> {out}"
    emit(result_block(title, metrics["test"], data.class_names, cm))
    summary = metrics.get("summary") or {}
    tag = f"ci{round(summary.get('ci_level', 0.95) * 100):d}"
    if summary.get(f"accuracy_{tag}"):
        lo, hi = summary[f"accuracy_{tag}"]
        emit(f"[gearnet] {summary['repeats']} repeats: accuracy {summary['accuracy_mean']:.4f} "
             f"({tag[2:]} % CI {lo:.4f}..{hi:.4f}), balanced accuracy {summary['balanced_accuracy_mean']:.4f}, "
             f"macro-F1 {summary['macro_f1_mean']:.4f}")


def _shown_features(cfg, data: PreparedData, metrics: dict) -> list[str]:
    """The features the model saw: the Fisher selection, or what the learned features track."""
    if not _runner(cfg).learns_features:
        return list(data.selected_names)
    return [f"{e['feature']} ~ {e['tracks']}" for e in metrics.get("learned_features") or []] or [
        f"learned from model.input={cfg.model.input}"]

"""One experiment, end to end: data → split → indicators → Fisher selection → model → run directory.

:func:`run` is what ``train.py`` calls: the one function of ``training`` that reads the
config tree.  It turns the config into settings objects once (:func:`experiment_settings`:
:class:`~gearnet.training.runners.ExperimentSettings`, every group validated) and hands them to
:func:`run_experiment`, which prepares each repeat's data (which writes nothing), fits the model
of ``model.kind`` through the registry :data:`~gearnet.training.runners.RUNNERS` (one
:class:`~gearnet.training.runners.Runner` per kind instead of ``if kind ==`` chains) and writes
every file of the run folder (``output_dir``), each through
:mod:`gearnet.utils.atomic`: ``config_resolved.yaml``, ``store_config.yaml``, ``split.json``,
``fisher_ranking.csv``, ``metrics.json``, ``confusion_matrix.csv`` / ``.png``, ``tensorboard/``
and ``checkpoints/best.ckpt`` holding everything inference needs.  What it prints goes through
:mod:`gearnet.training.console`.
"""

from __future__ import annotations

import json
import logging
import pathlib
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from gearnet.training.console import emit
from gearnet.training.data import PreparedData, prepare_data
from gearnet.training.model_settings import EvaluationSettings, FitResult, ModelSettings, TrainerSettings
from gearnet.training.prepare import PrepareSettings
from gearnet.training.runners import (
    MODEL_KINDS,
    RUNNERS,
    ExperimentSettings,
    Runner,
    fit_model,
    fit_sklearn,
    make_estimator,
    runner_of,
)

__all__ = ["ExperimentSettings", "Runner", "RUNNERS", "MODEL_KINDS", "prepare_settings", "experiment_settings",
           "run", "run_experiment", "fit_model", "make_estimator", "repeat_record", "fit_sklearn", "evaluate",
           "write_repeat_files", "write_outputs"]

log = logging.getLogger("gearnet.train")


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


def _model_options() -> dict[str, Any]:
    """The model options of ``configs/model``: name -> kind."""
    from gearnet.config import CONFIG_DIR

    return {p.stem: OmegaConf.load(p).get("kind") for p in sorted((CONFIG_DIR / "model").glob("*.yaml"))}


def experiment_settings(cfg: DictConfig) -> ExperimentSettings:
    """Every setting of ``cfg`` an experiment reads, validated once: the data side
    (:func:`prepare_settings`), the ``model``, ``trainer``, ``evaluation`` and ``logger`` groups.

    Parameters
    ----------
    cfg : DictConfig
        A composed ``train`` config.

    Returns
    -------
    ExperimentSettings

    Raises
    ------
    ValueError
        A setting of the wrong type or out of range, an unknown model kind or name, class weights
        for a model that takes none; the message names the key.
    """
    from gearnet.config import plain

    prepare = prepare_settings(cfg)
    trainer = TrainerSettings.from_mapping(plain(cfg.get("trainer")) or {})
    model = ModelSettings.from_mapping(plain(cfg.get("model")) or {}, options=_model_options())
    runner = runner_of(model)
    if not runner.class_weights and model.class_weight is not None:
        raise ValueError(f"model.class_weight={model.class_weight!r}: {model.name} takes no class weights "
                         "(ANFIS's least-squares step is unweighted); svm and rf do")
    logger = plain(cfg.get("logger")) or {}
    settings = ExperimentSettings(prepare=prepare, model=model, trainer=trainer,
                                  evaluation=EvaluationSettings.from_mapping(plain(cfg.get("evaluation"))),
                                  tensorboard=_tensorboard(logger))
    runner.check(settings)
    return settings


def _tensorboard(logger: dict[str, Any]) -> dict[str, Any] | None:
    tb = logger.get("tensorboard")
    return dict(tb) if isinstance(tb, dict) else None


def run(cfg: DictConfig, output_dir: str | pathlib.Path) -> dict:
    """Run the experiment described by ``cfg``; returns the metrics written to ``metrics.json``.

    Writes ``config_resolved.yaml``, turns ``cfg`` into :class:`ExperimentSettings` (every check
    before any data is touched) and hands them to :func:`run_experiment`; ``task=novelty`` goes to
    :func:`gearnet.training.monitor.novelty.run_novelty` with its plain settings instead.

    Parameters
    ----------
    cfg : DictConfig
        A composed ``train`` config (``train.py``'s).
    output_dir : str or pathlib.Path
        The run folder.

    Returns
    -------
    dict
        The metrics (:func:`run_experiment`).

    Raises
    ------
    ValueError
        A setting of the wrong type or out of range, naming the key; data the run cannot use.
    """
    from gearnet.utils.atomic import write_text

    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config_resolved.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    if cfg.get("task") is not None and cfg.task.get("name") == "novelty":  # one-class: no classifier
        from gearnet.config import plain
        from gearnet.training.monitor.novelty import NoveltySettings, run_novelty

        novelty = NoveltySettings.from_mapping(plain(cfg.task).get("novelty"))  # checked before any data
        trainer = TrainerSettings.from_mapping(plain(cfg.get("trainer")) or {})
        return run_novelty(prepare_settings(cfg), novelty, out, num_threads=trainer.num_threads)
    if cfg.get("task") is not None and cfg.task.get("name") == "monitor":  # each unit against its baseline
        from gearnet.config import plain
        from gearnet.training.monitor.histories import MonitorSettings, run_monitor
        from gearnet.training.prepare.store import open_store

        monitor = MonitorSettings.from_mapping(plain(cfg.task).get("monitor"))  # checked before any data
        prep = prepare_settings(cfg)
        if prep.data.kind != "histories":
            raise ValueError(f"task=monitor needs data=histories (a store of degradation histories), got "
                             f"data.kind={prep.data.kind!r}")
        trainer = TrainerSettings.from_mapping(plain(cfg.get("trainer")) or {})
        torch.set_num_threads(trainer.num_threads)
        return run_monitor(open_store(prep.data), monitor, float(prep.data.group.get("test_fraction", 0.5)),
                           int(cfg.seed), out)
    return run_experiment(experiment_settings(cfg), out)


def run_experiment(settings: ExperimentSettings, output_dir: str | pathlib.Path) -> dict:
    """Run one experiment from its settings and write its run folder (but ``config_resolved.yaml``).

    With ``evaluation.repeats = R > 1`` the whole chain (split, Fisher ranking, scaling, tuning,
    model) runs R times on splits drawn with seeds ``seed + r``; repeat 0 writes the run
    directory's files (checkpoint included), repeat ``r > 0`` its ``split.json`` and
    ``fisher_ranking.csv`` under ``repeats/<r>/``.  ``metrics.json`` keeps repeat 0's fields at
    the top level, every repeat's test metrics under ``repeats`` and their ``summary``.

    Parameters
    ----------
    settings : ExperimentSettings
        The validated settings (:func:`experiment_settings`).
    output_dir : str or pathlib.Path
        The run folder.

    Returns
    -------
    dict
        The metrics written to ``metrics.json``.

    Raises
    ------
    ValueError
        Data the run cannot use (too few classes for the split, ``features.k`` beyond the
        candidates, ...), naming the key.
    """
    from gearnet.training.reports.intervals import summarise_repeats

    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_repeats = settings.evaluation.repeats
    torch.set_num_threads(settings.trainer.num_threads)

    import pytorch_lightning as pl

    metrics: dict = {}
    repeats: list[dict] = []
    logger = None
    first: tuple[PreparedData, FitResult] | None = None
    for r in range(n_repeats):
        seed = settings.seed + r
        pl.seed_everything(seed, workers=True, verbose=False)
        rep_out = out if r == 0 else out / "repeats" / str(r)
        data = prepare_data(settings.prepare, seed=seed)  # validates task/data/features before any training
        write_repeat_files(data, rep_out)
        emit(data.warnings, err=True)
        if r == 0:
            logger = _make_logger(settings.tensorboard, out)
        result = fit_model(settings, data, rep_out, logger if r == 0 else None)
        rep_metrics = evaluate(settings, data, result)
        repeats.append(repeat_record(r, data, rep_metrics))
        if r == 0:
            metrics, first = rep_metrics, (data, result)
        log.info("repeat %d/%d (seed %d): test accuracy %.4f", r + 1, n_repeats, seed,
                 rep_metrics["test"]["accuracy"])
    metrics["repeats"] = repeats
    metrics["summary"] = summarise_repeats(repeats, settings.evaluation.ci_level)
    estimator = first[1].extra.get("estimator_object")
    if estimator is not None:  # the baselines' checkpoint: same inference metadata as ANFIS's
        from gearnet.models.persist import write_sklearn_checkpoint

        write_sklearn_checkpoint(out / "checkpoints" / "best.ckpt", estimator, first[0].metadata)
        metrics["best_checkpoint"] = "checkpoints/best.ckpt"
    write_outputs(settings, first[0], first[1], metrics, out, logger)
    return metrics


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
    if "consequents" in metrics:  # ANFIS: the conditioning of this repeat's least-squares fit
        record["consequents"] = metrics["consequents"]
    if metrics.get("redundancy"):
        record["max_abs_r_selected"] = metrics["redundancy"]["max_abs_r_selected"]
    return record


def evaluate(settings: ExperimentSettings, data: PreparedData, result: FitResult) -> dict:
    """Test metrics (scikit-learn) and the run's summary as written to ``metrics.json``.

    Parameters
    ----------
    settings : ExperimentSettings
        The run's settings.
    data : PreparedData
        The repeat's data.
    result : FitResult
        The repeat's fit.

    Returns
    -------
    dict
        One repeat's metrics (the top level of ``metrics.json`` for repeat 0).
    """
    from sklearn.metrics import accuracy_score, balanced_accuracy_score, confusion_matrix, f1_score

    from gearnet.training.console import summarise_test

    labels = list(range(len(data.class_names)))
    cm = confusion_matrix(data.y_test, result.y_pred, labels=labels)
    baseline = summarise_test(cm, data.class_names)
    prep, model = settings.prepare, settings.model
    learns = runner_of(model).learns_features
    return {
        "task": prep.task.name,
        "model": model.name,
        "data": prep.data.group.get("name", prep.data.group.get("kind")),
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
        "selected_features": [] if learns else [  # signal models learn theirs
            {"name": n, "jn_percent": jn, "j": j}
            for n, jn, j in zip(data.selected_names, data.selected_jn, data.selected_j, strict=True)
        ],
        # features.redundancy, its bound, the largest |Pearson r| between two selected features on
        # the training split and the candidates skipped as redundant (fisher_ranking.csv says why)
        "redundancy": None if learns else {
            "method": prep.features.redundancy,
            "max_correlation": prep.features.max_correlation if prep.features.redundancy != "none" else None,
            "max_abs_r_selected": data.max_abs_correlation,
            "skipped": [] if data.selection is None else data.selection.to_dict()["skipped"],
        },
        "n_train": int(data.y_train.shape[0]),
        "n_test": int(data.y_test.shape[0]),
        "n_dropped_invalid": int(data.n_dropped),
        "test": {
            "accuracy": float(accuracy_score(data.y_test, result.y_pred)),
            "balanced_accuracy": float(balanced_accuracy_score(data.y_test, result.y_pred)),
            "macro_f1": float(f1_score(data.y_test, result.y_pred, labels=labels, average="macro",
                                       zero_division=0)),
            "majority_rate": float(np.bincount(data.y_test, minlength=len(labels)).max()
                                   / max(1, data.y_test.shape[0])),
            "majority_class": baseline["majority_class"],
            "chance_level": baseline["chance_level"],
            "recall": baseline["recall"],
            "confusion_matrix": cm.tolist(),
        },
        "train_time_s": float(result.train_time_s),
        "seed": prep.seed,
        "repeat_seed": int(data.seed),
        "scaling": "input z-score" if learns else prep.features.scaling,
        "tuned": model.tune,
        "class_weight": model.class_weight,
        **{k: v for k, v in result.extra.items() if k in _EXTRA_METRICS},
    }


#: the entries of ``FitResult.extra`` that go into ``metrics.json``
_EXTRA_METRICS = ("best_checkpoint", "epochs_run", "val", "best_params", "tuning", "input", "hybrid",
                  "learned_features", "feature_naming", "consequents", "epoch_s", "strategy")


def _make_logger(tensorboard: dict[str, Any] | None, out: pathlib.Path):
    if tensorboard is None:
        return None
    from pytorch_lightning.loggers import TensorBoardLogger

    kwargs = {**tensorboard, "save_dir": str(out)}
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
        fh.write(data.ranking.csv_text(data.selection))


def write_outputs(settings: ExperimentSettings, data: PreparedData, result: FitResult, metrics: dict,
                  out: pathlib.Path, logger) -> None:
    """Write the run folder's results (``confusion_matrix.csv`` / ``.png``, ``metrics.json``, each
    atomically; TensorBoard's figures and hyper-parameters) and print the test block.

    Parameters
    ----------
    settings : ExperimentSettings
        The run's settings.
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

    runner = runner_of(settings.model)
    task, name = settings.prepare.task.name, settings.model.name
    cm = np.asarray(metrics["test"]["confusion_matrix"])
    header = ",".join(["true\\pred"] + data.class_names)
    rows = [",".join([name] + [str(v) for v in row]) for name, row in zip(data.class_names, cm, strict=True)]
    write_text(out / "confusion_matrix.csv", "\n".join([header, *rows]) + "\n")
    fig_cm = plot_confusion(cm, data.class_names, title=f"{name} · {task} (test)")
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
            "task": task,
            "model": name,
            "k": len(metrics.get("learned_features") or []) if runner.learns_features else len(data.selected_names),
            "criterion": settings.prepare.features.criterion,
            "protocol": data.split.protocol,
            "seed": settings.seed,
        }
        if runner.hparams is not None:
            hparams.update(runner.hparams(settings))
        logger.log_hyperparams(hparams, {"hp/test_acc": metrics["test"]["accuracy"],
                                         "hp/test_f1": metrics["test"]["macro_f1"]})
        logger.finalize("success")
    plt.close("all")
    log.info("test accuracy %.4f, macro-F1 %.4f; run directory %s",
             metrics["test"]["accuracy"], metrics["test"]["macro_f1"], out)
    from gearnet.training.console import result_block

    title = f"{task}/{name}, features {_shown_features(settings.model, data, metrics)} -> {out}"
    emit(result_block(title, metrics["test"], data.class_names, cm))
    summary = metrics.get("summary") or {}
    tag = f"ci{round(summary.get('ci_level', 0.95) * 100):d}"
    if summary.get(f"accuracy_{tag}"):
        lo, hi = summary[f"accuracy_{tag}"]
        emit(f"[gearnet] {summary['repeats']} repeats: accuracy {summary['accuracy_mean']:.4f} "
             f"({tag[2:]} % CI {lo:.4f}..{hi:.4f}), balanced accuracy {summary['balanced_accuracy_mean']:.4f}, "
             f"macro-F1 {summary['macro_f1_mean']:.4f}")


def _shown_features(model: ModelSettings, data: PreparedData, metrics: dict) -> list[str]:
    """The features the model saw: the Fisher selection, or what the learned features track."""
    if not runner_of(model).learns_features:
        return list(data.selected_names)
    return [f"{e['feature']} ~ {e['tracks']}" for e in metrics.get("learned_features") or []] or [
        f"learned from model.input={model.params.input}"]

"""One experiment, end to end: data → split → indicators → Fisher selection → model → run directory.

:func:`run` is what ``train.py`` calls.  Everything a run produces goes into its own folder
(``output_dir``): ``config_resolved.yaml``, ``split.json``, ``fisher_ranking.csv``,
``metrics.json``, ``confusion_matrix.csv`` / ``.png``, ``tensorboard/`` and, for ANFIS,
``checkpoints/best.ckpt`` holding everything inference needs.
"""

from __future__ import annotations

import json
import logging
import pathlib
import time

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from gearnet.training.config_checks import check_config
from gearnet.training.data import PreparedData, prepare_data
from gearnet.training.fit_result import FitResult

log = logging.getLogger("gearnet.train")

MODEL_KINDS = ("anfis", "sklearn", "signal")


def _check_model_config(cfg: DictConfig) -> None:
    kind = cfg.model.get("kind")
    if kind not in MODEL_KINDS:
        raise ValueError(f"model.kind {kind!r} is not supported; valid: {list(MODEL_KINDS)}")
    # model.name labels the run (metrics, reports): it must be a model option of that kind
    from gearnet.config import CONFIG_DIR

    options = {p.stem: OmegaConf.load(p).get("kind") for p in sorted((CONFIG_DIR / "model").glob("*.yaml"))}
    name = cfg.model.get("name")
    if options.get(name) != kind:
        valid = sorted(n for n, k in options.items() if k == kind)
        raise ValueError(f"model.name {name!r} is not a model option of kind {kind!r}; valid: {valid} "
                         f"(switch models with model=NAME, e.g. model=svm)")
    if kind in ("anfis", "signal") and cfg.model.get("class_weight") is not None:
        raise ValueError(f"model.class_weight={cfg.model.class_weight!r}: {cfg.model.name} takes no class weights "
                         "(ANFIS's least-squares step is unweighted); svm and rf do")
    if kind == "anfis":
        mode = cfg.task.get("output_mode", "classification")
        if mode not in ("classification", "regression"):
            raise ValueError(f"task.output_mode {mode!r}; valid: ['classification', 'regression']")


def run(cfg: DictConfig, output_dir: str | pathlib.Path) -> dict:
    """Run the experiment described by ``cfg``; returns the metrics written to ``metrics.json``.

    With ``evaluation.repeats = R > 1`` the whole chain (split, Fisher ranking, scaling, tuning,
    model) runs R times on splits drawn with seeds ``seed + r``; repeat 0 writes the run
    directory's files (checkpoint included), repeat ``r > 0`` its ``split.json`` and
    ``fisher_ranking.csv`` under ``repeats/<r>/``.  ``metrics.json`` keeps repeat 0's fields at
    the top level, every repeat's test metrics under ``repeats`` and their ``summary``.
    """
    from gearnet.training.reports.intervals import summarise_repeats

    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config_resolved.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    check_config(cfg)  # types and ranges of the settings, naming the key
    _check_model_config(cfg)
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
        data = prepare_data(cfg, rep_out, seed=seed)  # validates task/data/features before any training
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
    """Fit the configured model on one repeat's data (ANFIS under Lightning, or scikit-learn),
    after tuning it on the training split when ``model.tune`` is true."""
    from gearnet.training import tuning

    record = None
    if cfg.model.kind == "signal":  # cnn_anfis, cnn: windows in, tuned inside (docs/deep.md)
        from gearnet.training.deep.runner import fit_signal
        from gearnet.training.log_noise import quiet_lightning

        with quiet_lightning():
            return fit_signal(cfg, data, out, logger)
    if cfg.model.kind == "anfis":
        from gearnet.training.anfis_runner import fit_anfis
        from gearnet.training.log_noise import quiet_lightning

        if cfg.model.get("tune"):
            record = tuning.tune(cfg, tuning.anfis_estimator(cfg, data.seed), data.X_train, data.y_train,
                                 data.groups_train, data.seed)
            cfg = tuning.with_params(cfg, record["best_params"])
        with quiet_lightning():  # Lightning's advert and two notices that are not the user's business
            result = fit_anfis(cfg, data, out, logger)
    else:
        estimator = make_estimator(cfg, data.seed)
        if cfg.model.get("tune"):
            record = tuning.tune(cfg, estimator, data.X_train, data.y_train, data.groups_train, data.seed)
            estimator.set_params(**record["best_params"])
        result = fit_sklearn(estimator, data)
    if record is not None:
        result.extra["best_params"] = record["best_params"]
        result.extra["tuning"] = {k: v for k, v in record.items() if k != "best_params"}
    return result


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
        "selected_features": [] if cfg.model.kind == "signal" else [  # signal models learn theirs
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
        "scaling": "input z-score" if cfg.model.kind == "signal" else str(cfg.features.get("scaling", "standard")),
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


def write_outputs(cfg, data: PreparedData, result: FitResult, metrics: dict, out: pathlib.Path, logger) -> None:
    import matplotlib.pyplot as plt

    from gearnet.training.plots import plot_confusion

    cm = np.asarray(metrics["test"]["confusion_matrix"])
    header = ",".join(["true\\pred"] + data.class_names)
    rows = [",".join([name] + [str(v) for v in row]) for name, row in zip(data.class_names, cm, strict=True)]
    (out / "confusion_matrix.csv").write_text("\n".join([header, *rows]) + "\n")
    fig_cm = plot_confusion(cm, data.class_names, title=f"{cfg.model.name} · {cfg.task.name} (test)")
    fig_cm.savefig(out / "confusion_matrix.png")
    from gearnet.utils.atomic import write_text

    write_text(out / "metrics.json", json.dumps(metrics, indent=2))  # the run folder's own file

    if logger is not None:
        writer = logger.experiment
        writer.add_figure("test/confusion_matrix", fig_cm, global_step=0)
        if data.ranking_figure is not None and cfg.model.kind != "signal":
            writer.add_figure("features/fisher_ranking", data.ranking_figure, global_step=0)
        writer.add_scalar("test/acc", metrics["test"]["accuracy"], 0)
        writer.add_scalar("test/f1", metrics["test"]["macro_f1"], 0)
        if metrics["selected_features"]:  # the signal models select none
            writer.add_text("features/selected", ", ".join(
                f"{f['name']} ({f['jn_percent']:.2f} %)" for f in metrics["selected_features"]))
        hparams = {
            "task": cfg.task.name,
            "model": cfg.model.name,
            "k": len(metrics.get("learned_features") or []) if cfg.model.kind == "signal" else len(data.selected_names),
            "criterion": str(cfg.features.get("criterion", "pairwise")),
            "protocol": data.split.protocol,
            "seed": int(cfg.seed),
        }
        if cfg.model.kind == "anfis":
            hparams.update({"n_mfs": int(cfg.model.n_mfs), "rules": str(cfg.model.rules),
                            "learning": str(cfg.model.learning), "epochs": int(cfg.trainer.max_epochs)})
        if cfg.model.kind == "signal":
            hparams.update({"input": str(cfg.model.input), "lr": float(cfg.model.lr),
                            "hybrid": bool(cfg.model.get("hybrid", False)), "epochs": int(cfg.trainer.max_epochs)})
        logger.log_hyperparams(hparams, {"hp/test_acc": metrics["test"]["accuracy"],
                                         "hp/test_f1": metrics["test"]["macro_f1"]})
        logger.finalize("success")
    plt.close("all")
    log.info("test accuracy %.4f, macro-F1 %.4f; run directory %s",
             metrics["test"]["accuracy"], metrics["test"]["macro_f1"], out)
    from gearnet.training.console import result_block

    title = f"{cfg.task.name}/{cfg.model.name}, features {_shown_features(cfg, data, metrics)} -> {out}"
    for line in result_block(title, metrics["test"], data.class_names, cm):
        print(line)
    summary = metrics.get("summary") or {}
    tag = f"ci{round(summary.get('ci_level', 0.95) * 100):d}"
    if summary.get(f"accuracy_{tag}"):
        lo, hi = summary[f"accuracy_{tag}"]
        print(f"[gearnet] {summary['repeats']} repeats: accuracy {summary['accuracy_mean']:.4f} "
              f"({tag[2:]} % CI {lo:.4f}..{hi:.4f}), balanced accuracy {summary['balanced_accuracy_mean']:.4f}, "
              f"macro-F1 {summary['macro_f1_mean']:.4f}")


def _shown_features(cfg, data: PreparedData, metrics: dict) -> list[str]:
    """The features the model saw: the Fisher selection, or what the learned features track."""
    if cfg.model.kind != "signal":
        return list(data.selected_names)
    return [f"{e['feature']} ~ {e['tracks']}" for e in metrics.get("learned_features") or []] or [
        f"learned from model.input={cfg.model.input}"]

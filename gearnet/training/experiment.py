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
from dataclasses import dataclass, field

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from gearnet.training.config_checks import check_config
from gearnet.training.data import PreparedData, prepare_data

log = logging.getLogger("gearnet.train")

MODEL_KINDS = ("anfis", "sklearn")


@dataclass
class FitResult:
    y_pred: np.ndarray
    train_time_s: float
    extra: dict = field(default_factory=dict)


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
    if kind == "anfis":
        mode = cfg.task.get("output_mode", "classification")
        if mode not in ("classification", "regression"):
            raise ValueError(f"task.output_mode {mode!r}; valid: ['classification', 'regression']")


def run(cfg: DictConfig, output_dir: str | pathlib.Path) -> dict:
    """Run the experiment described by ``cfg``; returns the metrics written to ``metrics.json``."""
    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config_resolved.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    check_config(cfg)  # types and ranges of the settings, naming the key
    _check_model_config(cfg)
    torch.set_num_threads(int(cfg.trainer.get("num_threads", 1)))

    import pytorch_lightning as pl

    pl.seed_everything(int(cfg.seed), workers=True, verbose=False)

    data = prepare_data(cfg, out)  # validates task/data/features before any training
    logger = _make_logger(cfg, out)

    if cfg.model.kind == "anfis":
        from gearnet.training.anfis_runner import fit_anfis
        from gearnet.training.log_noise import quiet_lightning

        with quiet_lightning():  # Lightning's advert and two notices that are not the user's business
            result = fit_anfis(cfg, data, out, logger)
    else:
        result = fit_sklearn(cfg, data)

    metrics = evaluate(cfg, data, result)
    write_outputs(cfg, data, result, metrics, out, logger)
    return metrics


def fit_sklearn(cfg: DictConfig, data: PreparedData) -> FitResult:
    """Fit a scikit-learn baseline on exactly the selected, standardised training features."""
    from hydra.utils import instantiate

    estimator = instantiate(cfg.model.estimator)
    t0 = time.perf_counter()
    estimator.fit(data.X_train, data.y_train)
    train_time = time.perf_counter() - t0
    return FitResult(y_pred=np.asarray(estimator.predict(data.X_test)), train_time_s=train_time,
                     extra={"estimator": repr(estimator)})


def evaluate(cfg: DictConfig, data: PreparedData, result: FitResult) -> dict:
    """Test metrics (scikit-learn) and the run's summary as written to ``metrics.json``."""
    from sklearn.metrics import accuracy_score, confusion_matrix, f1_score

    labels = list(range(len(data.class_names)))
    cm = confusion_matrix(data.y_test, result.y_pred, labels=labels)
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
        "selected_features": [
            {"name": n, "jn_percent": jn, "j": j} for n, jn, j in zip(data.selected_names, data.selected_jn, data.selected_j, strict=True)
        ],
        "n_train": int(data.y_train.shape[0]),
        "n_test": int(data.y_test.shape[0]),
        "n_dropped_invalid": int(data.n_dropped),
        "test": {
            "accuracy": float(accuracy_score(data.y_test, result.y_pred)),
            "macro_f1": float(f1_score(data.y_test, result.y_pred, labels=labels, average="macro", zero_division=0)),
            "confusion_matrix": cm.tolist(),
        },
        "train_time_s": float(result.train_time_s),
        "seed": int(cfg.seed),
        **{k: v for k, v in result.extra.items() if k in ("best_checkpoint", "epochs_run", "val")},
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
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2))
    tmp.replace(out / "metrics.json")

    if logger is not None:
        writer = logger.experiment
        writer.add_figure("test/confusion_matrix", fig_cm, global_step=0)
        if data.ranking_figure is not None:
            writer.add_figure("features/fisher_ranking", data.ranking_figure, global_step=0)
        writer.add_scalar("test/acc", metrics["test"]["accuracy"], 0)
        writer.add_scalar("test/f1", metrics["test"]["macro_f1"], 0)
        writer.add_text("features/selected", ", ".join(
            f"{f['name']} ({f['jn_percent']:.2f} %)" for f in metrics["selected_features"]))
        hparams = {
            "task": cfg.task.name,
            "model": cfg.model.name,
            "k": len(data.selected_names),
            "criterion": str(cfg.features.get("criterion", "pairwise")),
            "protocol": data.split.protocol,
            "seed": int(cfg.seed),
        }
        if cfg.model.kind == "anfis":
            hparams.update({"n_mfs": int(cfg.model.n_mfs), "rules": str(cfg.model.rules),
                            "learning": str(cfg.model.learning), "epochs": int(cfg.trainer.max_epochs)})
        logger.log_hyperparams(hparams, {"hp/test_acc": metrics["test"]["accuracy"],
                                         "hp/test_f1": metrics["test"]["macro_f1"]})
        logger.finalize("success")
    plt.close("all")
    log.info("test accuracy %.4f, macro-F1 %.4f; run directory %s",
             metrics["test"]["accuracy"], metrics["test"]["macro_f1"], out)
    print(f"[gearnet] {cfg.task.name}/{cfg.model.name}: test accuracy {metrics['test']['accuracy']:.4f}, "
          f"macro-F1 {metrics['test']['macro_f1']:.4f}, features {data.selected_names} -> {out}")

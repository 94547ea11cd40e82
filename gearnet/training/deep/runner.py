"""The signal models under Lightning for one experiment: ``model=cnn_anfis`` and ``model=cnn``.

:func:`fit_signal` is what :func:`gearnet.training.experiment.fit_model` calls for
``model.kind=signal``: model inputs of this repeat's split (:mod:`gearnet.training.deep.data`),
optional tuning (``model.tune=true``: the ``tune_grid`` searched by the same grouped inner
cross-validation of the training split as every other model, :func:`gearnet.training.tuning.inner_cv`,
scored by ``evaluation.tune_scoring``), the fit (mini-batch Adam, ``trainer.max_epochs`` epochs,
best epoch by the validation loss kept as ``checkpoints/best.ckpt``), the test on the best epoch,
then, with the best weights:

* the learned features named by their correlation with the known features of the training
  windows (``cnn_anfis``; :mod:`gearnet.models.deep.feature_naming`), written into the checkpoint
  (``feature_names``, ``learned_features``) and ``metrics.json``;
* the training range of the head's inputs (``feature_stats``) for predict's domain guard;
* TensorBoard: the MFs of the learned features before and after training, the rules, and for
  ``model.input=angle`` the map of where in the revolution each feature responds
  (``feature_angle_map.png`` in the run folder, :mod:`gearnet.training.deep.saliency`).
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
import time
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, TensorDataset

from gearnet.training.data import PreparedData
from gearnet.training.deep.data import SignalInputs, build_inputs
from gearnet.training.fit_result import FitResult

log = logging.getLogger("gearnet.train")

#: what a signal model's tune_grid may name -> where it goes
SIGNAL_TUNABLE = ("lr", "weight_decay", "batch_size", "n_features", "n_mfs", "rules", "n_rules", "hidden",
                  "dropout", "hybrid", "ridge")


def _loader(x: torch.Tensor, y: torch.Tensor, batch_size: int, shuffle: bool = False, seed: int = 0) -> DataLoader:
    gen = torch.Generator().manual_seed(int(seed)) if shuffle else None
    return DataLoader(TensorDataset(x, y), batch_size=max(1, int(batch_size)), shuffle=shuffle, generator=gen)


def net_config(cfg: DictConfig, n_classes: int, in_channels: int, length: int, seed: int) -> dict[str, Any]:
    m = cfg.model
    if m.name == "cnn":
        return {"in_channels": in_channels, "n_samples": length, "n_classes": n_classes,
                "hidden": int(m.get("hidden", 100)), "dropout": float(m.get("dropout", 0.0))}
    n_mfs = OmegaConf.to_container(m.n_mfs) if OmegaConf.is_list(m.get("n_mfs")) else int(m.get("n_mfs", 2))
    return {"in_channels": in_channels, "n_samples": length, "n_classes": n_classes,
            "n_features": int(m.n_features), "n_mfs": n_mfs, "rules": str(m.get("rules", "grid")),
            "n_rules": m.get("n_rules"), "random_state": int(seed)}


def build_module(cfg: DictConfig, inputs: SignalInputs, n_classes: int, seed: int, metadata: dict | None = None):
    from gearnet.models.deep.lightning_module import SignalModule

    m = cfg.model
    ridge = m.get("ridge")
    return SignalModule(m.name, net_config(cfg, n_classes, inputs.in_channels, inputs.length, seed),
                        lr=float(m.lr), weight_decay=float(m.get("weight_decay", 0.0)), hybrid=bool(m.get("hybrid", False)),
                        ridge=None if ridge is None else float(ridge), metadata=metadata)


def _trainer(cfg: DictConfig, logger=None, callbacks=(), out: pathlib.Path | None = None, quiet: bool = False):
    import pytorch_lightning as pl

    from gearnet.training.log_noise import progress_bar_enabled

    t = cfg.trainer
    return pl.Trainer(
        max_epochs=int(t.max_epochs), accelerator=t.get("accelerator", "cpu"), devices=t.get("devices", 1),
        deterministic=bool(t.get("deterministic", True)),
        enable_progress_bar=False if quiet else progress_bar_enabled(t.get("enable_progress_bar")),
        enable_model_summary=bool(t.get("enable_model_summary", False)) and not quiet,
        log_every_n_steps=int(t.get("log_every_n_steps", 1)), logger=logger if logger is not None else False,
        callbacks=list(callbacks), enable_checkpointing=bool(callbacks), default_root_dir=str(out) if out else None,
        num_sanity_val_steps=0,
    )


def train_once(cfg: DictConfig, x_fit, y_fit, n_classes: int, inputs: SignalInputs, seed: int):
    """A module fitted on ``(x_fit, y_fit)`` for ``trainer.max_epochs`` epochs, no validation
    (tuning's inner folds)."""
    import pytorch_lightning as pl

    pl.seed_everything(int(seed), workers=True, verbose=False)
    module = build_module(cfg, inputs, n_classes, seed)
    bs = int(cfg.model.batch_size)
    module.prepare(x_fit, y_fit, bs)
    _trainer(cfg, quiet=True).fit(module, train_dataloaders=_loader(x_fit, y_fit, bs, shuffle=True, seed=seed))
    return module


def tune_signal(cfg: DictConfig, inputs: SignalInputs, data: PreparedData, n_classes: int) -> dict:
    """Grid search of ``model.tune_grid`` by grouped inner CV on the training split only."""
    from sklearn.metrics import get_scorer

    from gearnet.training.tuning import _grid, inner_cv

    grids = _grid(cfg)
    unknown = sorted({k for g in grids for k in g} - set(SIGNAL_TUNABLE))
    if unknown:
        raise ValueError(f"model.tune_grid: {unknown} cannot be tuned for {cfg.model.name}; tunable: {sorted(SIGNAL_TUNABLE)}")
    from sklearn.model_selection import ParameterGrid

    candidates = list(ParameterGrid(grids))
    evaluation = cfg.get("evaluation") or {}
    scoring = str(evaluation.get("tune_scoring", "balanced_accuracy"))
    scorer = get_scorer(scoring)._score_func
    folds = inner_cv(data.y_train, data.groups_train, int(evaluation.get("tune_folds", 3)), data.seed)
    t0 = time.perf_counter()
    scores = []
    for params in candidates:
        c = OmegaConf.merge(cfg, {"model": params})
        fold_scores = []
        for fit_rows, val_rows in folds:
            module = train_once(c, inputs.x_train[fit_rows], inputs.y_train[fit_rows], n_classes, inputs, data.seed)
            pred = module.predict_classes(inputs.x_train[val_rows]).numpy()
            fold_scores.append(float(scorer(inputs.y_train[val_rows].numpy(), pred)))
        scores.append(float(np.mean(fold_scores)))
        log.info("tuning %s %s: inner %s %.4f", cfg.model.name, params, scoring, scores[-1])
    best = int(np.argmax(scores))
    record = {"best_params": {k: (v.item() if isinstance(v, np.generic) else v) for k, v in candidates[best].items()},
              "best_cv_score": scores[best], "scoring": scoring, "folds": len(folds), "candidates": len(candidates),
              "failed_candidates": 0, "tune_time_s": time.perf_counter() - t0}
    log.info("tuned %s: %s (inner CV %s %.4f over %d candidates x %d folds)", cfg.model.name, record["best_params"],
             scoring, record["best_cv_score"], record["candidates"], record["folds"])
    return record


def fit_signal(cfg: DictConfig, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    """Fit, test and finish the checkpoint of one repeat (see the module docstring)."""
    import pytorch_lightning as pl
    from pytorch_lightning.callbacks import ModelCheckpoint

    n_classes = len(data.class_names)
    inputs = build_inputs(cfg, data)
    record = None
    if cfg.model.get("tune"):
        record = tune_signal(cfg, inputs, data, n_classes)
        cfg = OmegaConf.merge(cfg, {"model": record["best_params"]})
    pl.seed_everything(int(data.seed), workers=True, verbose=False)
    module = build_module(cfg, inputs, n_classes, data.seed, metadata=inputs.metadata)
    bs = int(cfg.model.batch_size)
    module.prepare(inputs.x_fit, inputs.y_fit, bs)
    writer = _writer(logger)
    if writer is not None and cfg.model.name == "cnn_anfis":
        _log_mfs(writer, module, None, "before", 0)
    has_val = inputs.x_val.shape[0] > 0
    checkpoint = ModelCheckpoint(dirpath=str(out / "checkpoints"), filename="best", monitor="val/loss" if has_val else "train/loss",
                                 mode="min", save_top_k=1, save_last=False, auto_insert_metric_name=False)
    trainer = _trainer(cfg, logger, [checkpoint], out)
    t0 = time.perf_counter()
    trainer.fit(module, train_dataloaders=_loader(inputs.x_fit, inputs.y_fit, bs, shuffle=True, seed=data.seed),
                val_dataloaders=_loader(inputs.x_val, inputs.y_val, 256) if has_val else None)
    train_time = time.perf_counter() - t0
    best = checkpoint.best_model_path
    trainer.test(module, dataloaders=_loader(inputs.x_test, inputs.y_test, 256), ckpt_path=best or None, verbose=False)
    y_pred = module.predict_classes(inputs.x_test).numpy()
    extra: dict[str, Any] = {"best_checkpoint": str(pathlib.Path(best).relative_to(out)) if best else None,
                             "epochs_run": int(trainer.current_epoch), "input": inputs.kind,
                             "hybrid": bool(cfg.model.get("hybrid", False)) if cfg.model.name == "cnn_anfis" else None,
                             "train_windows_per_s": float(inputs.x_fit.shape[0] * max(1, trainer.current_epoch) / train_time)}
    finish = finish_model(cfg, module, inputs)
    extra.update(finish)
    if best:
        update_checkpoint(pathlib.Path(best), {k: finish[k] for k in ("feature_names", "learned_features", "feature_stats", "feature_naming")
                                               if k in finish})
    if writer is not None:
        _log_after(writer, cfg, module, inputs, finish, out, int(trainer.current_epoch))
    elif cfg.model.name == "cnn_anfis" and inputs.kind == "angle":
        _angle_map(cfg, module, inputs, finish, out)
    extra.pop("feature_stats", None)
    if record is not None:
        extra["best_params"] = record["best_params"]
        extra["tuning"] = {k: v for k, v in record.items() if k != "best_params"}
    return FitResult(y_pred=y_pred, train_time_s=train_time, extra=extra)


def finish_model(cfg: DictConfig, module, inputs: SignalInputs) -> dict[str, Any]:
    """Names of the learned features and the training range of the head's inputs, best weights."""
    from gearnet.features.standardize import training_feature_stats

    z = module.run_eval(inputs.x_train, "features").double().numpy()
    out: dict[str, Any] = {"feature_stats": training_feature_stats(z)}
    if cfg.model.name == "cnn_anfis":
        from gearnet.models.deep.feature_naming import (
            format_feature_names,
            name_features,
            short_names,
        )

        entries = name_features(z, inputs.candidates, inputs.candidate_names)
        out["learned_features"] = entries
        out["feature_names"] = short_names(entries)
        out["feature_naming"] = inputs.candidate_note
        from gearnet.training.console import emit

        emit(format_feature_names(entries, f" ({inputs.candidate_note}, training split)"))
    else:
        out["feature_names"] = [f"hidden {j + 1}" for j in range(z.shape[1])]
    return out


def update_checkpoint(path: pathlib.Path, entries: dict[str, Any]) -> None:
    """Add ``entries`` to ``checkpoint["gearnet"]`` of ``path`` (temporary file, then rename)."""
    # our own file, just written by Lightning: plain values and tensors only (weights_only holds)
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    ckpt["gearnet"].update(entries)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        torch.save(ckpt, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _writer(logger):
    try:
        from pytorch_lightning.loggers import TensorBoardLogger
    except ImportError:  # pragma: no cover
        return None
    return logger.experiment if isinstance(logger, TensorBoardLogger) else None


def _log_mfs(writer, module, names, tag: str, step: int) -> None:
    from gearnet.models.plots import plot_membership_functions

    fig = plot_membership_functions(module.net.head, feature_names=names,
                                    title=f"membership functions of the learned features {tag} training")
    writer.add_figure(f"cnn_anfis/membership_functions_{tag}", fig, step)


def _log_after(writer, cfg, module, inputs: SignalInputs, finish: dict, out: pathlib.Path, step: int) -> None:
    if cfg.model.name != "cnn_anfis":
        return
    from gearnet.models.deep.feature_naming import format_signal_rules

    _log_mfs(writer, module, finish["feature_names"], "after", step)
    text = format_signal_rules(module.checkpoint_payload() | {k: finish[k] for k in ("feature_names", "learned_features")})
    writer.add_text("cnn_anfis/rules", "```\n" + text + "\n```", step)
    writer.add_text("cnn_anfis/learned_features", json.dumps(finish["learned_features"], indent=1), step)
    if inputs.kind == "angle":
        fig = _angle_map(cfg, module, inputs, finish, out)
        writer.add_figure("cnn_anfis/feature_angle_map", fig, step)


def _angle_map(cfg, module, inputs: SignalInputs, finish: dict, out: pathlib.Path):
    from gearnet.training.deep.saliency import angle_occlusion, plot_angle_saliency
    from gearnet.utils.atomic import save_figure

    meta = inputs.metadata["input"]
    teeth, spr = int(meta["gear_settings"]["teeth"]), int(meta["samples_per_rev"])
    centres, sal, examples = angle_occlusion(module.net, inputs.x_train, inputs.y_train, spr, teeth)
    fig = plot_angle_saliency(centres, sal, examples, finish["feature_names"], inputs.metadata["class_names"],
                              teeth=teeth, samples_per_rev=spr)
    save_figure(fig, out / "feature_angle_map.png")
    return fig

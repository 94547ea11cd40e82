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

import contextlib
import dataclasses
import json
import logging
import os
import pathlib
import time
from typing import Any

import numpy as np
import pytorch_lightning as pl
import torch
from torch.utils.data import DataLoader, TensorDataset

from gearnet.training.data import PreparedData
from gearnet.training.deep.data import SignalInputs, build_inputs
from gearnet.training.model_settings import (
    EvaluationSettings,
    FitResult,
    ModelSettings,
    SignalSettings,
    TrainerSettings,
)
from gearnet.training.prepare import FeatureSettings

__all__ = ["SIGNAL_TUNABLE", "EpochTimer", "net_config", "build_module", "train_once", "tune_signal", "fit_signal",
           "finish_model", "update_checkpoint"]

log = logging.getLogger("gearnet.train")

#: what a signal model's tune_grid may name -> where it goes
SIGNAL_TUNABLE = ("lr", "weight_decay", "batch_size", "n_features", "n_mfs", "rules", "n_rules", "hidden",
                  "dropout", "hybrid", "ridge")


def _loader(x: torch.Tensor, y: torch.Tensor, batch_size: int, shuffle: bool = False,
            seed: int = 0) -> DataLoader:
    gen = torch.Generator().manual_seed(int(seed)) if shuffle else None
    return DataLoader(TensorDataset(x, y), batch_size=max(1, int(batch_size)), shuffle=shuffle, generator=gen)


def net_config(model: ModelSettings, n_classes: int, in_channels: int, length: int, seed: int) -> dict[str, Any]:
    """The network's arguments (:func:`gearnet.models.deep.cnn.build_network`) of ``model``.

    Parameters
    ----------
    model : ModelSettings
        ``model=cnn`` or ``model=cnn_anfis`` (its :class:`SignalSettings`).
    n_classes : int
        Classes of the task.
    in_channels : int
        Input channels.
    length : int
        Input length [samples].
    seed : int
        The repeat's seed (the ANFIS head's initialisation).

    Returns
    -------
    dict
    """
    m: SignalSettings = model.params
    if model.name == "cnn":
        return {"in_channels": in_channels, "n_samples": length, "n_classes": n_classes,
                "hidden": m.hidden, "dropout": m.dropout}
    n_mfs = m.n_mfs if isinstance(m.n_mfs, int) else list(m.n_mfs)
    return {"in_channels": in_channels, "n_samples": length, "n_classes": n_classes,
            "n_features": m.n_features, "n_mfs": n_mfs, "rules": m.rules,
            "n_rules": m.n_rules, "random_state": int(seed)}


def build_module(model: ModelSettings, inputs: SignalInputs, n_classes: int, seed: int,
                 metadata: dict | None = None):
    """The signal model's LightningModule.

    Parameters
    ----------
    model : ModelSettings
        ``model=cnn`` or ``model=cnn_anfis``.
    inputs : SignalInputs
        The repeat's inputs (their channels and length).
    n_classes : int
        Classes of the task.
    seed : int
        The repeat's seed.
    metadata : dict or None
        The checkpoint's inference metadata.

    Returns
    -------
    gearnet.models.deep.lightning_module.SignalModule
    """
    from gearnet.models.deep.lightning_module import SignalModule

    m: SignalSettings = model.params
    return SignalModule(model.name, net_config(model, n_classes, inputs.in_channels, inputs.length, seed),
                        lr=m.lr, weight_decay=m.weight_decay, hybrid=m.hybrid, ridge=m.ridge, metadata=metadata)


def _strategy(t: TrainerSettings):
    """Lightning's strategy of ``trainer.strategy``: ``ddp`` as DDP whose processes are started for
    the fit (``spawn``), so that the experiment around it (splits, repeats, the run folder) runs
    once, in this process; gloo on CPU, nccl on GPUs."""
    if t.strategy == "auto":
        return "auto"
    from pytorch_lightning.strategies import DDPStrategy

    return DDPStrategy(start_method="spawn", process_group_backend="gloo" if t.accelerator == "cpu" else None)


class EpochTimer(pl.Callback):
    """Logs each training epoch's wall time as ``time/epoch_s`` (in the fit's processes too:
    Lightning hands the last value back to this process as a callback metric)."""

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        """The epoch's start time."""
        self.t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        """Log the epoch's wall time [s]."""
        pl_module.log("time/epoch_s", time.perf_counter() - self.t0, on_epoch=True, on_step=False)


@contextlib.contextmanager
def _shared_tensors_by_file(on: bool):
    """Tensors handed to the fit's processes through shared-memory files instead of passed file
    descriptors (which fail to map in some containers: "unable to resize file"), for the block."""
    if not on:
        yield
        return
    import torch.multiprocessing as tmp

    before = tmp.get_sharing_strategy()
    tmp.set_sharing_strategy("file_system")
    try:
        yield
    finally:
        tmp.set_sharing_strategy(before)


def _trainer(t: TrainerSettings, logger=None, callbacks=(), out: pathlib.Path | None = None, quiet: bool = False):
    import pytorch_lightning as pl

    from gearnet.training.log_noise import progress_bar_enabled

    return pl.Trainer(
        max_epochs=t.max_epochs, accelerator=t.accelerator, devices=t.devices, strategy=_strategy(t),
        deterministic=t.deterministic,
        enable_progress_bar=False if quiet else progress_bar_enabled(t.enable_progress_bar),
        enable_model_summary=t.enable_model_summary and not quiet,
        log_every_n_steps=t.log_every_n_steps, logger=logger if logger is not None else False,
        callbacks=list(callbacks), enable_checkpointing=bool(callbacks), default_root_dir=str(out) if out else None,
        num_sanity_val_steps=0,
    )


def train_once(model: ModelSettings, trainer: TrainerSettings, x_fit, y_fit, n_classes: int,
               inputs: SignalInputs, seed: int):
    """A module fitted on ``(x_fit, y_fit)`` for ``trainer.max_epochs`` epochs, no validation
    (tuning's inner folds).

    Parameters
    ----------
    model : ModelSettings
        The candidate's settings.
    trainer : TrainerSettings
        Lightning's settings.
    x_fit, y_fit : torch.Tensor
        Inputs [n, C, L] and labels [n].
    n_classes : int
        Classes of the task.
    inputs : SignalInputs
        The repeat's inputs (their shape).
    seed : int
        The repeat's seed.

    Returns
    -------
    SignalModule
        The fitted module.
    """
    import pytorch_lightning as pl

    pl.seed_everything(int(seed), workers=True, verbose=False)
    module = build_module(model, inputs, n_classes, seed)
    bs = model.params.batch_size
    module.prepare(x_fit, y_fit, bs)
    _trainer(trainer, quiet=True).fit(module, train_dataloaders=_loader(x_fit, y_fit, bs, shuffle=True, seed=seed))
    return module


def tune_signal(model: ModelSettings, trainer: TrainerSettings, evaluation: EvaluationSettings,
                inputs: SignalInputs, data: PreparedData, n_classes: int) -> dict:
    """Grid search of ``model.tune_grid`` by grouped inner CV on the training split only.

    Parameters
    ----------
    model : ModelSettings
        The ``model`` group and its grid.
    trainer : TrainerSettings
        Lightning's settings (each candidate trains ``trainer.max_epochs``).
    evaluation : EvaluationSettings
        The inner folds and the scorer.
    inputs : SignalInputs
        The repeat's inputs.
    data : PreparedData
        The repeat's data (the training split's runs, the seed).
    n_classes : int
        Classes of the task.

    Returns
    -------
    dict
        The tuning record, as :func:`gearnet.training.tuning.tune`'s.

    Raises
    ------
    ValueError
        A grid naming what the signal models cannot tune; too few runs for the folds.
    """
    from sklearn.metrics import get_scorer

    from gearnet.training.tuning import grids, inner_cv

    grid = grids(model)
    unknown = sorted({k for g in grid for k in g} - set(SIGNAL_TUNABLE))
    if unknown:
        raise ValueError(f"model.tune_grid: {unknown} cannot be tuned for {model.name}; "
                         f"tunable: {sorted(SIGNAL_TUNABLE)}")
    from sklearn.model_selection import ParameterGrid

    candidates = list(ParameterGrid(grid))
    scoring = evaluation.tune_scoring
    scorer = get_scorer(scoring)._score_func
    folds = inner_cv(data.y_train, data.groups_train, evaluation.tune_folds, data.seed)
    t0 = time.perf_counter()
    scores = []
    for params in candidates:
        c = model.tuned(params)
        fold_scores = []
        for fit_rows, val_rows in folds:
            module = train_once(c, trainer, inputs.x_train[fit_rows], inputs.y_train[fit_rows], n_classes, inputs,
                                data.seed)
            pred = module.predict_classes(inputs.x_train[val_rows]).numpy()
            fold_scores.append(float(scorer(inputs.y_train[val_rows].numpy(), pred)))
        scores.append(float(np.mean(fold_scores)))
        log.info("tuning %s %s: inner %s %.4f", model.name, params, scoring, scores[-1])
    best = int(np.argmax(scores))
    record = {"best_params": {k: (v.item() if isinstance(v, np.generic) else v)
                              for k, v in candidates[best].items()},
              "best_cv_score": scores[best], "scoring": scoring, "folds": len(folds), "candidates": len(candidates),
              "failed_candidates": 0, "tune_time_s": time.perf_counter() - t0}
    log.info("tuned %s: %s (inner CV %s %.4f over %d candidates x %d folds)", model.name, record["best_params"],
             scoring, record["best_cv_score"], record["candidates"], record["folds"])
    return record


def fit_signal(model: ModelSettings, trainer_settings: TrainerSettings, evaluation: EvaluationSettings,
               features: FeatureSettings, shaft_hz: float | None, data: PreparedData, out: pathlib.Path,
               logger) -> FitResult:
    """Fit, test and finish the checkpoint of one repeat (see the module docstring).

    Parameters
    ----------
    model : ModelSettings
        ``model=cnn_anfis`` or ``model=cnn`` (tuned here with ``model.tune``).
    trainer_settings : TrainerSettings
        Lightning's settings.
    evaluation : EvaluationSettings
        The inner folds and the scorer of the tuning.
    features : FeatureSettings
        The ``features`` group (the gear metrics and speed source of angle inputs).
    shaft_hz : float or None
        ``data.shaft_hz`` [Hz].
    data : PreparedData
        The repeat's data.
    out : pathlib.Path
        The repeat's folder (``checkpoints/``, ``feature_angle_map.png``).
    logger : TensorBoardLogger or None
        Repeat 0's logger.

    Returns
    -------
    FitResult
        Test predictions, training time and the signal model's extras (best checkpoint, epochs,
        input, hybrid, learned features, tuning).

    Raises
    ------
    ValueError
        Inputs the store cannot give (:func:`gearnet.training.deep.data.build_inputs`), a bad grid.
    """
    import pytorch_lightning as pl
    from pytorch_lightning.callbacks import ModelCheckpoint

    n_classes = len(data.class_names)
    inputs = build_inputs(model.params, features, shaft_hz, data)
    record = None
    if model.tune:
        record = tune_signal(model, trainer_settings, evaluation, inputs, data, n_classes)
        model = model.tuned(record["best_params"])
    pl.seed_everything(int(data.seed), workers=True, verbose=False)
    module = build_module(model, inputs, n_classes, data.seed, metadata=inputs.metadata)
    bs = model.params.batch_size
    module.prepare(inputs.x_fit, inputs.y_fit, bs)
    writer = _writer(logger)
    if writer is not None and model.name == "cnn_anfis":
        _log_mfs(writer, module, None, "before", 0)
    has_val = inputs.x_val.shape[0] > 0
    checkpoint = ModelCheckpoint(dirpath=str(out / "checkpoints"), filename="best",
                                 monitor="val/loss" if has_val else "train/loss",
                                 mode="min", save_top_k=1, save_last=False, auto_insert_metric_name=False)
    trainer = _trainer(trainer_settings, logger, [checkpoint, EpochTimer()], out)
    t0 = time.perf_counter()
    with _shared_tensors_by_file(trainer_settings.strategy != "auto"):
        trainer.fit(module, train_dataloaders=_loader(inputs.x_fit, inputs.y_fit, bs, shuffle=True, seed=data.seed),
                    val_dataloaders=_loader(inputs.x_val, inputs.y_val, 256) if has_val else None)
    train_time = time.perf_counter() - t0
    best = checkpoint.best_model_path
    epochs = int(trainer.current_epoch)
    epoch_s = trainer.callback_metrics.get("time/epoch_s")  # the last epoch's (none without an epoch)
    if trainer_settings.strategy != "auto":  # the fit's processes are gone: test here, in one
        epochs = trainer_settings.max_epochs  # no early stop: every epoch runs
        trainer = _trainer(dataclasses.replace(trainer_settings, strategy="auto", devices=1), logger, [], out,
                           quiet=True)
    trainer.test(module, dataloaders=_loader(inputs.x_test, inputs.y_test, 256), ckpt_path=best or None,
                 verbose=False)
    y_pred = module.predict_classes(inputs.x_test).numpy()
    extra: dict[str, Any] = {"best_checkpoint": str(pathlib.Path(best).relative_to(out)) if best else None,
                             "epochs_run": epochs, "input": inputs.kind,
                             "hybrid": model.params.hybrid if model.name == "cnn_anfis" else None,
                             "train_windows_per_s": float(inputs.x_fit.shape[0] * max(1, epochs)
                                                          / train_time)}
    extra["epoch_s"] = float(epoch_s) if epoch_s is not None else None
    extra["strategy"] = {"strategy": trainer_settings.strategy, "devices": trainer_settings.devices}
    finish = finish_model(model.name, module, inputs)
    extra.update(finish)
    if best:
        update_checkpoint(pathlib.Path(best), {k: finish[k] for k in ("feature_names", "learned_features",
                                                                      "feature_stats", "feature_naming")
                                               if k in finish})
    if writer is not None:
        _log_after(writer, model.name, module, inputs, finish, out, epochs)
    elif model.name == "cnn_anfis" and inputs.kind == "angle":
        _angle_map(module, inputs, finish, out)
    extra.pop("feature_stats", None)
    if record is not None:
        extra["best_params"] = record["best_params"]
        extra["tuning"] = {k: v for k, v in record.items() if k != "best_params"}
    return FitResult(y_pred=y_pred, train_time_s=train_time, extra=extra)


def finish_model(name: str, module, inputs: SignalInputs) -> dict[str, Any]:
    """Names of the learned features and the training range of the head's inputs, best weights.

    Parameters
    ----------
    name : str
        ``cnn_anfis`` (its learned features named by the known features they track) or ``cnn``.
    module : SignalModule
        The fitted module, best weights loaded.
    inputs : SignalInputs
        The repeat's inputs.

    Returns
    -------
    dict
        ``feature_stats``, ``feature_names`` and, for ``cnn_anfis``, ``learned_features`` and
        ``feature_naming``.
    """
    from gearnet.features.standardize import training_feature_stats

    z = module.run_eval(inputs.x_train, "features").double().numpy()
    out: dict[str, Any] = {"feature_stats": training_feature_stats(z)}
    if name == "cnn_anfis":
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
    """Add ``entries`` to ``checkpoint["gearnet"]`` of ``path`` (temporary file, then rename).

    Parameters
    ----------
    path : pathlib.Path
        A checkpoint Lightning has just written.
    entries : dict
        Plain values and tensors to add.
    """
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


def _log_after(writer, name: str, module, inputs: SignalInputs, finish: dict, out: pathlib.Path,
               step: int) -> None:
    if name != "cnn_anfis":
        return
    from gearnet.models.deep.feature_naming import format_signal_rules

    _log_mfs(writer, module, finish["feature_names"], "after", step)
    text = format_signal_rules(module.checkpoint_payload()
                               | {k: finish[k] for k in ("feature_names", "learned_features")})
    writer.add_text("cnn_anfis/rules", "```\n" + text + "\n```", step)
    writer.add_text("cnn_anfis/learned_features", json.dumps(finish["learned_features"], indent=1), step)
    if inputs.kind == "angle":
        fig = _angle_map(module, inputs, finish, out)
        writer.add_figure("cnn_anfis/feature_angle_map", fig, step)


def _angle_map(module, inputs: SignalInputs, finish: dict, out: pathlib.Path):
    from gearnet.training.deep.saliency import angle_occlusion, plot_angle_saliency
    from gearnet.utils.atomic import save_figure

    meta = inputs.metadata["input"]
    teeth, spr = int(meta["gear_settings"]["teeth"]), int(meta["samples_per_rev"])
    centres, sal, examples = angle_occlusion(module.net, inputs.x_train, inputs.y_train, spr, teeth)
    fig = plot_angle_saliency(centres, sal, examples, finish["feature_names"], inputs.metadata["class_names"],
                              teeth=teeth, samples_per_rev=spr)
    save_figure(fig, out / "feature_angle_map.png")
    return fig

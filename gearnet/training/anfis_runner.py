"""ANFIS under Lightning for one experiment: full-batch hybrid (or mini-batch gradient) training,
best checkpoint kept, test on the best checkpoint.

:func:`fit_anfis` is what the ``anfis`` runner (:data:`gearnet.training.runners.RUNNERS`) calls,
with the (tuned) :class:`~gearnet.training.model_settings.AnfisSettings`, the trainer's settings,
the task's output encoding and one repeat's data.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from gearnet.training.data import PreparedData
from gearnet.training.log_noise import progress_bar_enabled
from gearnet.training.model_settings import AnfisSettings, FitResult, TrainerSettings

__all__ = ["build_module", "fit_anfis"]


def _loader(X: np.ndarray, y: np.ndarray, batch_size: int, shuffle: bool = False, seed: int = 0):
    """Batches of ``(X, y)``; a full batch (hybrid training, validation, test) is built once and
    yielded as is each epoch, instead of being re-indexed sample by sample and re-collated (which
    took half of a 200-epoch fit)."""
    Xt, yt = torch.as_tensor(X, dtype=torch.float64), torch.as_tensor(y, dtype=torch.long)
    if not shuffle and int(batch_size) >= len(yt):
        return DataLoader([(Xt, yt)], batch_size=None)
    ds = TensorDataset(Xt, yt)
    gen = torch.Generator().manual_seed(seed) if shuffle else None
    return DataLoader(ds, batch_size=max(1, int(batch_size)), shuffle=shuffle, generator=gen)


def build_module(anfis: AnfisSettings, epochs: int, output_mode: str, class_codes: list | None,
                 data: PreparedData):
    """The ANFIS LightningModule of one repeat (not yet initialised from the data).

    Parameters
    ----------
    anfis : AnfisSettings
        The (tuned) hyper-parameters.
    epochs : int
        Training epochs (``trainer.max_epochs``) [epochs].
    output_mode : str
        ``classification`` or ``regression`` (``task.output_mode``).
    class_codes : list or None
        Codes per class of ``output_mode=regression``.
    data : PreparedData
        The repeat's data (inputs, classes, checkpoint metadata, seed).

    Returns
    -------
    gearnet.models.ANFISModule

    Raises
    ------
    ValueError
        Settings the layer cannot take (a grid rule base too large, codes that do not fit the
        classes, ...).
    """
    from gearnet.models import ANFISModule

    return ANFISModule(
        n_inputs=data.X_fit.shape[1],
        n_classes=len(data.class_names),
        output_mode=output_mode,
        class_codes=None if class_codes is None else list(class_codes),
        learning=anfis.learning,
        epochs=int(epochs),
        step_rule=anfis.step_rule,
        step_size=anfis.initial_step,
        lr=anfis.lr,
        ridge=anfis.ridge,
        n_mfs=anfis.n_mfs if isinstance(anfis.n_mfs, int) else list(anfis.n_mfs),
        rules=anfis.rules,
        n_rules=anfis.n_rules,
        random_state=int(data.seed),
        metadata=data.metadata,
    )


def fit_anfis(anfis: AnfisSettings, trainer_settings: TrainerSettings, output_mode: str, class_codes: list | None,
              data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    """Train ANFIS on one repeat's fit split, keep the best epoch (validation loss, else training
    loss) as ``checkpoints/best.ckpt`` and predict the test split with it.

    Parameters
    ----------
    anfis : AnfisSettings
        The (tuned) hyper-parameters.
    trainer_settings : TrainerSettings
        Lightning's settings (epochs, accelerator, ...).
    output_mode : str
        ``classification`` or ``regression`` (``task.output_mode``).
    class_codes : list or None
        Codes per class of ``output_mode=regression``.
    data : PreparedData
        The repeat's data.
    out : pathlib.Path
        The repeat's folder (``checkpoints/``).
    logger : TensorBoardLogger or None
        Repeat 0's logger.

    Returns
    -------
    FitResult
        Test predictions, training time, ``best_checkpoint`` (relative to ``out``) and
        ``epochs_run``.

    Raises
    ------
    ValueError
        Settings the layer cannot take (:func:`build_module`).
    """
    import pytorch_lightning as pl
    from pytorch_lightning.callbacks import ModelCheckpoint

    from gearnet.features.standardize import feature_units

    # errors (rule limit, codes, ...) before any training
    module = build_module(anfis, trainer_settings.max_epochs, output_mode, class_codes, data)
    module.init_from_data(data.X_fit)
    module.log_hparams_at_test = False  # experiment.write_outputs logs one run-level hparams entry
    # figures and rules in the features' own units (the scaling's inverse), training range drawn;
    # the "after training" ones from the checkpoint that is kept, logged below
    module.to_units, module.train_range = feature_units(data.metadata)
    module.final_from_checkpoint = True
    hybrid = anfis.learning == "hybrid"
    train_loader = _loader(data.X_fit, data.y_fit,
                           batch_size=len(data.y_fit) if hybrid else anfis.batch_size,
                           shuffle=not hybrid, seed=int(data.seed))
    has_val = data.X_val.shape[0] > 0
    val_loader = _loader(data.X_val, data.y_val, batch_size=max(1, len(data.y_val))) if has_val else None
    monitor = "val/loss" if has_val else "train/loss"
    checkpoint = ModelCheckpoint(dirpath=str(out / "checkpoints"), filename="best", monitor=monitor,
                                 mode="min", save_top_k=1, save_last=False, auto_insert_metric_name=False)
    t = trainer_settings
    if t.strategy != "auto":
        raise ValueError(f"trainer.strategy={t.strategy!r}: only the signal models (model=cnn_anfis, model=cnn) "
                         f"train on several processes; the ANFIS trains in one (trainer.strategy=auto)")
    trainer = pl.Trainer(
        max_epochs=t.max_epochs,
        accelerator=t.accelerator,
        devices=t.devices,
        deterministic=t.deterministic,
        enable_progress_bar=progress_bar_enabled(t.enable_progress_bar),  # null: only on a terminal
        enable_model_summary=t.enable_model_summary,
        log_every_n_steps=t.log_every_n_steps,
        logger=logger if logger is not None else False,
        callbacks=[checkpoint],
        default_root_dir=str(out),
        num_sanity_val_steps=0,
    )
    t0 = time.perf_counter()
    trainer.fit(module, train_dataloaders=train_loader, val_dataloaders=val_loader)
    train_time = time.perf_counter() - t0
    best = checkpoint.best_model_path
    test_loader = _loader(data.X_test, data.y_test, batch_size=max(1, len(data.y_test)))
    trainer.test(module, dataloaders=test_loader, ckpt_path=best or None, verbose=False)
    # the module now holds the best checkpoint's weights (or the last epoch's without one)
    epoch = module.saved_epoch if best and module.saved_epoch is not None else int(trainer.current_epoch)
    which = (f"best checkpoint {pathlib.Path(best).name}, epoch {epoch + 1} of {t.max_epochs}"
             if best else "last epoch")
    module.log_final(epoch, which)
    with torch.no_grad():
        y_pred = module.predict_classes(torch.as_tensor(data.X_test, dtype=torch.float64)).cpu().numpy()
    extra = {"best_checkpoint": str(pathlib.Path(best).relative_to(out)) if best else None,
             "epochs_run": int(trainer.current_epoch)}
    if hybrid:
        from gearnet.models.anfis.diagnostics import consequent_conditioning
        from gearnet.models.estimators import CLASSIFIER_RIDGE

        # the kept model's least-squares step on the fit split: condition numbers, rank, largest |a|
        # (ridge None is the module's default, CLASSIFIER_RIDGE)
        ridge = CLASSIFIER_RIDGE if anfis.ridge is None else float(anfis.ridge)
        extra["consequents"] = consequent_conditioning(module.layer, data.X_fit, ridge)
    return FitResult(y_pred=y_pred, train_time_s=train_time, extra=extra)

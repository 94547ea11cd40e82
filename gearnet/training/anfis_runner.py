"""ANFIS under Lightning for one experiment: full-batch hybrid (or mini-batch gradient) training,
best checkpoint kept, test on the best checkpoint."""

from __future__ import annotations

import pathlib
import time

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, TensorDataset

from gearnet.training.data import PreparedData
from gearnet.training.fit_result import FitResult
from gearnet.training.log_noise import progress_bar_enabled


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


def build_module(cfg: DictConfig, data: PreparedData):
    from gearnet.models import ANFISModule

    m = cfg.model
    codes = cfg.task.get("class_codes")
    return ANFISModule(
        n_inputs=data.X_fit.shape[1],
        n_classes=len(data.class_names),
        output_mode=cfg.task.get("output_mode", "classification"),
        class_codes=OmegaConf.to_container(codes) if codes is not None else None,
        learning=m.learning,
        epochs=int(cfg.trainer.max_epochs),
        step_rule=m.step_rule,
        step_size=float(m.initial_step),
        lr=float(m.lr),
        ridge=None if m.get("ridge") is None else float(m.ridge),
        n_mfs=OmegaConf.to_container(m.n_mfs) if OmegaConf.is_list(m.n_mfs) else int(m.n_mfs),
        rules=m.rules,
        n_rules=m.get("n_rules"),
        random_state=int(data.seed),
        metadata=data.metadata,
    )


def fit_anfis(cfg: DictConfig, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    import pytorch_lightning as pl
    from pytorch_lightning.callbacks import ModelCheckpoint

    from gearnet.features.standardize import feature_units

    module = build_module(cfg, data)  # errors (rule limit, codes, ...) before any training
    module.init_from_data(data.X_fit)
    module.log_hparams_at_test = False  # experiment.write_outputs logs one run-level hparams entry
    # figures and rules in the features' own units (the scaling's inverse), training range drawn;
    # the "after training" ones from the checkpoint that is kept, logged below
    module.to_units, module.train_range = feature_units(data.metadata)
    module.final_from_checkpoint = True
    hybrid = cfg.model.learning == "hybrid"
    train_loader = _loader(data.X_fit, data.y_fit,
                           batch_size=len(data.y_fit) if hybrid else cfg.model.batch_size,
                           shuffle=not hybrid, seed=int(data.seed))
    has_val = data.X_val.shape[0] > 0
    val_loader = _loader(data.X_val, data.y_val, batch_size=max(1, len(data.y_val))) if has_val else None
    monitor = "val/loss" if has_val else "train/loss"
    checkpoint = ModelCheckpoint(dirpath=str(out / "checkpoints"), filename="best", monitor=monitor,
                                 mode="min", save_top_k=1, save_last=False, auto_insert_metric_name=False)
    t = cfg.trainer
    trainer = pl.Trainer(
        max_epochs=int(t.max_epochs),
        accelerator=t.get("accelerator", "cpu"),
        devices=t.get("devices", 1),
        deterministic=bool(t.get("deterministic", True)),
        enable_progress_bar=progress_bar_enabled(t.get("enable_progress_bar")),  # null: only on a terminal
        enable_model_summary=bool(t.get("enable_model_summary", False)),
        log_every_n_steps=int(t.get("log_every_n_steps", 1)),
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
    which = (f"best checkpoint {pathlib.Path(best).name}, epoch {epoch + 1} of {int(cfg.trainer.max_epochs)}"
             if best else "last epoch")
    module.log_final(epoch, which)
    with torch.no_grad():
        y_pred = module.predict_classes(torch.as_tensor(data.X_test, dtype=torch.float64)).cpu().numpy()
    return FitResult(
        y_pred=y_pred,
        train_time_s=train_time,
        extra={"best_checkpoint": str(pathlib.Path(best).relative_to(out)) if best else None,
               "epochs_run": int(trainer.current_epoch)},
    )

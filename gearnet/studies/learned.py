"""The learned feature set of the detectability study: ``study.feature_sets`` may name ``cnn_anfis``.

Where the other sets compute features and fit ``study.classifier`` on the Fisher top-k, this one
trains ``model=cnn_anfis`` (docs/deep.md: the raw window -> WDCNN trunk -> ``n_features`` learned
features -> batch normalisation -> ANFIS) on each split's training windows and scores its test
windows: the same splits, the same noise, the same cells.  Settings (``study.learned``): ``epochs``,
``batch_size``, ``lr``, ``n_features``; every fit is seeded (``seed``).
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["LEARNED_SETS", "DEFAULTS", "fit_score_learned"]

LEARNED_SETS: tuple[str, ...] = ("cnn_anfis",)
DEFAULTS: dict[str, Any] = {"epochs": 60, "batch_size": 16, "lr": 3.0e-3, "n_features": 4}


def fit_score_learned(x: np.ndarray, y: np.ndarray, train: np.ndarray, test: np.ndarray,
                      settings: Mapping[str, Any] | None = None, seed: int = 0) -> float:
    """Test accuracy of a cnn_anfis trained on the raw windows ``x[train]``.

    Parameters
    ----------
    x : numpy.ndarray
        Raw windows [n, C, N].
    y : numpy.ndarray
        Labels [n].
    train, test : numpy.ndarray
        Row indices of the training and test windows.
    settings : mapping or None
        ``study.learned``: ``epochs``, ``batch_size``, ``lr``, ``n_features`` (:data:`DEFAULTS`).
    seed : int
        Seed of the fit.

    Returns
    -------
    float
        Test accuracy [-].

    Raises
    ------
    ValueError
        An unknown key in ``settings``.
    """
    import pytorch_lightning as pl
    import torch

    from gearnet.models.deep.lightning_module import SignalModule

    s = {**DEFAULTS, **dict(settings or {})}
    unknown = sorted(set(s) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"study.learned: unknown key(s) {unknown}; valid: {sorted(DEFAULTS)}")
    xt = torch.as_tensor(np.asarray(x, dtype=np.float64))
    mean = xt[train].mean(dim=(0, 2), keepdim=True)
    scale = xt[train].std(dim=(0, 2), keepdim=True)
    xn = ((xt - mean) / scale).to(torch.float32)
    yt = torch.as_tensor(np.asarray(y, dtype=np.int64))
    n_classes = int(yt.max()) + 1
    pl.seed_everything(int(seed), verbose=False)
    module = SignalModule("cnn_anfis", {"in_channels": int(xt.shape[1]), "n_samples": int(xt.shape[2]),
                                        "n_classes": n_classes, "n_features": int(s["n_features"]),
                                        "random_state": int(seed)}, lr=float(s["lr"]))
    bs = int(s["batch_size"])
    module.prepare(xn[train], yt[train], bs)
    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(xn[train], yt[train]), batch_size=bs,
                                         shuffle=True, generator=torch.Generator().manual_seed(int(seed)))
    rank_zero = logging.getLogger("pytorch_lightning.utilities.rank_zero")
    level = rank_zero.level
    rank_zero.setLevel(logging.WARNING)  # hundreds of fits: no "GPU available" lines per fit
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="You defined a `validation_step` but have no `val_dataloader`")
            warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
            trainer = pl.Trainer(max_epochs=int(s["epochs"]), accelerator="cpu", deterministic=True, logger=False,
                                 enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
            trainer.fit(module, loader)
    finally:
        rank_zero.setLevel(level)
    pred = module.predict_classes(xn[test]).numpy()
    return float(np.mean(pred == np.asarray(y)[test]))

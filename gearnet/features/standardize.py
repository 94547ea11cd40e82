"""Standardisation fitted on the training split: ``(f - mean) / scale``, constant features scale 1."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class Standardizer:
    """Per-feature z-score with population std (ddof 0), fitted on training features only.

    Features with zero spread on the training split get ``scale = 1`` (so they map to 0, never NaN).
    Works on numpy arrays and torch tensors of shape ``[n, ...]`` (statistics over axis 0).
    """

    def __init__(self) -> None:
        self.mean_: np.ndarray | None = None
        self.scale_: np.ndarray | None = None

    def fit(self, F: np.ndarray) -> Standardizer:
        F = np.asarray(F, dtype=np.float64)
        if F.ndim < 1 or F.shape[0] < 1:
            raise ValueError(f"Standardizer.fit needs at least one sample, got shape {F.shape}")
        if not np.isfinite(F).all():
            bad = np.flatnonzero(~np.isfinite(F.reshape(F.shape[0], -1)).all(axis=0))
            raise ValueError(f"Standardizer.fit: features contain NaN or inf (flat feature column(s) {bad.tolist()})")
        self.mean_ = F.mean(axis=0)
        std = F.std(axis=0)
        const = np.ptp(F, axis=0) == 0
        self.scale_ = np.where(const | (std == 0), 1.0, std)
        return self

    def _check(self, shape: tuple[int, ...]) -> None:
        if self.mean_ is None:
            raise ValueError("Standardizer is not fitted; call fit(training_features) first")
        if tuple(shape) != self.mean_.shape:
            raise ValueError(f"features have per-sample shape {tuple(shape)}, the Standardizer was fitted on {self.mean_.shape}")

    def transform(self, F):
        """Standardise ``F`` [n, ...] (or a single sample of the fitted shape)."""
        if isinstance(F, torch.Tensor):
            single = tuple(F.shape) == self.mean_.shape if self.mean_ is not None else False
            self._check(tuple(F.shape) if single else tuple(F.shape[1:]))
            mean = torch.as_tensor(self.mean_, dtype=F.dtype, device=F.device)
            scale = torch.as_tensor(self.scale_, dtype=F.dtype, device=F.device)
            return (F - mean) / scale
        F = np.asarray(F, dtype=np.float64)
        single = self.mean_ is not None and F.shape == self.mean_.shape
        self._check(F.shape if single else F.shape[1:])
        return (F - self.mean_) / self.scale_

    def fit_transform(self, F):
        return self.fit(F).transform(F)

    @property
    def n_features(self) -> int:
        if self.mean_ is None:
            raise ValueError("Standardizer is not fitted")
        return int(self.mean_.size)

    def state_dict(self) -> dict[str, Any]:
        if self.mean_ is None:
            raise ValueError("Standardizer is not fitted")
        return {"mean": self.mean_.tolist(), "scale": self.scale_.tolist()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Standardizer:
        s = cls()
        s.mean_ = np.asarray(state["mean"], dtype=np.float64)
        s.scale_ = np.asarray(state["scale"], dtype=np.float64)
        if s.mean_.shape != s.scale_.shape or not (s.scale_ > 0).all():
            raise ValueError("Standardizer state: mean and scale must have equal shapes and scale > 0")
        return s

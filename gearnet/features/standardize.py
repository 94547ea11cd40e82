"""Standardisation fitted on the training split: ``(f - mean) / scale``, constant features scale 1."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

__all__ = ["Standardizer", "SCALINGS", "FeatureScaler", "ScalingModule", "training_feature_stats", "feature_units"]


class Standardizer:
    """Per-feature z-score with population std (ddof 0), fitted on training features only.

    Features with zero spread on the training split get ``scale = 1`` (so they map to 0, never NaN).
    Works on numpy arrays and torch tensors of shape ``[n, ...]`` (statistics over axis 0).
    """

    def __init__(self) -> None:
        self.mean_: np.ndarray | None = None
        self.scale_: np.ndarray | None = None

    def fit(self, F: np.ndarray) -> Standardizer:
        """Fit the per-feature mean and population std on training features.

        Parameters
        ----------
        F : numpy.ndarray
            Training features ``[n, ...]`` (statistics over axis 0), finite.

        Returns
        -------
        Standardizer
            ``self``, fitted.

        Raises
        ------
        ValueError
            Without a sample, or for features holding NaN or inf.

        Examples
        --------
        >>> import numpy as np
        >>> s = Standardizer().fit(np.array([[1.0, 5.0], [3.0, 5.0]]))
        >>> s.mean_.tolist(), s.scale_.tolist()
        ([2.0, 5.0], [1.0, 1.0])
        >>> s.transform(np.array([[3.0, 5.0]])).tolist()
        [[1.0, 0.0]]
        """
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
            raise ValueError(f"features have per-sample shape {tuple(shape)}, "
                             f"the Standardizer was fitted on {self.mean_.shape}")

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
        """:meth:`fit` on ``F``, then ``F`` standardised.

        Parameters
        ----------
        F : numpy.ndarray
            Training features ``[n, ...]``.

        Returns
        -------
        numpy.ndarray
            The standardised features, of the shape of ``F``.
        """
        return self.fit(F).transform(F)

    @property
    def n_features(self) -> int:
        """Number of features per sample (all axes after the first).

        Raises
        ------
        ValueError
            If the standardizer is not fitted.
        """
        if self.mean_ is None:
            raise ValueError("Standardizer is not fitted")
        return int(self.mean_.size)

    def state_dict(self) -> dict[str, Any]:
        """The fitted statistics as plain lists (checkpoint metadata).

        Returns
        -------
        dict
            ``{"mean": [...], "scale": [...]}``.

        Raises
        ------
        ValueError
            If the standardizer is not fitted.
        """
        if self.mean_ is None:
            raise ValueError("Standardizer is not fitted")
        return {"mean": self.mean_.tolist(), "scale": self.scale_.tolist()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Standardizer:
        """A fitted standardizer from :meth:`state_dict`'s output.

        Parameters
        ----------
        state : dict
            ``{"mean": ..., "scale": ...}``.

        Returns
        -------
        Standardizer
            The standardizer.

        Raises
        ------
        ValueError
            If mean and scale differ in shape or a scale is not > 0.
        """
        s = cls()
        s.mean_ = np.asarray(state["mean"], dtype=np.float64)
        s.scale_ = np.asarray(state["scale"], dtype=np.float64)
        if s.mean_.shape != s.scale_.shape or not (s.scale_ > 0).all():
            raise ValueError("Standardizer state: mean and scale must have equal shapes and scale > 0")
        return s


# -- scaling options (features.scaling) ------------------------------------------------------------
SCALINGS = ("standard", "robust", "quantile", "log")

#: indicators in signal amplitude units (m/s^2 for an accelerometer), always > 0 for a non-silent
#: window, spanning orders of magnitude between faults (the broken tooth's RMS is ~70x healthy):
#: the ones ``scaling=log`` takes the logarithm of.
AMPLITUDE_INDICATORS = ("std", "rms", "sr", "s_alpha")

#: floor of the logarithm's argument at inference (a dead-sensor window has RMS 0)
LOG_FLOOR = 1e-300


class FeatureScaler:
    """Scaling of the selected features, fitted on the training split: an optional non-linear
    map, then ``(g - center) / scale``.

    ``kind``:

    - ``standard``: z-score (mean, population std), as :class:`Standardizer`;
    - ``robust``: ``(f - median) / IQR`` (25-75 % interquartile range; scikit-learn
      ``RobustScaler`` defaults), insensitive to one far-out class;
    - ``quantile``: each feature mapped to its training-split empirical CDF in [0, 1]
      (piecewise linear between ``min(1000, n)`` quantiles, clipped outside them; scikit-learn
      ``QuantileTransformer`` with uniform output), then z-scored;
    - ``log``: natural log of the amplitude-like features (:data:`AMPLITUDE_INDICATORS`, when
      every training value is > 0; ``log_features`` says which), then z-scored.

    Constant features (zero spread on the training split) get scale 1.
    """

    def __init__(self, kind: str = "standard", n_quantiles: int = 1000) -> None:
        if kind not in SCALINGS:
            raise ValueError(f"features.scaling {kind!r} is not supported; valid: {list(SCALINGS)}")
        self.kind = kind
        self.n_quantiles = int(n_quantiles)
        self.log_features: list[bool] | None = None
        self.quantiles_: np.ndarray | None = None  # [K, n] per-feature training quantiles
        self.center_: np.ndarray | None = None
        self.scale_: np.ndarray | None = None

    # numpy reference path ------------------------------------------------------------------------
    def _premap(self, F: np.ndarray) -> np.ndarray:
        G = np.array(F, dtype=np.float64, copy=True)
        if self.kind == "log":
            cols = np.flatnonzero(self.log_features)
            G[:, cols] = np.log(np.maximum(G[:, cols], LOG_FLOOR))
        elif self.kind == "quantile":
            refs = np.linspace(0.0, 1.0, self.quantiles_.shape[0])
            for j in range(G.shape[1]):
                G[:, j] = np.interp(G[:, j], self.quantiles_[:, j], refs)
        return G

    def fit(self, F: np.ndarray, feature_names: list[str] | None = None) -> FeatureScaler:
        """Fit the scaling on training features.

        Parameters
        ----------
        F : numpy.ndarray
            Training features ``[n, k]``, finite.
        feature_names : list of str, optional
            The ``k`` feature names (``channel:indicator``); for ``log``, they say which features
            are amplitude-like (:data:`AMPLITUDE_INDICATORS`).

        Returns
        -------
        FeatureScaler
            ``self``, fitted.

        Raises
        ------
        ValueError
            For features not ``[n >= 1, k]``, holding NaN or inf, or a name count other than ``k``.
        """
        F = np.asarray(F, dtype=np.float64)
        if F.ndim != 2 or F.shape[0] < 1:
            raise ValueError(f"FeatureScaler.fit needs features [n >= 1, k], got shape {F.shape}")
        if not np.isfinite(F).all():
            bad = np.flatnonzero(~np.isfinite(F).all(axis=0))
            raise ValueError(f"FeatureScaler.fit: features contain NaN or inf (column(s) {bad.tolist()})")
        names = list(feature_names) if feature_names is not None else [""] * F.shape[1]
        if len(names) != F.shape[1]:
            raise ValueError(f"FeatureScaler.fit: {len(names)} feature names for {F.shape[1]} columns")
        self.log_features = [
            self.kind == "log" and n.split(":")[-1] in AMPLITUDE_INDICATORS and bool((F[:, j] > 0).all())
            for j, n in enumerate(names)
        ]
        if self.kind == "quantile":
            k = max(2, min(self.n_quantiles, F.shape[0]))
            self.quantiles_ = np.maximum.accumulate(np.quantile(F, np.linspace(0.0, 1.0, k), axis=0), axis=0)
        G = self._premap(F)
        if self.kind == "robust":
            q25, med, q75 = np.quantile(G, [0.25, 0.5, 0.75], axis=0)
            center, spread = med, q75 - q25
        else:
            center, spread = G.mean(axis=0), G.std(axis=0)
        self.center_ = center
        self.scale_ = np.where((spread > 0) & (np.ptp(G, axis=0) > 0), spread, 1.0)
        return self

    def transform(self, F: np.ndarray) -> np.ndarray:
        """Scale features with the fitted statistics (the numpy reference of :class:`ScalingModule`).

        Parameters
        ----------
        F : numpy.ndarray
            Features ``[n, k]``.

        Returns
        -------
        numpy.ndarray
            ``[n, k]`` float64.

        Raises
        ------
        ValueError
            If the scaler is not fitted or ``F`` does not have ``k`` columns.
        """
        if self.center_ is None:
            raise ValueError("FeatureScaler is not fitted; call fit(training_features) first")
        F = np.asarray(F, dtype=np.float64)
        if F.ndim != 2 or F.shape[1] != self.center_.size:
            raise ValueError(f"features have shape {F.shape}; the scaler was fitted on {self.center_.size} columns")
        return (self._premap(F) - self.center_) / self.scale_

    def fit_transform(self, F, feature_names=None) -> np.ndarray:
        """:meth:`fit`, then :meth:`transform` of the same features.

        Parameters
        ----------
        F : numpy.ndarray
            Training features ``[n, k]``.
        feature_names : list of str, optional
            As for :meth:`fit`.

        Returns
        -------
        numpy.ndarray
            ``[n, k]`` scaled features.
        """
        return self.fit(F, feature_names).transform(F)

    @property
    def affine(self) -> bool:
        """Whether the scaling is ``(f - center) / scale`` alone (standard, robust)."""
        return self.kind in ("standard", "robust") or (self.kind == "log" and not any(self.log_features))

    def inverse_transform(self, Z: np.ndarray) -> np.ndarray:
        """Model inputs ``Z [n, k]`` back in the features' own units (every map is monotone).

        The quantile map is inverted within the training range only: ``z`` beyond it (a CDF value
        outside [0, 1]) maps to the training extreme.  ``inverse_transform(transform(F)) == F``
        for standard, robust and log, and for quantile wherever the training quantiles are
        distinct and ``F`` lies inside their range.
        """
        if self.center_ is None:
            raise ValueError("FeatureScaler is not fitted; call fit(training_features) first")
        Z = np.asarray(Z, dtype=np.float64)
        if Z.ndim != 2 or Z.shape[1] != self.center_.size:
            raise ValueError(f"inputs have shape {Z.shape}; the scaler was fitted on {self.center_.size} columns")
        F = Z * self.scale_ + self.center_
        if self.kind == "log":
            cols = np.flatnonzero(self.log_features)
            F[:, cols] = np.exp(F[:, cols])
        elif self.kind == "quantile":
            refs = np.linspace(0.0, 1.0, self.quantiles_.shape[0])
            for j in range(F.shape[1]):
                F[:, j] = np.interp(np.clip(F[:, j], 0.0, 1.0), refs, self.quantiles_[:, j])
        return F

    # persistence (plain lists: checkpoints load with weights_only=True) ---------------------------
    @property
    def mean_(self) -> np.ndarray:  # the affine part, under the names checkpoints use
        """The centre of the affine part (``center_``), under the name checkpoints use."""
        return self.center_

    def state_dict(self) -> dict[str, Any]:
        """The fitted scaling as plain values (checkpoint metadata).

        Returns
        -------
        dict
            ``kind``, ``log_features``, ``quantiles`` (None unless ``quantile``), ``center`` and
            ``scale``.

        Raises
        ------
        ValueError
            If the scaler is not fitted.
        """
        if self.center_ is None:
            raise ValueError("FeatureScaler is not fitted")
        return {"kind": self.kind, "log_features": list(self.log_features),
                "quantiles": None if self.quantiles_ is None else self.quantiles_.tolist(),
                "center": self.center_.tolist(), "scale": self.scale_.tolist()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> FeatureScaler:
        """A fitted scaler from :meth:`state_dict`'s output.

        Parameters
        ----------
        state : dict
            As :meth:`state_dict` returns it (``kind`` defaults to ``standard``).

        Returns
        -------
        FeatureScaler
            The scaler.

        Raises
        ------
        ValueError
            If the values do not fit together (lengths, ``scale > 0``, quantiles of ``quantile``).
        """
        s = cls(str(state.get("kind", "standard")))
        s.center_ = np.asarray(state["center"], dtype=np.float64)
        s.scale_ = np.asarray(state["scale"], dtype=np.float64)
        n = s.center_.size
        s.log_features = [bool(v) for v in (state.get("log_features") or [False] * n)]
        if state.get("quantiles") is not None:
            s.quantiles_ = np.asarray(state["quantiles"], dtype=np.float64)
        if s.scale_.shape != (n,) or not (s.scale_ > 0).all() or len(s.log_features) != n:
            raise ValueError(f"scaling state: center, scale and log_features need {n} values each, scale > 0")
        if s.kind == "quantile" and (s.quantiles_ is None or s.quantiles_.ndim != 2 or s.quantiles_.shape[1] != n):
            raise ValueError(f"scaling state: kind 'quantile' needs quantiles [K, {n}]")
        return s


class ScalingModule(torch.nn.Module):
    """The torch (and exportable) path of :class:`FeatureScaler.transform`, features ``[B, n]``.

    The quantile map finds each value's interval by counting the training quantiles at or below
    it, in two steps: against every ``G``-th quantile (``G = ceil(sqrt(K))``, 32 for the default
    1000), then against the ``G`` quantiles of the block that count points to (one gather), so
    ``2 sqrt(K)`` comparisons per value instead of ``K`` -- the same count, since the quantiles are
    sorted.  Comparisons, sums and gathers trace and export to ONNX.  It then interpolates linearly
    as ``np.interp`` does in the numpy reference; the two agree wherever the training quantiles
    are distinct.
    """

    def __init__(self, state: dict[str, Any], dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        s = FeatureScaler.from_state_dict(state)
        self.kind = s.kind
        self.register_buffer("center", torch.as_tensor(s.center_, dtype=dtype))
        self.register_buffer("scale", torch.as_tensor(s.scale_, dtype=dtype))
        self.register_buffer("log_mask", torch.as_tensor(s.log_features, dtype=torch.bool))
        q = s.quantiles_ if s.quantiles_ is not None else np.zeros((2, s.center_.size))
        k, n = q.shape
        g = max(1, math.ceil(math.sqrt(k)))
        nb = -(-k // g)
        padded = np.full((nb * g, n), np.inf)
        padded[:k] = q
        self.k, self.g = k, g
        self.register_buffer("quantiles", torch.as_tensor(q, dtype=dtype))  # [K, n]
        self.register_buffer("q_coarse", torch.as_tensor(q[::g], dtype=dtype))  # [nb, n]: q[0], q[G], ...
        # feature j's quantiles one after the other: block b of feature j at j*nb*G + b*G
        self.register_buffer("q_flat", torch.as_tensor(padded.T.reshape(-1), dtype=dtype))
        self.register_buffer("feature_base", torch.arange(n) * (nb * g))
        self.register_buffer("lane", torch.arange(g))

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        """Scale features ``f [B, n]`` as :meth:`FeatureScaler.transform` does.

        Parameters
        ----------
        f : torch.Tensor
            Features ``[B, n]``.

        Returns
        -------
        torch.Tensor
            ``[B, n]`` scaled features.
        """
        if self.kind == "log":
            f = torch.where(self.log_mask, torch.log(torch.clamp(f, min=LOG_FLOOR)), f)
        elif self.kind == "quantile":
            k, g = self.k, self.g
            coarse = (f.unsqueeze(1) >= self.q_coarse.unsqueeze(0)).sum(dim=1)  # [B, n] in 0..nb
            block = torch.clamp(coarse - 1, min=0)
            start = self.feature_base + block * g  # [B, n] first quantile of the block
            fine = (f.unsqueeze(-1) >= self.q_flat[start.unsqueeze(-1) + self.lane]).sum(dim=-1)
            below = torch.where(coarse == 0, torch.zeros_like(fine), block * g + fine)  # [B, n] quantiles <= f
            idx = torch.clamp(below - 1, 0, k - 2)
            lo = self.q_flat[self.feature_base + idx]
            hi = self.q_flat[self.feature_base + idx + 1]
            width = hi - lo
            pos = width > 0.0
            t = torch.where(pos, (f - lo) / torch.where(pos, width, torch.ones_like(width)), torch.zeros_like(f))
            u = (idx.to(f.dtype) + torch.clamp(t, 0.0, 1.0)) / (k - 1)
            f = torch.where(below == 0, torch.zeros_like(u), torch.where(below >= k, torch.ones_like(u), u))
        return (f - self.center) / self.scale


def training_feature_stats(X_train: np.ndarray) -> dict[str, list[float]]:
    """The training range of the model inputs, kept in a checkpoint for predict's domain guard
    (:mod:`gearnet.deploy.domain_guard`): per-feature ``min``, ``max``, ``mean`` and ``std`` (population) of the
    standardised training features ``X_train [n_samples, n_features]``, and ``percentiles``
    (``[101, n_features]``: the 0th, 1st, ..., 100th, ``numpy.percentile``), with which ``gearnet rules``
    says which quantiles of the training data a membership set covers; as plain lists (checkpoint metadata)."""
    X = np.asarray(X_train, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0:
        raise ValueError(f"training features must be [n_samples >= 1, n_features], got {list(X.shape)}")
    return {
        "min": X.min(axis=0).tolist(),
        "max": X.max(axis=0).tolist(),
        "mean": X.mean(axis=0).tolist(),
        "std": X.std(axis=0).tolist(),
        "percentiles": np.percentile(X, np.arange(101), axis=0).tolist(),
    }


def feature_units(payload: dict[str, Any]):
    """``(to_units, train_range)`` for a checkpoint payload: the inverse of its scaling (model
    inputs ``z [n, k]`` -> the features' own units; ``scaling``, or else the z-score of
    ``feature_mean``/``feature_scale``) and the training minimum and maximum of each feature in
    those units (from ``feature_stats``; None without them).  ``(None, None)`` when the payload
    holds no scaling at all."""
    state = payload.get("scaling")
    if state is None and payload.get("feature_scale") is not None:
        state = {"kind": "standard", "center": payload.get("feature_mean"), "scale": payload["feature_scale"]}
    if state is None:
        return None, None
    scaler = FeatureScaler.from_state_dict(state)
    stats = payload.get("feature_stats")
    train_range = None
    if stats and stats.get("min") is not None and stats.get("max") is not None:
        lo, hi = scaler.inverse_transform(np.asarray([stats["min"], stats["max"]], dtype=np.float64))
        train_range = (lo, hi)
    return scaler.inverse_transform, train_range

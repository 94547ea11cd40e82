"""Raw windows -> class probabilities: the one inference path shared by predict and export.

:class:`GearnetPipeline` is an ``nn.Module`` built from a training checkpoint.  Its forward pass
takes raw windows ``x [batch, channels, segment_samples]`` -- the checkpoint's ``channels`` in
that order -- and returns class probabilities ``[batch, n_classes]`` (columns in ``class_names``
order):

1. the features of the checkpoint's ``feature_set`` per channel (:meth:`GearnetPipeline.set_features`):
   the 13 time-domain indicators (``gearnet.features.compute_indicators``, float64, with the
   checkpoint's ``indicator_settings``), the 8 TSA gear metrics at the checkpoint's ``shaft_hz``
   (or ``--shaft-hz``), or both -> ``[B, C, m]``;
2. the Fisher mask: the ``(channel, indicator)`` pairs of ``mask``, in model-input order;
3. the scaling fitted on the training split (``scaling``: an optional log of the amplitude
   features or an empirical-CDF map, then ``(g - feature_mean) / feature_scale``;
   :class:`gearnet.features.standardize.ScalingModule`; checkpoints without ``scaling`` are z-scored);
4. the model: the ANFIS layer, or a scikit-learn SVM / k-NN / random forest (``sklearn``, stored
   with skops, :mod:`gearnet.models.persist`);
5. probabilities: softmax of the outputs (``output_mode = "classification"``), or, for the
   paper's regression on class codes, softmax of ``-(y - code)^2 / (2 s^2)`` with ``s`` half the
   smallest code spacing (as :func:`gearnet.models.targets.probabilities`); for scikit-learn
   models ``predict_proba``, or, for an SVM without ``probability=True``, the one-hot of its
   ``predict`` (so the predicted class always equals the estimator's own ``predict``).

Checkpoints are Lightning ``.ckpt`` files (or plain ``torch.save`` dicts) holding
``checkpoint["gearnet"] = {"anfis": layer.to_dict(), **metadata}`` (ANFIS) or
``{"sklearn": persist.dump_sklearn(estimator), **metadata}`` (the baselines).
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np
import torch
from torch import nn

from gearnet.deploy.checkpoints import (
    MODEL_KEYS,
    REQUIRED_KEYS,
    load_checkpoint_payload,
    rate_known,
)

EAGER_CHUNK = 256  # indicator rows (window x channel) per pass in eager use
TRACE_CHUNK = 2**62  # one pass for tracing: a traced Python loop would freeze the batch size

class GearnetPipeline(nn.Module):
    """Raw windows ``[B, len(channels), segment_samples]`` -> probabilities ``[B, n_classes]``."""

    def __init__(self, payload: dict[str, Any], source: str = "checkpoint") -> None:
        super().__init__()
        from gearnet.features.indicators import IndicatorSettings
        from gearnet.features.standardize import ScalingModule
        from gearnet.models.anfis import ANFISLayer
        from gearnet.models.targets import check_codes

        missing = [k for k in REQUIRED_KEYS if k not in payload]
        if missing:
            raise ValueError(f"checkpoint payload lacks {missing}")
        self.layer: ANFISLayer | None = None
        self.sklearn_model = None
        if "anfis" in payload:
            self.layer = ANFISLayer.from_dict(payload["anfis"])
            self.layer.eval()
            self.model_name = "anfis"
            n_model_inputs, dtype = self.layer.n_inputs, self.layer.centres.dtype
        elif "sklearn" in payload:
            from gearnet.models.persist import load_sklearn

            self.sklearn_model = load_sklearn(payload["sklearn"], source)
            self.model_name = str(payload["sklearn"].get("class", "scikit-learn model"))
            n_model_inputs, dtype = int(getattr(self.sklearn_model, "n_features_in_", -1)), torch.float64
        else:
            raise ValueError(f"{source}: the payload holds no model (one of {list(MODEL_KEYS)})")
        self.chunk_size = EAGER_CHUNK
        self.channels: list[str] = list(payload["channels"])
        self.store_channels: list[str] | None = (
            list(payload["store_channels"]) if payload.get("store_channels") else None
        )
        self.channel_indices: list[int] | None = (
            [int(i) for i in payload["channel_indices"]] if payload.get("channel_indices") is not None else None
        )
        self.class_names: list[str] = list(payload["class_names"])
        self.fs_hz = float(payload["fs_hz"])
        self.fs_hz_known = rate_known(payload)
        self.segment_samples = int(payload["segment_samples"])
        self.output_mode = str(payload.get("output_mode") or "classification")
        self.feature_names = list(payload.get("feature_names") or [])
        self.feature_stats = payload.get("feature_stats")  # training range for gearnet.deploy.domain_guard
        self.settings = IndicatorSettings(**(payload.get("indicator_settings") or {}))
        self.indicator_settings = dict(payload.get("indicator_settings") or {})
        self._init_feature_set(payload)
        mask = np.asarray(payload["mask"], dtype=np.int64).reshape(-1, 2)
        n_in = mask.shape[0]
        if n_in != n_model_inputs:
            raise ValueError(f"checkpoint: mask has {n_in} features but the model ({self.model_name}) takes {n_model_inputs}")
        if mask[:, 0].min() < 0 or mask[:, 0].max() >= len(self.channels):
            raise ValueError(f"checkpoint: mask channel index out of range for channels {self.channels}")
        mean = np.asarray(payload["feature_mean"], dtype=np.float64)
        scale = np.asarray(payload["feature_scale"], dtype=np.float64)
        if mean.shape != (n_in,) or scale.shape != (n_in,):
            raise ValueError(f"checkpoint: feature_mean/feature_scale must have {n_in} values")
        self.register_buffer("mask_channel", torch.as_tensor(mask[:, 0]))
        self.register_buffer("mask_indicator", torch.as_tensor(mask[:, 1]))
        self.register_buffer("feature_mean", torch.as_tensor(mean, dtype=dtype))
        self.register_buffer("feature_scale", torch.as_tensor(scale, dtype=dtype))
        scaling = payload.get("scaling") or {"kind": "standard", "center": mean.tolist(), "scale": scale.tolist()}
        self.scaling = ScalingModule(scaling, dtype=dtype)
        self.scaling_kind = self.scaling.kind
        if self.sklearn_model is not None:
            classes = np.asarray(getattr(self.sklearn_model, "classes_", []))
            if classes.ndim != 1 or not np.isin(classes, np.arange(len(payload["class_names"]))).all():
                raise ValueError(f"{source}: the {self.model_name} model's classes {classes.tolist()} are not "
                                 f"indices of class_names {list(payload['class_names'])}")
            self.sklearn_classes = classes.astype(np.int64)
            self.sklearn_has_proba = hasattr(self.sklearn_model, "predict_proba") and (
                not hasattr(self.sklearn_model, "probability") or bool(self.sklearn_model.probability))
        if self.output_mode == "regression":
            codes = check_codes(payload.get("class_codes"), len(self.class_names))
            srt = np.sort(codes)
            s = 0.5 * float(np.min(np.diff(srt))) if len(codes) > 1 else 1.0
            self.register_buffer("class_codes", torch.as_tensor(codes, dtype=dtype))
            self.code_inv_2s2 = 1.0 / (2.0 * s * s)
        elif self.output_mode == "classification":
            if self.layer is not None and self.layer.n_outputs != len(self.class_names):
                raise ValueError(
                    f"checkpoint: {self.layer.n_outputs} ANFIS outputs for {len(self.class_names)} classes"
                )
            self.register_buffer("class_codes", torch.zeros(0, dtype=dtype))
            self.code_inv_2s2 = 0.0
        else:
            raise ValueError(f"checkpoint: output_mode {self.output_mode!r}; expected 'classification' or 'regression'")
        self._regression = self.output_mode == "regression"
        self.metadata = {
            "class_names": self.class_names,
            "channels": self.channels,
            "store_channels": self.store_channels,
            "channel_indices": self.channel_indices,
            "segment_samples": self.segment_samples,
            "fs_hz": self.fs_hz,
            "fs_hz_known": self.fs_hz_known,
            "output_mode": self.output_mode,
            "model": self.model_name,
            "scaling": self.scaling_kind,
            "feature_names": self.feature_names,
            "indicator_settings": self.indicator_settings,
            "feature_set": self.feature_set,
            "gear_settings": self.gear_settings.to_dict(),
            "shaft_hz": self.shaft_hz,
            "speed_source": self.speed_source,
            "input": f"float [batch, {len(self.channels)}, {self.segment_samples}] raw windows, channels {self.channels}",
            "output": f"float64 [batch, {len(self.class_names)}] class probabilities, columns {self.class_names}",
        }

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike) -> GearnetPipeline:
        return cls(load_checkpoint_payload(path), source=f"checkpoint {path}")

    def features(self, x: torch.Tensor, pulses=None) -> torch.Tensor:
        """Standardised model inputs ``[B, n_features]`` for raw windows ``x`` (``pulses``: see
        :meth:`set_features`)."""
        F = self.set_features(x.to(torch.float64), pulses)
        f = F[:, self.mask_channel, self.mask_indicator].to(self.feature_mean.dtype)
        return self.scaling(f)

    def sklearn_proba(self, z: torch.Tensor) -> torch.Tensor:
        """Probabilities [B, n_classes] of the scikit-learn model for scaled features ``z``."""
        Z = z.detach().cpu().numpy()
        out = np.zeros((Z.shape[0], len(self.class_names)))
        if Z.shape[0] == 0:
            return torch.as_tensor(out)
        if self.sklearn_has_proba:
            out[:, self.sklearn_classes] = self.sklearn_model.predict_proba(Z)
        else:  # hard decisions (an SVM without probability=True): one-hot of predict
            out[np.arange(Z.shape[0]), np.asarray(self.sklearn_model.predict(Z), dtype=np.int64)] = 1.0
        return torch.as_tensor(out, dtype=torch.float64)

    # -- feature set (issue 12): paper = 13 indicators, gear = 8 TSA metrics, all = both ----------
    def _init_feature_set(self, payload: dict[str, Any]) -> None:
        from gearnet.features.feature_sets import check_feature_set
        from gearnet.features.gear_metrics import GearSettings

        self.feature_set = check_feature_set(str(payload.get("feature_set") or "paper"))
        self.gear_settings = GearSettings.from_mapping(payload.get("gear_settings"))
        hz = payload.get("shaft_hz")
        self.shaft_hz: float | None = None if hz is None else float(hz)
        self.speed_source = payload.get("speed_source")  # what located the TSA's angle in training
        self.tacho_pulses_per_rev = payload.get("tacho_pulses_per_rev")

    def set_shaft_hz(self, shaft_hz: float | None) -> None:
        """Shaft speed (Hz) the gear metrics use (``gearnet predict --shaft-hz``); None keeps the checkpoint's."""
        if shaft_hz is not None:
            if not (float(shaft_hz) > 0 and math.isfinite(float(shaft_hz))):
                raise ValueError(f"--shaft-hz must be a positive number of Hz, got {shaft_hz!r}")
            self.shaft_hz = float(shaft_hz)
            if hasattr(self, "metadata"):
                self.metadata["shaft_hz"] = self.shaft_hz

    def set_features(self, x: torch.Tensor, pulses=None) -> torch.Tensor:
        """All candidates of the checkpoint's feature set ``[B, C, m]`` (float64) for raw windows.
        ``pulses``: ``(per-window tachometer pulse times, pulses_per_rev)`` for the TSA of the
        gear metrics (eager use, ``gearnet predict --tacho-column``); None: the shaft speed."""
        from gearnet.features.gear_metrics import gear_metrics_one_speed
        from gearnet.features.indicators import compute_indicators

        parts = []
        if self.feature_set in ("paper", "all"):
            # chunk_size: rows per pass in eager use; one pass (no Python loop) when traced for export
            parts.append(compute_indicators(x, self.settings, chunk_size=self.chunk_size))
        if self.feature_set in ("gear", "all") and pulses is not None:
            from gearnet.features.gear_metrics import compute_gear_metrics

            parts.append(compute_gear_metrics(x, self.fs_hz, None, self.gear_settings, pulses=list(pulses[0]),
                                              pulses_per_rev=int(pulses[1])))
        elif self.feature_set in ("gear", "all"):
            if self.shaft_hz is None:
                raise ValueError(f"this checkpoint uses features.set={self.feature_set}, which needs the shaft "
                                 "speed: give it with --shaft-hz (Hz)")
            parts.append(gear_metrics_one_speed(x, self.fs_hz, self.shaft_hz, self.gear_settings))
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))

    def head(self, z: torch.Tensor) -> torch.Tensor:
        """Probabilities ``[B, n_classes]`` for scaled model inputs ``z`` (the output of :meth:`features`)."""
        if self.sklearn_model is not None:
            return self.sklearn_proba(z)
        out = self.layer(z)
        if self._regression:
            return torch.softmax(-((out - self.class_codes) ** 2) * self.code_inv_2s2, dim=1)
        return torch.softmax(out, dim=1)

    def check_windows(self, x: torch.Tensor | np.ndarray) -> None:
        """Raise unless ``x`` is ``[B, len(channels), segment_samples]``."""
        shape = tuple(x.shape)
        if len(shape) != 3 or shape[1:] != (len(self.channels), self.segment_samples):
            raise ValueError(
                f"windows must be [batch, {len(self.channels)}, {self.segment_samples}] "
                f"(channels {self.channels}), got {list(shape)}"
            )

    @torch.no_grad()
    def predict_proba(self, x: np.ndarray | torch.Tensor, batch_size: int = 1024) -> np.ndarray:
        """Probabilities for windows ``x`` as a NumPy array, evaluated in batches."""
        return self.predict_with_features(x, batch_size)[0]

    @torch.no_grad()
    def predict_with_features(self, x: np.ndarray | torch.Tensor, batch_size: int = 1024, *,
                              pulses=None, pulses_per_rev: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """``(probabilities [B, n_classes], scaled model inputs [B, n_features])`` for windows ``x``,
        the features computed once (``gearnet predict`` checks them with its domain guard);
        ``pulses``: per-window tachometer pulse times for the gear metrics' TSA."""
        self.check_windows(x)
        x = torch.as_tensor(np.asarray(x) if not torch.is_tensor(x) else x)
        probs, feats = [], []
        for i in range(0, x.shape[0], batch_size):
            z = self.features(x[i : i + batch_size],
                              None if pulses is None else (pulses[i : i + batch_size], pulses_per_rev))
            feats.append(z.cpu().numpy())
            probs.append(self.head(z).cpu().numpy())
        if not probs:
            return np.empty((0, len(self.class_names))), np.empty((0, len(self.feature_names)))
        return np.concatenate(probs), np.concatenate(feats)

    def metadata_json(self) -> str:
        return json.dumps(self.metadata)

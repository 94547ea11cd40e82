"""Raw windows -> class probabilities: the one inference path shared by predict and export.

:class:`GearnetPipeline` is an ``nn.Module`` built from a training checkpoint.  Its forward pass
takes raw windows ``x [batch, channels, segment_samples]`` -- the checkpoint's ``channels`` in
that order -- and returns class probabilities ``[batch, n_classes]`` (columns in ``class_names``
order):

1. the model inputs: the ``(channel, feature)`` pairs of the Fisher ``mask``, in model-input
   order.  For ``feature_set = "paper"`` only what they need is computed: one pass of
   :func:`gearnet.features.compute_indicators` over the channels the mask reads, for the
   indicators it names, forming just the terms those need (float64, the checkpoint's
   ``indicator_settings``; the same values as in the full set of 13).  For ``gear`` and ``all``
   every candidate of the set is computed
   (:meth:`GearnetPipeline.set_features`: the 13 indicators, the 8 TSA gear metrics at the
   checkpoint's ``shaft_hz`` or ``--shaft-hz``, or both -> ``[B, C, m]``) and the mask picks the
   inputs;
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
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from gearnet.deploy.checkpoints import (
    MODEL_KEYS,
    load_checkpoint_payload,
    rate_known,
    validate_payload,
)
from gearnet.utils.timing import StageTimer, stage

__all__ = ["PREDICT_BATCH", "WindowPredictions", "GearnetPipeline", "nan_where_not_finite", "check_speed_fits_grid"]

#: windows per batch of :meth:`GearnetPipeline.predict_windows`
PREDICT_BATCH = 256


class WindowPredictions(NamedTuple):
    """What :meth:`GearnetPipeline.predict_windows` returns for ``B`` windows."""

    proba: np.ndarray  #: [B, n_classes] class probabilities (one-class: the one-hot of the alarm)
    inputs: np.ndarray  #: [B, n_features] scaled model inputs (for the domain guard)
    flat: np.ndarray  #: [B, channels] bool: the channel is constant in the window (sensor fault)
    score: np.ndarray | None = None  #: [B] the one-class score (task=novelty), else None


class GearnetPipeline(nn.Module):
    """Raw windows ``[B, len(channels), segment_samples]`` -> probabilities ``[B, n_classes]``."""

    def __init__(self, payload: dict[str, Any], source: str = "checkpoint") -> None:
        super().__init__()
        from gearnet.features.indicators import IndicatorSettings
        from gearnet.features.standardize import ScalingModule
        from gearnet.models.anfis.layer import ANFISLayer
        from gearnet.models.targets import check_codes

        payload = validate_payload(payload, source)  # types, ranges, lengths: deploy/checkpoints.py
        self.source = source
        self.layer: ANFISLayer | None = None
        self.sklearn_model = None
        self.threshold: float | None = None
        if "oneclass" in payload:  # task=novelty: the T^2 of the scaled inputs, alarm above the threshold
            from gearnet.monitoring.oneclass import HotellingT2

            oneclass = HotellingT2.from_dict(payload["oneclass"], f"{source}: 'oneclass'")
            self.model_name = "hotelling"
            n_model_inputs, dtype = oneclass.n_features, torch.float64
            self.register_buffer("oneclass_mean", torch.as_tensor(oneclass.mean_, dtype=dtype))
            self.register_buffer("oneclass_precision", torch.as_tensor(oneclass.precision_, dtype=dtype))
            self.threshold = float(payload["threshold"])
        elif "anfis" in payload:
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
        self.training_sha256 = list(payload.get("training_sha256") or [])  # the training recordings
        self.settings = IndicatorSettings(**(payload.get("indicator_settings") or {}))
        self.indicator_settings = dict(payload.get("indicator_settings") or {})
        self._init_feature_set(payload)
        mask = np.asarray(payload["mask"], dtype=np.int64).reshape(-1, 2)
        n_in = mask.shape[0]
        if n_in != n_model_inputs:
            raise ValueError(f"checkpoint: mask has {n_in} features but the model ({self.model_name}) "
                             f"takes {n_model_inputs}")
        if mask[:, 0].min() < 0 or mask[:, 0].max() >= len(self.channels):
            raise ValueError(f"checkpoint: mask channel index out of range for channels {self.channels}")
        mean = np.asarray(payload["feature_mean"], dtype=np.float64)
        scale = np.asarray(payload["feature_scale"], dtype=np.float64)
        if mean.shape != (n_in,) or scale.shape != (n_in,):
            raise ValueError(f"checkpoint: feature_mean/feature_scale must have {n_in} values")
        self.register_buffer("mask_channel", torch.as_tensor(mask[:, 0]))
        self.register_buffer("mask_indicator", torch.as_tensor(mask[:, 1]))
        self._init_model_inputs(mask)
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
            "input": (f"float [batch, {len(self.channels)}, {self.segment_samples}] raw windows, "
                      f"channels {self.channels}"),
            "output": f"float64 [batch, {len(self.class_names)}] class probabilities, columns {self.class_names}",
        }
        if self.threshold is not None:
            self.metadata.update(
                threshold=self.threshold, threshold_rule=payload.get("threshold_rule"),
                target_false_alarm_rate=payload.get("target_false_alarm_rate"),
                output=f"float64 [batch, 1] Hotelling T^2 score; anomalous where score > threshold "
                       f"({self.threshold:.6g}), else healthy")

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike) -> GearnetPipeline:
        """The pipeline of an indicator-model checkpoint (ANFIS or scikit-learn).

        Parameters
        ----------
        path : str or os.PathLike
            A ``.ckpt`` written by ``train.py``, read by
            :func:`gearnet.deploy.checkpoints.load_checkpoint_payload` (never fully unpickled).

        Returns
        -------
        GearnetPipeline

        Raises
        ------
        FileNotFoundError
            No such file.
        ValueError
            Not a gearnet checkpoint, or a payload that fails validation (one line naming the
            file and the key).  A signal model's checkpoint needs
            :func:`gearnet.deploy.signal_pipeline.load_pipeline`.
        """
        return cls(load_checkpoint_payload(path), source=f"checkpoint {path}")

    def _init_model_inputs(self, mask: np.ndarray) -> None:
        """The indicators to compute (``feature_set = "paper"``): one pass over the channels the
        model reads (``input_channels``), computing the indicators any of them needs
        (``input_names``: fewer, larger operations than one pass per channel, which is what
        counts at these sizes), and the column of each model input in its output (``input_index``)."""
        from gearnet.features.indicators import INDICATORS, N_INDICATORS, IndicatorWorkspace

        self.workspace = IndicatorWorkspace()  # eager: scratch buffers reused call after call
        self.input_names: tuple[str, ...] | None = None
        if self.feature_set != "paper":
            return
        if mask[:, 1].min() < 0 or mask[:, 1].max() >= N_INDICATORS:
            raise ValueError(f"checkpoint: mask indicator index out of range [0, {N_INDICATORS})")
        chans = sorted({int(c) for c in mask[:, 0]})
        inds = sorted({int(i) for i in mask[:, 1]})
        self.input_names = tuple(INDICATORS[i] for i in inds)
        self.input_channels = chans
        # a contiguous run of channels is a view of the window; others are gathered
        self.input_slice = (chans[0], chans[-1] + 1) if chans == list(range(chans[0], chans[-1] + 1)) else None
        self.register_buffer("input_channel_index", torch.as_tensor(chans))
        self.register_buffer("input_index", torch.as_tensor(
            [chans.index(int(c)) * len(inds) + inds.index(int(i)) for c, i in mask]))

    def features(self, x: torch.Tensor, pulses=None) -> torch.Tensor:
        """Standardised model inputs ``[B, n_features]`` for raw windows ``x`` (``pulses``: see
        :meth:`set_features`)."""
        return self.scaling(self.raw_inputs(x, pulses))

    def raw_inputs(self, x: torch.Tensor, pulses=None) -> torch.Tensor:
        """The model inputs before scaling ``[B, n_features]`` for raw windows ``x``."""
        return self._inputs_and_extremes(x, pulses)[0]

    def _inputs_and_extremes(self, x: torch.Tensor, pulses=None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(raw model inputs [B, n], max [B, C], min [B, C])`` of windows ``x``: the largest and
        smallest sample of every channel, found once for the indicators' peak and the flat check
        (``pulses``: see :meth:`set_features`)."""
        x = x.to(torch.float64)
        hi, lo = x.amax(-1), x.amin(-1)
        if self.input_names is None:
            F = self.set_features(x, pulses)
            f = F[:, self.mask_channel, self.mask_indicator]
        else:
            from gearnet.features.indicators import compute_indicators

            if self.input_slice is not None:
                a, b = self.input_slice
                xs, ext = x[:, a:b], (hi[:, a:b], lo[:, a:b])
            else:
                idx = self.input_channel_index
                xs, ext = x.index_select(1, idx), (hi.index_select(1, idx), lo.index_select(1, idx))
            F = compute_indicators(xs, self.settings, indicators=self.input_names, workspace=self.workspace,
                                   extremes=ext)
            f = F.reshape(x.shape[0], -1)[:, self.input_index]
        return f.to(self.feature_mean.dtype), hi, lo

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
        # how the training files were read (columns, tachometer, rate) and the training speeds [Hz]
        self.recording: dict[str, Any] = dict(payload.get("recording") or {})
        self.training_speeds_hz = payload.get("training_speeds_hz")

    def set_shaft_hz(self, shaft_hz: float | None) -> None:
        """Shaft speed (Hz) the gear metrics use (``gearnet predict --shaft-hz``); None keeps the checkpoint's."""
        if shaft_hz is not None:
            if not (float(shaft_hz) > 0 and math.isfinite(float(shaft_hz))):
                raise ValueError(f"--shaft-hz must be a positive number of Hz, got {shaft_hz!r}")
            # the mesh must be resolved at this speed, and the trained grid fine enough (every shaft)
            check_speed_fits_grid(self, [float(shaft_hz)], self.fs_hz, f"--shaft-hz {float(shaft_hz):g}")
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
            parts.append(compute_indicators(x, self.settings, workspace=self.workspace))
        kind = "orders" if self.feature_set == "orders" else "gear"
        from_tsa, n_cols = None, None
        if kind == "orders":
            from gearnet.features.shafts import ORDER_FEATURES, orders_from_tsa

            from_tsa, n_cols = orders_from_tsa, len(ORDER_FEATURES)
        angle = {} if from_tsa is None else {"from_tsa": from_tsa, "n_columns": n_cols}
        if self.feature_set in ("gear", "all", "orders") and self.gear_settings.shafts:  # per shaft of a gear train
            from gearnet.features.shafts import compute_shaft_metrics

            if pulses is None and self.shaft_hz is None:
                raise ValueError(f"this checkpoint uses features.set={self.feature_set}, which needs the shaft "
                                 "speed: give it with --shaft-hz (Hz) or a tachometer with --tacho-column")
            parts.append(compute_shaft_metrics(
                x, self.fs_hz, self.gear_settings.shafts, self.gear_settings,
                shaft_hz=self.shaft_hz if pulses is None else None,
                pulses=None if pulses is None else list(pulses[0]),
                pulses_per_rev=1 if pulses is None else int(pulses[1]), kind=kind))
        elif self.feature_set in ("gear", "all", "orders") and pulses is not None:
            from gearnet.features.gear_metrics import compute_gear_metrics

            parts.append(compute_gear_metrics(x, self.fs_hz, None, self.gear_settings, pulses=list(pulses[0]),
                                              pulses_per_rev=int(pulses[1]), **angle))
        elif self.feature_set in ("gear", "all", "orders"):
            if self.shaft_hz is None:
                raise ValueError(f"this checkpoint uses features.set={self.feature_set}, which needs the shaft "
                                 "speed: give it with --shaft-hz (Hz)")
            parts.append(gear_metrics_one_speed(x, self.fs_hz, self.shaft_hz, self.gear_settings, **angle))
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Probabilities ``[B, n_classes]`` (float64) for raw windows ``x [B, C, S]``: :meth:`head`
        of :meth:`features` (the graph the export traces; the shape is not checked here).  Every
        output of a window holding a NaN or an infinity is NaN (:func:`nan_where_not_finite`)."""
        return self.head(self.features(x)) + nan_where_not_finite(x)

    def head(self, z: torch.Tensor) -> torch.Tensor:
        """Probabilities ``[B, n_classes]`` for scaled model inputs ``z`` (the output of :meth:`features`);
        for a one-class checkpoint the score ``[B, 1]`` (:meth:`oneclass_score`)."""
        if self.threshold is not None:
            return self.oneclass_score(z)
        if self.sklearn_model is not None:
            return self.sklearn_proba(z)
        out = self.layer(z)
        if self._regression:
            return torch.softmax(-((out - self.class_codes) ** 2) * self.code_inv_2s2, dim=1)
        return torch.softmax(out, dim=1)

    def oneclass_score(self, z: torch.Tensor) -> torch.Tensor:
        """The Hotelling T^2 ``[B, 1]`` of scaled model inputs ``z``: ``(z - mean)^T S^-1 (z - mean)``."""
        d = z - self.oneclass_mean
        return ((d @ self.oneclass_precision) * d).sum(dim=1, keepdim=True)

    def check_windows(self, x: torch.Tensor | np.ndarray) -> None:
        """Raise unless ``x`` is ``[B, len(channels), segment_samples]``."""
        shape = tuple(x.shape)
        if len(shape) != 3 or shape[1:] != (len(self.channels), self.segment_samples):
            raise ValueError(
                f"windows must be [batch, {len(self.channels)}, {self.segment_samples}] "
                f"(channels {self.channels}), got {list(shape)}"
            )

    @torch.no_grad()
    def predict_proba(self, x: np.ndarray | torch.Tensor, batch_size: int = PREDICT_BATCH) -> np.ndarray:
        """Probabilities for windows ``x`` as a NumPy array, evaluated in batches."""
        return self.predict_windows(x, batch_size).proba

    @torch.no_grad()
    def predict_with_features(self, x: np.ndarray | torch.Tensor, batch_size: int = PREDICT_BATCH, *,
                              pulses=None, pulses_per_rev: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """``(probabilities [B, n_classes], scaled model inputs [B, n_features])`` for windows ``x``
        (``pulses``: per-window tachometer pulse times for the gear metrics' TSA)."""
        out = self.predict_windows(x, batch_size, pulses=pulses, pulses_per_rev=pulses_per_rev)
        return out.proba, out.inputs

    @torch.no_grad()
    def predict_windows(self, x: np.ndarray | torch.Tensor, batch_size: int = PREDICT_BATCH,
                        timer: StageTimer | None = None, *, pulses=None,
                        pulses_per_rev: int = 1) -> WindowPredictions:
        """Probabilities, scaled model inputs and flat-channel flags of windows ``x``, batch by batch,
        the features computed once (``gearnet predict`` checks them with its domain guard).
        ``timer`` (a :class:`~gearnet.utils.timing.StageTimer`) gets the seconds of the stages
        ``indicators`` (with each channel's max and min), ``scaling``, ``model`` and ``flat check``.
        ``pulses``: per-window tachometer pulse times (``pulses_per_rev`` a revolution) for the TSA
        of the gear metrics; None: the checkpoint's shaft speed."""
        from gearnet.deploy.domain_guard import flat_from_range

        self.check_windows(x)
        x = torch.as_tensor(np.asarray(x) if not torch.is_tensor(x) else x)
        n = x.shape[0]
        proba = np.empty((n, len(self.class_names)))
        inputs = np.empty((n, int(self.feature_mean.shape[0])))
        flat = np.empty((n, len(self.channels)), dtype=bool)
        score = None if self.threshold is None else np.empty(n)
        for i in range(0, n, int(batch_size)):
            xb = x[i : i + int(batch_size)]
            with stage(timer, "indicators"):
                pb = None if pulses is None else (pulses[i : i + xb.shape[0]], pulses_per_rev)
                f, hi, lo = self._inputs_and_extremes(xb, pb)
            with stage(timer, "scaling"):
                z = self.scaling(f)
            with stage(timer, "model"):
                if score is None:
                    proba[i : i + xb.shape[0]] = self.head(z).cpu().numpy()
                else:  # one-class: the score, and the one-hot of [healthy, anomalous]
                    s = self.oneclass_score(z)[:, 0].cpu().numpy()
                    score[i : i + xb.shape[0]] = s
                    proba[i : i + xb.shape[0]] = np.stack([s <= self.threshold, s > self.threshold], axis=1)
            inputs[i : i + xb.shape[0]] = z.cpu().numpy()
            with stage(timer, "flat check"):  # from the extremes the indicators used
                flat[i : i + xb.shape[0]] = flat_from_range(hi.cpu().numpy(), lo.cpu().numpy())
        bad = ~np.isfinite(proba).all(axis=1)
        if bad.any():  # never a NaN prediction: a finite checkpoint on finite features gives none
            k = int(np.flatnonzero(bad)[0])
            cause = ("its features are not finite" if not np.isfinite(inputs[k]).all()
                     else f"the {self.model_name} model gave non-finite outputs")
            raise ValueError(f"{self.source}: {int(bad.sum())} of {len(bad)} windows got non-finite "
                             f"probabilities (first: window {k}: {cause}); no prediction is made from them")
        return WindowPredictions(proba, inputs, flat, score)

    def metadata_json(self) -> str:
        """:attr:`metadata` (class names, channels, window, rate, model, features, input and
        output) as the JSON text stored in exported files."""
        return json.dumps(self.metadata)


def check_speed_fits_grid(pipeline, speeds_hz, fs_hz: float, where: str) -> None:
    """:func:`gearnet.features.gear_metrics.check_angle_grid` of the checkpoint's gear settings on
    every shaft at the slowest of ``speeds_hz``: the mesh below Nyquist and the trained TSA grid
    fine enough, in words for inference (``where`` names what gave the speed).

    Raises
    ------
    ValueError
        One line naming ``where``, the speed, the samples per revolution, the checkpoint's grid.
    """
    if getattr(pipeline, "feature_set", "paper") == "paper" or len(speeds_hz) == 0:
        return
    from gearnet.features.gear_metrics import check_angle_grid
    from gearnet.features.shafts import shaft_settings

    gear = pipeline.gear_settings
    slowest = float(np.min(np.asarray(speeds_hz, dtype=np.float64)))
    for ratio, st in [(sh.ratio, shaft_settings(gear, sh)) for sh in gear.shafts] or [(1.0, gear)]:
        check_angle_grid(float(fs_hz), slowest * ratio, st, fixed_by=where)


def nan_where_not_finite(x: torch.Tensor) -> torch.Tensor:
    """``[B, 1]`` float64: 0 for a window of ``x [B, ...]`` whose samples are all finite, NaN for one
    holding a NaN or an infinity (``(x - x)`` summed over the window: exactly 0, or NaN).

    Added to a pipeline's outputs, it makes every probability (or score) of a non-finite window
    NaN in the eager pipeline and in both exports alike (one operator set: ``Sub``, ``ReduceSum``,
    ``Add``), whatever the model would have made of it; a consumer reads no class from a row that
    is not finite (the exports' contract, docs/recordings.md)."""
    return (x.to(torch.float64) - x.to(torch.float64)).flatten(1).sum(dim=1, keepdim=True)

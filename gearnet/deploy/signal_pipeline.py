"""Raw windows -> class probabilities for the signal models (``model=cnn_anfis``, ``model=cnn``).

:class:`SignalPipeline` is the counterpart of :class:`gearnet.deploy.pipeline.GearnetPipeline`
for a checkpoint whose payload holds a ``signal_model`` (:mod:`gearnet.models.deep.cnn`) instead of an
indicator model.  It has the same interface (``channels``, ``class_names``, ``fs_hz``,
``segment_samples``, ``check_windows``, ``predict_proba``, ``predict_with_features``,
``set_shaft_hz``, ``metadata_json``), so ``gearnet predict`` and its domain guard use either.
Its forward pass, all of it traceable:

1. ``model.input`` at one shaft speed (:class:`gearnet.features.signal_inputs.InputTransform`):
   the raw window, its angle-domain resampling or its TSA residual, float64;
   the speed is the median training speed stored in the checkpoint, or ``--shaft-hz``;
2. per-channel normalisation with the training split's ``input_mean`` / ``input_scale``;
3. the network's features (float32 trunk): ``cnn_anfis`` the normalised learned features (the
   ANFIS inputs), ``cnn`` its hidden layer -- what the domain guard checks against
   ``feature_stats``;
4. the head: the ANFIS layer's class scores or WDCNN's logits -> softmax, float64.

:func:`load_pipeline` reads any gearnet checkpoint and returns the right pipeline;
:func:`export_signal_pipeline` writes one as TorchScript or ONNX (input ``windows``, output
``probabilities``, dynamic batch, metadata as for the indicator pipelines).
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import warnings
from typing import Any

import numpy as np
import torch
from torch import nn

from gearnet.deploy.checkpoints import SIGNAL_MODEL_KEY, load_checkpoint_payload, rate_known
from gearnet.deploy.pipeline import WindowPredictions, nan_where_not_finite

__all__ = ["SignalPipeline", "load_pipeline", "export_signal_pipeline"]


class SignalPipeline(nn.Module):
    """Raw windows ``[B, len(channels), segment_samples]`` -> probabilities ``[B, n_classes]``."""

    def __init__(self, payload: dict[str, Any], source: str = "checkpoint") -> None:
        super().__init__()
        from gearnet.features.gear_metrics import GearSettings
        from gearnet.models.deep.cnn import network_from_dict

        self.source = source
        self.net = network_from_dict(payload[SIGNAL_MODEL_KEY], source)
        self.model_name = str(payload[SIGNAL_MODEL_KEY]["arch"])
        cfg = self.net.config()
        self.channels: list[str] = list(payload["channels"])
        self.store_channels = list(payload["store_channels"]) if payload.get("store_channels") else None
        self.channel_indices = ([int(i) for i in payload["channel_indices"]]
                                if payload.get("channel_indices") is not None else None)
        self.class_names: list[str] = list(payload["class_names"])
        self.fs_hz = float(payload["fs_hz"])
        self.fs_hz_known = rate_known(payload)
        self.segment_samples = int(payload["segment_samples"])
        if cfg["n_classes"] != len(self.class_names):
            raise ValueError(f"{source}: the {self.model_name} network has {cfg['n_classes']} outputs for "
                             f"{len(self.class_names)} classes {self.class_names}")
        if cfg["in_channels"] != len(self.channels):
            raise ValueError(f"{source}: the network takes {cfg['in_channels']} channels, the checkpoint names "
                             f"{len(self.channels)} {self.channels}")
        spec = dict(payload["input"])
        self.input_kind = str(spec.get("kind"))
        self.n_revs = spec.get("n_revs")
        self.gear_settings = GearSettings.from_mapping(spec.get("gear_settings"))
        hz = spec.get("shaft_hz")
        self.shaft_hz: float | None = None if hz is None else float(hz)
        self.output_mode = "classification"
        # no TSA gear metrics: the angle-domain inputs resample at one shaft speed per window
        self.feature_set: str | None = None
        self.speed_source: str | None = None
        self.tacho_pulses_per_rev: int | None = None
        self.recording: dict[str, Any] = dict(payload.get("recording") or {})
        self.training_speeds_hz = payload.get("training_speeds_hz")
        self.training_sha256: list[str] = list(payload.get("training_sha256") or [])  # the training recordings
        self.feature_names = list(payload.get("feature_names") or [])
        self.feature_stats = payload.get("feature_stats")
        self.learned_features = payload.get("learned_features")
        mean = np.asarray(payload["input_mean"], dtype=np.float64)
        scale = np.asarray(payload["input_scale"], dtype=np.float64)
        if mean.shape != (len(self.channels),) or scale.shape != mean.shape or not (scale > 0).all():
            raise ValueError(f"{source}: input_mean / input_scale must hold one value per channel "
                             f"({len(self.channels)}), the scales > 0")
        self.register_buffer("input_mean", torch.as_tensor(mean).reshape(1, -1, 1))
        self.register_buffer("input_scale", torch.as_tensor(scale).reshape(1, -1, 1))
        self._build_transform()
        if self.transform.length != cfg["n_samples"]:
            raise ValueError(f"{source}: model.input={self.input_kind} gives {self.transform.length} samples, "
                             f"the network was built for {cfg['n_samples']}")
        self.n_features = int(self.net.n_features)
        if self.feature_names and len(self.feature_names) != self.n_features:
            raise ValueError(f"{source}: {len(self.feature_names)} feature names for {self.n_features} features")
        self.eval()

    def _build_transform(self) -> None:
        from gearnet.features.signal_inputs import InputTransform

        if self.input_kind != "raw" and self.shaft_hz is None:
            raise ValueError(f"this checkpoint uses model.input={self.input_kind}, which needs the shaft speed: "
                             "give it with --shaft-hz (Hz)")
        self.transform = InputTransform(self.input_kind, self.segment_samples, fs_hz=self.fs_hz,
                                        shaft_hz=self.shaft_hz, gear=self.gear_settings, n_revs=self.n_revs).to(
            self.input_mean.device)

    @property
    def metadata(self) -> dict[str, Any]:
        """What an exported file stores about the pipeline: class names, channels, window length,
        rate, model and its input kind, speed, feature names, input and output shapes."""
        return {
            "class_names": self.class_names, "channels": self.channels, "store_channels": self.store_channels,
            "channel_indices": self.channel_indices, "segment_samples": self.segment_samples,
            "fs_hz": self.fs_hz, "fs_hz_known": self.fs_hz_known, "output_mode": self.output_mode,
            "model": self.model_name, "model_input": self.input_kind, "n_revs": self.n_revs,
            "gear_settings": self.gear_settings.to_dict(), "shaft_hz": self.shaft_hz,
            "feature_names": self.feature_names, "learned_features": self.learned_features,
            "input": (f"float [batch, {len(self.channels)}, {self.segment_samples}] raw windows, "
                      f"channels {self.channels}"),
            "output": f"float64 [batch, {len(self.class_names)}] class probabilities, columns {self.class_names}",
        }

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike) -> SignalPipeline:
        """The pipeline of a signal-model checkpoint (``model=cnn_anfis`` or ``cnn``).

        Parameters
        ----------
        path : str or os.PathLike
            A ``.ckpt`` written by ``train.py``, read by
            :func:`gearnet.deploy.checkpoints.load_checkpoint_payload` (never fully unpickled).

        Returns
        -------
        SignalPipeline

        Raises
        ------
        FileNotFoundError
            No such file.
        ValueError
            Not a gearnet checkpoint, or a payload whose network, channels, classes or input
            normalisation do not fit together.
        """
        return cls(load_checkpoint_payload(path), source=f"checkpoint {path}")

    def set_shaft_hz(self, shaft_hz: float | None) -> None:
        """Shaft speed (Hz) of the angle-domain input (``gearnet predict --shaft-hz``); None keeps the checkpoint's."""
        if shaft_hz is None:
            return
        if not (float(shaft_hz) > 0 and math.isfinite(float(shaft_hz))):
            raise ValueError(f"--shaft-hz must be a positive number of Hz, got {shaft_hz!r}")
        self.shaft_hz = float(shaft_hz)
        if self.input_kind != "raw":
            self._build_transform()

    # -- forward ---------------------------------------------------------------------------------
    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The head's inputs ``[B, n_features]`` (float64) for raw windows ``x``."""
        z = (self.transform(x.to(torch.float64)) - self.input_mean) / self.input_scale
        return self.net.features(z.to(torch.float32)).to(torch.float64)

    def head(self, z: torch.Tensor) -> torch.Tensor:
        """Probabilities ``[B, n_classes]`` for the head's inputs ``z`` (the output of :meth:`features`)."""
        if self.model_name == "cnn_anfis":
            return torch.softmax(self.net.head(z), dim=1)
        return torch.softmax(self.net.head(z.to(torch.float32)).to(torch.float64), dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Probabilities ``[B, n_classes]`` (float64) for raw windows ``x [B, C, S]``: :meth:`head`
        of :meth:`features` (the graph the export traces); every probability of a window holding a NaN
        or an infinity is NaN (:func:`gearnet.deploy.pipeline.nan_where_not_finite`)."""
        return self.head(self.features(x)) + nan_where_not_finite(x)

    def check_windows(self, x: torch.Tensor | np.ndarray) -> None:
        """Raise unless ``x`` is ``[B, len(channels), segment_samples]``."""
        shape = tuple(x.shape)
        if len(shape) != 3 or shape[1:] != (len(self.channels), self.segment_samples):
            raise ValueError(f"windows must be [batch, {len(self.channels)}, {self.segment_samples}] "
                             f"(channels {self.channels}), got {list(shape)}")

    @torch.no_grad()
    def predict_proba(self, x: np.ndarray | torch.Tensor, batch_size: int = 256) -> np.ndarray:
        """Probabilities ``[B, n_classes]`` for windows ``x [B, C, S]`` as a NumPy array, evaluated
        ``batch_size`` windows at a time (raises ``ValueError`` for windows of the wrong shape)."""
        return self.predict_with_features(x, batch_size)[0]

    @torch.no_grad()
    def predict_with_features(self, x: np.ndarray | torch.Tensor,
                              batch_size: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """``(probabilities [B, n_classes], head inputs [B, n_features])`` for windows ``x``."""
        out = self.predict_windows(x, batch_size)
        return out.proba, out.inputs

    @torch.no_grad()
    def predict_windows(self, x: np.ndarray | torch.Tensor, batch_size: int = 256, timer=None, *,
                        pulses=None, pulses_per_rev: int = 1) -> WindowPredictions:
        """Probabilities, head inputs and flat-channel flags of windows ``x``, batch by batch (as
        :meth:`gearnet.deploy.pipeline.GearnetPipeline.predict_windows`; ``timer`` gets the stages
        ``model`` and ``flat check``).  ``pulses``: tachometer pulses are not used by these models
        (``model.input=raw`` needs no angle; ``angle`` / ``residual`` resample at the shaft speed),
        so they are refused for the angle-domain inputs rather than silently ignored."""
        from gearnet.deploy.domain_guard import flat_from_range
        from gearnet.utils.timing import stage

        if pulses is not None and self.input_kind != "raw":
            raise ValueError(f"this {self.model_name} checkpoint (model.input={self.input_kind}) resamples each "
                             "window at one shaft speed, not at tachometer pulses: drop --tacho-column and give "
                             "--shaft-hz")
        self.check_windows(x)
        x = torch.as_tensor(np.asarray(x) if not torch.is_tensor(x) else x)
        n = x.shape[0]
        proba = np.empty((n, len(self.class_names)))
        inputs = np.empty((n, self.n_features))
        flat = np.empty((n, len(self.channels)), dtype=bool)
        for i in range(0, n, int(batch_size)):
            xb = x[i : i + int(batch_size)].to(torch.float64)
            with stage(timer, "model"):
                z = self.features(xb)
                proba[i : i + xb.shape[0]] = self.head(z).cpu().numpy()
            inputs[i : i + xb.shape[0]] = z.cpu().numpy()
            with stage(timer, "flat check"):
                flat[i : i + xb.shape[0]] = flat_from_range(xb.amax(-1).cpu().numpy(), xb.amin(-1).cpu().numpy())
        return WindowPredictions(proba, inputs, flat)

    def metadata_json(self) -> str:
        """:attr:`metadata` as the JSON text stored in exported files."""
        return json.dumps(self.metadata)


def load_pipeline(path: str | os.PathLike):
    """The inference pipeline of any gearnet checkpoint: :class:`SignalPipeline` for a signal
    model, else :class:`gearnet.deploy.pipeline.GearnetPipeline`."""
    payload = load_checkpoint_payload(path)
    if SIGNAL_MODEL_KEY in payload:
        return SignalPipeline(payload, source=f"checkpoint {path}")
    from gearnet.deploy.pipeline import GearnetPipeline

    return GearnetPipeline(payload, source=f"checkpoint {path}")


def export_signal_pipeline(pipeline: SignalPipeline, out: str | os.PathLike, fmt: str = "torchscript",
                           *, opset: int = 17, overwrite: bool = True) -> pathlib.Path:
    """Write ``pipeline`` as TorchScript (traced; metadata in the extra file ``gearnet.json``) or
    ONNX (legacy exporter, dynamic batch axis; metadata in ``metadata_props["gearnet"]``), through
    :func:`gearnet.utils.atomic.atomic_path` (without ``overwrite`` an output that exists by the
    end, another writer's, is kept and this one refused)."""
    from gearnet.deploy.export import WindowCheck
    from gearnet.utils.atomic import atomic_path

    if fmt not in ("torchscript", "onnx"):
        raise ValueError(f"format must be one of ['torchscript', 'onnx'], got {fmt!r}")
    out = pathlib.Path(out)
    pipeline = pipeline.eval()
    example = torch.randn(2, len(pipeline.channels), pipeline.segment_samples, dtype=torch.float64,
                          generator=torch.Generator().manual_seed(0))
    with atomic_path(out, overwrite=overwrite, what="export") as tmp, warnings.catch_warnings():
        # benign here: tracer notes on the fixed window length and shape checks, exporter notices
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.filterwarnings("ignore", message="Exporting aten::index operator")
        warnings.filterwarnings("ignore", message="Constant folding - Only steps=1")  # the reflect padding
        if fmt == "torchscript":
            with torch.no_grad():
                traced = torch.jit.trace(pipeline, (example,), check_trace=False)
            checked = torch.jit.script(WindowCheck(traced, len(pipeline.channels), pipeline.segment_samples))
            torch.jit.save(checked, str(tmp), _extra_files={"gearnet.json": pipeline.metadata_json()})
        else:
            import onnx

            torch.onnx.export(pipeline, (example,), str(tmp), dynamo=False, opset_version=opset,
                              input_names=["windows"], output_names=["probabilities"],
                              dynamic_axes={"windows": {0: "batch"}, "probabilities": {0: "batch"}})
            model = onnx.load(str(tmp))
            entry = model.metadata_props.add()
            entry.key, entry.value = "gearnet", pipeline.metadata_json()
            onnx.save(model, str(tmp))
    return out

"""Data side of the signal models (``model=cnn_anfis``, ``model=cnn``): windows as model inputs.

The split is the one :func:`gearnet.training.data.prepare_data` drew for this repeat (the same
function as for the indicator models, so every protocol and every repeat seed gives the same
train / validation / test segments to every model).  On top of it:

1. the windows of the checkpoint's channels (``features.channels``, default all) are read from
   the store and turned into ``model.input`` (``raw``, ``angle`` or ``residual``;
   :mod:`gearnet.features.signal_inputs`), with each segment's shaft speed from the speed source
   of the gear metrics (:func:`gearnet.features.feature_sets.segment_shaft_hz`);
2. each channel is normalised with the mean and standard deviation of the **training** split's
   inputs (stored in the checkpoint), float32;
3. for naming the learned features (:mod:`gearnet.models.deep.feature_naming`): the 13 indicators of
   the training windows and, where the rate and the speed are known, the 8 gear metrics (over the
   whole revolutions the windows hold, at least one).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from gearnet.store import SignalStore
from gearnet.training.data import PreparedData
from gearnet.training.model_settings import SignalSettings
from gearnet.training.prepare import FeatureSettings

__all__ = ["SignalInputs", "segment_speeds", "build_inputs"]

log = logging.getLogger("gearnet.train")


@dataclass
class SignalInputs:
    """A signal model's inputs for every side of one repeat's split, normalised, float32.

    Parameters
    ----------
    kind : str
        ``model.input``: ``raw``, ``angle`` or ``residual``.
    x_train, y_train : torch.Tensor
        The whole training split's inputs [n, C, L] and labels [n].
    x_fit, y_fit : torch.Tensor
        The training split minus the validation carve-out.
    x_val, y_val : torch.Tensor
        The validation carve-out.
    x_test, y_test : torch.Tensor
        The test split.
    metadata : dict
        The checkpoint's inference metadata (the input's kind, length, normalisation).
    candidates : numpy.ndarray or None
        Known features of the training windows [n_train, m] (for naming the learned ones).
    candidate_names : list of str
        Their names.
    candidate_note : str
        Which known features they are.
    """

    kind: str
    x_train: torch.Tensor        # normalised model inputs of the whole training split [n, C, L]
    y_train: torch.Tensor
    x_fit: torch.Tensor          # training minus the validation carve-out
    y_fit: torch.Tensor
    x_val: torch.Tensor
    y_val: torch.Tensor
    x_test: torch.Tensor
    y_test: torch.Tensor
    metadata: dict[str, Any]     # checkpoint metadata (inference)
    candidates: np.ndarray | None = None  # known features of the training windows [n_train, m]
    candidate_names: list[str] = field(default_factory=list)
    candidate_note: str = ""

    @property
    def in_channels(self) -> int:
        """Input channels ``C``."""
        return int(self.x_train.shape[1])

    @property
    def length(self) -> int:
        """Input length ``L`` [samples]."""
        return int(self.x_train.shape[2])


def _gear_settings(features: FeatureSettings):
    from gearnet.features.gear_metrics import GearSettings

    return GearSettings.from_mapping(features.gear)


def segment_speeds(features: FeatureSettings, shaft_hz: float | None, store: SignalStore, gear) -> np.ndarray:
    """Shaft speed of every store segment, from the speed source of the gear metrics.

    Parameters
    ----------
    features : FeatureSettings
        The ``features`` group (``features.speed_estimate``).
    shaft_hz : float or None
        ``data.shaft_hz``: the shaft speed where the store gives none [Hz].
    store : SignalStore
        The run's store.
    gear : GearSettings
        The gear metrics' settings (the monitored gear's teeth).

    Returns
    -------
    numpy.ndarray
        Shaft speed per segment [Hz].

    Raises
    ------
    ValueError
        No speed source (:func:`gearnet.features.feature_sets.segment_shaft_hz`).
    """
    from gearnet.features.feature_sets import segment_shaft_hz

    return segment_shaft_hz(store, shaft_hz=shaft_hz, estimate=features.speed_estimate, teeth=gear.teeth)


def _check_rate(store: SignalStore, kind: str) -> None:
    if int(store.attrs.get("fs_hz_known", 1)) == 0:
        raise ValueError(
            f"model.input={kind} resamples to the shaft angle and needs the sampling rate, but the rate of "
            f"{store.path} is unknown (fs_hz_known = 0): give it (data.fs_hz=... for data=spectraquest) and the "
            f"shaft speed (data.shaft_hz=...), or use model.input=raw"
        )


def build_inputs(signal: SignalSettings, features: FeatureSettings, shaft_hz: float | None,
                 data: PreparedData) -> SignalInputs:
    """Model inputs of every side of this repeat's split (see the module docstring).

    Parameters
    ----------
    signal : SignalSettings
        The model's settings (``model.input``, ``model.input_revolutions``).
    features : FeatureSettings
        The ``features`` group (gear metrics, speed estimate).
    shaft_hz : float or None
        ``data.shaft_hz`` [Hz].
    data : PreparedData
        The repeat's data (store, split, channels).

    Returns
    -------
    SignalInputs

    Raises
    ------
    ValueError
        An angle-domain input on a store of unknown rate, ``model.input_revolutions`` beyond the
        windows, a constant training channel.
    """
    from gearnet.features.signal_inputs import check_input_kind, compute_inputs, whole_revolutions

    kind = check_input_kind(signal.input)
    store = SignalStore(data.store_path)
    channel_idx = [store.channel_names.index(c) for c in data.channels]  # every training channel
    gear = _gear_settings(features)
    fs = float(store.fs_hz)
    speeds = None
    n_revs = None
    if kind != "raw":
        _check_rate(store, kind)
        speeds = segment_speeds(features, shaft_hz, store, gear)
        wanted = signal.input_revolutions
        n_revs = whole_revolutions(store.segment_samples, fs,
                                   speeds[np.concatenate([data.split.train, data.split.test])])
        if wanted is not None:
            if not (isinstance(wanted, int) and not isinstance(wanted, bool) and 1 <= wanted <= n_revs):
                raise ValueError(f"model.input_revolutions={wanted!r}: expected an integer in [1, {n_revs}] "
                                 f"(the whole revolutions every window holds) or null")
            n_revs = int(wanted)

    def inputs(idx: np.ndarray) -> torch.Tensor:
        x = store.read(np.asarray(idx, dtype=np.int64))[:, channel_idx, :]
        return compute_inputs(x, kind, fs_hz=fs, shaft_hz=None if speeds is None else speeds[idx], gear=gear,
                              n_revs=n_revs)

    raw_train = inputs(data.split.train)
    mean = raw_train.mean(dim=(0, 2))
    scale = raw_train.std(dim=(0, 2))
    if not torch.isfinite(scale).all() or (scale <= 0).any():
        raise ValueError(f"model.input={kind}: a channel of the training inputs is constant (std {scale.tolist()})")

    def norm(x: torch.Tensor) -> torch.Tensor:
        return ((x - mean[None, :, None]) / scale[None, :, None]).to(torch.float32)

    yt = {k: torch.as_tensor(np.asarray(v), dtype=torch.long) for k, v in
          (("train", data.y_train), ("fit", data.y_fit), ("val", data.y_val), ("test", data.y_test))}
    metadata = dict(data.metadata)
    for key in ("mask", "feature_mean", "feature_scale", "scaling", "feature_names", "feature_stats",
                "feature_set", "gear_settings", "shaft_hz"):
        metadata.pop(key, None)  # the indicator pipeline's selection: not this model's inputs
    metadata.update({
        "channels": list(data.channels),  # a signal model reads every channel it was trained on
        "channel_indices": channel_idx,
        "input": {"kind": kind, "length": int(raw_train.shape[2]), "samples_per_rev": gear.samples_per_rev,
                  "n_revs": n_revs, "gear_settings": gear.to_dict(),
                  "shaft_hz": None if speeds is None else float(np.median(speeds[data.split.train]))},
        "input_mean": mean.tolist(),
        "input_scale": scale.tolist(),
        "output_mode": "classification",
        "class_codes": None,
    })
    out = SignalInputs(
        kind=kind, x_train=norm(raw_train), y_train=yt["train"],
        x_fit=norm(inputs(data.fit_idx)), y_fit=yt["fit"],
        x_val=norm(inputs(data.val_idx)), y_val=yt["val"],
        x_test=norm(inputs(data.split.test)), y_test=yt["test"],
        metadata=metadata,
    )
    _add_candidates(out, lambda: segment_speeds(features, shaft_hz, store, gear), store, data, channel_idx, gear,
                    speeds)
    store.close()
    return out


def _add_candidates(out: SignalInputs, speeds_of, store: SignalStore, data: PreparedData,
                    channel_idx: list[int], gear, speeds: np.ndarray | None) -> None:
    """The 13 indicators (and the gear metrics where possible) of the raw training windows."""
    import dataclasses

    from gearnet.features.gear_metrics import GEAR_METRICS, compute_gear_metrics
    from gearnet.features.indicators import INDICATORS, IndicatorSettings, compute_indicators

    x = store.read(np.asarray(data.split.train, dtype=np.int64))[:, channel_idx, :].astype(np.float64)
    channels = [store.channel_names[i] for i in channel_idx]
    settings = IndicatorSettings(**(data.metadata.get("indicator_settings") or {}))
    parts = [np.asarray(compute_indicators(x, settings))]
    names = [list(INDICATORS)]
    note = "the 13 indicators"
    if int(store.attrs.get("fs_hz_known", 1)) == 0:
        note += " (no gear metrics: the sampling rate is unknown)"
    else:
        try:
            hz = speeds if speeds is not None else speeds_of()
            hz = hz[data.split.train]
            from gearnet.features.signal_inputs import whole_revolutions

            revs = whole_revolutions(store.segment_samples, float(store.fs_hz), hz)
            g = dataclasses.replace(gear, min_revolutions=min(gear.min_revolutions, revs))
            parts.append(np.asarray(compute_gear_metrics(x, float(store.fs_hz), hz, g)))
            names.append(list(GEAR_METRICS))
            note += " and the 8 gear metrics"
        except ValueError as exc:  # no speed, too short a window, too coarse an angle grid
            note += f" (no gear metrics: {str(exc).splitlines()[0][:160]})"
    F = np.concatenate(parts, axis=-1)  # [n, C, m]
    per = [n for group in names for n in group]
    multi = len(channels) > 1
    out.candidate_names = [f"{c}:{n}" if multi else n for c in channels for n in per]
    out.candidates = F.reshape(F.shape[0], -1)
    out.candidate_note = note

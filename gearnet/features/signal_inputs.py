"""What the signal models (``model=cnn_anfis``, ``model=cnn``) see of a window: ``model.input``.

``raw``
    the window as stored, ``[B, C, N]``.
``angle``
    the window resampled to the shaft angle: its first ``n_revs`` whole revolutions of the shaft
    carrying the monitored gear, at ``samples_per_rev`` equally spaced angles
    (:func:`gearnet.features.angle.resample_to_angle`, the resampling of the gear metrics, with
    the speed source of the gear metrics: ``data.shaft_hz``, the store's per-segment speed, or
    the spectrum estimate; :func:`gearnet.features.feature_sets.segment_shaft_hz`),
    ``[B, C, n_revs * samples_per_rev]``.  Sample ``j`` lies at ``360 j / samples_per_rev``
    degrees from the window's first sample.
``residual``
    the TSA residual: the mean of those revolutions (the time-synchronous average) minus its
    mean and its regular orders (mesh harmonics and the first shaft orders, as the gear metrics'
    residual ``e``, :mod:`gearnet.features.gear_metrics`), ``[B, C, samples_per_rev]``.

Two paths compute the same thing:

* :func:`compute_inputs` -- the batch path of training, one speed per window (sparse
  interpolation operators per distinct speed, as the gear metrics);
* :class:`InputTransform` -- an ``nn.Module`` at one speed (the checkpoint's, or
  ``gearnet predict --shaft-hz``), written with gathers and matrix products only, so that it
  traces into TorchScript and ONNX.  Its interpolation weights are those of the batch path's
  operator (read out of it, not recomputed), and the residual is a projection on the orthonormal
  cosine/sine basis of the regular orders, which equals the FFT mask of the gear metrics because
  the DFT basis is orthogonal; the tests hold the two paths and the FFT definition to each other.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from gearnet.features.angle import (
    SINC_HALF_TAPS,
    _interpolation_operator,
    check_revolutions,
    resample_to_angle,
    revolutions_in_window,
    synchronous_average,
)
from gearnet.features.gear_metrics import GearSettings, check_angle_grid

__all__ = [
    "INPUT_KINDS", "check_input_kind", "input_length", "whole_revolutions", "regular_basis", "tsa_residual",
    "compute_inputs", "InputTransform",
]

INPUT_KINDS: tuple[str, ...] = ("raw", "angle", "residual")


def check_input_kind(kind: str) -> str:
    """``kind`` if it is one of :data:`INPUT_KINDS` (a signal model's ``model.input``).

    Parameters
    ----------
    kind : str
        The input kind.

    Returns
    -------
    str
        ``kind``.

    Raises
    ------
    ValueError
        If ``kind`` is not one of :data:`INPUT_KINDS`.

    Examples
    --------
    >>> check_input_kind("raw")
    'raw'
    """
    if kind not in INPUT_KINDS:
        raise ValueError(f"model.input must be one of {list(INPUT_KINDS)}, got {kind!r}")
    return kind


def input_length(kind: str, segment_samples: int, samples_per_rev: int | None = None,
                 n_revs: int | None = None) -> int:
    """Length of the model input for windows of ``segment_samples``."""
    check_input_kind(kind)
    if kind == "raw":
        return int(segment_samples)
    if samples_per_rev is None or (kind == "angle" and n_revs is None):
        raise ValueError(f"model.input={kind} needs samples_per_rev and the revolution count")
    return int(samples_per_rev) * (int(n_revs) if kind == "angle" else 1)


def whole_revolutions(segment_samples: int, fs_hz: float, shaft_hz: np.ndarray, min_revolutions: int = 1) -> int:
    """Whole revolutions every window holds (the slowest window decides); refused below
    ``min_revolutions``, naming the window length needed."""
    check_revolutions(int(segment_samples), float(fs_hz), shaft_hz, int(min_revolutions),
                      what="model.input=angle|residual")
    return int(np.min(revolutions_in_window(int(segment_samples), float(fs_hz), np.asarray(shaft_hz, float))))


def regular_basis(settings: GearSettings, dtype=torch.float64) -> torch.Tensor:
    """Orthonormal basis ``[L, P]`` of the regular orders of a revolution of ``L = samples_per_rev``
    samples (cosine and sine per order; the Nyquist order has a cosine only)."""
    L = settings.samples_per_rev
    n = torch.arange(L, dtype=torch.float64)
    cols = []
    for k in settings.regular_orders():
        arg = 2.0 * math.pi * k * n / L
        if 2 * k == L:
            cols.append(torch.cos(arg) / math.sqrt(L))
        else:
            cols += [torch.cos(arg) * math.sqrt(2.0 / L), torch.sin(arg) * math.sqrt(2.0 / L)]
    return torch.stack(cols, 1).to(dtype)


def tsa_residual(tsa: torch.Tensor, basis: torch.Tensor) -> torch.Tensor:
    """Residual of TSA rows ``[..., L]``: minus the mean and the projection on ``basis``."""
    centred = tsa - tsa.mean(-1, keepdim=True)
    return centred - (centred @ basis) @ basis.T


def compute_inputs(x: np.ndarray | torch.Tensor, kind: str, *, fs_hz: float | None = None,
                   shaft_hz: np.ndarray | float | None = None, gear: GearSettings | None = None,
                   n_revs: int | None = None) -> torch.Tensor:
    """Model inputs (float64 ``[B, C, L]``) of windows ``x [B, C, N]``; one speed per window."""
    check_input_kind(kind)
    xt = torch.as_tensor(np.asarray(x) if not torch.is_tensor(x) else x).to(torch.float64)
    if xt.ndim != 3:
        raise ValueError(f"windows must be [batch, channels, samples], got {tuple(xt.shape)}")
    if kind == "raw":
        return xt
    st = gear if gear is not None else GearSettings()
    if fs_hz is None or shaft_hz is None or n_revs is None:
        raise ValueError(f"model.input={kind} needs the sampling rate, the shaft speed and the revolution count")
    hz = np.broadcast_to(np.asarray(shaft_hz, dtype=np.float64).reshape(-1), (xt.shape[0],))
    if xt.shape[0] == 0:
        return torch.empty(0, xt.shape[1], input_length(kind, xt.shape[2], st.samples_per_rev, n_revs),
                           dtype=torch.float64)
    check_revolutions(xt.shape[2], float(fs_hz), hz, int(n_revs), what=f"model.input={kind}")
    check_angle_grid(float(fs_hz), hz, st)
    xa = resample_to_angle(xt, float(fs_hz), torch.as_tensor(hz.copy()), st.samples_per_rev, int(n_revs),
                           operators={})
    if kind == "angle":
        return xa
    return tsa_residual(synchronous_average(xa, st.samples_per_rev), regular_basis(st))


class InputTransform(nn.Module):
    """``[B, C, N] -> [B, C, L]`` for one shaft speed, traceable (TorchScript and ONNX)."""

    def __init__(self, kind: str, segment_samples: int, *, fs_hz: float | None = None,
                 shaft_hz: float | None = None, gear: GearSettings | None = None,
                 n_revs: int | None = None) -> None:
        super().__init__()
        self.kind = check_input_kind(kind)
        self.segment_samples = int(segment_samples)
        st = gear if gear is not None else GearSettings()
        self.samples_per_rev = st.samples_per_rev
        self.n_revs = None if n_revs is None else int(n_revs)
        self.length = input_length(kind, segment_samples, st.samples_per_rev, n_revs)
        if kind == "raw":
            return
        if fs_hz is None or shaft_hz is None or n_revs is None:
            raise ValueError(f"model.input={kind} needs the sampling rate, the shaft speed and the revolution count")
        check_revolutions(self.segment_samples, float(fs_hz), float(shaft_hz), int(n_revs), what=f"model.input={kind}")
        check_angle_grid(float(fs_hz), float(shaft_hz), st)
        m = st.samples_per_rev * int(n_revs)
        speed = torch.tensor(float(shaft_hz), dtype=torch.float64)
        op = _interpolation_operator(self.segment_samples, float(fs_hz), speed, st.samples_per_rev, m, torch.float64)
        taps = 2 * SINC_HALF_TAPS  # every row of the CSR operator holds exactly these many weights
        cols = op.col_indices().reshape(m, taps)
        self.register_buffer("tap_index", cols.T.contiguous())          # [taps, m] into the padded window
        self.register_buffer("tap_weight", op.values().reshape(m, taps).T.contiguous())  # [taps, m]
        if kind == "residual":
            self.register_buffer("basis", regular_basis(st))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Model inputs ``[B, C, L]`` of windows ``x [B, C, segment_samples]`` (float64): ``raw``
        the windows themselves, ``angle`` their resampling to ``samples_per_rev`` points a
        revolution (windowed-sinc taps, reflect-padded ends), ``residual`` the TSA of that with
        its mean and the regular meshing orders removed (:func:`tsa_residual`)."""
        if self.kind == "raw":
            return x
        a = SINC_HALF_TAPS
        b, c, n = x.shape
        padded = torch.nn.functional.pad(x.reshape(b * c, 1, n), (a, a), mode="reflect").reshape(b, c, n + 2 * a)
        out = padded[:, :, self.tap_index[0]] * self.tap_weight[0]
        for j in range(1, self.tap_index.shape[0]):
            out = out + padded[:, :, self.tap_index[j]] * self.tap_weight[j]
        if self.kind == "angle":
            return out
        tsa = out.reshape(b, c, -1, self.samples_per_rev).mean(2)
        return tsa_residual(tsa, self.basis)

"""Healthy statistics of a signal, by one documented method for a recording and a simulation alike.

Every statistic is computed on windows of ``window`` samples (default 2048, the rig's study
window; the mean of each window removed) and reported as the mean over the windows of one
recording or one run group:

* **kurtosis** ``N sum (x - x_bar)^4 / (sum (x - x_bar)^2)^2`` (Pearson, 3 for a Gaussian) and
  **crest factor** ``max |x - x_bar| / RMS``, per window;
* **mesh-harmonic share** (:func:`mesh_share`): the fraction of the power up to the usable band
  ``fs / 2.56`` that lies within ``+- half_width`` shaft orders (default 0.5, i.e. +-15 Hz at
  30 Hz) of the mesh harmonics ``h z f_shaft``, ``h = 1, 2, ...``, from the Welch periodogram of
  the windows (Hann, ``window`` samples, no overlap: each window's periodogram, averaged);
* **spectral shape** (:func:`band_shares`): the shares of the same power in bands of mesh
  orders ``[0, 0.5), [0.5, 1.5), [1.5, 2.5), [2.5, 3.5), [3.5, 5.5)`` x ``z f_shaft`` (what is
  left of the usable band goes to the last), and the spectral centroid in mesh orders.

Frequencies are in Hz of ``fs_hz``; for a recording of unknown rate use the shaft period in
samples (``fs_hz = 1``, ``shaft_hz = 1 / period``): the statistics are the same.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MESH_BANDS", "window_indicators", "welch_windows", "mesh_share", "band_shares",
           "healthy_stats"]

#: Bands of the spectral shape, in mesh orders (multiples of the mesh frequency).
MESH_BANDS = ((0.0, 0.5), (0.5, 1.5), (1.5, 2.5), (2.5, 3.5), (3.5, 5.5))
ANALYSER_FACTOR = 2.56


def _windows(x: np.ndarray, window: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    n = x.shape[-1] // window
    if n < 1:
        raise ValueError(f"a signal of {x.shape[-1]} samples holds no window of {window}")
    w = x[..., : n * window].reshape(x.shape[:-1] + (n, window))
    return w - w.mean(axis=-1, keepdims=True)


def window_indicators(x: np.ndarray, window: int = 2048) -> dict[str, np.ndarray]:
    """Kurtosis and crest factor of each window of ``x [..., N]`` -> ``[..., n_windows]``."""
    w = _windows(x, window)
    m2 = np.mean(w * w, axis=-1)
    m4 = np.mean(w**4, axis=-1)
    safe = np.where(m2 > 0, m2, 1.0)
    return {"kurtosis": np.where(m2 > 0, m4 / safe**2, 0.0),
            "crest": np.where(m2 > 0, np.max(np.abs(w), axis=-1) / np.sqrt(safe), 0.0)}


def welch_windows(x: np.ndarray, fs_hz: float, window: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """``(f [F], psd [..., F])``: the mean of the windows' Hann periodograms (no overlap)."""
    w = _windows(x, window)
    han = np.hanning(window)
    spec = np.abs(np.fft.rfft(w * han, axis=-1)) ** 2 / (fs_hz * np.sum(han**2))
    spec[..., 1:-1] *= 2.0
    return np.fft.rfftfreq(window, 1.0 / fs_hz), spec.mean(axis=-2)


def mesh_share(x: np.ndarray, fs_hz: float, shaft_hz: float, teeth: int, window: int = 2048,
               half_width: float = 0.5) -> np.ndarray:
    """Share of the power up to ``fs / 2.56`` within ``+- half_width`` shaft orders of the mesh
    harmonics (module docstring), ``[...]``."""
    f, p = welch_windows(x, fs_hz, window)
    band = f <= fs_hz / ANALYSER_FACTOR
    order = f / shaft_hz
    near = np.zeros(f.shape, dtype=bool)
    for h in range(1, int(order[band].max() // teeth) + 2):
        near |= np.abs(order - h * teeth) <= half_width
    total = p[..., band].sum(axis=-1)
    return p[..., band & near].sum(axis=-1) / np.where(total > 0, total, 1.0)


def band_shares(x: np.ndarray, fs_hz: float, shaft_hz: float, teeth: int,
                window: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """``(shares [..., len(MESH_BANDS)], centroid [...])`` of the power up to ``fs / 2.56`` in
    :data:`MESH_BANDS` (mesh orders) and its centroid in mesh orders."""
    f, p = welch_windows(x, fs_hz, window)
    band = f <= fs_hz / ANALYSER_FACTOR
    mo = f / (shaft_hz * teeth)
    total = p[..., band].sum(axis=-1)
    safe = np.where(total > 0, total, 1.0)
    shares = []
    for i, (lo, hi) in enumerate(MESH_BANDS):
        top = np.inf if i == len(MESH_BANDS) - 1 else hi
        shares.append(p[..., band & (mo >= lo) & (mo < top)].sum(axis=-1) / safe)
    centroid = (p[..., band] * mo[band]).sum(axis=-1) / safe
    return np.stack(shares, axis=-1), centroid


def healthy_stats(x: np.ndarray, fs_hz: float, shaft_hz: float, teeth: int,
                  window: int = 2048) -> dict[str, float | list[float]]:
    """All of the module's statistics of one signal ``x [N]`` (window means)."""
    ind = window_indicators(x, window)
    shares, centroid = band_shares(x, fs_hz, shaft_hz, teeth, window)
    return {"kurtosis": float(np.mean(ind["kurtosis"])), "crest": float(np.mean(ind["crest"])),
            "mesh_share": float(mesh_share(x, fs_hz, shaft_hz, teeth, window)),
            "bands": [float(v) for v in shares], "centroid": float(centroid),
            "rms": float(np.sqrt(np.mean(_windows(x, window) ** 2)))}

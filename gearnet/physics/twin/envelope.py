"""The transfer-path envelope of a recording (step 2 of :mod:`gearnet.physics.twin.calibration`):
``n_modes`` housing modes whose summed power response ``sum_k A_k w^4 / ((w_k^2 - w^2)^2 +
(2 z_k w_k w)^2)`` fits the log of a channel's Welch spectrum (``scipy.optimize.least_squares``),
started from its largest peaks."""

from __future__ import annotations

import math

import numpy as np
import scipy.ndimage
import scipy.optimize

__all__ = ["fit_envelope"]


def _mode_power(f, fk, zk, ak):
    w, wk = 2 * np.pi * f[None, :], 2 * np.pi * np.asarray(fk)[:, None]
    zk = np.asarray(zk)[:, None]
    return np.asarray(ak)[:, None] * w**4 / ((wk * wk - w * w) ** 2 + (2 * zk * wk * w) ** 2)


def fit_envelope(f_hz: np.ndarray, psd: np.ndarray, n_modes: int, band_hz: tuple[float, float],
                 damping_range: tuple[float, float] = (0.005, 0.3)) -> dict[str, list[float]]:
    """Modes ``{freq_hz, damping, amplitude}`` whose summed power response fits ``log psd``
    over ``band_hz`` (module docstring), amplitudes in the PSD's units per (rad/s)^4 ... (the
    level is set later; only the shape matters).  Started from the ``n_modes`` largest peaks of
    the spectrum smoothed over 1/12 octave."""
    f_hz, psd = np.asarray(f_hz, float), np.asarray(psd, float)
    m = (f_hz >= band_hz[0]) & (f_hz <= band_hz[1]) & (psd > 0)
    f, y = f_hz[m], np.log(psd[m])
    if f.size < 4 * n_modes:
        raise ValueError(f"the band {band_hz} Hz holds {f.size} spectral lines: too few for "
                         f"{n_modes} modes")
    sm = scipy.ndimage.uniform_filter1d(y, size=max(3, f.size // 60))
    pk = np.flatnonzero((sm[1:-1] > sm[:-2]) & (sm[1:-1] >= sm[2:])) + 1
    pk = pk[np.argsort(sm[pk])[::-1]][:n_modes]
    while pk.size < n_modes:  # fewer peaks than modes: spread the rest over the band
        pk = np.append(pk, int(f.size * (pk.size + 0.5) / (n_modes + 1)))
    f0 = np.sort(f[pk])
    z0 = np.full(n_modes, 0.05)
    a0 = np.exp(np.interp(f0, f, sm)) * (2 * 0.05) ** 2  # peak of one mode = a / (2 z)^2

    def resid(v):
        fk, zk, la = v[:n_modes], v[n_modes:2 * n_modes], v[2 * n_modes:]
        model = _mode_power(f, fk, zk, np.exp(la)).sum(axis=0)
        return np.log(np.maximum(model, 1e-300)) - y

    lo = np.concatenate([np.full(n_modes, band_hz[0]), np.full(n_modes, damping_range[0]),
                         np.full(n_modes, -np.inf)])
    hi = np.concatenate([np.full(n_modes, band_hz[1] * 1.2), np.full(n_modes, damping_range[1]),
                         np.full(n_modes, np.inf)])
    v0 = np.clip(np.concatenate([f0, z0, np.log(a0)]), lo + 1e-9, hi - 1e-9)
    sol = scipy.optimize.least_squares(resid, v0, bounds=(lo, hi), x_scale="jac", max_nfev=4000)
    fk, zk, ak = sol.x[:n_modes], sol.x[n_modes:2 * n_modes], np.exp(sol.x[2 * n_modes:])
    order = np.argsort(fk)
    rms_db = float(np.sqrt(np.mean(sol.fun**2)) * 10 / math.log(10))
    return {"freq_hz": [float(v) for v in fk[order]], "damping": [float(v) for v in zk[order]],
            "amplitude": [float(v) for v in ak[order]], "fit_rms_db": rms_db}

"""Baseline-referenced features: one unit's inspections against that unit's own healthy baseline.

In service a gearbox is trended against itself (Decker, Handschuh & Zakrajsek 1994; Lebold et al.
2000; MONITORING_FACTS section 5): its first inspections after running-in are its baseline, and
every later inspection is read as a change from it.  For inspection ``k`` with TSA ``t_k``, its
residual ``r_k`` and difference signal ``d_k`` (:func:`~gearnet.features.gear_metrics.tsa_components`)
and plain features ``f_k`` (the 13 indicators and 8 gear metrics), with ``B`` the baseline records
and ``m_p(s) = mean((s - mean s)^p)``:

==================  ==============================================================  ============
name                definition                                                      healthy
==================  ==============================================================  ============
``tsa_change``      ``m2(t_k - tbar_B) / v_B``: energy of the change of the TSA     ~1
                    against the baseline's mean TSA, over the same quantity of the
                    baseline records themselves (each against the others' mean,
                    rescaled by ``(1 + 1/B) / (1 + 1/(B - 1))``: the same variance)
``tsa_change_kurt`` ``m4(t_k - tbar_B) / v_B^2``                                    ~3
``tsa_change_peak`` ``max |t_k - tbar_B| / sqrt(v_B)``                              ~3-4
``na4_star``        ``m4(r_k) / [mean_B m2(r_j)]^2`` (NA4*, Decker et al. 1994)      ~3
``fm4_star``        ``m4(d_k) / [mean_B m2(d_j)]^2`` (FM4*)                          ~3
``z:<feature>``     ``(f_k - mean_B f) / std_B f`` for every plain feature           ~N(0, 1)
==================  ==============================================================  ============

The baseline records themselves are referenced leave-one-out (each against the other ``B - 1``),
so that their values are spread as a later healthy record's are.  Everything is numpy; the TSA
and its components come from :mod:`gearnet.features`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from gearnet.features.gear_metrics import GearSettings, tsa_components
from gearnet.features.tacho import pulse_tsa, shaft_angle, window_revolutions

__all__ = ["TSA_CHANGE_NAMES", "referenced_names", "inspection_tsa", "inspection_features", "baseline_referenced"]

TSA_CHANGE_NAMES = ("tsa_change", "tsa_change_kurt", "tsa_change_peak", "na4_star", "fm4_star")

#: a baseline standard deviation below this share of the feature's baseline scale counts as this
#: share (a feature constant over the baseline would otherwise give infinite z-scores)
STD_FLOOR_REL = 1e-6


def referenced_names(feature_names: Sequence[str]) -> list[str]:
    """The names of :func:`baseline_referenced`'s columns for plain features ``feature_names``."""
    return [*TSA_CHANGE_NAMES, *(f"z:{n}" for n in feature_names)]


def inspection_tsa(x: np.ndarray, fs_hz: float, pulses: Sequence[np.ndarray], samples_per_rev: int,
                   min_revolutions: int = 10, pulses_per_rev: int = 1, period_revolutions: int = 1) -> np.ndarray:
    """The TSA of each inspection ``x [n, samples]`` (one channel) over its whole revolutions,
    located by its tachometer ``pulses`` (s from its first sample) -> ``[n, samples_per_rev]``,
    starting at the shaft's angle 0 (its pulse), so inspections line up with each other.

    ``period_revolutions``: average a whole number of these periods (the largest that fits): the
    hunting-tooth period ``z_gear / gcd(z_pinion, z_gear)`` (48 for the 19/48 pair) makes every
    pinion tooth meet every gear tooth equally often, so the mating gear's deviations add the
    same to every inspection's TSA whatever the gears' alignment at its start.

    Raises
    ------
    ValueError
        An inspection with fewer than ``min_revolutions`` whole revolutions, naming it.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or len(pulses) != x.shape[0]:
        raise ValueError(f"x must be [n, samples] with one pulse array per row; got {x.shape} and {len(pulses)}")
    revs = np.array([window_revolutions(p, x.shape[1], fs_hz, pulses_per_rev) for p in pulses], dtype=int)
    period = int(period_revolutions)
    revs = revs - revs % period
    short = np.flatnonzero(revs < max(min_revolutions, period))
    if short.size:
        i = int(short[0])
        raise ValueError(f"inspection {i}: {revs[i]} whole revolutions ({period}-revolution periods) in "
                         f"{x.shape[1]} samples; the baseline TSA needs at least {max(min_revolutions, period)} "
                         f"(record longer inspections)")
    out = np.empty((x.shape[0], int(samples_per_rev)))
    xt = torch.from_numpy(x)[:, None]
    for r in np.unique(revs):  # one batch per number of revolutions
        rows = np.flatnonzero(revs == r)
        out[rows] = pulse_tsa(xt[rows], fs_hz, [pulses[i] for i in rows], pulses_per_rev, int(samples_per_rev),
                              int(r))[:, 0].numpy()
    # pulse_tsa starts at the angle of the window's first sample (phi0 <= 0 from the pulse): rotate
    # every TSA to start at the pulse, the shaft's angle 0 (an exact fractional shift: each order k
    # times exp(-i k phi0)), so that recordings started at different angles line up
    per = 2 * np.pi / pulses_per_rev
    phi0 = np.array([shaft_angle(np.asarray(p, dtype=np.float64), per, np.array([0.0]))[0] for p in pulses])
    spec = np.fft.rfft(out, axis=1)
    k = np.arange(spec.shape[1])
    return np.fft.irfft(spec * np.exp(-1j * np.outer(phi0, k)), n=int(samples_per_rev), axis=1)


def inspection_features(x: np.ndarray, fs_hz: float, pulses: Sequence[np.ndarray], gear: GearSettings,
                        min_revolutions: int = 10, period_revolutions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The plain features and the TSA of inspections ``x [n, samples]`` (one channel):
    ``(features [n, 21], tsa [n, L])``, the 13 indicators of the recording and the 8 gear metrics
    of its TSA (:func:`inspection_tsa`, computed once for both), in the order of
    ``feature_names("all")``."""
    from gearnet.features.feature_sets import compute_feature_set
    from gearnet.features.gear_metrics import metrics_from_tsa

    x = np.asarray(x)
    tsa = inspection_tsa(x, fs_hz, pulses, gear.samples_per_rev, min_revolutions, period_revolutions=period_revolutions)
    feats = np.concatenate([np.asarray(compute_feature_set(x[:, None], "paper"))[:, 0],
                            metrics_from_tsa(torch.from_numpy(tsa), gear).numpy()], axis=1)
    return feats, tsa


def _moment(s: np.ndarray, p: int) -> np.ndarray:
    d = s - s.mean(-1, keepdims=True)
    return np.mean(d**p, axis=-1)


def _fit_predict(base_cov: np.ndarray, base_y: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Least squares of ``base_y [b, m]`` on ``[1, covariates - their baseline mean]`` over the
    baseline rows, evaluated at ``cov [r, q]`` -> ``[r, m]`` (no covariates: the baseline mean)."""
    if base_cov.shape[1] == 0:
        return np.broadcast_to(base_y.mean(0), (cov.shape[0], base_y.shape[1]))
    mu, sd = base_cov.mean(0), base_cov.std(0)
    sd = np.where(sd > 0, sd, 1.0)
    a = np.column_stack([np.ones(base_cov.shape[0]), (base_cov - mu) / sd])
    coef, *_ = np.linalg.lstsq(a, base_y, rcond=None)
    return np.column_stack([np.ones(cov.shape[0]), (cov - mu) / sd]) @ coef


def _reference(feat: np.ndarray, tsa: np.ndarray, res: np.ndarray, dif: np.ndarray, cov: np.ndarray,
               base: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Rows ``rows`` referenced to the baseline records ``base`` (index arrays)."""
    b = base.size
    q = cov.shape[1]
    # the baseline's expected TSA at each row's operating point (its mean without covariates)
    expect = _fit_predict(cov[base], tsa[base], cov[rows])
    # the baseline's own change energy, each record against the others' fit, rescaled to the
    # variance of a new record against the fit of all b: (1 + (q+1)/b) / (1 + (q+1)/(b - 1))
    loo = np.stack([tsa[j] - _fit_predict(cov[base[base != j]], tsa[base[base != j]], cov[[j]])[0] for j in base])
    k = q + 1
    v = float(np.mean(_moment(loo, 2))) * (1 + k / b) / (1 + k / (b - 1))
    v = max(v, np.finfo(float).tiny)
    change = tsa[rows] - expect
    m2r = max(float(np.mean(_moment(res[base], 2))), np.finfo(float).tiny)
    m2d = max(float(np.mean(_moment(dif[base], 2))), np.finfo(float).tiny)
    fit = _fit_predict(cov[base], feat[base], np.concatenate([cov[base], cov[rows]]))
    resid = feat[base] - fit[:b]
    sd = np.sqrt(np.sum(resid**2, axis=0) / max(b - k, 1))
    sd = np.maximum(sd, STD_FLOOR_REL * np.maximum(np.abs(feat[base].mean(0)), np.finfo(float).tiny))
    cols = [_moment(change, 2) / v, _moment(change, 4) / v**2, np.abs(change).max(-1) / np.sqrt(v),
            _moment(res[rows], 4) / m2r**2, _moment(dif[rows], 4) / m2d**2]
    return np.column_stack([*cols, (feat[rows] - fit[b:]) / sd])


def baseline_referenced(features: np.ndarray, tsa: np.ndarray, n_baseline: int,
                        gear: GearSettings, covariates: np.ndarray | None = None) -> np.ndarray:
    """One unit's inspections (in time order) referenced to its first ``n_baseline``.

    Parameters
    ----------
    features : ndarray [n, F]
        The plain features of every inspection.
    tsa : ndarray [n, L]
        Their TSAs (:func:`inspection_tsa`, ``L = gear.samples_per_rev``).
    n_baseline : int
        Baseline records: the unit's first inspections (>= 3).
    gear : GearSettings
        The TSA's orders (teeth, shaft harmonics, sidebands) for the residual and difference.
    covariates : ndarray [n, q], optional
        The operating point of every inspection (e.g. load [N m] and speed [rpm]): the baseline
        is then conditioned on it - the TSA and every feature a row is compared with are the
        baseline's least-squares fit on ``[1, covariates]`` at that row's operating point, and
        a z-score divides by the fit's residual spread (``B - q - 1`` degrees of freedom).  A
        baseline that ignores a varying load compares records of different loads: the mesh
        response scales with load and swamps a local fault.  Needs ``n_baseline >= q + 3``.

    Returns
    -------
    ndarray [n, 5 + F]
        The columns of :func:`referenced_names`; the baseline rows leave-one-out.
    """
    feat = np.asarray(features, dtype=np.float64)
    tsa = np.asarray(tsa, dtype=np.float64)
    n = feat.shape[0]
    if feat.ndim != 2 or tsa.ndim != 2 or tsa.shape[0] != n:
        raise ValueError(f"features [n, F] and tsa [n, L] must have one row per inspection; got {feat.shape} "
                         f"and {tsa.shape}")
    if not 3 <= int(n_baseline) <= n:
        raise ValueError(f"n_baseline = {n_baseline!r}: expected 3 <= n_baseline <= {n} (the unit's inspections)")
    if not (np.isfinite(feat).all() and np.isfinite(tsa).all()):
        raise ValueError("features and tsa must be finite")
    cov = np.zeros((n, 0)) if covariates is None else np.asarray(covariates, dtype=np.float64).reshape(n, -1)
    if not np.isfinite(cov).all():
        raise ValueError("covariates must be finite (one row per inspection)")
    if int(n_baseline) < cov.shape[1] + 3:
        raise ValueError(f"n_baseline = {n_baseline!r} with {cov.shape[1]} covariate(s): expected n_baseline >= "
                         f"{cov.shape[1] + 3} (the leave-one-out fit needs residual degrees of freedom)")
    _, res, dif = tsa_components(torch.from_numpy(tsa), gear)
    res, dif = res.numpy(), dif.numpy()
    base = np.arange(int(n_baseline))
    out = np.empty((n, len(TSA_CHANGE_NAMES) + feat.shape[1]))
    later = np.arange(int(n_baseline), n)
    if later.size:
        out[later] = _reference(feat, tsa, res, dif, cov, base, later)
    for j in base:  # leave-one-out: the baseline records against the others
        others = base[base != j]
        out[j] = _reference(feat, tsa, res, dif, cov, others, np.array([j]))[0]
    return out

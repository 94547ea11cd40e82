"""Prognostic performance metrics (Saxena et al. 2008, 2009, 2010) on plain arrays, times in hours.

Notation, per failed unit: predictions made at times ``t_i`` (h), the true remaining life
``r*(t_i) = t_EoL - t_i`` (h), and each prediction given as draws ``rul_draws_h [n_times, n_draws]``
(posterior samples, particle values or per-tree predictions; one column is a point prediction).

* :func:`phm08_score` -- the asymmetric PHM08 challenge score (late predictions cost more).
* :func:`rul_rmse_h` -- root-mean-square RUL error.
* :func:`relative_accuracy` -- ``RA = 1 - |r* - r_hat| / r*``.
* :func:`alpha_lambda` -- alpha-lambda accuracy: the draw mass inside the shrinking cone
  ``[(1 - alpha) r*, (1 + alpha) r*]`` at ``t_lambda`` reaches ``beta``.
* :func:`prognostic_horizon_h` -- how long before end of life the predictions enter, and stay
  inside, the constant band ``r*(t) +- alpha * t_EoL``.
* :func:`prognostic_summary` -- all of the above over a set of units, as a JSON-ready dict.
* :class:`UnitPrediction` -- one unit's prediction times, true RULs and draws.

Bands are closed: a draw on an edge counts as inside.  Draws may be ``+inf`` (an estimator's
"never within the horizon"): such a draw lies outside every band.  NaN is refused everywhere.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "UnitPrediction",
    "phm08_score",
    "rul_rmse_h",
    "relative_accuracy",
    "alpha_lambda",
    "prognostic_horizon_h",
    "prognostic_summary",
]

#: PHM08 score constants (h): an early prediction (d < 0) costs exp(-d/13) - 1, a late one exp(d/10) - 1.
PHM08_EARLY_H = 13.0
PHM08_LATE_H = 10.0

#: Relative tolerance within which the rows of a unit must agree on ``t_EoL = t_i + r*(t_i)``.
EOL_RTOL = 1e-9

#: The lambdas at which :func:`prognostic_summary` reports alpha-lambda accuracy.
SUMMARY_LAMBDAS = (0.25, 0.5, 0.75)


def _pred_true(rul_pred_h: Any, rul_true_h: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(pred, true)`` as flat float arrays of one shape, non-empty and finite, ``true >= 0``."""
    pred = np.asarray(rul_pred_h, dtype=np.float64)
    true = np.asarray(rul_true_h, dtype=np.float64)
    if pred.shape != true.shape:
        raise ValueError(f"rul_pred_h has shape {pred.shape} and rul_true_h {true.shape}; expected the same shape")
    if pred.size == 0:
        raise ValueError("rul_pred_h is empty; expected at least one prediction")
    if not np.isfinite(pred).all():
        raise ValueError(f"rul_pred_h holds a non-finite value ({pred[~np.isfinite(pred)].flat[0]}); "
                         "expected finite hours")
    _check_true(true)
    return pred.reshape(-1), true.reshape(-1)


def _check_true(true: np.ndarray) -> None:
    """A ``ValueError`` naming ``rul_true_h`` unless every value is finite and >= 0."""
    if not np.isfinite(true).all():
        raise ValueError(f"rul_true_h holds a non-finite value ({true[~np.isfinite(true)].flat[0]}); "
                         "expected finite hours >= 0")
    if (true < 0).any():
        raise ValueError(f"rul_true_h holds a negative value ({true[true < 0].flat[0]}); "
                         "expected a true remaining life >= 0 h")


def _fraction(name: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` as a float in (0, 1] (or [0, 1] with ``allow_zero``), else a ``ValueError`` naming ``name``."""
    v = float(value)
    ok = (0.0 <= v <= 1.0) if allow_zero else (0.0 < v <= 1.0)
    if not ok:
        expected = "[0, 1]" if allow_zero else "(0, 1]"
        raise ValueError(f"{name}={value!r}; expected a number in {expected}")
    return v


def phm08_score(rul_pred_h: Any, rul_true_h: Any, *, mean: bool = False) -> float:
    """The PHM08 challenge score of RUL predictions (Saxena, Goebel, Simon & Eklund 2008).

    ``rul_pred_h`` and ``rul_true_h`` are array-likes of one shape (h).  With ``d = pred - true``,
    each prediction costs ``exp(-d / 13) - 1`` when early (``d < 0``) and ``exp(d / 10) - 1`` when
    late (``d >= 0``).  The score is the **sum** of these costs over all predictions (as in the
    challenge; 0 is perfect); ``mean=True`` gives the mean cost per prediction instead.

    Hours are taken as the score's time unit: the constants 13 and 10 were set for cycles, so the
    score of a fleet in hours is comparable only with other scores in hours."""
    pred, true = _pred_true(rul_pred_h, rul_true_h)
    d = pred - true
    cost = np.where(d < 0, np.expm1(-np.minimum(d, 0.0) / PHM08_EARLY_H), np.expm1(np.maximum(d, 0.0) / PHM08_LATE_H))
    return float(cost.mean() if mean else cost.sum())


def rul_rmse_h(rul_pred_h: Any, rul_true_h: Any) -> float:
    """Root-mean-square error ``sqrt(mean((pred - true)^2))`` (h) of RUL predictions.

    ``rul_pred_h`` and ``rul_true_h`` are array-likes of one shape (h).  Symmetric in early and
    late errors, so report it next to :func:`phm08_score`."""
    pred, true = _pred_true(rul_pred_h, rul_true_h)
    return float(np.sqrt(np.mean((pred - true) ** 2)))


def relative_accuracy(rul_pred_h: Any, rul_true_h: Any) -> float | np.ndarray:
    """Relative accuracy ``RA = 1 - |r* - r_hat| / r*`` of each prediction (1 is perfect; it can be negative).

    ``rul_pred_h`` (``r_hat``) and ``rul_true_h`` (``r*``) are array-likes of one shape (h), with
    ``r* > 0`` (RA is undefined at end of life).  Returns a float for scalar inputs, else an array
    of their shape."""
    pred = np.asarray(rul_pred_h, dtype=np.float64)
    true = np.asarray(rul_true_h, dtype=np.float64)
    _pred_true(pred, true)
    if (true == 0).any():
        raise ValueError("rul_true_h holds 0; expected a true remaining life > 0 h (RA divides by it)")
    ra = 1.0 - np.abs(true - pred) / true
    return float(ra) if ra.ndim == 0 else ra


def _unit(times_h: Any, rul_true_h: Any, rul_draws_h: Any, *,
          allow_empty: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One unit's ``(times [n], true [n], draws [n, k])``, checked; ``rul_draws_h [n]`` is taken as
    point predictions (one draw each)."""
    t = np.asarray(times_h, dtype=np.float64)
    true = np.asarray(rul_true_h, dtype=np.float64)
    draws = np.asarray(rul_draws_h, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"times_h has shape {t.shape}; expected a 1-D array [n_times]")
    if true.shape != t.shape:
        raise ValueError(f"rul_true_h has shape {true.shape} and times_h {t.shape}; expected the same shape")
    if draws.ndim == 1:
        draws = draws.reshape(-1, 1)
    if draws.ndim != 2 or draws.shape[0] != t.size:
        raise ValueError(f"rul_draws_h has shape {draws.shape}; expected [n_times, n_draws] with n_times = {t.size}")
    if t.size == 0:
        if allow_empty:
            return t, true, draws
        raise ValueError("times_h is empty; expected at least one prediction")
    if draws.shape[1] == 0:
        raise ValueError(f"rul_draws_h has shape {draws.shape}; expected at least one draw per prediction")
    if not np.isfinite(t).all():
        raise ValueError(f"times_h holds a non-finite value ({t[~np.isfinite(t)][0]}); expected finite hours")
    if t.size > 1 and not (np.diff(t) > 0).all():
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ValueError(f"times_h is not strictly increasing (times_h[{i}]={t[i]}, times_h[{i + 1}]={t[i + 1]}); "
                         "expected prediction times in increasing order")
    _check_true(true)
    if np.isnan(draws).any():
        raise ValueError("rul_draws_h holds NaN; expected RUL draws in hours (+inf allowed)")
    eol = t + true
    if not np.allclose(eol, eol[0], rtol=EOL_RTOL, atol=EOL_RTOL * max(abs(eol[0]), 1.0)):
        i = int(np.argmax(np.abs(eol - eol[0])))
        raise ValueError(f"times_h + rul_true_h is not one end of life: {eol[0]} h at row 0 but {eol[i]} h at row {i}; "
                         f"expected all rows to agree within a relative {EOL_RTOL}")
    return t, true, draws


def _mass(draws: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Per row, the fraction of the draws inside the closed interval ``[lo, hi]``."""
    return ((draws >= lo[:, None]) & (draws <= hi[:, None])).mean(axis=1)


def _index_at_lambda(t: np.ndarray, true: np.ndarray, lam: float) -> int:
    """The row of the last prediction made at or before ``t_lambda = t_P + lam (t_EoL - t_P)``."""
    eol = t[0] + true[0]
    t_lam = t[0] + lam * (eol - t[0])
    slack = 1e-12 * max(abs(eol), 1.0)  # so a prediction made exactly at t_lambda is not lost to rounding
    return int(np.searchsorted(t, t_lam + slack, side="right")) - 1


def alpha_lambda(times_h: Any, rul_true_h: Any, rul_draws_h: Any, *, alpha: float = 0.2, lam: float = 0.5,
                 beta: float = 0.5) -> bool:
    """Alpha-lambda accuracy of one unit's predictions (Saxena et al. 2009): True when, at time
    ``t_lambda``, at least a fraction ``beta`` of the predicted RUL draws lies inside the cone
    ``[(1 - alpha) r*, (1 + alpha) r*]``.

    * ``times_h [n]`` -- prediction times (h, strictly increasing);
    * ``rul_true_h [n]`` -- true RUL ``r*(t_i) = t_EoL - t_i`` (h, >= 0); every row must give the
      same ``t_EoL = times_h[i] + rul_true_h[i]`` within a relative 1e-9;
    * ``rul_draws_h [n, n_draws]`` -- the draws of each prediction (h); a 1-D ``[n]`` is taken as
      point predictions;
    * ``alpha`` in (0, 1] -- the cone's half-width relative to ``r*``; ``lam`` in [0, 1];
      ``beta`` in (0, 1] -- the mass required.

    ``t_P = times_h[0]`` and ``t_lambda = t_P + lam (t_EoL - t_P)``.  Predictions are made at
    discrete times, so the one judged is **the last prediction made at or before t_lambda**
    (the estimate available at ``t_lambda``; the first prediction when ``lam = 0``), and its cone
    is centred on the true RUL at that prediction's own time, ``r*(t_i)``."""
    a = _fraction("alpha", alpha)
    lam = _fraction("lam", lam, allow_zero=True)
    b = _fraction("beta", beta)
    t, true, draws = _unit(times_h, rul_true_h, rul_draws_h)
    i = _index_at_lambda(t, true, lam)
    r = true[i:i + 1]
    return bool(_mass(draws[i:i + 1], (1.0 - a) * r, (1.0 + a) * r)[0] >= b)


def prognostic_horizon_h(times_h: Any, rul_true_h: Any, rul_draws_h: Any, *, alpha: float = 0.2,
                         beta: float = 0.5) -> float:
    """Prognostic horizon ``PH = t_EoL - t_i`` (h) of one unit's predictions (Saxena et al. 2009).

    Arguments as in :func:`alpha_lambda`.  The band is of constant width: ``r*(t) +- alpha * t_EoL``,
    with ``t_EoL`` the end-of-life time measured from the start of the unit's life (so
    ``times_h`` count from that start and ``t_EoL`` must be > 0).  ``t_i`` is the first prediction
    time from which that prediction **and every later one** hold a draw mass >= ``beta`` inside the
    band (the stricter reading: the predictions must stay inside).  0.0 when no such time exists
    (the last prediction falls outside)."""
    a = _fraction("alpha", alpha)
    b = _fraction("beta", beta)
    t, true, draws = _unit(times_h, rul_true_h, rul_draws_h)
    eol = t[0] + true[0]
    if eol <= 0:
        raise ValueError(f"times_h[0] + rul_true_h[0] = {eol} h; expected an end of life > 0 h from the start of life")
    inside = _mass(draws, true - a * eol, true + a * eol) >= b
    stays = np.logical_and.accumulate(inside[::-1])[::-1]  # inside here and at every later prediction
    if not stays.any():
        return 0.0
    return float(eol - t[int(np.argmax(stays))])


@dataclass(frozen=True, eq=False)
class UnitPrediction:
    """One failed unit's predictions, for :func:`prognostic_summary`.

    ``times_h [n]`` prediction times (h, from the start of the unit's life), ``rul_true_h [n]``
    true RULs (h), ``rul_draws_h [n, n_draws]`` the draws of each prediction (h; ``[n]`` for point
    predictions).  ``n = 0`` (empty arrays) is a unit with no prediction.  The arrays are checked
    when the summary reads them."""

    times_h: Any
    rul_true_h: Any
    rul_draws_h: Any


def _read_unit(k: int, unit: UnitPrediction | Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit ``k`` of :func:`prognostic_summary` as checked arrays; errors name ``units[k]``."""
    if isinstance(unit, UnitPrediction):
        parts = (unit.times_h, unit.rul_true_h, unit.rul_draws_h)
    elif isinstance(unit, Mapping):
        missing = [key for key in ("times_h", "rul_true_h", "rul_draws_h") if key not in unit]
        if missing:
            raise ValueError(f"units[{k}] lacks the key(s) {missing}; expected a dict with times_h, rul_true_h, "
                             "rul_draws_h")
        parts = (unit["times_h"], unit["rul_true_h"], unit["rul_draws_h"])
    else:
        raise ValueError(f"units[{k}] is a {type(unit).__name__}; expected a UnitPrediction or a dict with "
                         "times_h, rul_true_h, rul_draws_h")
    try:
        return _unit(*parts, allow_empty=True)
    except ValueError as err:
        raise ValueError(f"units[{k}]: {err}") from None


def prognostic_summary(units: Sequence[UnitPrediction | Mapping[str, Any]]) -> dict[str, Any]:
    """The prognostic metrics of a set of failed units, as a JSON-ready dict (plain floats, ints, None).

    ``units``: a non-empty list of :class:`UnitPrediction` or of dicts with the keys ``times_h``,
    ``rul_true_h``, ``rul_draws_h`` (as in :func:`alpha_lambda`).  The point prediction of a row is
    the median of its draws.  Keys:

    * ``rul_rmse_h`` -- :func:`rul_rmse_h` over all predictions of all units (h);
    * ``alpha_lambda`` -- the fraction of units for which :func:`alpha_lambda` (alpha = 0.2,
      lam = 0.5, beta = 0.5) is true;
    * ``alpha_lambda_by_lambda`` -- the same at ``{"0.25": .., "0.5": .., "0.75": ..}``;
    * ``phm08_score`` -- :func:`phm08_score` as the **mean** per prediction over all predictions;
    * ``prognostic_horizon_h`` -- the median over units of :func:`prognostic_horizon_h`
      (alpha = 0.2, beta = 0.5), h;
    * ``relative_accuracy_0.5`` -- the mean over units of :func:`relative_accuracy` of the
      prediction judged at lam = 0.5 (the last one at or before ``t_0.5``);
    * ``n_units``, ``n_predictions``.

    A unit with no prediction counts in ``n_units``, as alpha-lambda false and as horizon 0; it has
    no relative accuracy and is left out of that mean (as is a unit whose judged prediction is at
    end of life, where RA is undefined).  A key with nothing to average (no prediction at all) is None.
    A row whose median draw is infinite is refused (a ``ValueError``): the point errors would be
    infinite and the dict no longer JSON."""
    if isinstance(units, (str, bytes, Mapping)) or not isinstance(units, Sequence):
        raise ValueError(f"units is a {type(units).__name__}; expected a list of UnitPrediction or dicts")
    if len(units) == 0:
        raise ValueError("units is empty; expected at least one unit")
    checked = [_read_unit(k, u) for k, u in enumerate(units)]
    preds, trues, horizons, ras = [], [], [], []
    hits = {lam: 0 for lam in SUMMARY_LAMBDAS}
    for k, (t, true, draws) in enumerate(checked):
        if t.size == 0:
            horizons.append(0.0)
            continue
        point = np.median(draws, axis=1)
        if not np.isfinite(point).all():
            i = int(np.flatnonzero(~np.isfinite(point))[0])
            raise ValueError(f"units[{k}]: the median of rul_draws_h[{i}] is {point[i]}; expected finite point "
                             "predictions (cap the draws at a horizon)")
        preds.append(point)
        trues.append(true)
        horizons.append(prognostic_horizon_h(t, true, draws, alpha=0.2, beta=0.5))
        for lam in SUMMARY_LAMBDAS:
            hits[lam] += alpha_lambda(t, true, draws, alpha=0.2, lam=lam, beta=0.5)
        i = _index_at_lambda(t, true, 0.5)
        if true[i] > 0:
            ras.append(float(relative_accuracy(point[i], true[i])))
    n = len(checked)
    pred = np.concatenate(preds) if preds else np.empty(0)
    true = np.concatenate(trues) if trues else np.empty(0)
    scored = pred.size > 0
    return {
        "rul_rmse_h": rul_rmse_h(pred, true) if scored else None,
        "alpha_lambda": hits[0.5] / n,
        "alpha_lambda_by_lambda": {str(lam): hits[lam] / n for lam in SUMMARY_LAMBDAS},
        "phm08_score": phm08_score(pred, true, mean=True) if scored else None,
        "prognostic_horizon_h": float(np.median(horizons)),
        "relative_accuracy_0.5": float(np.mean(ras)) if ras else None,
        "n_units": n,
        "n_predictions": int(pred.size),
    }

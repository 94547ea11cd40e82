"""Remaining useful life from an exponential degradation model with a Bayesian update (times in hours).

The model of MATLAB's ``exponentialDegradationModel``, after Gebraeel (2006)::

    S(t) = phi + theta * exp(beta * t + eps - sigma^2 / 2),   eps ~ N(0, sigma^2)

with ``(ln theta, beta)`` jointly Gaussian.  Taking ``L_i = ln(S_i - phi) + sigma^2 / 2 =
ln theta + beta * t_i + eps_i`` makes the model linear-Gaussian in ``w = (ln theta, beta)``, so with
``X = [1, t_i]`` and a prior ``N(mu0, Sigma0)`` the posterior stays Gaussian::

    Sigma_post = (Sigma0^-1 + X^T X / sigma^2)^-1,   mu_post = Sigma_post (Sigma0^-1 mu0 + X^T L / sigma^2)

and the health indicator crosses a threshold ``D`` at ``t_D = (ln(D - phi) - ln theta + sigma^2/2) / beta``
(the crossing of the noise-free path ``eps = 0``); the RUL at ``t_now`` is ``t_D - t_now``.

* :class:`ExponentialDegradation` -- the model: :meth:`~ExponentialDegradation.fit_prior` from
  training histories, :meth:`~ExponentialDegradation.update` with one unit's observations,
  :meth:`~ExponentialDegradation.predict_rul_draws` for the RUL distribution.

``t`` is in hours on one clock for the training histories and the monitored unit (hours since
the start of life, or since the alarm: the model does not care, as long as it is the same);
``beta`` is per hour; ``S`` is the health indicator in its own unit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

__all__ = ["NOISE_VAR_FLOOR", "ExponentialDegradation", "track_rul_draws"]

#: Smallest noise variance (of ``ln(S - phi)``) :meth:`ExponentialDegradation.fit_prior` returns:
#: noise-free training histories pool to a residual variance of ~0, which the update divides by.
#: 1e-12 (a standard deviation of 1e-6 in ``ln S``) lies far below any measured indicator's noise.
NOISE_VAR_FLOOR = 1e-12

#: Default relative ridge of :meth:`ExponentialDegradation.fit_prior` on the prior covariance.
PRIOR_RIDGE = 1e-3

#: Default RUL cap, as a multiple of the longest training history, for draws that never cross.
HORIZON_LIVES = 10.0


def _observations(t_h: Any, s: Any, phi: float, where: str) -> tuple[np.ndarray, np.ndarray]:
    """``(t [n], ln(S - phi) [n])`` of one set of observations, checked; errors start with ``where``."""
    t = np.asarray(t_h, dtype=np.float64)
    y = np.asarray(s, dtype=np.float64)
    if t.ndim != 1 or y.shape != t.shape:
        raise ValueError(f"{where}: t_h has shape {t.shape} and s {y.shape}; expected two 1-D arrays of one length")
    if t.size == 0:
        raise ValueError(f"{where}: t_h is empty; expected at least one observation")
    if not (np.isfinite(t).all() and np.isfinite(y).all()):
        raise ValueError(f"{where}: t_h or s holds a non-finite value; expected finite hours and indicator values")
    bad = np.flatnonzero(y <= phi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{where}: s[{i}]={y[i]} at t_h={t[i]} is not above phi={phi}; expected S > phi "
                         "(the model takes ln(S - phi))")
    return t, np.log(y - phi)


def _design(t: np.ndarray) -> np.ndarray:
    """The design matrix ``X = [1, t]`` of shape ``[n, 2]``."""
    return np.column_stack([np.ones_like(t), t])


@dataclass(frozen=True, eq=False)
class ExponentialDegradation:
    """Exponential degradation model ``S(t) = phi + theta exp(beta t + eps - sigma^2/2)`` with a
    Gaussian belief on ``(ln theta, beta)``.

    * ``phi`` -- the intercept of the health indicator (its unit);
    * ``posterior_mean [2]`` -- the mean of ``(ln theta, beta)``, ``beta`` per hour;
    * ``posterior_cov [2, 2]`` -- their covariance (symmetric positive definite);
    * ``noise_var`` -- ``sigma^2``, the variance of the noise ``eps`` on ``ln(S - phi)`` (> 0);
    * ``max_life_h`` -- the longest training history seen by :meth:`fit_prior` (h), which sets the
      default RUL cap of :meth:`predict_rul_draws`; None when unknown.

    Immutable: :meth:`update` returns a new model.  Before any update the posterior is the prior."""

    phi: float
    posterior_mean: np.ndarray
    posterior_cov: np.ndarray
    noise_var: float
    max_life_h: float | None = None

    def __post_init__(self) -> None:
        """Check and freeze the fields (arrays are copied and made read-only)."""
        phi = float(self.phi)
        if not np.isfinite(phi):
            raise ValueError(f"phi={self.phi!r}; expected a finite number")
        mean = np.array(self.posterior_mean, dtype=np.float64)
        cov = np.array(self.posterior_cov, dtype=np.float64)
        if mean.shape != (2,) or not np.isfinite(mean).all():
            raise ValueError(f"posterior_mean has shape {mean.shape}; expected 2 finite values (ln theta, beta)")
        if cov.shape != (2, 2) or not np.isfinite(cov).all():
            raise ValueError(f"posterior_cov has shape {cov.shape}; expected a finite 2 x 2 covariance")
        if not np.allclose(cov, cov.T, rtol=1e-10, atol=0.0):
            raise ValueError(f"posterior_cov={cov.tolist()} is not symmetric; expected a covariance matrix")
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise ValueError(f"posterior_cov={cov.tolist()} is not positive definite; expected a covariance "
                             "matrix with positive eigenvalues") from None
        noise = float(self.noise_var)
        if not (np.isfinite(noise) and noise > 0):
            raise ValueError(f"noise_var={self.noise_var!r}; expected a finite variance > 0")
        life = self.max_life_h
        if life is not None:
            life = float(life)
            if not (np.isfinite(life) and life > 0):
                raise ValueError(f"max_life_h={self.max_life_h!r}; expected hours > 0 or None")
        mean.setflags(write=False)
        cov = 0.5 * (cov + cov.T)
        cov.setflags(write=False)
        for name, value in (("phi", phi), ("posterior_mean", mean), ("posterior_cov", cov),
                            ("noise_var", noise), ("max_life_h", life)):
            object.__setattr__(self, name, value)

    @classmethod
    def fit_prior(cls, histories: Sequence[tuple[Any, Any]], *, phi: float, min_points: int = 3,
                  ridge: float = PRIOR_RIDGE) -> ExponentialDegradation:
        """A prior from the degrading part of training units' histories.

        * ``histories`` -- a list of at least 2 pairs ``(t_h [n], s [n])``, one per training unit:
          inspection times (h) and health-indicator values, from the unit's alarm on (while it
          degrades); every ``s`` must exceed ``phi`` (else a ``ValueError`` naming the history);
        * ``phi`` -- the model's intercept, in the indicator's unit;
        * ``min_points`` -- the fewest observations a history may hold (>= 3: one residual degree
          of freedom beyond the line's two parameters);
        * ``ridge`` -- a relative ridge (>= 0) on the prior covariance, see below.

        Per history, ordinary least squares of ``ln(S - phi)`` on ``t`` gives an intercept ``a_u``
        and slope ``beta_u``.  ``noise_var`` is the pooled residual variance
        ``sum(SSR_u) / sum(n_u - 2)`` (at least :data:`NOISE_VAR_FLOOR`), and since
        ``E[ln(S - phi)] = ln theta - sigma^2 / 2``, ``ln theta_u = a_u + noise_var / 2``.  The prior
        mean is the mean of ``(ln theta_u, beta_u)`` over histories and the prior covariance their
        sample covariance ``C`` (ddof 1) plus ``ridge * diag(diag(C))``: each variance grows by the
        fraction ``ridge`` (default 1e-3), so the covariance of 2 histories (rank 1) is positive
        definite.  Histories that all give the same ``ln theta`` or the same ``beta`` have no spread
        to build a prior from and raise a ``ValueError``.  ``max_life_h`` is the largest ``t_h``
        of any history."""
        phi = float(phi)
        if not np.isfinite(phi):
            raise ValueError(f"phi={phi!r}; expected a finite number")
        if isinstance(min_points, bool) or int(min_points) != min_points or min_points < 3:
            raise ValueError(f"min_points={min_points!r}; expected an integer >= 3")
        ridge = float(ridge)
        if not (np.isfinite(ridge) and ridge >= 0):
            raise ValueError(f"ridge={ridge!r}; expected a finite number >= 0")
        if isinstance(histories, (str, bytes)) or not isinstance(histories, Sequence):
            raise ValueError(f"histories is a {type(histories).__name__}; expected a list of (t_h, s) pairs")
        if len(histories) < 2:
            raise ValueError(f"histories holds {len(histories)} history; expected at least 2 to estimate a "
                             "prior covariance")
        coefs, ssr, dof, life = [], 0.0, 0, 0.0
        for k, pair in enumerate(histories):
            if len(pair) != 2:
                raise ValueError(f"histories[{k}] has {len(pair)} items; expected a pair (t_h, s)")
            t, y = _observations(pair[0], pair[1], phi, f"histories[{k}]")
            if t.size < min_points:
                raise ValueError(f"histories[{k}] holds {t.size} observations; expected at least "
                                 f"min_points={min_points}")
            if np.ptp(t) == 0:
                raise ValueError(f"histories[{k}]: every t_h is {t[0]}; expected at least 2 distinct times")
            x = _design(t)
            c, *_ = np.linalg.lstsq(x, y, rcond=None)
            coefs.append(c)
            ssr += float(np.sum((y - x @ c) ** 2))
            dof += t.size - 2
            life = max(life, float(t.max()))
        noise = max(ssr / dof, NOISE_VAR_FLOOR)
        w = np.array(coefs)
        w[:, 0] += 0.5 * noise
        cov = np.cov(w, rowvar=False, ddof=1)
        spread = np.diag(cov)
        if (spread <= 0).any():
            which = "ln theta" if spread[0] <= 0 else "beta"
            raise ValueError(f"histories: every history gives the same {which}; expected histories that differ "
                             "(the prior covariance would be singular)")
        cov = cov + ridge * np.diag(spread)
        return cls(phi=phi, posterior_mean=w.mean(axis=0), posterior_cov=cov, noise_var=noise,
                   max_life_h=life if life > 0 else None)

    def update(self, t_h: Any, s: Any) -> ExponentialDegradation:
        """A new model whose belief is this one's updated with the observations ``s [n]`` (the
        indicator, each above ``phi``) made at ``t_h [n]`` (h) on one unit.

        The current posterior is the prior of the update, so feeding a unit's observations one at
        a time (``m.update(t1, s1).update(t2, s2)``) gives the same model as all at once
        (``m.update([t1, t2], [s1, s2])``): pass each observation once."""
        t, y = _observations(t_h, s, self.phi, "update")
        x = _design(t)
        labels = y + 0.5 * self.noise_var
        prior_prec = np.linalg.inv(self.posterior_cov)
        prec = prior_prec + x.T @ x / self.noise_var
        rhs = prior_prec @ self.posterior_mean + x.T @ labels / self.noise_var
        cov = np.linalg.inv(prec)
        mean = np.linalg.solve(prec, rhs)
        return replace(self, posterior_mean=mean, posterior_cov=0.5 * (cov + cov.T))

    def predict_rul_draws(self, t_now_h: float, threshold: float, *, n_draws: int = 1000,
                          rng: np.random.Generator | int | None = None,
                          horizon_h: float | None = None) -> np.ndarray:
        """Draws ``[n_draws]`` of the remaining life (h) at ``t_now_h`` until the indicator reaches
        ``threshold`` (its unit, > ``phi``).

        Each draw takes ``(ln theta, beta)`` from the posterior and returns ``t_D - t_now_h`` with
        ``t_D = (ln(threshold - phi) - ln theta + noise_var / 2) / beta``; then

        * ``beta <= 0`` (never rising to the threshold) or a crossing more than ``horizon_h`` ahead
          gives ``horizon_h``;
        * a crossing already passed (``t_D < t_now_h``) gives 0.

        ``horizon_h`` (h, > 0) default: :data:`HORIZON_LIVES` (10) times ``max_life_h``, the longest
        training history seen by :meth:`fit_prior`; ``inf`` when that is unknown (a model built
        directly), so such draws are ``inf``.  ``rng``: a :class:`numpy.random.Generator`, or an
        integer seed for :func:`numpy.random.default_rng`; None is seed 0, so a call is repeatable
        (pass a generator to draw afresh)."""
        t_now = float(t_now_h)
        if not np.isfinite(t_now):
            raise ValueError(f"t_now_h={t_now_h!r}; expected finite hours")
        d = float(threshold)
        if not (np.isfinite(d) and d > self.phi):
            raise ValueError(f"threshold={threshold!r}; expected a finite indicator value above phi={self.phi}")
        if isinstance(n_draws, bool) or int(n_draws) != n_draws or n_draws < 1:
            raise ValueError(f"n_draws={n_draws!r}; expected an integer >= 1")
        if horizon_h is None:
            horizon = np.inf if self.max_life_h is None else HORIZON_LIVES * self.max_life_h
        else:
            horizon = float(horizon_h)
            if not (horizon > 0):  # also refuses NaN; inf is allowed
                raise ValueError(f"horizon_h={horizon_h!r}; expected hours > 0 (or None for the default)")
        if not isinstance(rng, np.random.Generator):
            if rng is not None and (isinstance(rng, bool) or not isinstance(rng, (int, np.integer))):
                raise ValueError(f"rng={rng!r}; expected a numpy.random.Generator, an integer seed or None")
            rng = np.random.default_rng(0 if rng is None else int(rng))
        chol = np.linalg.cholesky(self.posterior_cov)
        w = self.posterior_mean + rng.standard_normal((int(n_draws), 2)) @ chol.T
        log_theta, beta = w[:, 0], w[:, 1]
        rising = beta > 0
        rul = np.full(int(n_draws), horizon, dtype=np.float64)
        top = np.log(d - self.phi) + 0.5 * self.noise_var
        rul[rising] = (top - log_theta[rising]) / beta[rising] - t_now
        return np.clip(rul, 0.0, horizon)


def track_rul_draws(prior: ExponentialDegradation, t_h: Any, s: Any, threshold: float, *, n_draws: int = 1000,
                    rng: np.random.Generator | int | None = None) -> list[np.ndarray]:
    """RUL draws at every point of one unit's track ``(t_h [n], s [n])`` (hours on the prior's
    clock, e.g. since the alarm; the indicator), each from the prior updated with the points so
    far that lie above ``phi`` (the prior alone while none does), capped at the prior's
    ``max_life_h`` (the longest training history: a falling indicator gives ``beta <= 0``, whose
    crossing would be never; :meth:`ExponentialDegradation.predict_rul_draws`'s default where it is
    unknown).

    Returns
    -------
    list of ndarray
        ``n`` arrays of ``n_draws`` RUL draws (h), in the order of the points.
    """
    t = np.asarray(t_h, dtype=np.float64).reshape(-1)
    v = np.asarray(s, dtype=np.float64).reshape(-1)
    if t.shape != v.shape:
        raise ValueError(f"t_h and s must have one value per point; got {t.shape} and {v.shape}")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(0 if rng is None else int(rng))
    out = []
    for m in range(t.size):
        ok = v[: m + 1] > prior.phi
        model = prior.update(t[: m + 1][ok], v[: m + 1][ok]) if ok.any() else prior
        out.append(model.predict_rul_draws(float(t[m]), threshold, n_draws=n_draws, rng=rng,
                                           horizon_h=prior.max_life_h))
    return out

"""One-class models fitted on healthy feature rows alone, and alarm thresholds at a false-alarm rate.

* :class:`HotellingT2` - the Hotelling T^2 statistic (the squared Mahalanobis distance)
  ``T^2 = (x - xbar)^T S^-1 (x - xbar)`` against the healthy mean ``xbar`` and covariance ``S``,
  with the classical unbiased covariance (``shrinkage="none"``, the textbook statistic whose
  limits Tracy, Young & Mason 1992 give) or the Ledoit-Wolf shrunk covariance
  (``shrinkage="ledoit_wolf"``, :class:`sklearn.covariance.LedoitWolf`: invertible for few rows
  or collinear features, e.g. an RMS and a standard deviation of the same zero-mean signal).
  Its phase-II limit (a new observation) ``p (n+1)(n-1) / (n (n-p)) F_{1-alpha}(p, n-p)`` and
  the known-parameter limit ``chi2_{1-alpha}(p)``.
* :func:`threshold_at_rate` - the empirical (split-conformal) threshold on held-out healthy
  scores: the ``k``-th smallest of ``m`` scores with ``k = ceil((1 - rate)(m + 1))``, so that a
  fresh exchangeable healthy score exceeds it with probability ``(m + 1 - k) / (m + 1) <= rate``.
  It needs ``m >= (1 - rate) / rate`` scores (99 for a rate of 0.01).
* :func:`threshold_wilson_hilferty` - the parametric threshold for fewer scores: the cube roots
  of the scores taken as normal (Wilson & Hilferty 1931: the cube root of a chi-square variable
  is close to normal), threshold = the cube of the normal prediction limit
  ``mean + t_{1-rate}(m-1) sd sqrt(1 + 1/m)`` of the cube roots.

Plain arrays in and out; :meth:`HotellingT2.to_dict` holds plain lists and numbers, so a
checkpoint loads it with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["SHRINKAGE", "HotellingT2", "phase2_limit", "threshold_at_rate", "min_scores_for_rate",
           "threshold_wilson_hilferty"]

#: covariance estimators of :class:`HotellingT2`
SHRINKAGE = ("none", "ledoit_wolf")


def _rows(x: Any, what: str, p: int | None = None) -> np.ndarray:
    """``x`` as a finite float64 ``[n, p]`` array, or one ValueError naming ``what``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise ValueError(f"{what}: expected a 2-D array [rows, features], got shape {list(arr.shape)}")
    if p is not None and arr.shape[1] != p:
        raise ValueError(f"{what}: {arr.shape[1]} features, but the model was fitted on {p}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{what}: {int((~np.isfinite(arr)).sum())} non-finite value(s) (NaN/inf); expected "
                         "finite features")
    return arr


def _alpha(alpha: float, what: str = "alpha") -> float:
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float, np.floating)) or not 0.0 < float(alpha) < 1.0:
        raise ValueError(f"{what}={alpha!r}: expected a false-alarm probability in (0, 1)")
    return float(alpha)


class HotellingT2:
    """Hotelling T^2 of feature rows against a healthy reference.

    Parameters
    ----------
    shrinkage : str
        ``none`` (default: the unbiased sample covariance, ``ddof = 1``; it must be positive
        definite) or ``ledoit_wolf`` (the Ledoit-Wolf shrunk covariance).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.random.default_rng(0).normal(size=(50, 2))
    >>> m = HotellingT2().fit(x)
    >>> bool(m.score(m.mean_[None, :])[0] == 0.0)
    True
    """

    def __init__(self, shrinkage: str = "none") -> None:
        if shrinkage not in SHRINKAGE:
            raise ValueError(f"shrinkage={shrinkage!r}: expected one of {list(SHRINKAGE)}")
        self.shrinkage = shrinkage
        self.mean_: np.ndarray | None = None
        self.precision_: np.ndarray | None = None
        self.n_: int = 0
        self.shrinkage_coefficient_: float | None = None

    @property
    def n_features(self) -> int:
        """The number of features ``p`` of the fitted model."""
        self._check_fitted()
        return int(self.mean_.shape[0])

    def _check_fitted(self) -> None:
        if self.mean_ is None or self.precision_ is None:
            raise ValueError("HotellingT2 is not fitted: call fit(x) on healthy rows first")

    def fit(self, x: Any) -> HotellingT2:
        """Fit the mean and (shrunk) covariance on healthy rows ``x [n, p]``; returns ``self``.

        Raises
        ------
        ValueError
            Fewer than 2 rows, non-finite values, or (``shrinkage="none"``) a covariance that is
            not positive definite (fewer rows than features, or collinear features).
        """
        x = _rows(x, "HotellingT2.fit(x)")
        n, p = x.shape
        if n < 2:
            raise ValueError(f"HotellingT2.fit(x): {n} row(s); expected at least 2 healthy rows")
        mean = x.mean(axis=0)
        if self.shrinkage == "ledoit_wolf":
            from sklearn.covariance import LedoitWolf

            lw = LedoitWolf(assume_centered=False).fit(x)
            cov, self.shrinkage_coefficient_ = lw.covariance_, float(lw.shrinkage_)
        else:
            cov = np.atleast_2d(np.cov(x, rowvar=False, ddof=1))
            self.shrinkage_coefficient_ = None
        w, v = np.linalg.eigh(cov)
        if not (w[0] > 1e-12 * max(float(w[-1]), np.finfo(float).tiny)):
            rank = int((w > 1e-12 * max(float(w[-1]), np.finfo(float).tiny)).sum())
            raise ValueError(f"HotellingT2.fit(x): the covariance of {n} rows x {p} features has rank {rank} < {p} "
                             "(fewer rows than features, collinear or constant features); use shrinkage="
                             "'ledoit_wolf' or fewer features")
        self.mean_ = mean
        self.precision_ = (v / w) @ v.T
        self.precision_ = 0.5 * (self.precision_ + self.precision_.T)
        self.n_ = int(n)
        return self

    def score(self, x: Any) -> np.ndarray:
        """T^2 of every row of ``x [m, p]``: ``(x - mean)^T S^-1 (x - mean)`` [-], shape ``[m]``."""
        self._check_fitted()
        d = _rows(x, "HotellingT2.score(x)", self.n_features) - self.mean_
        return np.einsum("ij,jk,ik->i", d, self.precision_, d)

    def phase2_limit(self, alpha: float) -> float:
        """Upper control limit for a new observation at false-alarm probability ``alpha``:
        ``p (n+1)(n-1) / (n (n-p)) F_{1-alpha}(p, n-p)`` (Tracy, Young & Mason 1992; exact for
        Gaussian rows and the unshrunk covariance).

        Raises
        ------
        ValueError
            ``alpha`` not in (0, 1), or ``n <= p`` (the F distribution needs ``n - p >= 1``).
        """
        return phase2_limit(self.n_features, self.n_, _alpha(alpha))

    def chi2_limit(self, alpha: float) -> float:
        """Upper limit for known mean and covariance: ``chi2_{1-alpha}(p)``."""
        from scipy.stats import chi2

        return float(chi2.ppf(1.0 - _alpha(alpha), self.n_features))

    def to_dict(self) -> dict[str, Any]:
        """The fitted model as plain values (lists, numbers, strings)."""
        self._check_fitted()
        return {"kind": "hotelling", "shrinkage": self.shrinkage, "n": self.n_,
                "shrinkage_coefficient": self.shrinkage_coefficient_,
                "mean": self.mean_.tolist(), "precision": self.precision_.tolist()}

    @classmethod
    def from_dict(cls, state: Any, source: str = "HotellingT2 state") -> HotellingT2:
        """The model written by :meth:`to_dict`, checked (shapes, finite, symmetric precision).

        Raises
        ------
        ValueError
            A state that is not one :meth:`to_dict` writes, naming ``source`` and the key.
        """
        if not isinstance(state, dict) or state.get("kind") != "hotelling":
            raise ValueError(f"{source}: expected a dict with kind 'hotelling' (HotellingT2.to_dict())")
        model = cls(str(state.get("shrinkage", "none")))
        try:
            mean = np.asarray(state["mean"], dtype=np.float64)
            precision = np.asarray(state["precision"], dtype=np.float64)
            n = int(state["n"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{source}: 'mean', 'precision' and 'n' expected ({type(exc).__name__}: {exc})") from None
        p = mean.shape[0] if mean.ndim == 1 else -1
        if p < 1 or precision.shape != (p, p) or not np.isfinite(mean).all() or not np.isfinite(precision).all():
            raise ValueError(f"{source}: 'mean' must hold p finite numbers and 'precision' a finite p x p matrix; "
                             f"got shapes {list(mean.shape)} and {list(precision.shape)}")
        if not np.allclose(precision, precision.T, rtol=1e-10, atol=1e-12) or n < 2:
            raise ValueError(f"{source}: 'precision' must be symmetric and 'n' >= 2")
        model.mean_, model.precision_, model.n_ = mean, precision, n
        coef = state.get("shrinkage_coefficient")
        model.shrinkage_coefficient_ = None if coef is None else float(coef)
        return model


def phase2_limit(p: int, n: int, alpha: float) -> float:
    """The phase-II T^2 limit ``p (n+1)(n-1) / (n (n-p)) F_{1-alpha}(p, n-p)`` for ``p`` features
    and a reference of ``n`` rows (error naming both if ``n <= p``)."""
    from scipy.stats import f

    alpha = _alpha(alpha)
    if n <= p:
        raise ValueError(f"phase-II limit: n={n} reference rows for p={p} features; the F limit needs n > p")
    return float(p * (n + 1) * (n - 1) / (n * (n - p)) * f.ppf(1.0 - alpha, p, n - p))


def min_scores_for_rate(rate: float) -> int:
    """The fewest held-out scores :func:`threshold_at_rate` accepts at ``rate``:
    ``ceil((1 - rate) / rate)`` (99 for 0.01, 19 for 0.05)."""
    rate = _alpha(rate, "rate")
    return int(math.ceil((1.0 - rate) / rate - 1e-9))


def _scores(scores: Any, what: str) -> np.ndarray:
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim != 1 or s.size == 0 or not np.isfinite(s).all():
        raise ValueError(f"{what}: expected a non-empty 1-D array of finite scores, got shape {list(s.shape)}")
    return s


def threshold_at_rate(scores_healthy: Any, rate: float) -> float:
    """The alarm threshold at which at most ``rate`` of fresh healthy scores exceed it (alarm:
    ``score > threshold``), from ``m`` held-out healthy scores.

    The split-conformal quantile: the ``k``-th smallest score with ``k = ceil((1 - rate)(m + 1))``.
    A fresh score exchangeable with the ``m`` (same healthy population, not used in the fit)
    exceeds it with probability ``(m + 1 - k) / (m + 1) <= rate`` (continuous scores).

    Parameters
    ----------
    scores_healthy : array-like
        ``[m]`` scores of healthy rows the model was not fitted on.
    rate : float
        The target false-alarm rate, in (0, 1).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``rate`` not in (0, 1), or ``m < ceil((1 - rate) / rate)`` (:func:`min_scores_for_rate`).

    Examples
    --------
    >>> threshold_at_rate(list(range(1, 100)), 0.01)   # m = 99: the largest
    99.0
    >>> threshold_at_rate(list(range(1, 20)), 0.1)     # k = ceil(0.9 * 20) = 18
    18.0
    """
    rate = _alpha(rate, "rate")
    s = np.sort(_scores(scores_healthy, "threshold_at_rate(scores_healthy)"))
    m, need = s.size, min_scores_for_rate(rate)
    if m < need:
        raise ValueError(f"threshold_at_rate: {m} held-out healthy scores at rate={rate:g}; the empirical quantile "
                         f"needs at least {need} (k = ceil((1 - rate)(m + 1)) <= m)")
    k = int(math.ceil((1.0 - rate) * (m + 1) - 1e-9))
    return float(s[k - 1])


def threshold_wilson_hilferty(scores_healthy: Any, rate: float) -> float:
    """The parametric alarm threshold for few held-out scores: the cube roots ``c`` of the ``m``
    scores taken as normal (Wilson-Hilferty), threshold ``(mean(c) + t_{1-rate}(m-1) sd(c)
    sqrt(1 + 1/m))^3``: the normal prediction limit of a fresh cube root, cubed.

    Raises
    ------
    ValueError
        ``rate`` not in (0, 1), fewer than 3 scores, or negative scores.

    Examples
    --------
    >>> round(threshold_wilson_hilferty([1.0, 8.0, 27.0], 0.5), 6)   # the median cube root, cubed
    8.0
    """
    from scipy.stats import t

    rate = _alpha(rate, "rate")
    s = _scores(scores_healthy, "threshold_wilson_hilferty(scores_healthy)")
    if s.size < 3 or (s < 0).any():
        raise ValueError(f"threshold_wilson_hilferty: {s.size} score(s), min {float(s.min()):g}; expected at least 3 "
                         "non-negative scores")
    c = np.cbrt(s)
    m = c.size
    limit = c.mean() + float(t.ppf(1.0 - rate, m - 1)) * c.std(ddof=1) * math.sqrt(1.0 + 1.0 / m)
    return float(max(limit, 0.0) ** 3)

"""Initial premise MFs: grid partition (MATLAB genfis/GridPartition) and clustering
(one rule per cluster, in the spirit of genfis2/genfis3).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["grid_init", "fuzzy_cmeans", "cluster_init"]

_CROSS_HALF = 2.0 * math.sqrt(2.0 * math.log(2.0))  # sigma = spacing / 2.3548 -> cross at 0.5


def _width_floor(X: np.ndarray) -> np.ndarray:
    """Per-input smallest admissible initial sigma (a constant input gets sigma 1)."""
    span = X.max(axis=0) - X.min(axis=0)
    floor = 1e-3 * span
    floor[span <= 0] = 1.0
    return floor


def grid_init(X: np.ndarray, n_mfs: list[int], m_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Centres evenly spaced over [min, max] of each input; sigma = spacing / 2.3548.

    Returns ``centres, sigma`` of shape [n_inputs, m_max]; padded slots get (0, 1).
    One MF on an input: centre at the midpoint, sigma = span / 2.3548 (mu = 0.5 at both ends).
    A constant input gets sigma = 1.
    """
    X = np.asarray(X, dtype=np.float64)
    n = X.shape[1]
    centres = np.zeros((n, m_max))
    sigma = np.ones((n, m_max))
    lo, hi = X.min(axis=0), X.max(axis=0)
    for i, m in enumerate(n_mfs):
        span = hi[i] - lo[i]
        if m == 1:
            centres[i, 0] = 0.5 * (lo[i] + hi[i])
            sigma[i, 0] = span / _CROSS_HALF if span > 0 else 1.0
            continue
        centres[i, :m] = np.linspace(lo[i], hi[i], m)
        sigma[i, :m] = span / (m - 1) / _CROSS_HALF if span > 0 else 1.0
    return centres, sigma


def fuzzy_cmeans(
    X: np.ndarray,
    n_clusters: int,
    exponent: float = 2.0,
    max_iter: int = 100,
    tol: float = 1e-5,
    random_state: int | None = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Fuzzy c-means (Bezdek), MATLAB ``fcm`` defaults (exponent 2, 100 iterations, 1e-5).

    Returns ``centres`` [n_clusters, n_features] and memberships ``U`` [n_samples, n_clusters].
    """
    X = np.asarray(X, dtype=np.float64)
    rng = np.random.default_rng(random_state)
    U = rng.random((X.shape[0], n_clusters))
    U /= U.sum(axis=1, keepdims=True)
    power = 2.0 / (exponent - 1.0)
    obj_prev = np.inf
    for _ in range(max_iter):
        Um = U**exponent
        centres = (Um.T @ X) / Um.sum(axis=0)[:, None]
        d2 = ((X[:, None, :] - centres[None]) ** 2).sum(-1)
        d2 = np.maximum(d2, np.finfo(float).tiny)
        obj = float((Um * d2).sum())
        inv = d2 ** (-power / 2.0)
        U = inv / inv.sum(axis=1, keepdims=True)
        if abs(obj_prev - obj) < tol:
            break
        obj_prev = obj
    return centres, U


def cluster_init(
    X: np.ndarray, n_rules: int, method: str = "kmeans", random_state: int | None = 0
) -> tuple[np.ndarray, np.ndarray]:
    """One rule per cluster: centres [n_rules, n_inputs] and sigma [n_rules, n_inputs].

    sigma is the (membership-weighted, for FCM) standard deviation of the cluster along each
    input, floored at 1e-3 of the input's span; a cluster holding one point gets the grid width
    span / (n_rules * 2.3548).
    """
    X = np.asarray(X, dtype=np.float64)
    n_samples = X.shape[0]
    if n_rules > n_samples:
        raise ValueError(
            f"n_rules: got {n_rules} clusters for {n_samples} samples; expected n_rules <= "
            f"n_samples"
        )
    if method == "kmeans":
        from sklearn.cluster import KMeans

        km = KMeans(n_clusters=n_rules, n_init=10, random_state=random_state).fit(X)
        centres = km.cluster_centers_
        W = np.zeros((n_samples, n_rules))
        W[np.arange(n_samples), km.labels_] = 1.0
    elif method == "fcm":
        centres, W = fuzzy_cmeans(X, n_rules, random_state=random_state)
        W = W**2.0
    else:
        raise ValueError(f"method: got {method!r}; expected 'kmeans' or 'fcm'")
    mass = W.sum(axis=0)  # [R]
    var = np.einsum("br,brk->rk", W, (X[:, None, :] - centres[None]) ** 2) / np.maximum(
        mass, 1e-300
    )[:, None]
    sigma = np.sqrt(var)
    span = X.max(axis=0) - X.min(axis=0)
    default = np.where(span > 0, span / (n_rules * _CROSS_HALF), 1.0)
    sigma = np.where((mass[:, None] <= 1.0) | (sigma <= 0), default[None, :], sigma)
    sigma = np.maximum(sigma, _width_floor(X)[None, :])
    return centres, sigma

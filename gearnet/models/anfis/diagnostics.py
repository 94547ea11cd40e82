"""What a reader needs to trust a fitted rule base: the conditioning of the least-squares step and
each consequent term's share of its rule's output variance on the training data.

* :func:`consequent_conditioning`: the design matrix ``Phi [n, R (n_in + 1)]`` of the consequents
  (:meth:`ANFISLayer.design_matrix`), its columns scaled to unit norm as the hybrid step's
  Jacobi-scaled ridge sees them (``lambda_j = ridge (Phi^T Phi)_jj``).  With ``s`` its singular
  values, the design's condition number is ``s_max / s_min`` and that of the ridged normal
  equations actually solved is ``(s_max^2 + ridge) / (s_min^2 + ridge)``.
* :func:`rule_input_moments`: per rule, the mean and covariance of the inputs ``z`` over the
  training samples weighted by the rule's normalised firing strength (where the rule speaks).
* :func:`variance_shares`: rule output ``f = a . z + b``; term ``i``'s share of ``Var f`` is
  ``a_i Cov(z_i, f) / Var f = a_i (Sigma a)_i / (a^T Sigma a)``.  The shares sum to 1; a negative
  share is a term that cancels others (two near-identical inputs with opposite large
  coefficients show up as one share far above 1 and one far below 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
import torch

__all__ = ["consequent_conditioning", "rule_input_moments", "variance_shares"]


def _design(layer, X) -> tuple[np.ndarray, np.ndarray]:
    x = torch.as_tensor(np.asarray(X, dtype=np.float64), dtype=layer.centres.dtype)
    with torch.no_grad():
        wbar = layer.firing(x)
        phi = layer.design_matrix(x, wbar)
    return phi.double().cpu().numpy(), wbar.double().cpu().numpy()


def consequent_conditioning(layer, X: np.ndarray, ridge: float) -> dict[str, Any]:
    """Conditioning of the consequents' least-squares step of ``layer`` on inputs ``X [n, n_in]``.

    Parameters
    ----------
    layer : ANFISLayer
        The fitted layer.
    X : ndarray
        The training inputs (scaled units z) [n, n_in].
    ridge : float
        The relative ridge of the hybrid step [-] (``lambda_j = ridge (Phi^T Phi)_jj``).

    Returns
    -------
    dict
        ``condition_number`` (the unit-column design, ``s_max / s_min``; ``inf`` if singular),
        ``condition_number_solved`` (the ridged normal equations), ``rank`` (numerical rank of
        the design), ``n_params``, ``ridge`` and ``max_abs_coefficient`` (largest ``|a|`` of a
        consequent input term, z units) of the layer as it is.
    """
    phi, _ = _design(layer, X)
    norms = np.linalg.norm(phi, axis=0)
    scaled = phi / np.where(norms > 0, norms, 1.0)
    s = scipy.linalg.svdvals(scaled)
    s_max, s_min = float(s[0]), float(s[-1]) if s.size >= phi.shape[1] else 0.0
    tol = s_max * max(phi.shape) * np.finfo(float).eps
    a = layer.consequents.detach().double().cpu().numpy()[..., :-1]
    return {
        "condition_number": float(s_max / s_min) if s_min > 0 else float("inf"),
        "condition_number_solved": float((s_max ** 2 + ridge) / (s_min ** 2 + ridge)) if ridge > 0 or s_min > 0
        else float("inf"),
        "rank": int((s > tol).sum()),
        "n_params": int(phi.shape[1]),
        "ridge": float(ridge),
        "max_abs_coefficient": float(np.abs(a).max()) if a.size else 0.0,
    }


def rule_input_moments(layer, X: np.ndarray) -> dict[str, list]:
    """Per rule, the firing-weighted mean and covariance of the inputs ``X [n, n_in]`` (z units).

    Parameters
    ----------
    layer : ANFISLayer
        The fitted layer.
    X : ndarray
        Training inputs [n, n_in].

    Returns
    -------
    dict
        ``weight`` [R] (the rule's share of the normalised firing strength, summing to 1 over
        rules), ``mean`` [R, n_in] and ``cov`` [R, n_in, n_in] (weighted, normalised by the
        weights' sum), as plain lists (checkpoint metadata).
    """
    X = np.asarray(X, dtype=np.float64)
    _, wbar = _design(layer, X)
    total = wbar.sum(axis=0)  # [R]
    w = wbar / np.where(total > 0, total, 1.0)
    mean = w.T @ X  # [R, n_in]
    d = X[None, :, :] - mean[:, None, :]  # [R, n, n_in]
    cov = np.einsum("rn,rni,rnj->rij", w.T, d, d)
    return {"weight": (total / max(total.sum(), 1e-300)).tolist(), "mean": mean.tolist(), "cov": cov.tolist()}


def variance_shares(coef: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Each term's share of ``Var(a . z)`` for inputs of covariance ``cov [n, n]``:
    ``a_i (cov a)_i / (a^T cov a)``; zeros where the variance is 0.

    Parameters
    ----------
    coef : ndarray
        The consequent's input coefficients ``a`` [n] (z units).
    cov : ndarray
        The inputs' covariance [n, n].

    Returns
    -------
    ndarray
        The shares [n] (summing to 1 unless all are 0).

    Examples
    --------
    >>> import numpy as np
    >>> variance_shares(np.array([1.0, 1.0]), np.eye(2)).tolist()
    [0.5, 0.5]
    """
    a = np.asarray(coef, dtype=np.float64)
    S = np.asarray(cov, dtype=np.float64)
    Sa = S @ a
    var = float(a @ Sa)
    if not var > 0:
        return np.zeros_like(a)
    return a * Sa / var

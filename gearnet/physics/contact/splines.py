"""The C2 cubic splines of the contact tables (:class:`~gearnet.physics.contact.model.ContactTables`):
coefficients from a table on a uniform grid, and the value and slope of a row at any pair angle.
The fast path reads the same coefficients (:mod:`gearnet.physics.contact.fast`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["spline_coefficients", "spline_value"]


def spline_coefficients(y: np.ndarray, h: float) -> np.ndarray:
    """Per row of ``y [rows, n]`` on a uniform grid of step ``h``: the not-a-knot C2 cubic spline
    (``scipy.interpolate.CubicSpline``) as coefficients ``[rows, n-1, 4]``, highest power first
    in the local coordinate ``x = psi - psi_i``.

    Parameters
    ----------
    y : numpy.ndarray
        Table values ``[rows, n]`` (or one row ``[n]``), n >= 2: stiffness [N/m] or gap [m].
    h : float
        Grid step [rad].

    Returns
    -------
    numpy.ndarray
        Coefficients ``[rows, n-1, 4]`` (C-contiguous): on piece ``i``,
        ``y(x) = ((c0 x + c1) x + c2) x + c3``, ``0 <= x <= h``.

    Examples
    --------
    >>> spline_coefficients(np.array([0.0, 1.0, 2.0]), 0.5)[0, 1]  # a line of slope 2
    array([0., 0., 2., 1.])
    """
    from scipy.interpolate import CubicSpline

    x = h * np.arange(y.shape[-1])
    return np.ascontiguousarray(np.stack([CubicSpline(x, row).c.T for row in np.atleast_2d(y)]))


def spline_value(coef: np.ndarray, rows: np.ndarray | None, psi0: float, dpsi: float,
                 psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and derivative of the table splines ``coef[rows]`` at ``psi`` (clamped to the table).

    Parameters
    ----------
    coef : numpy.ndarray
        Spline coefficients ``[rows, n-1, 4]`` (:func:`spline_coefficients`).
    rows : numpy.ndarray or None
        The row to read at each ``psi`` (integers, the shape of ``psi``); None: row 0.
    psi0, dpsi : float
        First grid point and grid step of the table [rad].
    psi : numpy.ndarray
        Pair angles [rad]; outside ``[psi0, psi0 + (n-1) dpsi]`` the end values are read.

    Returns
    -------
    value, derivative : numpy.ndarray
        The spline and its derivative along ``psi`` (per radian), the shape of ``psi``.

    Examples
    --------
    >>> y = np.array([[0.0, 1.0, 4.0, 9.0]])  # psi**2 on the grid 0, 1, 2, 3
    >>> spline_value(spline_coefficients(y, 1.0), None, 0.0, 1.0, np.array([1.5, 5.0]))
    (array([2.25, 9.  ]), array([3., 6.]))
    """
    n = coef.shape[1] + 1
    u = (np.clip(psi, psi0, psi0 + dpsi * (n - 1)) - psi0) / dpsi
    i = np.clip(np.floor(u).astype(np.int64), 0, n - 2)
    x = (u - i) * dpsi
    c = coef[rows, i] if rows is not None else coef[0, i]
    val = ((c[..., 0] * x + c[..., 1]) * x + c[..., 2]) * x + c[..., 3]
    der = (3.0 * c[..., 0] * x + 2.0 * c[..., 1]) * x + c[..., 2]
    return val, der

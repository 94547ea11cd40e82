"""Features referred to a gearbox's own healthy baseline, for sim-to-real (``gearnet transfer --baseline healthy``).

A detector trained on a twin meets a real gearbox whose levels (sensor gain, mounting, path,
background) the twin only approximates.  What a user with healthy recordings of their own
gearbox can always do is refer every feature to that gearbox's healthy state, as condition
monitoring does (docs/monitoring.md): ``z = (f - mean_ref) / std_ref`` per channel and feature,
the reference being healthy windows of the same gearbox.

* **Recording**: per load (an operating condition), the reference is the first
  ``fraction`` of the windows of each healthy recording at that load (commissioning data);
  those windows are then left out of every test, so no scored window is its own reference.
* **Twin**: the reference is the twin's own healthy windows (the store's training data).

:func:`healthy_reference` marks the reference windows, :func:`refer_to` applies it per group.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BASELINES", "healthy_reference", "refer_to"]

#: ``none``: features as they are; ``healthy``: referred to each side's healthy baseline.
BASELINES = ("none", "healthy")


def healthy_reference(healthy: np.ndarray, file_idx: np.ndarray, fraction: float) -> np.ndarray:
    """The reference windows: the first ``ceil(fraction x n)`` windows (in time order) of each
    healthy recording, ``n`` its windows (at least one window, and at least one left to test).

    Parameters
    ----------
    healthy : numpy.ndarray
        ``[n_windows]`` bool, the window is of a healthy recording.
    file_idx : numpy.ndarray
        ``[n_windows]`` the recording of each window, windows of a recording in time order.
    fraction : float
        In (0, 1).

    Returns
    -------
    numpy.ndarray
        ``[n_windows]`` bool.

    Raises
    ------
    ValueError
        ``fraction`` outside (0, 1); a healthy recording of one window.

    Examples
    --------
    >>> healthy_reference(np.array([True] * 4 + [False] * 2), np.array([0, 0, 0, 0, 1, 1]), 0.25).tolist()
    [True, False, False, False, False, False]
    """
    if not (isinstance(fraction, (int, float)) and math.isfinite(fraction) and 0.0 < fraction < 1.0):
        raise ValueError(f"--baseline-fraction = {fraction!r}: expected a number in (0, 1)")
    healthy, file_idx = np.asarray(healthy, dtype=bool), np.asarray(file_idx)
    ref = np.zeros(healthy.size, dtype=bool)
    for f in np.unique(file_idx[healthy]):
        members = np.flatnonzero((file_idx == f) & healthy)
        if members.size < 2:
            raise ValueError(f"healthy recording {int(f)} has {members.size} window: a baseline needs one window "
                             "to refer to and one to test")
        ref[members[: min(members.size - 1, max(1, math.ceil(fraction * members.size)))]] = True
    return ref


def refer_to(F: np.ndarray, reference: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """``F`` referred to its reference windows, group by group: ``(F - mean) / std`` over the
    group's reference windows (``std`` 0 -> 1: a constant feature is only shifted).

    Parameters
    ----------
    F : numpy.ndarray
        ``[n_windows, ...]`` features (per channel and feature).
    reference : numpy.ndarray
        ``[n_windows]`` bool, the reference windows.
    groups : numpy.ndarray
        ``[n_windows]`` the group of each window (a load); every group needs a reference window.

    Returns
    -------
    numpy.ndarray
        The referred features, shaped as ``F``.

    Raises
    ------
    ValueError
        A group without a reference window.

    Examples
    --------
    >>> F = np.array([[1.0], [3.0], [5.0], [10.0], [20.0], [40.0]])
    >>> refer_to(F, np.array([1, 1, 0, 1, 1, 0], bool), np.array([0, 0, 0, 1, 1, 1]))[:, 0].tolist()
    [-1.0, 1.0, 3.0, -1.0, 1.0, 5.0]
    """
    F = np.asarray(F, dtype=np.float64)
    reference, groups = np.asarray(reference, dtype=bool), np.asarray(groups)
    out = np.empty_like(F)
    for g in np.unique(groups):
        members = groups == g
        ref = F[members & reference]
        if ref.shape[0] == 0:
            raise ValueError(f"group {g!r} has no healthy reference window")
        sd = ref.std(axis=0)
        out[members] = (F[members] - ref.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    return out

"""Domain guard for predictions: is a window like the data the model was trained on?

A classifier answers for any input, also for one it has never seen the like of: a recording in
other units (g instead of m/s^2: every amplitude feature x 9.81, z-scores of 25-30) or a dead
sensor gets a confident class.  This module flags such windows instead of trusting them:

* **out of range**: a window whose model input (the standardised feature, a z-score against the
  training split's mean and standard deviation) lies outside the training range widened by
  ``margin`` training standard deviations on each side, ``[min - margin*std, max + margin*std]``
  (default margin :data:`Z_MARGIN` = 3).  The training range comes from the checkpoint's
  ``feature_stats`` (:func:`gearnet.features.standardize.training_feature_stats`, written by ``train.py``); a checkpoint
  without them falls back to ``|z| <= FALLBACK_Z_LIMIT`` (6).  Non-finite features are out of
  range too.
* **sensor fault**: a window in which a model channel is flat (constant: peak-to-peak at most
  :data:`FLAT_REL_TOL` times its largest absolute value, e.g. all zeros or a stuck value).

The checks never change a prediction; ``gearnet predict`` reports them per window and per file,
and refuses flagged windows with ``--strict``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gearnet.io.readers import FLAT_REL_TOL, flat_channels, flat_from_range  # re-exported for the pipelines

__all__ = ["Z_MARGIN", "FALLBACK_Z_LIMIT", "FLAT_REL_TOL", "WindowCheck", "DomainGuard", "summary_counts", "problems",
           "guard_recording", "flat_channels", "flat_from_range"]

#: out-of-range margin beyond the training extremes, in training standard deviations
Z_MARGIN = 3.0
#: |z| limit for checkpoints that carry no training statistics (standardised training data sit
#: within about +-3; + Z_MARGIN)
FALLBACK_Z_LIMIT = 6.0


@dataclass(frozen=True)
class WindowCheck:
    """The guard's verdict on one window."""

    #: feature name -> z-score (None where not finite), only the out-of-range features
    out_of_range: dict[str, float | None] = field(default_factory=dict)
    #: model channels whose signal is constant in this window
    flat_channels: list[str] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        """The verdict as the keys of a window's JSON line of ``gearnet predict``.

        Returns
        -------
        dict
            ``out_of_range`` and ``sensor_fault`` (bool), plus ``out_of_range_features``
            (feature -> z-score) and ``flat_channels`` where they are not empty.

        Examples
        --------
        >>> WindowCheck(flat_channels=["acc"]).as_json()
        {'out_of_range': False, 'sensor_fault': True, 'flat_channels': ['acc']}
        """
        out: dict[str, Any] = {"out_of_range": bool(self.out_of_range)}
        if self.out_of_range:
            out["out_of_range_features"] = dict(self.out_of_range)
        out["sensor_fault"] = bool(self.flat_channels)
        if self.flat_channels:
            out["flat_channels"] = list(self.flat_channels)
        return out


class DomainGuard:
    """Checks windows against a checkpoint's training distribution (see the module docstring)."""

    def __init__(self, feature_names: list[str], stats: dict[str, Any] | None, margin: float = Z_MARGIN):
        self.feature_names = list(feature_names)
        n = len(self.feature_names)
        if not margin >= 0:
            raise ValueError(f"margin: got {margin!r}; expected >= 0 (training standard deviations)")
        if stats:
            lo, hi, std = (np.asarray(stats[k], dtype=np.float64) for k in ("min", "max", "std"))
            if not lo.shape == hi.shape == std.shape == (n,):
                raise ValueError(f"checkpoint: feature_stats must hold {n} values per statistic")
            self.low, self.high = lo - margin * std, hi + margin * std
            self.basis = f"training range +- {margin:g} training std"
        else:
            self.low, self.high = np.full(n, -FALLBACK_Z_LIMIT), np.full(n, FALLBACK_Z_LIMIT)
            self.basis = f"|z| <= {FALLBACK_Z_LIMIT:g} (the checkpoint stores no training range)"

    @classmethod
    def for_pipeline(cls, pipeline, margin: float = Z_MARGIN) -> DomainGuard:
        """The guard of a loaded pipeline: its model inputs, their names and training statistics.

        Parameters
        ----------
        pipeline : GearnetPipeline or SignalPipeline
            Its ``n_features`` (signal pipelines) or the length of ``feature_mean`` gives the
            number of inputs; ``feature_names`` names them where it has one name per input (else
            ``feature 0``, ``feature 1``, ...); ``feature_stats`` (None: the fallback limit).
        margin : float
            Widening of the training range on each side [training standard deviations], >= 0.

        Returns
        -------
        DomainGuard

        Raises
        ------
        ValueError
            ``margin`` negative, or statistics of the wrong length.
        """
        n = int(getattr(pipeline, "n_features", None) or pipeline.feature_mean.shape[0])  # signal pipelines: n_features
        names = list(pipeline.feature_names) if len(pipeline.feature_names) == n else [f"feature {i}" for i in range(n)]
        return cls(names, getattr(pipeline, "feature_stats", None), margin)

    def check(self, z: np.ndarray, windows: np.ndarray | None, channels: list[str],
              flat: np.ndarray | None = None) -> list[WindowCheck]:
        """Verdicts for standardised features ``z [B, n_features]`` of raw ``windows [B, C, S]``
        (or, instead of the windows, their flat-channel flags ``flat [B, C]``, as
        :meth:`GearnetPipeline.predict_windows` gives them)."""
        z = np.asarray(z, dtype=np.float64)
        bad = ~((z >= self.low) & (z <= self.high))  # NaN compares False: out of range
        flat = flat_channels(windows) if flat is None else np.asarray(flat, dtype=bool)
        checks = [_CLEAN] * z.shape[0]  # one shared verdict for the (usual) clean window
        for b in np.flatnonzero(bad.any(axis=1) | flat.any(axis=1)):
            oor = {self.feature_names[j]: (float(z[b, j]) if np.isfinite(z[b, j]) else None)
                   for j in np.flatnonzero(bad[b])}
            checks[b] = WindowCheck(oor, [channels[c] for c in np.flatnonzero(flat[b])])
        return checks

    def describe(self, j: int) -> str:
        """The accepted interval of model input ``j`` as text, e.g. ``[-4.1, 5.3]`` (z-scores).

        Examples
        --------
        >>> DomainGuard(["rms"], None).describe(0)
        '[-6, 6]'
        """
        return f"[{self.low[j]:.3g}, {self.high[j]:.3g}]"


_CLEAN = WindowCheck()


def summary_counts(checks: list[WindowCheck]) -> dict[str, int]:
    """Per-file counts for the summary line."""
    return {"out_of_range": sum(bool(c.out_of_range) for c in checks),
            "sensor_fault": sum(bool(c.flat_channels) for c in checks)}


def problems(path, checks: list[WindowCheck], guard: DomainGuard) -> list[str]:
    """One-line descriptions of the flagged windows of one file (empty when none is flagged)."""
    n = len(checks)
    out = []
    oor = [(k, c) for k, c in enumerate(checks) if c.out_of_range]
    if oor:
        names = sorted({f for _, c in oor for f in c.out_of_range})
        k, c = oor[0]
        name, z = next(iter(c.out_of_range.items()))
        zs = "not finite" if z is None else f"z = {z:+.3g}"
        out.append(
            f"{path}: {len(oor)} of {n} windows outside the training distribution (feature(s) "
            f"{names}; e.g. window {k}: {name} {zs}, accepted {guard.describe(guard.feature_names.index(name))}, "
            f"{guard.basis}); wrong units or another machine?"
        )
    flat = [(k, c) for k, c in enumerate(checks) if c.flat_channels]
    if flat:
        chans = sorted({ch for _, c in flat for ch in c.flat_channels})
        out.append(f"{path}: {len(flat)} of {n} windows with a flat (constant) signal on channel(s) "
                   f"{chans}: sensor fault?")
    return out


_log = logging.getLogger(__name__)


def guard_recording(pipeline, windows: np.ndarray | None, z: np.ndarray, path, *, strict: bool = False,
                    warn: Callable[[str], None] = _log.warning, flat: np.ndarray | None = None) -> list[WindowCheck]:
    """Check one recording's windows and their scaled model inputs ``z`` (from
    :meth:`GearnetPipeline.predict_windows`, with its ``flat`` flags or the windows themselves);
    each problem is passed to ``warn`` (one line per kind; default: the
    ``gearnet.deploy.domain_guard`` logger), or, with ``strict``, raised as a ValueError naming
    the file."""
    guard = DomainGuard.for_pipeline(pipeline)
    checks = guard.check(z, windows, list(pipeline.channels), flat)
    for message in problems(path, checks, guard):
        if strict:
            raise ValueError(f"{message}; --strict refuses such windows")
        warn(message)
    return checks

"""Gear metrics of every shaft of a gear train, from one tachometer.

A gearbox with several stages has one shaft per stage boundary: on the PHM 2009 spur gearbox the
input shaft carries a 32T pinion, the idler a 96T and a 48T gear, the output an 80T gear, and the
tachometer sits on the input shaft.  Each shaft turns at a fixed ratio of the tachometer shaft's
speed, so each has its own time-synchronous average (TSA): the vibration resampled to *that*
shaft's angle and averaged over its revolutions, in which the gears on it stand out and the others
average away (they do when the ratio is not a whole number; with a whole ratio, as 32/96, an event
of the slower shaft recurs at one angle of the faster one every few revolutions, and its TSA
keeps it at the ratio's share of its amplitude).

* :class:`ShaftSpec` (defined beside :class:`~gearnet.features.gear_metrics.GearSettings`, whose
  ``shafts`` list it makes up) - a shaft: its name, its speed as a ratio of the tachometer shaft's, the
  teeth of the gears on it (the monitored gear first), its TSA grid.
* :func:`gear_train_shafts` - the shafts of a train of stages in series from their tooth counts;
* :func:`shaft_pulses` - the once-per-revolution marks of a shaft, interpolated from the
  tachometer shaft's pulses (the same piecewise-linear angle between pulses that the TSA assumes,
  :mod:`gearnet.features.tacho`).
* :func:`compute_shaft_metrics` - the 8 gear metrics of :mod:`gearnet.features.gear_metrics` per
  shaft, named ``"<shaft>:<metric>"`` (:func:`shaft_metric_names`), or (``kind="orders"``) the
  order ratios of :func:`orders_from_tsa` (:data:`ORDER_FEATURES`, the ``features.set=orders``).

Order ratios (:data:`ORDER_FEATURES`; ``A_k`` the one-sided amplitude ``2 |T[k]| / L`` of order
``k`` of the shaft's TSA, ``z`` the monitored gear's teeth):

=======  =====================================================================
o1..o3   ``log(A_k / A_z)``, ``k = 1, 2, 3``: the shaft orders over the mesh order
sb1..3   ``log((A_{hz-1} + A_{hz+1}) / A_{hz})``, ``h = 1, 2, 3``: each mesh harmonic's
         first sidebands over that harmonic (0 where ``hz + 1`` is above the TSA's Nyquist order)
na4      NA4 of :mod:`gearnet.features.gear_metrics` (the residual's kurtosis)
fm4      FM4 (the difference signal's kurtosis)
=======  =====================================================================

All are dimensionless: a gain common to the orders of a shaft (the sensor, much of the transfer
path at the mesh frequency) cancels, and the kurtosis-type metrics have none.  Each amplitude is
raised by ``CONSTANT_RTOL x max|t|`` before the ratio, so a missing order gives a large negative
finite value and a constant window 0 in every column.

A shaft's gear metrics are those of :func:`gearnet.features.gear_metrics.compute_gear_metrics` with
``teeth`` the monitored gear, ``other_teeth`` the other gears on the shaft and the shaft's own
pulses or speed; the tests hold them to it at a constant speed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import torch

from gearnet.features.gear_metrics import (
    CONSTANT_RTOL,
    GEAR_METRICS,
    GearSettings,
    ShaftSpec,
    compute_gear_metrics,
    metrics_from_tsa,
)

__all__ = ["ORDER_FEATURES", "SHAFT_FEATURE_KINDS", "ShaftSpec", "compute_shaft_metrics", "gear_train_shafts",
           "kind_columns", "orders_from_tsa", "shaft_metric_names", "shaft_pulses", "shaft_settings"]

#: the order ratios of :func:`orders_from_tsa`, in column order
ORDER_FEATURES: tuple[str, ...] = ("o1", "o2", "o3", "sb1", "sb2", "sb3", "na4", "fm4")
#: what :func:`compute_shaft_metrics` computes per shaft: the gear metrics or the order ratios
SHAFT_FEATURE_KINDS: tuple[str, ...] = ("gear", "orders")
_ORDERS = (1, 2, 3)  # shaft orders of o1..o3
_HARMONICS = (1, 2, 3)  # mesh harmonics of sb1..sb3


def orders_from_tsa(tsa: torch.Tensor, settings: GearSettings) -> torch.Tensor:
    """The order ratios (:data:`ORDER_FEATURES`, module docstring) of TSA rows ``[R, L]`` -> ``[R, 8]``.

    Examples
    --------
    >>> L, z = 256, 20
    >>> th = 2 * math.pi * torch.arange(L, dtype=torch.float64) / L
    >>> t = 0.1 * torch.cos(th) + torch.cos(z * th) + 0.5 * torch.cos((z + 1) * th)
    >>> f = orders_from_tsa(t[None], GearSettings(teeth=z, samples_per_rev=L))
    >>> [round(v, 4) for v in f[0, [0, 3]].tolist()]  # log(0.1), log(0.5)
    [-2.3026, -0.6931]
    """
    L = settings.samples_per_rev
    if tsa.shape[-1] != L:
        raise ValueError(f"TSA rows have {tsa.shape[-1]} samples, expected samples_per_rev = {L}")
    z, top = settings.teeth, L // 2
    amp = torch.fft.rfft(tsa, dim=-1).abs() * (2.0 / L)
    if L % 2 == 0:
        amp[..., top] *= 0.5  # the Nyquist bin is not doubled
    floor = (CONSTANT_RTOL * tsa.abs().amax(-1)).clamp_min(torch.finfo(tsa.dtype).tiny)
    cols = [torch.log((amp[..., k] + floor) / (amp[..., z] + floor)) for k in _ORDERS]
    for h in _HARMONICS:
        if h * z + 1 > top:
            cols.append(torch.zeros_like(floor))
            continue
        sb = amp[..., h * z - 1] + amp[..., h * z + 1]
        cols.append(torch.log((sb + floor) / (amp[..., h * z] + floor)))
    gear = metrics_from_tsa(tsa, settings)
    cols += [gear[..., GEAR_METRICS.index("na4")], gear[..., GEAR_METRICS.index("fm4")]]
    return torch.stack(cols, dim=-1)


def kind_columns(kind: str) -> tuple[str, ...]:
    """The per-shaft column names of a :data:`SHAFT_FEATURE_KINDS` entry (``gear``: :data:`GEAR_METRICS`,
    ``orders``: :data:`ORDER_FEATURES`).

    Raises
    ------
    ValueError
        Another kind.
    """
    if kind == "gear":
        return GEAR_METRICS
    if kind == "orders":
        return ORDER_FEATURES
    raise ValueError(f"shaft feature kind must be one of {list(SHAFT_FEATURE_KINDS)}, got {kind!r}")


def gear_train_shafts(stages: Sequence[tuple[int, int]], names: Sequence[str], slowest_input_hz: float,
                      fs_hz: float) -> list[ShaftSpec]:
    """The shafts of a train of stages in series, the tachometer on the input shaft.

    Stage ``i`` is ``(driving teeth, driven teeth)``; shaft ``i`` carries the driven gear of stage
    ``i - 1`` and the driving pinion of stage ``i``.  Each shaft monitors its pinion (the gear that
    drives the next stage; the output shaft its gear) and counts its other gear's mesh as regular.

    Parameters
    ----------
    stages : sequence of (int, int)
        ``(driving, driven)`` teeth of each stage, input first.
    names : sequence of str
        One name per shaft (``len(stages) + 1``), input first.
    slowest_input_hz : float
        The slowest input-shaft speed the metrics will see [Hz]: each shaft's TSA grid is the power
        of two at or above the time samples of one of its revolutions there and 4 x its most teeth
        (a real drive runs a little below its nominal speed: 29.87 Hz for the PHM 2009 rig's
        "30 Hz"; a power of two leaves room for that and keeps the FFT fast).
    fs_hz : float
        Sampling rate [Hz].

    Returns
    -------
    list of ShaftSpec

    Raises
    ------
    ValueError
        A name count that does not match the stages, or a stage that is not two tooth counts >= 1.

    Examples
    --------
    >>> shafts = gear_train_shafts([(32, 96), (48, 80)], ["input", "idler", "output"], 30.0, 200e3 / 3)
    >>> [(s.name, round(s.ratio, 4), s.teeth, s.samples_per_rev) for s in shafts]
    [('input', 1.0, (32,), 4096), ('idler', 0.3333, (48, 96), 8192), ('output', 0.2, (80,), 16384)]
    """
    stages = [tuple(st) for st in stages]
    if len(names) != len(stages) + 1:
        raise ValueError(f"features.gear.shafts: {len(stages)} stages need {len(stages) + 1} shaft names, "
                         f"got {list(names)}")
    for st in stages:
        if len(st) != 2 or any(isinstance(z, bool) or not isinstance(z, (int, np.integer)) or z < 1 for z in st):
            raise ValueError(f"features.gear.shafts: a stage is (driving teeth, driven teeth), got {st!r}")
    out, ratio = [], 1.0
    for i, name in enumerate(names):
        if i > 0:
            ratio *= stages[i - 1][0] / stages[i - 1][1]
        teeth = ((stages[i][0],) if i < len(stages) else ()) + ((stages[i - 1][1],) if i > 0 else ())
        need = max(fs_hz / (ratio * slowest_input_hz), 4.0 * max(teeth))
        out.append(ShaftSpec(name, ratio, teeth, 1 << int(math.ceil(math.log2(need)))))
    return out


def shaft_settings(base: GearSettings, shaft: ShaftSpec) -> GearSettings:
    """``base`` for ``shaft``: its monitored gear's teeth, the other gears on it, its TSA grid.

    Raises
    ------
    ValueError
        Settings the shaft's gears do not fit (e.g. an angle grid under 4 x its most teeth); the
        message names the setting.
    """
    spr = shaft.samples_per_rev if shaft.samples_per_rev is not None else base.samples_per_rev
    try:
        return dataclasses.replace(base, teeth=shaft.teeth[0], other_teeth=shaft.teeth[1:], samples_per_rev=spr)
    except ValueError as exc:
        raise ValueError(f"features.gear.shafts[{shaft.name}]: {exc}") from None


def shaft_pulses(times_s: np.ndarray, pulses_per_rev: int, ratio: float) -> np.ndarray:
    """Marks of a shaft turning at ``ratio`` times the tachometer shaft, ``pulses_per_rev`` per
    revolution of it, from the tachometer's pulse times.

    The tachometer shaft's angle is taken as linear in time between its pulses (as the TSA takes
    it); the shaft's angle is ``ratio`` times it, counted from the first pulse, and its marks are
    the times at which it passes ``j / pulses_per_rev`` revolutions, for every such angle between
    the first and the last pulse.  Where ``pulses_per_rev / ratio`` is a whole number ``m`` the
    marks are every ``m``-th pulse, exactly.

    Parameters
    ----------
    times_s : numpy.ndarray
        The tachometer pulse times [s], increasing.
    pulses_per_rev : int
        Tachometer pulses per revolution of its shaft, and marks per revolution of the shaft.
    ratio : float
        The shaft's speed over the tachometer shaft's [-].

    Returns
    -------
    numpy.ndarray
        The shaft's mark times [s].

    Examples
    --------
    >>> shaft_pulses(np.arange(7) * 0.01, 2, 0.5)  # 2 per rev at 50 Hz -> 2 per rev at 25 Hz
    array([0.  , 0.02, 0.04, 0.06])
    """
    t = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if t.size < 2:
        return t.copy()
    theta = np.arange(t.size) / float(pulses_per_rev)  # tachometer shaft, revolutions since the first pulse
    top = theta[-1] * ratio  # the shaft's revolutions over the pulses
    marks = np.arange(int(math.floor(top * pulses_per_rev * (1 + 1e-12))) + 1) / float(pulses_per_rev)
    return np.interp(marks / ratio, theta, t)


def shaft_metric_names(shafts: Sequence[ShaftSpec], kind: str = "gear") -> list[str]:
    """``["<shaft>:fm0", ..., "<shaft>:slf", ...]`` in the column order of :func:`compute_shaft_metrics`
    (``kind="orders"``: ``"<shaft>:o1"`` ... ``"<shaft>:fm4"``)."""
    cols = kind_columns(kind)
    return [f"{s.name}:{m}" for s in shafts for m in cols]


def compute_shaft_metrics(x: torch.Tensor | np.ndarray, fs_hz: float, shafts: Sequence[ShaftSpec],
                          settings: GearSettings | None = None, *,
                          shaft_hz: float | np.ndarray | None = None,
                          pulses: Sequence[np.ndarray | None] | None = None,
                          pulses_per_rev: int = 1, kind: str = "gear") -> torch.Tensor | np.ndarray:
    """The 8 gear metrics of every shaft for every (window, channel): ``[B, C, N] -> [B, C, 8 S]``
    (``kind="orders"``: the 8 order ratios of :func:`orders_from_tsa` instead).

    Parameters
    ----------
    x : torch.Tensor or numpy.ndarray
        Windows ``[batch, channels, samples]``.
    fs_hz : float
        Sampling rate [Hz].
    shafts : sequence of ShaftSpec
        The shafts, in the order of the output's blocks of 8 columns.
    settings : GearSettings or None
        The base settings (``teeth`` and ``other_teeth`` are set per shaft).
    shaft_hz : float, array or None
        The tachometer shaft's speed [Hz] (one, or one per window), for windows without pulses.
    pulses : sequence of numpy.ndarray or None
        Per window, the tachometer pulse times [s from the window's first sample] (None: a window
        without pulses, which uses ``shaft_hz``).
    pulses_per_rev : int
        Tachometer pulses per revolution of the tachometer shaft.
    kind : str
        ``gear`` (the gear metrics) or ``orders`` (the order ratios), :data:`SHAFT_FEATURE_KINDS`.

    Returns
    -------
    torch.Tensor or numpy.ndarray
        ``[batch, channels, 8 x len(shafts)]`` float64, columns named by :func:`shaft_metric_names`;
        numpy for a numpy input.

    Raises
    ------
    ValueError
        Too few revolutions of a shaft in a window (the message names the shaft), an angle grid
        a shaft's gears or speed do not fit, or the errors of
        :func:`~gearnet.features.gear_metrics.compute_gear_metrics`.
    """
    if not shafts:
        raise ValueError("compute_shaft_metrics: no shafts given (features.gear.shafts is empty)")
    names = [s.name for s in shafts]
    if len(set(names)) != len(names):
        raise ValueError(f"features.gear.shafts: shaft names must differ, got {names}")
    base = settings if settings is not None else GearSettings()
    cols = kind_columns(kind)
    from_tsa = orders_from_tsa if kind == "orders" else None
    as_numpy = isinstance(x, np.ndarray)
    parts = []
    for shaft in shafts:
        st = shaft_settings(base, shaft)
        hz = None if shaft_hz is None else np.asarray(shaft_hz, dtype=np.float64) * shaft.ratio
        own = None
        if pulses is not None:
            own = [None if p is None else shaft_pulses(p, pulses_per_rev, shaft.ratio) for p in pulses]
        try:
            m = compute_gear_metrics(x, fs_hz, hz, st, pulses=own, pulses_per_rev=pulses_per_rev, from_tsa=from_tsa,
                                     n_columns=len(cols))
        except ValueError as exc:
            raise ValueError(f"shaft {shaft.name!r} (ratio {shaft.ratio:.6g}, teeth {list(shaft.teeth)}): "
                             f"{exc}") from None
        parts.append(torch.from_numpy(m) if as_numpy else m)
    out = torch.cat(parts, dim=-1)
    return out.numpy() if as_numpy else out

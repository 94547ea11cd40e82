"""The classic gear-diagnostic metrics on the time-synchronous average, batched in torch.

Pipeline per (window, channel): resample to the shaft angle and average over the window's whole
revolutions (:mod:`gearnet.features.angle`) -> TSA ``t[0..L-1]`` (``L = samples_per_rev``, one
revolution) -> its order spectrum ``T[k] = rfft(t)`` (order ``k`` = ``k`` cycles per revolution)
-> the signals of Stewart (1977), Zakrajsek, Townsend & Decker (NASA TM-105950, 1993) and Lebold
et al. (MFPT 54, 2000), with ``z`` = teeth of the gear on this shaft:

- *regular* ``r``: the orders removed as "regular meshing": mesh harmonics ``h z`` (``h >= 1``)
  and the shaft orders ``1..shaft_harmonics``;
- *residual* ``e = t - mean(t) - r``;
- *difference* ``d``: the residual without the first ``sidebands`` sideband orders ``h z +- s``;
- *envelope* ``b = |analytic(band-pass of t over orders z - w .. z + w)|`` (``w = envelope_half_band``,
  default ``floor((z - 1) / 2)``), the amplitude envelope of the primary mesh region.

Metrics (``GEAR_METRICS``; ``kurt(s) = N sum (s - s_bar)^4 / (sum (s - s_bar)^2)^2``, ``A_k`` the
one-sided amplitude ``2 |T[k]| / L`` of order ``k``):

====  =======================================================  ========================
fm0   ``(max t - min t) / sum_h A_{h z}``                       Stewart 1977
fm4   ``kurt(d)``                                              Stewart 1977
na4   ``kurt(e)`` (one record: M = 1 in Zakrajsek's NA4)         Zakrajsek et al. 1993
nb4   ``kurt(b)`` (one record: M = 1)                           Zakrajsek et al. 1993
m6a   ``N^2 sum (d - d_bar)^6 / (sum (d - d_bar)^2)^3``          Martin 1989 (Lebold 2000)
m8a   ``N^3 sum (d - d_bar)^8 / (sum (d - d_bar)^2)^4``          Martin 1989 (Lebold 2000)
er    ``RMS(d) / RMS(r)``                                       Swansson 1980 (Lebold 2000)
slf   ``(A_{z-1} + A_{z+1}) / std(t)``                          Lebold et al. 2000
====  =======================================================  ========================

Degenerate windows (finite, documented values; never NaN for finite input): with the window's
scale ``P = max|t|``, a moment ratio whose signal has spread ``sqrt(m_2) <= CONSTANT_RTOL * P``
is 0 (as the kurtosis of the 13 indicators), and a ratio whose denominator is at most
``CONSTANT_RTOL * P`` is 0 (FM0 of a window without mesh harmonics, ER without regular part, SLF
of a constant window).  A constant window therefore gives 0 for every metric.

:func:`compute_gear_metrics` is the batched torch path; :func:`gear_metrics_reference` computes the
same definitions for one window with numpy/scipy (``np.sinc`` interpolation, ``np.fft``,
``scipy.signal.hilbert``, ``scipy.stats``); the tests hold them to each other.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch

from gearnet.features.angle import (
    check_revolutions,
    resample_to_angle,
    revolutions_in_window,
    synchronous_average,
)
from gearnet.features.indicator_settings import settings_from_mapping

__all__ = [
    "GEAR_METRICS", "GearSettings", "ShaftSpec", "check_angle_grid", "metrics_from_tsa", "tsa_components",
    "compute_gear_metrics",
    "gear_metrics_one_speed", "tsa_reference", "gear_metrics_reference",
]

GEAR_METRICS: tuple[str, ...] = ("fm0", "fm4", "na4", "nb4", "m6a", "m8a", "er", "slf")
N_GEAR_METRICS = len(GEAR_METRICS)
CONSTANT_RTOL = 1e-10
CHUNK_ROWS = 256  # (window x channel) rows per pass: keeps the [rows, 3, L] intermediates small


@dataclasses.dataclass(frozen=True)
class ShaftSpec:
    """One shaft of a gear train.

    Parameters
    ----------
    name : str
        The shaft's name, the prefix of its metrics (``"input"``, ``"idler"``, ``"output"``).
    ratio : float
        Its speed divided by the tachometer shaft's speed [-] (the input shaft: 1; the idler of a
        32/96 stage: 1/3).
    teeth : tuple of int
        Teeth of the gears on it, the monitored gear first (the idler: ``(48, 96)`` monitors the
        48T, whose mesh feeds the next stage, and counts the 96T's mesh as regular).
    samples_per_rev : int or None
        Angle samples per revolution of its TSA (even); None: the base settings' value.

    Raises
    ------
    ValueError
        An empty or non-identifier name, a ratio that is not a positive finite number, no teeth.

    Examples
    --------
    >>> ShaftSpec("idler", 32 / 96, (48, 96)).teeth
    (48, 96)
    """

    name: str
    ratio: float
    teeth: tuple[int, ...]
    samples_per_rev: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"features.gear.shafts: a shaft name must be a plain word (letters, digits, _), "
                             f"got {self.name!r}")
        r = self.ratio
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise ValueError(f"features.gear.shafts[{self.name}].ratio must be a number > 0 (its speed over the "
                             f"tachometer shaft's), got {r!r}")
        teeth = self.teeth
        if isinstance(teeth, (int, np.integer)):
            teeth = (teeth,)
        if not isinstance(teeth, (tuple, list)) or not teeth:
            raise ValueError(f"features.gear.shafts[{self.name}].teeth must list the teeth of each gear on the "
                             f"shaft (at least one), got {self.teeth!r}")
        object.__setattr__(self, "ratio", float(r))
        object.__setattr__(self, "teeth", tuple(teeth))



@dataclasses.dataclass(frozen=True)
class GearSettings:
    """Parameters of the angle-domain metrics (frozen, hashable: usable in cache keys).

    Parameters
    ----------
    teeth : teeth of the monitored gear on the shaft whose speed is given (19: the simulated pinion).
    samples_per_rev : angle samples per revolution of the TSA (even, >= 4 * teeth so that the
        first mesh harmonic and its sidebands are resolved, and at least the ``fs / shaft_hz``
        time samples of a revolution: a coarser angle grid would alias the signal's upper band
        onto non-mesh orders, which the residual and difference signals read as damage).
    min_revolutions : whole revolutions a window must hold (the TSA averages them); shorter
        windows are refused, naming this number.
    shaft_harmonics : shaft orders ``1..shaft_harmonics`` counted as regular (removed from the
        residual).
    sidebands : sideband orders ``+-1..+-sidebands`` about every mesh harmonic removed from the
        difference signal (1 = the first-order sidebands, as in FM4's definition).
    envelope_half_band : half width (orders) of the band about the mesh order whose envelope
        gives NB4; ``None`` = ``floor((teeth - 1) / 2)``.
    other_teeth : teeth of the other gears on the same shaft (an idler carries two): their mesh
        harmonics and sidebands are regular meshing too, so they leave the residual and difference
        signals, and FM0 divides by the harmonics of every mesh; SLF and NB4 stay about the
        monitored gear's mesh ``teeth``.  ``()`` (the default): one gear on the shaft.
    shafts : the shafts of a gear train (:class:`ShaftSpec`, or mappings with its fields ``name``,
        ``ratio``, ``teeth``, ``samples_per_rev``; ``features.gear.shafts``): the 8 metrics are then
        computed per shaft (:func:`gearnet.features.shafts.compute_shaft_metrics`, named
        ``"<shaft>:<metric>"``), each with its own teeth and grid in place of ``teeth``,
        ``other_teeth`` and ``samples_per_rev``.  ``()`` (the default): one shaft, the one whose
        speed or pulses are given.
    """

    teeth: int = 19
    samples_per_rev: int = 2048
    min_revolutions: int = 2
    shaft_harmonics: int = 2
    sidebands: int = 1
    envelope_half_band: int | None = None
    other_teeth: tuple[int, ...] = ()
    shafts: tuple[ShaftSpec, ...] = ()

    def __post_init__(self) -> None:
        shafts = self.shafts
        if isinstance(shafts, (str, bytes, Mapping)) or not isinstance(shafts, (tuple, list)):
            raise ValueError(f"features.gear.shafts must be a list of shafts (name, ratio, teeth), got {shafts!r}")
        specs = []
        for v in shafts:
            if isinstance(v, Mapping):
                unknown = sorted(set(v) - {"name", "ratio", "teeth", "samples_per_rev"})
                if unknown or not {"name", "ratio", "teeth"} <= set(v):
                    raise ValueError(f"features.gear.shafts: a shaft has keys name, ratio, teeth (and "
                                     f"samples_per_rev), got {dict(v)!r}")
                v = ShaftSpec(v["name"], v["ratio"], v["teeth"], v.get("samples_per_rev"))
            if not isinstance(v, ShaftSpec):
                raise ValueError(f"features.gear.shafts: a shaft is a mapping (name, ratio, teeth), got {v!r}")
            specs.append(v)
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError(f"features.gear.shafts: shaft names must differ, got {names}")
        object.__setattr__(self, "shafts", tuple(specs))
        others = self.other_teeth
        if isinstance(others, (str, bytes)) or not isinstance(others, (tuple, list)):
            raise ValueError(f"features.gear.other_teeth must be a list of tooth counts, got {others!r}")
        for v in others:
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"features.gear.other_teeth must hold integers >= 1, got {others!r}")
        object.__setattr__(self, "other_teeth", tuple(int(v) for v in others))
        for name in ("teeth", "samples_per_rev", "min_revolutions"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"features.gear.{name} must be an integer >= 1, got {v!r}")
        for name in ("shaft_harmonics", "sidebands"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"features.gear.{name} must be an integer >= 0, got {v!r}")
        most = max(self.all_teeth)
        if self.samples_per_rev % 2 or self.samples_per_rev < 4 * most:
            what = "teeth" if most == self.teeth else "the most teeth on the shaft"
            raise ValueError(f"features.gear.samples_per_rev must be even and >= 4 x {what} = {4 * most}, "
                             f"got {self.samples_per_rev!r}")
        fewest = min(self.all_teeth)
        if self.sidebands >= fewest / 2:
            what = "teeth" if fewest == self.teeth else "the fewest teeth on the shaft"
            raise ValueError(f"features.gear.sidebands must be < {what} / 2 = {fewest / 2:g}, "
                             f"got {self.sidebands!r}")
        w = self.half_band
        if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or not 0 <= w < self.teeth:
            raise ValueError(f"features.gear.envelope_half_band must be an integer in "
                             f"[0, teeth - 1 = {self.teeth - 1}] or null, got {self.envelope_half_band!r}")

    @property
    def all_teeth(self) -> tuple[int, ...]:
        """Teeth of every gear on the shaft, the monitored one first."""
        return (self.teeth, *self.other_teeth)

    @property
    def half_band(self) -> int:
        """Half width of NB4's envelope band about the mesh order [orders]:
        ``envelope_half_band``, or ``(teeth - 1) // 2`` where that is None."""
        return (self.teeth - 1) // 2 if self.envelope_half_band is None else self.envelope_half_band

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> GearSettings:
        """Build from a config mapping (``cfg.features.gear``); unknown keys are errors."""
        return settings_from_mapping(cls, values, "features.gear key(s)")

    def to_dict(self) -> dict[str, Any]:
        """The settings as a plain mapping (``other_teeth`` as a list, ``shafts`` as mappings), for
        checkpoints and stores;
        :meth:`from_mapping` reads it back."""
        out = dataclasses.asdict(self)
        out["other_teeth"] = list(self.other_teeth)
        out["shafts"] = [{**dataclasses.asdict(s), "teeth": list(s.teeth)} for s in self.shafts]
        return out

    # -- order sets (positive orders 1..L/2) ------------------------------------------------------
    def mesh_orders(self) -> list[int]:
        """Every mesh harmonic ``h z`` up to ``L / 2``, of every gear on the shaft."""
        top = self.samples_per_rev // 2
        return sorted({k for z in self.all_teeth for k in range(z, top + 1, z)})

    def regular_orders(self) -> list[int]:
        """The orders removed as regular meshing: every mesh harmonic (:meth:`mesh_orders`) and
        the shaft orders ``1..shaft_harmonics``, up to ``samples_per_rev / 2``, sorted.

        Examples
        --------
        >>> GearSettings(teeth=5, samples_per_rev=40, shaft_harmonics=1).regular_orders()
        [1, 5, 10, 15, 20]
        """
        top = self.samples_per_rev // 2
        shaft = [k for k in range(1, self.shaft_harmonics + 1) if k <= top]
        return sorted(set(self.mesh_orders()) | set(shaft))

    def sideband_orders(self) -> list[int]:
        """The sideband orders ``h z +- 1..sidebands`` of every mesh harmonic, in ``1..samples_per_rev / 2``
        and not regular (:meth:`regular_orders`), sorted: what the difference signal also removes.

        Examples
        --------
        >>> GearSettings(teeth=5, samples_per_rev=40, shaft_harmonics=1).sideband_orders()
        [4, 6, 9, 11, 14, 16, 19]
        """
        top = self.samples_per_rev // 2
        out = set()
        for m in self.mesh_orders():
            for s in range(1, self.sidebands + 1):
                out.update(k for k in (m - s, m + s) if 1 <= k <= top)
        return sorted(out - set(self.regular_orders()))

    def envelope_orders(self) -> list[int]:
        """The band of NB4's envelope: orders ``teeth - half_band .. teeth + half_band``.

        Examples
        --------
        >>> GearSettings(teeth=5, samples_per_rev=40).envelope_orders()
        [3, 4, 5, 6, 7]
        """
        return list(range(self.teeth - self.half_band, self.teeth + self.half_band + 1))


def check_angle_grid(fs_hz: float, shaft_hz, settings: GearSettings, fixed_by: str | None = None) -> None:
    """Refuse an angle grid coarser than the time grid (it would alias; see :class:`GearSettings`),
    and a shaft speed at which the recording cannot hold the gear mesh: the mesh order ``teeth``
    and its ``sidebands`` must lie below the Nyquist frequency, i.e. more than
    ``2 (teeth + sidebands)`` time samples per revolution.  ``fixed_by``: the grid is a trained
    checkpoint's and this names what gave the speed (``gearnet predict``): the message then asks
    whether the speed is right rather than to set a training key."""
    hz = np.asarray(shaft_hz, dtype=np.float64)
    fastest = float(np.max(hz))
    most = max(settings.all_teeth)
    top = most + settings.sidebands
    if not fastest * top < float(fs_hz) / 2:
        raise ValueError(
            f"shaft speed {fastest:g} Hz at {fs_hz:g} Hz gives {float(fs_hz) / fastest:.3g} samples per "
            f"revolution: the gear mesh (order {most}, sidebands +-{settings.sidebands}) would lie "
            f"above the Nyquist frequency, and the gear metrics would read aliases; expected a shaft speed "
            f"below {float(fs_hz) / (2 * top):.4g} Hz (more than {2 * top} samples per revolution)"
        )
    slowest = float(np.min(hz))
    per_rev = float(fs_hz) / slowest
    if settings.samples_per_rev < per_rev * (1 - 1e-9) and fixed_by is not None:
        raise ValueError(
            f"{fixed_by}: a shaft speed of {slowest:.4g} Hz gives {per_rev:.1f} samples per revolution at "
            f"{float(fs_hz):g} Hz, more than the checkpoint's TSA grid of {settings.samples_per_rev} angle samples "
            f"resolves: it was trained for faster shafts (is the speed right? else retrain with "
            f"features.gear.samples_per_rev >= {int(math.ceil(per_rev))})")
    if settings.samples_per_rev < per_rev * (1 - 1e-9):
        need = 1 << int(math.ceil(math.log2(per_rev)))
        raise ValueError(
            f"features.gear.samples_per_rev = {settings.samples_per_rev} is below the {per_rev:.1f} samples of one "
            f"revolution ({fs_hz:g} Hz / {slowest:g} Hz): the angle grid would alias the signal; set "
            f"features.gear.samples_per_rev >= {int(math.ceil(per_rev))} (e.g. {need + need % 2})"
        )


def _masks(st: GearSettings, dtype, device) -> torch.Tensor:
    """Real masks ``[4, L/2+1, 2]`` over ``view_as_real(rfft(t))`` giving, after ``irfft``: the
    regular, residual and difference signals, and the Hilbert transform of the mesh band (whose
    plain band-pass is the 4th row's ``-i`` rotated back: see :func:`metrics_from_tsa`)."""
    n_bins = st.samples_per_rev // 2 + 1
    regular = torch.zeros(n_bins, dtype=dtype, device=device)
    regular[st.regular_orders()] = 1.0
    residual = 1.0 - regular
    residual[0] = 0.0
    difference = residual.clone()
    difference[st.sideband_orders()] = 0.0
    band = torch.zeros(n_bins, dtype=dtype, device=device)
    band[st.envelope_orders()] = 1.0
    # real-valued masks on (re, im): identity for the first four, multiplication by -i for the
    # Hilbert transform of the band: (re, im) -> (im, -re)
    ident = torch.stack([regular, residual, difference, band])[:, :, None].expand(4, n_bins, 2)
    return ident.contiguous(), band


def _moment_ratios(s: torch.Tensor, powers: tuple[int, ...], floor: torch.Tensor) -> list[torch.Tensor]:
    """``m_{2p} / m_2^p`` along the last axis for each ``p`` in ``powers``; 0 where the spread
    ``sqrt(m_2)`` is at most ``floor`` (broadcast over the leading axes)."""
    d = s - s.mean(-1, keepdim=True)
    d2 = d * d
    m2 = d2.mean(-1)
    flat = m2.sqrt() <= floor
    m2 = torch.where(flat, torch.ones_like(m2), m2)
    out, term, have = [], d2, 1
    for p in powers:
        while have < p:
            term = term * d2
            have += 1
        out.append(torch.where(flat, torch.zeros_like(m2), term.mean(-1) / m2**p))
    return out


def _ratio_or_zero(num: torch.Tensor, den: torch.Tensor, floor: torch.Tensor) -> torch.Tensor:
    bad = den <= floor
    return torch.where(bad, torch.zeros_like(num), num / torch.where(bad, torch.ones_like(den), den))


def tsa_components(tsa: torch.Tensor, settings: GearSettings) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The regular, residual and difference signals of TSA rows ``[R, L]`` (float64), each
    ``[R, L]``, exactly as :func:`metrics_from_tsa` forms them (Lebold et al. 2000): regular =
    the mesh harmonics and shaft orders ``1..shaft_harmonics``; residual = TSA - mean - regular;
    difference = residual without the first ``sidebands`` sidebands of every mesh harmonic."""
    L = settings.samples_per_rev
    if tsa.shape[-1] != L:
        raise ValueError(f"TSA rows have {tsa.shape[-1]} samples, expected samples_per_rev = {L}")
    masks, _ = _masks(settings, tsa.dtype, tsa.device)
    T = torch.view_as_real(torch.fft.rfft(tsa, dim=-1))
    sig = torch.fft.irfft(torch.view_as_complex((T[:, None] * masks[:3]).contiguous()), n=L, dim=-1)
    return sig[:, 0], sig[:, 1], sig[:, 2]


def metrics_from_tsa(tsa: torch.Tensor, settings: GearSettings) -> torch.Tensor:
    """The 8 metrics of TSA rows ``[R, L]`` (float64) -> ``[R, 8]`` in :data:`GEAR_METRICS` order."""
    st = settings
    L = st.samples_per_rev
    if tsa.shape[-1] != L:
        raise ValueError(f"TSA rows have {tsa.shape[-1]} samples, expected samples_per_rev = {L}")
    masks, band = _masks(st, tsa.dtype, tsa.device)
    floor = CONSTANT_RTOL * tsa.abs().amax(-1)
    T = torch.view_as_real(torch.fft.rfft(tsa, dim=-1))  # [R, L/2+1, 2]
    hilb = torch.stack([T[..., 1], -T[..., 0]], -1) * band[:, None]  # -i * T on the band
    spec = torch.cat([T[:, None] * masks, hilb[:, None]], 1)  # [R, 5, L/2+1, 2]
    sig = torch.fft.irfft(torch.view_as_complex(spec), n=L, dim=-1)  # [R, 5, L]
    regular, residual, difference = sig[:, 0], sig[:, 1], sig[:, 2]
    envelope = torch.hypot(sig[:, 3], sig[:, 4])  # |band-pass + i Hilbert(band-pass)|
    orders = torch.as_tensor(st.mesh_orders(), device=tsa.device)
    scale = torch.full((orders.numel(),), 2.0 / L, dtype=tsa.dtype, device=tsa.device)
    if st.mesh_orders()[-1] == L // 2:
        scale[-1] = 1.0 / L  # the Nyquist bin is not doubled
    mesh_amp = (torch.linalg.vector_norm(T[:, orders], dim=-1) * scale).sum(-1)
    fm0 = _ratio_or_zero(tsa.amax(-1) - tsa.amin(-1), mesh_amp, floor)
    fm4, m6a, m8a = _moment_ratios(difference, (2, 3, 4), floor)
    na4, nb4 = _moment_ratios(torch.stack([residual, envelope], 1), (2,), floor[:, None])[0].unbind(1)
    rms_d = difference.square().mean(-1).sqrt()
    rms_r = regular.square().mean(-1).sqrt()
    er = _ratio_or_zero(rms_d, rms_r, floor)
    z = st.teeth
    sb = torch.linalg.vector_norm(T[:, [z - 1, z + 1]], dim=-1).sum(-1) * (2.0 / L)
    slf = _ratio_or_zero(sb, (tsa - tsa.mean(-1, keepdim=True)).square().mean(-1).sqrt(), floor)
    return torch.stack([fm0, fm4, na4, nb4, m6a, m8a, er, slf], dim=-1)


def compute_gear_metrics(
    x: torch.Tensor | np.ndarray,
    fs_hz: float,
    shaft_hz: float | np.ndarray | torch.Tensor | None,
    settings: GearSettings | None = None,
    *,
    chunk_rows: int = CHUNK_ROWS,
    pulses: Sequence[np.ndarray | None] | None = None,
    pulses_per_rev: int = 1,
    from_tsa: Callable[[torch.Tensor, GearSettings], torch.Tensor] | None = None,
    n_columns: int = N_GEAR_METRICS,
) -> torch.Tensor | np.ndarray:
    """The 8 gear metrics of every (window, channel): ``[B, C, N] -> [B, C, 8]`` (float64).

    ``from_tsa`` (with its ``n_columns``) replaces :func:`metrics_from_tsa` as the map of TSA
    rows ``[R, L]`` to features ``[R, n_columns]`` (the order ratios of
    :func:`gearnet.features.shafts.orders_from_tsa`); the TSA is the same.

    ``shaft_hz`` is the speed of the shaft carrying the monitored gear: one value, or one per
    window.  ``pulses``: optionally, per window, the tachometer pulse times of that shaft (s from
    the window's first sample, ``pulses_per_rev`` per revolution; ``None`` for a window without):
    those windows are resampled between their pulses (:mod:`gearnet.features.tacho`, as MATLAB's
    ``tsa(x, fs, tPulse)``) and need no speed.  Each window is resampled over the ``R`` whole
    revolutions it holds (windows with the same ``R`` are batched together, so a window's
    metrics never depend on the batch it came in); windows with fewer than
    ``settings.min_revolutions`` are refused.  A numpy input gives a numpy output."""
    from gearnet.features.tacho import pulse_speed_hz, pulse_tsa, window_revolutions

    as_numpy = isinstance(x, np.ndarray)
    xt = torch.from_numpy(x) if as_numpy else x
    if not torch.is_tensor(xt) or xt.ndim != 3:
        raise ValueError(f"x must be a tensor/array [batch, channels, samples], got {getattr(xt, 'shape', type(xt))}")
    st = settings if settings is not None else GearSettings()
    xt = xt.to(torch.float64)
    b, c, n = xt.shape
    if pulses is not None and len(pulses) != b:
        raise ValueError(f"pulses must be one entry per window ({b}), got {len(pulses)}")
    tach = np.array([pulses is not None and pulses[i] is not None for i in range(b)], dtype=bool)
    fn = metrics_from_tsa if from_tsa is None else from_tsa
    out = torch.empty(b, c, int(n_columns), dtype=torch.float64, device=xt.device)
    if b == 0:
        return out.numpy() if as_numpy else out
    hz = np.full(b, np.nan)
    if not tach.all():
        if shaft_hz is None:
            raise ValueError("compute_gear_metrics: windows without tachometer pulses need shaft_hz")
        given = shaft_hz.detach().cpu() if torch.is_tensor(shaft_hz) else shaft_hz
        given = np.asarray(given, dtype=np.float64).reshape(-1)
        if given.size not in (1, b):
            raise ValueError(f"shaft_hz must be one value or one per window ({b}), got {given.size}")
        hz = np.broadcast_to(given, (b,)).copy()
        check_revolutions(n, fs_hz, hz[~tach], st.min_revolutions)
    revs = np.zeros(b, dtype=np.int64)
    revs[~tach] = revolutions_in_window(n, fs_hz, hz[~tach])  # per window: independent of the batch
    for i in np.flatnonzero(tach):
        hz[i] = pulse_speed_hz(pulses[i], pulses_per_rev)
        revs[i] = window_revolutions(pulses[i], n, fs_hz, pulses_per_rev)
        if revs[i] < st.min_revolutions:
            raise ValueError(f"window {i}: its tachometer pulses give {revs[i]} whole revolutions in "
                             f"{n} samples; the gear metrics need at least {st.min_revolutions} (use longer "
                             "windows or lower features.gear.min_revolutions)")
    check_angle_grid(fs_hz, hz, st)
    step = max(1, int(chunk_rows) // max(c, 1))
    operators: dict = {}  # interpolation operator per distinct speed, shared by the chunks of this call
    for with_pulses in (False, True):
        for r in np.unique(revs[tach == with_pulses]):
            rows = np.flatnonzero((revs == r) & (tach == with_pulses))
            for s in range(0, rows.size, step):
                part = rows[s : s + step]
                if part[-1] - part[0] == part.size - 1:  # contiguous rows: slice, no copy
                    sel = slice(int(part[0]), int(part[-1]) + 1)
                else:
                    sel = torch.as_tensor(part, device=xt.device)
                if with_pulses:
                    tsa = pulse_tsa(xt[sel], fs_hz, [pulses[i] for i in part], pulses_per_rev,
                                    st.samples_per_rev, int(r))
                else:
                    xa = resample_to_angle(xt[sel], fs_hz, torch.as_tensor(hz[part], device=xt.device),
                                           st.samples_per_rev, int(r), operators=operators)
                    tsa = synchronous_average(xa, st.samples_per_rev)
                out[sel] = fn(tsa.reshape(-1, st.samples_per_rev), st).reshape(-1, c, int(n_columns))
    return out.numpy() if as_numpy else out


def gear_metrics_one_speed(x: torch.Tensor, fs_hz: float, shaft_hz: float,
                           settings: GearSettings | None = None,
                           from_tsa: Callable[[torch.Tensor, GearSettings], torch.Tensor] | None = None,
                           n_columns: int = N_GEAR_METRICS) -> torch.Tensor:
    """:func:`compute_gear_metrics` for one speed shared by every window, in one pass with no
    Python loop over the batch (traceable: the batch size stays dynamic in TorchScript/ONNX);
    ``from_tsa``, ``n_columns`` as there."""
    st = settings if settings is not None else GearSettings()
    b, c, n = x.shape
    revs = check_revolutions(int(n), fs_hz, float(shaft_hz), st.min_revolutions)
    check_angle_grid(fs_hz, float(shaft_hz), st)
    xa = resample_to_angle(x.to(torch.float64), fs_hz, float(shaft_hz), st.samples_per_rev, revs)
    tsa = synchronous_average(xa, st.samples_per_rev)
    fn = metrics_from_tsa if from_tsa is None else from_tsa
    return fn(tsa.reshape(-1, st.samples_per_rev), st).reshape(b, c, int(n_columns))


# -- numpy/scipy reference (one window at a time) ------------------------------------------------
def _ref_ratio(num: float, den: float, floor: float) -> float:
    return 0.0 if den <= floor else float(num / den)


def _ref_moment(s: np.ndarray, power: int, floor: float) -> float:
    from scipy import stats

    if np.std(s) <= floor:
        return 0.0
    if power == 2:
        return float(stats.kurtosis(s, fisher=False, bias=True))
    return float(stats.moment(s, 2 * power) / stats.moment(s, 2) ** power)


def tsa_reference(window: np.ndarray, fs_hz: float, shaft_hz: float, settings: GearSettings, n_revs: int) -> np.ndarray:
    """numpy TSA of one 1-D window: Kaiser-windowed sinc interpolation at the angle samples
    (``np.sinc``, ``np.i0``, mirrored ends as ``np.pad(mode="reflect")``), mean over revolutions."""
    from gearnet.features.angle import KAISER_BETA, SINC_HALF_TAPS

    a = SINC_HALF_TAPS
    L = settings.samples_per_rev
    n = window.size
    pos = np.clip(np.arange(n_revs * L) * fs_hz / (L * shaft_hz), 0.0, n - 1.0)
    base = np.floor(pos)
    idx = base[:, None] + np.arange(-a + 1, a + 1)[None, :]
    d = pos[:, None] - idx
    w = np.sinc(d) * np.i0(KAISER_BETA * np.sqrt(np.clip(1 - (d / a) ** 2, 0, None))) / np.i0(KAISER_BETA)
    w[np.abs(d) >= a] = 0.0
    w /= w.sum(1, keepdims=True)
    padded = np.pad(window, a, mode="reflect")
    values = (padded[idx.astype(np.int64) + a] * w).sum(1)
    return values.reshape(n_revs, L).mean(0)


def gear_metrics_reference(window: np.ndarray, fs_hz: float, shaft_hz: float,
                           settings: GearSettings | None = None) -> np.ndarray:
    """The 8 metrics of one 1-D window with numpy/scipy (reference of :func:`compute_gear_metrics`)."""
    from scipy.signal import hilbert

    st = settings if settings is not None else GearSettings()
    w = np.asarray(window, dtype=np.float64)
    n_revs = check_revolutions(w.size, fs_hz, shaft_hz, st.min_revolutions)
    check_angle_grid(fs_hz, shaft_hz, st)
    t = tsa_reference(w, fs_hz, shaft_hz, st, n_revs)
    L = st.samples_per_rev
    floor = CONSTANT_RTOL * np.max(np.abs(t))
    T = np.fft.rfft(t)
    keep_reg = np.zeros(T.size, bool)
    keep_reg[st.regular_orders()] = True
    regular = np.fft.irfft(np.where(keep_reg, T, 0), n=L)
    residual = t - t.mean() - regular
    drop = keep_reg.copy()
    drop[0] = True
    drop[st.sideband_orders()] = True
    difference = np.fft.irfft(np.where(drop, 0, T), n=L)
    band = np.zeros(T.size, bool)
    band[st.envelope_orders()] = True
    envelope = np.abs(hilbert(np.fft.irfft(np.where(band, T, 0), n=L)))
    amp = 2.0 * np.abs(T) / L
    amp[-1] /= 2.0
    mesh_amp = sum(amp[k] for k in st.mesh_orders())
    z = st.teeth
    rms = lambda s: float(np.sqrt(np.mean(s**2)))  # noqa: E731
    return np.array([
        _ref_ratio(np.ptp(t), mesh_amp, floor),
        _ref_moment(difference, 2, floor),
        _ref_moment(residual, 2, floor),
        _ref_moment(envelope, 2, floor),
        _ref_moment(difference, 3, floor),
        _ref_moment(difference, 4, floor),
        _ref_ratio(rms(difference), rms(regular), floor),
        _ref_ratio(amp[z - 1] + amp[z + 1], np.std(t), floor),
    ])

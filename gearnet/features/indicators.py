"""The 13 time-domain indicators of Habbouche et al. (2025), computed in torch on batches.

The paper names the indicators but gives no formula; the definitions below are the ones
recommended in ``METHOD_FACTS.md`` §1.2 (see ``docs/features.md`` for the sources and the
readings of FJ, S_r and S_alpha).  Window ``x[0..N-1]``, ``mu = mean(x)``, central moments
``m_k = (1/N) sum (x - mu)^k``, ``P = max|x|``, ``A = (1/N) sum |x|``, ``RMS = sqrt((1/N) sum x^2)``:

====  ================  ==========================================================  =============
 #    name              formula (default variant)                                   constant window
====  ================  ==========================================================  =============
 1    mean              mu                                                          c
 2    std               sqrt(N m_2 / (N - ddof)), ddof = 1                          0
 3    skewness          m_3 / m_2^(3/2) (biased)                                    0
 4    rms               sqrt((1/N) sum x^2)                                         |c|
 5    kurtosis          m_4 / m_2^2 (biased, non-excess: Gaussian = 3)              0 (-3 excess)
 6    crest_factor      P / RMS                                                     1
 7    entropy           -sum p_n ln p_n, p_n = x_n^2 / sum x^2 (energy entropy)     ln N
 8    shape_factor      RMS / A                                                     1
 9    operator_energy   kurtosis of TKEO psi_n = x_n^2 - x_{n-1} x_{n+1}, n=1..N-2   0
 10   clearance_factor  P / S_r                                                     1
 11   impulse_factor    P / A                                                       1
 12   sr                S_r = ((1/N) sum sqrt|x|)^2 (square-root amplitude)         |c|
 13   s_alpha           A (mean absolute amplitude)                                 |c|
====  ================  ==========================================================  =============

Degenerate windows (documented policy, never NaN for finite input): a window whose spread
``sqrt(m_2)`` is at most ``CONSTANT_RTOL * max|x|`` counts as constant, and its standardised
moments (skewness, kurtosis ratio m_4/m_2^2) are 0; the same rule applies to the TKEO sequence
(spread at most ``CONSTANT_RTOL * max|x|^2``), so EOP = 0 when psi is constant -- which is the
case for a pure sine, whose TKEO is the constant A^2 sin^2(Omega).  Amplitude ratios with a zero
denominator (only possible for the all-zero window, where the numerator is 0 as well) are 1, the
value every non-zero constant window has.  The energy entropy of the all-zero window is ln N (the
uniform distribution, again the constant-window value); the histogram entropy of any constant
window is 0 and ``wentropy`` of the all-zero window is 0 (0 ln 0 := 0).

Inputs containing NaN or inf give NaN/inf indicators for that (segment, channel); the dataset layer
(:mod:`gearnet.features.dataset`) detects them and raises or drops.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

log = logging.getLogger(__name__)

INDICATORS: tuple[str, ...] = (
    "mean",
    "std",
    "skewness",
    "rms",
    "kurtosis",
    "crest_factor",
    "entropy",
    "shape_factor",
    "operator_energy",
    "clearance_factor",
    "impulse_factor",
    "sr",
    "s_alpha",
)
N_INDICATORS = len(INDICATORS)
#: Relative spread below which a window (or its TKEO) counts as constant (see module docstring).
CONSTANT_RTOL = 1e-10
MIN_SAMPLES = 4  # TKEO needs 3 samples, the bias-corrected kurtosis needs N > 3

ENTROPY_VARIANTS = ("energy", "histogram", "wentropy")
EOP_VARIANTS = ("kurtosis", "mean")
PEAK_VARIANTS = ("abs", "max")
BACKENDS = ("eager", "compiled")
EAGER_CHUNK = 64  # default rows per chunk, eager backend (intermediates stay in L2)
COMPILED_CHUNK = 8192  # default rows per chunk, compiled backend



def settings_from_mapping(cls, values: Mapping[str, Any] | None, what: str):
    """``cls(**values)`` for a settings dataclass, ``cls()`` for None; unknown keys are a
    ValueError naming them (as ``what``) and the valid ones."""
    if values is None:
        return cls()
    values = dict(values)
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; valid: {valid}")
    return cls(**values)


@dataclasses.dataclass(frozen=True)
class IndicatorSettings:
    """Variant choices of the indicators (frozen and hashable: usable in cache keys/checkpoints).

    Parameters
    ----------
    entropy : ``"energy"`` (default) normalised-energy Shannon entropy ``-sum p ln p``,
        ``p_n = x_n^2 / sum x^2``; ``"histogram"`` Shannon entropy (nats) of the amplitude
        histogram with ``entropy_bins`` equal bins over ``[min x, max x]``; ``"wentropy"`` legacy
        MATLAB ``wentropy(x, 'shannon') = -sum x^2 ln x^2`` (amplitude-dependent).
    entropy_bins : number of histogram bins (``entropy="histogram"`` only).
    std_ddof : divisor ``N - std_ddof`` of the standard deviation; 1 (MATLAB ``std``) or 0.
    bias_corrected : skewness and kurtosis with the sample-size correction (scipy ``bias=False``,
        MATLAB flag 0) instead of the biased moment ratios.
    kurtosis_excess : subtract 3 from the kurtosis (Gaussian = 0); the default is non-excess.
        Does not affect ``operator_energy`` (always non-excess kurtosis of the TKEO).
    eop : ``"kurtosis"`` (default) non-excess kurtosis of the TKEO sequence, or ``"mean"`` its mean.
    peak : peak ``P`` used by CF, FJ and IF: ``"abs"`` = max|x| (default) or ``"max"`` = max x.
    """

    entropy: str = "energy"
    entropy_bins: int = 64
    std_ddof: int = 1
    bias_corrected: bool = False
    kurtosis_excess: bool = False
    eop: str = "kurtosis"
    peak: str = "abs"

    def __post_init__(self) -> None:
        _check_choice("entropy", self.entropy, ENTROPY_VARIANTS)
        _check_choice("eop", self.eop, EOP_VARIANTS)
        _check_choice("peak", self.peak, PEAK_VARIANTS)
        if isinstance(self.std_ddof, bool) or self.std_ddof not in (0, 1):
            raise ValueError(f"std_ddof must be 0 or 1, got {self.std_ddof!r}")
        if isinstance(self.entropy_bins, bool) or not isinstance(self.entropy_bins, (int, np.integer)) or self.entropy_bins < 2:
            raise ValueError(f"entropy_bins must be an integer >= 2, got {self.entropy_bins!r}")
        for name in ("bias_corrected", "kurtosis_excess"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> IndicatorSettings:
        """Build from a config mapping (e.g. ``cfg.features.variants``); unknown keys are errors."""
        return settings_from_mapping(cls, values, "indicator variant(s)")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> IndicatorSettings:
        return self.from_mapping({**self.to_dict(), **changes})


def _check_choice(name: str, value: Any, valid: tuple[str, ...]) -> None:
    if value not in valid:
        raise ValueError(f"{name} must be one of {list(valid)}, got {value!r}")


# ------------------------------------------------------------------------------------------------
# Fused reductions.  Everything below works on rows: x is [R, N] (R = batch * channels).
# The sums are taken around a shift c (the mean of a strided subsample, a cheap estimate of mu) so
# that central moments follow from one pass without cancellation: with d = x - c, delta = mean(d),
# m_2 = <d^2> - delta^2, m_3 = <d^3> - 3 delta <d^2> + 2 delta^3, m_4 = ... (binomial expansion).
# The powers of d are formed in float64; the other per-sample terms in the working precision
# (float32 for float32/half input, float64 for float64 input), summed in that precision over 8
# samples only, in a fixed order, then in float64.  See :func:`_row_sums` for the error budget.
# ------------------------------------------------------------------------------------------------

# column layout of the sum table returned by _row_sums (all sums of the scaled row x * 2^k)
_C, _S1, _S2, _S3, _S4, _SA, _SR, _PA, _PX, _W, _LS, _CP, _T1, _T2, _T3, _T4, _SC = range(17)
_N_SUMS = 17
#: Group layout of the interior samples: ``LANES`` consecutive samples side by side, ``GROUP_DEPTH``
#: of those rows summed one after the other in the working precision (see :func:`_row_sums`).
LANES = 16
GROUP_DEPTH = 8
# sign applied to each sum column when combining (the TKEO terms are summed as -psi, below)
_TERM_SIGNS = (1, 1, 1, 1, 1, 1, 0, 1, -1, 1, -1, 1)
# largest |exponent| of the power-of-two row scale per working dtype (the scale stays normal)
_MAX_EXP = {torch.float32: 126, torch.float64: 1022}


def _terms(xm, xl, xr, c, p, cp, need_max: bool, need_w: bool, eop_kurtosis: bool, exact_unary: bool = True):
    """Per-sample terms of the scaled samples ``xm`` (any shape ending in the sample axes).

    ``xl``/``xr`` are the left/right neighbours of ``xm`` (None: no TKEO terms), ``c`` the float64
    shift, ``p`` the (scaled) peak max|x|, ``cp`` the TKEO shift, all broadcastable.  The powers of
    ``d = x - c`` are formed in float64 (the skewness of a near-symmetric window needs ~1e-10
    absolute); ``|x|``, ``sqrt|x|``, ``x^2 ln(|x|/P)`` and the TKEO in the working precision
    (sign-definite terms, or shifted ones).  The TKEO is formed as ``q = x (dl + dr) + dl dr =
    -psi`` with ``dl = x[n-1] - x[n]``, ``dr = x[n+1] - x[n]``: algebraically ``x_l x_r - x^2``, but
    with rounding errors proportional to ``|x||dl + dr| + |dl dr|`` instead of ``x^2`` (a smooth
    signal has a small TKEO that ``x^2 - x_l x_r`` would lose to cancellation in float32).  Returns
    12 entries (None where not needed), in the order d, d^2, d^3, d^4, |x|, sqrt|x|, x (for the
    max), x^2 ln(|x|/P), e, e^2, e^3, e^4 with ``e = q + cp``.
    """
    d = xm.to(torch.float64) - c
    d2 = d * d
    a = xm.abs()
    # exact_unary (eager): sqrt and log correctly rounded on every device (float64, rounded once;
    # library float32 kernels -- MKL, CUDA -- may be an ulp off), so CPU and GPU eager add the same
    # float32 numbers; the compiled CPU kernel's sqrt is IEEE already, its log may be an ulp off.
    sq = a.to(torch.float64).sqrt().to(a.dtype) if exact_unary else a.sqrt()
    out = [d, d2, d2 * d, d2 * d2, a, sq, xm if need_max else None]
    if need_w:  # x^2 ln(|x|/P): exactly 0 at the peak; the clamp maps x = 0 to a finite log (times 0)
        ratio = (a / p).clamp_min(torch.finfo(xm.dtype).tiny)
        lg = torch.log(ratio.to(torch.float64)).to(a.dtype) if exact_unary else torch.log(ratio)
        out.append(a * a * lg)
    else:
        out.append(None)
    if xl is None:
        return out + [None] * 4
    dl = xl - xm
    dr = xr - xm
    q = xm * (dl + dr) + dl * dr  # = -psi
    if not eop_kurtosis:
        return out + [q, None, None, None]
    e = q + cp  # = -(psi - cp)
    e2 = e * e
    return out + [e, e2, e2 * e, e2 * e2]


def _group_partials(per_slice_terms: list) -> list:
    """Partial sums over the rows of a group strictly in row order, from the terms of each row.

    Computing every term slice by slice gives each term one consumer, so inductor keeps them all
    in one loop (compiled backend).  Entry 6 (x, for the max) is reduced by maximum instead.
    """
    acc = list(per_slice_terms[0])
    for row in per_slice_terms[1:]:
        acc = [None if u is None else (torch.maximum(u, v) if i == 6 else u + v)
               for i, (u, v) in enumerate(zip(acc, row, strict=True))]
    return acc


def _group_partials_eager(terms: list) -> list:
    """:func:`_group_partials` from the terms of the whole grouped view [..., depth, LANES].

    Same float32 rounding (the same adds in the same order), with few large ops: the float32
    terms are stacked so that each of the ``depth - 1`` additions covers all of them.  The
    float64 terms (order-insensitive) and the max are reduced directly.
    """
    out: list = [None] * len(terms)
    f32 = [i for i, t in enumerate(terms) if t is not None and i != 6 and t.dtype != torch.float64]
    for i, t in enumerate(terms):
        if t is not None and i not in f32:
            out[i] = t.amax(-2) if i == 6 else t.sum(-2)
    if f32:
        stacked = torch.stack([terms[i] for i in f32])
        acc = stacked[..., 0, :].clone()
        for k in range(1, stacked.shape[-2]):
            acc += stacked[..., k, :]
        for j, i in enumerate(f32):
            out[i] = acc[j]
    return out


def _row_sums(x: torch.Tensor, need_max: bool, need_w: bool, eop_kurtosis: bool,
              per_slice: bool = False) -> torch.Tensor:
    """All per-row reductions, fused by ``torch.compile`` into one main loop: float64 [R, 17].

    The row is first scaled by an exact power of two ``2^k`` that brings ``P = max|x|`` into
    [0.5, 2) (no overflow/underflow of the fourth powers in float32, in any physical unit); all
    sums are of the scaled row (the scale is the last column; :func:`_finalize` undoes it).

    Summation: the interior samples 1..N-2 (the index range of the TKEO) are laid out as groups of
    ``GROUP_DEPTH x LANES`` samples (a view, no copy); each working-precision term is summed over
    the ``GROUP_DEPTH`` rows of a group one after the other (``LANES`` vector lanes side by side,
    no horizontal reduction), and these partial sums of 8 terms are added in float64; the lanes
    left after the last full group form one shallower group.  The float64 terms, the last < 16
    samples and the two end samples are summed in float64.  So the float32 rounding is confined to 8-term partial sums (relative error ~3u,
    u = 6e-8, per partial, averaging down over the row), the result does not depend on how a
    backend orders a reduction (eager and compiled add the same float32 numbers in the same order;
    they differ only where a float32 log is an ulp apart, ~1e-8 relative in the entropy), and the
    compiled kernel reads the input once.  ``P`` is exact and ``ln(|x|/P)`` exactly 0 at the
    peak (a division, not a reciprocal), which keeps the energy entropy of a window dominated by
    one sample accurate.
    float64 input runs in float64 throughout.
    """
    r, n = x.shape
    x = x if x.dtype in (torch.float32, torch.float64) else x.to(torch.float32)
    f64 = torch.float64
    p = x.abs().amax(-1, keepdim=True)
    p_safe = torch.where(p > 0, p, torch.ones_like(p)).to(f64)
    lim = _MAX_EXP[x.dtype]
    k = torch.floor(torch.log2(p_safe)).clamp(-lim, lim)
    scale = torch.pow(2.0, -k)  # exact power of two (float64); any power of two would do
    x = x * scale.to(x.dtype)  # exact
    p = p * scale.to(p.dtype)
    m = n - 2
    stride = max(1, m // 32)
    sub = x[:, 1:-1:stride]
    c = sub.to(f64).mean(-1, keepdim=True)  # shift: mean of a strided subsample
    p_safe = torch.where(p > 0, p, torch.ones_like(p))
    cp = None
    if eop_kurtosis:  # TKEO shift: subsample mean of psi, in float64 so that every backend rounds it alike
        s64, l64, r64 = sub.to(f64), x[:, 0:-2:stride].to(f64), x[:, 2::stride].to(f64)
        cp = (s64 * s64 - l64 * r64).mean(-1, keepdim=True).to(x.dtype)
    flags = (need_max, need_w, eop_kurtosis)
    group = GROUP_DEPTH * LANES
    ng = m // group
    full = ng * group
    sums: list[list[torch.Tensor]] = [[] for _ in _TERM_SIGNS]

    def add(terms):
        for i, t in enumerate(terms):
            if t is None:
                continue
            if i == 6:  # max x
                sums[i].append(t.reshape(r, -1).amax(-1).to(f64))
            else:
                sums[i].append(t.to(f64).reshape(r, -1).sum(-1))

    shifts = [c.view(r, 1, 1), p_safe.view(r, 1, 1), cp.view(r, 1, 1) if cp is not None else None]
    # full groups, then one shallower group of the whole lanes left, then the last < LANES samples
    tail_rows = (m - full) // LANES
    for start, count, depth in ((0, ng, GROUP_DEPTH), (full, 1 if tail_rows else 0, tail_rows)):
        if not count:
            continue
        def groups(o, start=start, count=count, depth=depth):
            return x[:, o + start : o + start + count * depth * LANES].reshape(r, count, depth, LANES)
        xm, xl, xr = groups(1), groups(0), groups(2)
        if per_slice:
            add(_group_partials([_terms(xm[..., j, :], xl[..., j, :], xr[..., j, :], *shifts, *flags,
                                        exact_unary=False) for j in range(depth)]))
        else:
            add(_group_partials_eager(_terms(xm, xl, xr, *(None if t is None else t[..., None] for t in shifts),
                                             *flags)))
    rest = full + tail_rows * LANES
    if rest < m:
        def tail(o):
            return x[:, o + rest : o + m]
        add(_terms(tail(1), tail(0), tail(2), c, p_safe, cp, *flags, exact_unary=not per_slice))
    add(_terms(x[:, :: n - 1], None, None, c, p_safe, cp, *flags, exact_unary=not per_slice))
    zeros = torch.zeros(r, dtype=f64, device=x.device)
    cols = [c[:, 0]]
    for i, sign in enumerate(_TERM_SIGNS):
        vals = sums[i]
        if i == 6:  # the peak columns: max|x|, then max x
            cols.append(p[:, 0].to(f64))
            cols.append(torch.stack(vals, -1).amax(-1) if vals else zeros)
            continue
        total = sum(vals) if vals else zeros
        cols.append(-total if sign < 0 else total)
        if i == 7:  # after the entropy sum: ln P and the TKEO shift
            cols.append(torch.log(p_safe[:, 0].to(f64)))
            cols.append(cp[:, 0].to(f64) if eop_kurtosis else zeros)
    cols.append(scale[:, 0])
    return torch.stack(cols, -1)


_COMPILED: dict[IndicatorSettings, Any] = {}
# inline every per-sample term into the one loop over the groups (inductor would otherwise store
# the TKEO and log terms, read 8x per group, in buffers and loop over the row several times)
_INDUCTOR_OPTIONS = {"realize_reads_threshold": 1000, "realize_opcount_threshold": 100_000,
                     "realize_cpu_opcount_threshold": 100_000, "realize_acc_reads_threshold": 100_000,
                     "realize_cpu_acc_reads_threshold": 100_000}


def _compiled_indicators(st: IndicatorSettings):
    """torch.compile'd (inductor: fused C++/Triton kernel) rows [R, N] -> indicators [R, 13]."""
    if st not in _COMPILED:
        flags = _flags(st)

        def fn(x):
            hist = _histogram_entropy(x, st.entropy_bins) if st.entropy == "histogram" else None
            return _finalize(_row_sums(x, *flags, per_slice=True), x.shape[-1], st, hist)
        # static window length (constant index arithmetic in the loop), dynamic row count
        _COMPILED[st] = torch.compile(fn, dynamic=False, options=_INDUCTOR_OPTIONS)
    return _COMPILED[st]


def _flags(st: IndicatorSettings) -> tuple[bool, bool, bool]:
    return st.peak == "max", st.entropy != "histogram", st.eop == "kurtosis"


def _central(s1, s2, s3, s4, n):
    """Central moments m2, m3, m4 from sums of powers of the shifted values d = x - c."""
    delta = s1 / n
    e2, e3, e4 = s2 / n, s3 / n, s4 / n
    d2 = delta * delta
    m2 = e2 - d2
    m3 = e3 - 3.0 * delta * e2 + 2.0 * delta * d2
    m4 = e4 - 4.0 * delta * e3 + 6.0 * d2 * e2 - 3.0 * d2 * d2
    return delta, m2.clamp_min(0.0), m3, m4.clamp_min(0.0)


def _ratio_or(num: torch.Tensor, den: torch.Tensor, value: float) -> torch.Tensor:
    """num / den, with ``value`` where den == 0."""
    safe = torch.where(den == 0, torch.ones_like(den), den)
    return torch.where(den == 0, torch.full_like(num, value), num / safe)


def _finalize(s: torch.Tensor, n: int, st: IndicatorSettings, hist_entropy: torch.Tensor | None) -> torch.Tensor:
    """Indicators [R, 13] from the sum table [R, 17] (float64, sums of the scaled rows x * s)."""
    scale = s[:, _SC]
    delta, m2, m3, m4 = _central(s[:, _S1], s[:, _S2], s[:, _S3], s[:, _S4], n)
    mu = s[:, _C] + delta
    p_abs = s[:, _PA]
    constant = m2 <= (CONSTANT_RTOL * p_abs) ** 2
    safe_m2 = torch.where(constant, torch.ones_like(m2), m2)
    skew = torch.where(constant, torch.zeros_like(m2), m3 / (safe_m2 * torch.sqrt(safe_m2)))
    kurt = torch.where(constant, torch.zeros_like(m2), m4 / (safe_m2 * safe_m2))
    if st.bias_corrected:
        skew = skew * math.sqrt(n * (n - 1.0)) / (n - 2.0)
        corrected = ((n + 1.0) * (kurt - 3.0) + 6.0) * (n - 1.0) / ((n - 2.0) * (n - 3.0)) + 3.0
        kurt = torch.where(constant, kurt, corrected)
    if st.kurtosis_excess:
        kurt = kurt - 3.0
    std = torch.sqrt(m2 * (n / (n - st.std_ddof))) / scale
    ms = m2 + mu * mu
    rms = torch.sqrt(ms)
    a = s[:, _SA] / n
    sr = (s[:, _SR] / n) ** 2
    peak = p_abs if st.peak == "abs" else s[:, _PX]  # ratios below are scale-free
    cf = _ratio_or(peak, rms, 1.0)
    sf = _ratio_or(rms, a, 1.0)
    fj = _ratio_or(peak, sr, 1.0)
    imp = _ratio_or(peak, a, 1.0)
    if st.entropy == "energy":
        # EP = ln E - (1/E) sum x^2 ln x^2 = ln(E/P^2) - (2/E) sum x^2 ln(|x|/P), scale-free
        energy = ms * n  # sum x^2 = N (m_2 + mu^2)
        safe_e = torch.where(energy == 0, torch.ones_like(energy), energy)
        ent = torch.where(energy == 0, torch.full_like(energy, math.log(n)),
                          torch.log(safe_e) - 2.0 * s[:, _LS] - 2.0 * s[:, _W] / safe_e)
        ent = ent.clamp(0.0, math.log(n))  # exact range; removes rounding residue at the ends
    elif st.entropy == "wentropy":
        # -sum x^2 ln x^2 with x = x_s / s: -(2 / s^2) (W_s + (ln P_s - ln s) E_s)
        ent = -2.0 * (s[:, _W] + (s[:, _LS] - torch.log(scale)) * ms * n) / (scale * scale)
    else:
        ent = hist_entropy
    m = n - 2
    if st.eop == "kurtosis":
        _, pm2, _, pm4 = _central(s[:, _T1], s[:, _T2], s[:, _T3], s[:, _T4], m)
        pconst = pm2 <= (CONSTANT_RTOL * p_abs * p_abs) ** 2
        safe_p = torch.where(pconst, torch.ones_like(pm2), pm2)
        eop = torch.where(pconst, torch.zeros_like(pm2), pm4 / (safe_p * safe_p))
    else:
        eop = s[:, _T1] / m / (scale * scale)
    return torch.stack([mu / scale, std, skew, rms / scale, kurt, cf, ent, sf, eop, fj, imp,
                        sr / scale, a / scale], -1)


def _histogram_entropy(x: torch.Tensor, bins: int) -> torch.Tensor:
    """Shannon entropy (nats) of the equal-width amplitude histogram of each row of x [R, N].

    Bin index as ``numpy.histogram``: ``floor((x - lo) * bins / (hi - lo))``, the maximum in the
    last bin; a constant row puts everything in one bin (entropy 0).
    """
    x64 = x.to(torch.float64)
    lo = x64.amin(-1, keepdim=True)
    hi = x64.amax(-1, keepdim=True)
    span = hi - lo
    norm = bins / torch.where(span > 0, span, torch.ones_like(span))
    idx = ((x64 - lo) * norm).floor().clamp_(0, bins - 1).to(torch.int64)
    counts = torch.zeros(x.shape[0], bins, dtype=torch.float64, device=x.device)
    counts.scatter_add_(1, idx, torch.ones_like(x64))
    p = counts / x.shape[-1]
    return -torch.special.xlogy(p, p).sum(-1)


def compute_indicators(
    x: torch.Tensor | np.ndarray,
    settings: IndicatorSettings | None = None,
    *,
    backend: str = "eager",
    chunk_size: int | None = None,
    **variants: Any,
) -> torch.Tensor | np.ndarray:
    """The 13 indicators of every (segment, channel): ``[batch, channels, samples] -> [batch, channels, 13]``.

    Parameters
    ----------
    x : signals, any real float dtype, on CPU or GPU (a numpy array is accepted too).
    settings : variant choices (default :class:`IndicatorSettings()`); keyword ``variants``
        (e.g. ``entropy="histogram"``) override single fields.
    backend : ``"eager"`` (plain torch ops, default) or ``"compiled"`` (sums and indicators fused
        by ``torch.compile`` into one kernel that reads each window once: ~10x faster on CPU for
        large batches, with a one-off compile of a few seconds per settings and window length;
        falls back to eager with a warning if compiling fails).  Both give the same values to
        ~1e-12 relative (float32 partial sums in a fixed order, see :func:`_row_sums`).
    chunk_size : rows (segment x channel) processed at a time; default :data:`EAGER_CHUNK` (keeps
        the eager intermediates in cache) or :data:`COMPILED_CHUNK` (the compiled kernel keeps
        nothing per sample, larger chunks only save per-call overhead).

    Returns
    -------
    float64 tensor ``[batch, channels, 13]`` on ``x``'s device, columns in the order of
    :data:`INDICATORS` (float64 whatever the input dtype; the moments run in float64 and every
    other sum in float64 over float32 partial sums of 8 samples, so float32 input of long windows
    keeps ~1e-7 relative accuracy or better).  A numpy input gives a numpy float64 array.
    """
    as_numpy = isinstance(x, np.ndarray)
    if as_numpy:
        x = torch.from_numpy(x)
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"x must be a torch tensor or numpy array, got {type(x).__name__}")
    if x.ndim != 3:
        raise ValueError(f"x must have shape [batch, channels, samples], got shape {tuple(x.shape)}")
    if not (x.dtype.is_floating_point):
        x = x.to(torch.float64)
    n = x.shape[-1]
    if n < MIN_SAMPLES:
        raise ValueError(f"segments need at least {MIN_SAMPLES} samples, got {n}")
    st = settings if settings is not None else IndicatorSettings()
    if not isinstance(st, IndicatorSettings):
        raise ValueError(f"settings must be an IndicatorSettings, got {type(st).__name__}")
    if variants:
        st = st.replace(**variants)
    _check_choice("backend", backend, BACKENDS)
    b, ch = x.shape[0], x.shape[1]
    rows = x.reshape(b * ch, n)
    if chunk_size is None:
        chunk_size = EAGER_CHUNK if backend == "eager" else COMPILED_CHUNK
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size!r}")
    step = int(chunk_size)
    if backend == "compiled" and b * ch:
        out = _run_compiled(rows, st, step)
    else:
        out = _run_eager(rows, st, step)
    out = out.reshape(b, ch, N_INDICATORS)
    return out.numpy() if as_numpy else out


def _run_eager(rows: torch.Tensor, st: IndicatorSettings, step: int) -> torch.Tensor:
    n = rows.shape[-1]
    flags = _flags(st)
    sums = torch.empty(rows.shape[0], _N_SUMS, dtype=torch.float64, device=rows.device)
    hist = torch.empty(rows.shape[0], dtype=torch.float64, device=rows.device) if st.entropy == "histogram" else None
    for i in range(0, rows.shape[0], step):
        chunk = rows[i : i + step]
        sums[i : i + step] = _row_sums(chunk, *flags)
        if hist is not None:
            hist[i : i + step] = _histogram_entropy(chunk, st.entropy_bins)
    return _finalize(sums, n, st, hist)


def _run_compiled(rows: torch.Tensor, st: IndicatorSettings, step: int) -> torch.Tensor:
    fn = _compiled_indicators(st)
    if fn is None:  # compiling failed before
        return _run_eager(rows, st, EAGER_CHUNK)
    out = torch.empty(rows.shape[0], N_INDICATORS, dtype=torch.float64, device=rows.device)
    try:
        for i in range(0, rows.shape[0], step):
            chunk = rows[i : i + step]
            torch._dynamo.maybe_mark_dynamic(chunk, 0)
            out[i : i + step] = fn(chunk)
    except Exception as exc:  # no compiler / unsupported platform: stay correct, just slower
        log.warning("torch.compile of the indicator kernel failed (%s); using eager torch", exc)
        _COMPILED[st] = None
        return _run_eager(rows, st, EAGER_CHUNK)
    return out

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
import math
from typing import Any

import numpy as np
import torch

from gearnet.features.indicator_settings import (  # re-exported (defined here before)
    ENTROPY_VARIANTS as ENTROPY_VARIANTS,
)
from gearnet.features.indicator_settings import EOP_VARIANTS as EOP_VARIANTS
from gearnet.features.indicator_settings import PEAK_VARIANTS as PEAK_VARIANTS
from gearnet.features.indicator_settings import IndicatorSettings as IndicatorSettings
from gearnet.features.indicator_settings import settings_from_mapping as settings_from_mapping

__all__ = ["INDICATORS", "N_INDICATORS", "IndicatorWorkspace", "check_indicator_names", "compute_indicators",
           "IndicatorSettings", "settings_from_mapping", "ENTROPY_VARIANTS", "EOP_VARIANTS", "PEAK_VARIANTS"]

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

# ------------------------------------------------------------------------------------------------
# The kernel.  Everything below works on rows: x is [R, N] (R = batch * channels), in chunks of
# rows.  A row whose peak P = max|x| lies outside [2^-30, 2^30] (float32; [2^-64, 2^64] float64) is
# scaled by an exact power of two 2^-k that brings P into [1, 2) (no overflow or underflow of x^4
# or psi^2 in any unit; undone at the end; the sums scale exactly, the results change only where
# a sqrt of an odd power of two or the log of the energy rounds differently).  The moments and the TKEO
# are formed in float64 from the scaled row (float32 samples, their squares and their products are
# exact in float64) by two passes (mean, then the powers of x - mean: no cancellation); |x|,
# sqrt|x| and x^2 ln(|x|/P) are formed in the input's precision and summed by torch's cascade sum.
# In eager use every operation writes into scratch buffers that live for the whole call (fresh
# pages for each intermediate cost more than the arithmetic), sqrt and log run through NumPy's
# SIMD kernels on CPU, and the passes are cut to the fewest torch offers: |x| and the peak in one
# pass over each chunk while it is in the cache, (x - mean)^2 and (psi - mean)^2 in one op each
# (psi's over psi), the third moment and the fourth-power sums as one BLAS dot per row on CPU
# (NumPy's stacked matmul: one read, nothing written; torch's vector_norm costs 2.5x a sum), the
# 0 ln 0 terms of zero samples (NaN) left out by a nansum instead of a clamp pass.  The float32
# |x| and its sqrt/log terms live in the bytes of the float64 copy, written after them: 16 bytes
# of scratch per sample, so a chunk of CHUNK_SAMPLES stays in the cache; every view, NumPy view
# and sum row is made once per chunk size (each torch op costs ~2-6 us to dispatch here).
# Traced for export, the same quantities are recorded as plain allocating torch ops (square and
# sum, the clamp).  There is no compiled variant: nothing to wait for on first use.
# ------------------------------------------------------------------------------------------------

#: central-moment order each indicator needs (1: mean, 2: variance, 3: third, 4: fourth)
_MOMENT_ORDER = {"mean": 1, "std": 2, "skewness": 3, "rms": 2, "kurtosis": 4, "crest_factor": 2,
                 "shape_factor": 2}
_ABS = frozenset({"shape_factor", "impulse_factor", "s_alpha"})
_SQRT = frozenset({"clearance_factor", "sr"})
# largest |exponent| of the power-of-two row scale per working dtype (the scale stays normal)
_MAX_EXP = {torch.float32: 126, torch.float64: 1022}
#: a row whose peak lies in [2^-e, 2^e] is used as it is (e per working dtype): x^2 stays normal in
#: float32 down to 2^-24 of the peak, and x^8 (psi^4) in float64 down to 2^-53 of the peak
SAFE_EXP = {torch.float32: 30, torch.float64: 64}
#: default chunk: about this many samples per scratch buffer (8 MB of scratch, in L3; the best of
#: 2^17..2^20 on 2560-sample float32 segments, one thread: 2^18 2-4 % slower per sample, from the
#: per-op dispatch, 2^20 20-40 % slower, from cache misses)
CHUNK_SAMPLES = 1 << 19


@dataclasses.dataclass(frozen=True)
class _Plan:
    """What a call computes: the moment order, the amplitude and TKEO terms, the columns."""

    names: tuple[str, ...]
    order: int
    need_abs: bool
    need_sqrt: bool
    need_log: bool
    need_hist: bool
    need_tkeo: bool

    @classmethod
    def of(cls, names: tuple[str, ...], st: IndicatorSettings) -> _Plan:
        ent = "entropy" in names
        log_ent = ent and st.entropy != "histogram"  # energy and wentropy need sum x^2 (order 2)
        order = max([_MOMENT_ORDER.get(nm, 0) for nm in names] + [2 if log_ent else 0])
        return cls(names, order, bool(_ABS.intersection(names)), bool(_SQRT.intersection(names)),
                   log_ent, ent and st.entropy == "histogram", "operator_energy" in names)


class IndicatorWorkspace:
    """Scratch buffers of :func:`compute_indicators`, reused across the chunks of a call and, when
    the caller passes the same workspace again, across calls (a split computed batch by batch,
    ``gearnet predict``).  Without one each call allocates its own.  Not for concurrent threads."""

    def __init__(self) -> None:
        self._bufs: dict[tuple, torch.Tensor] = {}

    def buffer(self, name: str, rows: int, cols: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
        """A contiguous ``[rows, cols]`` view of the buffer ``name`` (grown when too small)."""
        key = (name, dtype, device)
        buf = self._bufs.get(key)
        if buf is None or buf.numel() < rows * cols:
            buf = torch.empty(rows * cols, dtype=dtype, device=device)
            self._bufs[key] = buf
        return buf[: rows * cols].view(rows, cols)


class _Scratch:
    """Named output buffers of the chunks of one size (eager; every view, NumPy view and sum row
    is made once per chunk size, not per chunk), or ``None`` for each (traced: allocating ops)."""

    def __init__(self, ws: IndicatorWorkspace | None, rows: int, work: torch.dtype, device: torch.device,
                 keys: tuple[list[str], list[str]] = ([], [])) -> None:
        self.ws, self.rows, self.work, self.device = ws, rows, work, device
        self._views: dict[tuple, Any] = {}
        self.plain: dict[str, torch.Tensor] = {}
        if ws is not None:  # the chunk's sums: [k, rows] tables (input dtype, float64), one row per key
            self.tables = [ws.buffer(f"sums{j}", max(1, len(ks)), rows, dt, device)
                           for j, (ks, dt) in enumerate(zip(keys, (work, torch.float64), strict=True))]
            self.sums = {k: self.tables[j][i] for j, ks in enumerate(keys) for i, k in enumerate(ks)}

    def __call__(self, name: str, cols: int, f64: bool = False) -> torch.Tensor | None:
        if self.ws is None:
            return None
        key = (name, cols, f64)
        view = self._views.get(key)
        if view is None:
            if name in ("a", "t") and self.work == torch.float32:  # float32 |x| and its terms share
                # the bytes of the float64 copy "d" (dead before it is written): half the cache
                half = self.ws.buffer("d", self.rows, cols, torch.float64, self.device).view(-1).view(torch.float32)
                view = half.view(2, self.rows, cols)[int(name == "t")]
            else:
                view = self.ws.buffer(name, self.rows, cols, torch.float64 if f64 else self.work, self.device)
            self._views[key] = view
        return view

    def keep(self, key: tuple, make) -> Any:
        """``make()`` once per chunk size (a view of the buffers, or its NumPy array)."""
        v = self._views.get(key)
        if v is None:
            v = self._views[key] = make()
        return v


def _op(fn, *args, out: torch.Tensor | None, **kw) -> torch.Tensor:
    """``fn(*args)`` written into ``out`` (eager; ``out`` may be one of the inputs) or returned as
    a new tensor (``out is None``: traced)."""
    return fn(*args, **kw) if out is None else fn(*args, out=out, **kw)


def _inplace(fn, t: torch.Tensor, *args, eager: bool, **kw) -> torch.Tensor:
    """``fn(t, *args)`` written over ``t`` (a tensor of the kernel's own, never an input): into
    ``t`` with ``out=`` in eager use, as torch's in-place method when traced (TorchScript runs it
    in place; the ONNX exporter turns it into a plain operation)."""
    return fn(t, *args, out=t, **kw) if eager else getattr(t, fn.__name__ + "_")(*args, **kw)


def _unary(name: str, s: _Scratch, src: str, dst: str, n: int) -> torch.Tensor:
    """``sqrt`` or ``log`` of the scratch buffer ``src`` into ``dst`` (eager): NumPy's SIMD
    kernels on CPU (several times faster than torch's CPU kernels for these two), torch's own op
    on another device."""
    if s.device.type == "cpu":
        getattr(np, name)(s.keep(("np", src, n), lambda: s(src, n).numpy()),
                          out=s.keep(("np", dst, n), lambda: s(dst, n).numpy()))
        return s(dst, n)
    return getattr(torch, name)(s(src, n), out=s(dst, n))


def _row_scale(x: torch.Tensor, extremes: tuple[torch.Tensor, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """Peak and power-of-two scale of every row of ``x [R, n]``: float64 ``[R]`` each
    (``extremes``: each row's max and min, if the caller has them)."""
    hi, lo = (x.amax(-1), x.amin(-1)) if extremes is None else (extremes[0].to(x.dtype), extremes[1].to(x.dtype))
    return _scale_of(torch.maximum(hi, -lo), hi, x.dtype)  # max|x|, exact; NaN propagates


def _scale_of(peak: torch.Tensor, hi: torch.Tensor, dtype: torch.dtype) -> dict[str, torch.Tensor]:
    """:func:`_row_scale` from each row's ``peak`` = max|x| and ``hi`` = max x (input dtype)."""
    f64 = torch.float64
    p = peak.to(f64)
    lim = _MAX_EXP[dtype]
    k = torch.floor(torch.log2(torch.where(p > 0.0, p, torch.ones_like(p)))).clamp(-lim, lim)
    # rows whose peak is within 2^+-SAFE_EXP are left as they are (no pass over them in eager use)
    k = torch.where(k.abs() <= SAFE_EXP[dtype], torch.zeros_like(k), k)
    scale = torch.pow(2.0, -k)  # an exact power of two (exp2 has no ONNX operator)
    ps = p * scale  # max|x_s|: in [1, 2), or within 2^+-SAFE_EXP, or 0
    return {"scale": scale, "ps": ps, "hi": hi.to(f64)}


_WORK_SUMS = ("abs", "sqrt", "w")  # the sums formed in the input precision


def _sum_keys(plan: _Plan, st: IndicatorSettings) -> list[str]:
    """The keys :func:`_row_sums` fills for ``plan``."""
    keys = [k for k, on in (("abs", plan.need_abs), ("sqrt", plan.need_sqrt), ("w", plan.need_log)) if on]
    if plan.need_tkeo:
        keys += ["t2", "t4"] if st.eop == "kurtosis" else ["t1"]
    return keys + ["mu", "m2", "m3", "m4"][: plan.order]


def _row_sums(x: torch.Tensor, rs: dict[str, torch.Tensor], plan: _Plan, st: IndicatorSettings, s: _Scratch,
              sums: dict[str, torch.Tensor] | None) -> dict[str, torch.Tensor]:
    """Row sums of rows ``x [r, n]`` (float32 or float64) scaled by ``rs["scale"]`` (its rows):
    into the rows of ``sums`` (eager: the chunk's tables) or as new tensors (traced).  See
    :func:`_finalize`."""
    n = int(x.shape[-1])
    f64 = torch.float64
    eager = s.ws is not None
    out: dict[str, torch.Tensor] = {}

    def total(name: str, t: torch.Tensor) -> None:  # row sums of t, in t's precision
        out[name] = t.sum(-1) if sums is None else torch.sum(t, -1, out=sums[name])

    def dot(name: str, u: torch.Tensor, v: torch.Tensor) -> None:  # eager: row sums of u * v, nothing
        if x.device.type == "cpu":  # else written: one BLAS dot per row (NumPy's stacked matmul)
            np.matmul(s.keep(("np", u.data_ptr(), u.dtype, u.shape, 0), lambda: u.numpy()[:, None, :]),
                      s.keep(("np", v.data_ptr(), v.dtype, v.shape, 1), lambda: v.numpy()[:, :, None]),
                      out=s.keep(("np", name), lambda: sums[name].numpy().reshape(-1, 1, 1)))
        elif u is v:  # the squared L2 norm
            torch.linalg.vector_norm(u, dim=-1, out=sums[name]).square_()
        else:  # v is the kernel's own
            torch.sum(torch.mul(u, v, out=v), -1, out=sums[name])
        out[name] = sums[name]

    def norm2(name: str, t: torch.Tensor) -> None:  # row sums of t^2, overwriting t when traced
        if sums is None:  # (the exported graphs keep their square-and-sum)
            out[name] = t.mul_(t).sum(-1)
        else:
            dot(name, t, t)

    def mean_col(name: str, t: torch.Tensor, cols: int) -> torch.Tensor:  # [r, 1] row means of t
        if sums is None:
            return t.mean(-1, keepdim=True)
        c, count = s.keep(("col", name), lambda: ((sums[name] if name in sums else s(name, 1, True)).view(-1, 1),
                                                  torch.tensor(float(cols), dtype=f64, device=t.device)))
        return torch.sum(t, -1, keepdim=True, out=c).div_(count)  # = torch.mean, bit for bit

    unscaled = rs.get("unscaled", False)  # eager, every row in the safe range: no scaling pass
    xs = x if unscaled else _op(torch.mul, x, rs["scale"].to(x.dtype)[:, None], out=s("xs", n))  # exact
    if plan.need_abs or plan.need_sqrt or plan.need_log:
        if "abs" in rs:  # eager: |x| found with the peak (scaled in place: exact)
            a = rs["abs"] if unscaled else rs["abs"].mul_(rs["scale"].to(x.dtype)[:, None])
        else:
            a = _op(torch.abs, xs, out=s("a", n))
        if plan.need_abs:
            total("abs", a)
        if plan.need_sqrt:
            total("sqrt", _unary("sqrt", s, "a", "t", n) if eager else torch.sqrt(a))
        if plan.need_log:  # sum x_s^2 ln(|x_s|/P_s): the division makes the peak's term exactly 0
            ps_safe = rs["ps_col"] if "ps_col" in rs else _safe_peak(rs["ps"], x.dtype)[:, None]
            t = _op(torch.div, a, ps_safe, out=s("t", n))
            a2 = _inplace(torch.mul, a, a, eager=eager)
            if eager:  # a zero sample's term 0 * ln 0 is NaN here (no warning: _run), left out of
                # the sum (a NaN sample makes the energy, and with it the entropy, NaN all the same)
                t = _unary("log", s, "t", "t", n)
                torch.nansum(torch.mul(t, a2, out=t), -1, out=sums["w"])
                out["w"] = sums["w"]
            else:  # 0 ln 0 -> 0 through the clamp
                t = t.clamp_min_(torch.finfo(x.dtype).tiny).log_()
                total("w", t.mul_(a2))
    if plan.order == 0 and not plan.need_tkeo:
        return out
    d = xs if xs.dtype == f64 else (xs.to(f64) if not eager else s("d", n, True).copy_(xs))
    own = eager and d is not x  # d is a scratch buffer: the moments may overwrite it
    if plan.need_tkeo:  # psi_n = x_n^2 - x_{n-1} x_{n+1}, n = 1..N-2 (exact products for float32 input)
        ends = (s.keep(("ends", xs.dtype), lambda: (d[:, 1:-1], d[:, :-2], d[:, 2:])) if own  # d: "d" or "xs"
                else (d[:, 1:-1], d[:, :-2], d[:, 2:]))
        psi = _op(torch.mul, ends[0], ends[0], out=s("e", n - 2, True))
        psi = _inplace(torch.addcmul, psi, ends[1], ends[2], value=-1.0, eager=eager)
        if st.eop == "kurtosis":  # (psi - mean)^2 in one pass (as sub then square, rounded alike)
            c = mean_col("pc", psi, n - 2)
            if eager:  # over psi
                e2 = torch._C._nn.mse_loss(psi, s.keep(("pcx",), lambda: c.expand_as(psi)), 0, out=psi)
            else:
                e = psi.sub_(c)
                e2 = e * e
            total("t2", e2)
            norm2("t4", e2)
        else:
            total("t1", psi)
    if plan.order:
        c = mean_col("mu", d, n)
        out["mu"] = c[:, 0]
        if plan.order >= 2:  # central moments from x - mean (the mean is exact to float64 rounding)
            if eager:  # (x - mean)^2 in one pass, then x - mean over d for the third moment
                d2 = torch._C._nn.mse_loss(d, s.keep(("mux",), lambda: c.expand_as(d)), 0, out=s("e", n, True))
                dev = torch.sub(d, c, out=d if own else s("dev", n, True)) if plan.order >= 3 else None
            else:  # traced: d is the kernel's own tensor unless the input needed no scaling pass
                dev = d.sub_(c) if d is not x else d - c
                d2 = dev * dev
            total("m2", d2)
            if plan.order >= 3:
                if eager:
                    dot("m3", d2, dev)
                else:
                    total("m3", d2 * dev)
            if plan.order >= 4:
                norm2("m4", d2)
    return out


def _safe_peak(ps: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``P_s`` per row in ``dtype``, 1 for the all-zero row."""
    return torch.where(ps > 0.0, ps, torch.ones_like(ps)).to(dtype)


def _ratio_or(num: torch.Tensor, den: torch.Tensor, value: float) -> torch.Tensor:
    """num / den, with ``value`` where den == 0."""
    safe = torch.where(den == 0.0, torch.ones_like(den), den)
    return torch.where(den == 0.0, torch.full_like(num, value), num / safe)


def _finalize(v: dict[str, torch.Tensor], n: int, st: IndicatorSettings, plan: _Plan,
              hist_entropy: torch.Tensor | None) -> torch.Tensor:
    """The requested indicators ``[r, len(plan.names)]`` from the row scale (:func:`_row_scale`) and
    the row sums (:func:`_row_sums`) in ``v``."""
    v = {k: t.to(torch.float64) for k, t in v.items()}
    scale, ps = v["scale"], v["ps"]
    m = n - 2
    cols: dict[str, torch.Tensor] = {}
    need = set(plan.names)
    if plan.order:
        mu = v["mu"]
        cols["mean"] = mu / scale
    if plan.order >= 2:
        m2 = v["m2"] / n
        constant = m2 <= (CONSTANT_RTOL * ps) ** 2
        safe_m2 = torch.where(constant, torch.ones_like(m2), m2)
        ms = m2 + mu * mu
        rms = torch.sqrt(ms)
        cols["std"] = torch.sqrt(m2 * (n / (n - st.std_ddof))) / scale
        cols["rms"] = rms / scale
    if plan.order >= 3:
        skew = torch.where(constant, torch.zeros_like(m2), (v["m3"] / n) / (safe_m2 * torch.sqrt(safe_m2)))
        if st.bias_corrected:
            skew = skew * math.sqrt(n * (n - 1.0)) / (n - 2.0)
        cols["skewness"] = skew
    if plan.order >= 4:
        kurt = torch.where(constant, torch.zeros_like(m2), (v["m4"] / n) / (safe_m2 * safe_m2))
        if st.bias_corrected:
            corrected = ((n + 1.0) * (kurt - 3.0) + 6.0) * (n - 1.0) / ((n - 2.0) * (n - 3.0)) + 3.0
            kurt = torch.where(constant, kurt, corrected)
        cols["kurtosis"] = kurt - 3.0 if st.kurtosis_excess else kurt
    peak = ps if st.peak == "abs" else v["hi"] * scale  # the ratios below are scale-free
    if "crest_factor" in need:
        cols["crest_factor"] = _ratio_or(peak, rms, 1.0)
    if plan.need_abs:
        a = v["abs"] / n
        cols["s_alpha"] = a / scale
        cols["impulse_factor"] = _ratio_or(peak, a, 1.0)
        if "shape_factor" in need:
            cols["shape_factor"] = _ratio_or(rms, a, 1.0)
    if plan.need_sqrt:
        sr = (v["sqrt"] / n) ** 2
        cols["sr"] = sr / scale
        cols["clearance_factor"] = _ratio_or(peak, sr, 1.0)
    if plan.need_log:
        energy = ms * n  # sum x_s^2 = N (m_2 + mu^2)
        safe_e = torch.where(energy == 0.0, torch.ones_like(energy), energy)
        safe_p = torch.where(ps > 0.0, ps, torch.ones_like(ps))
        if st.entropy == "energy":  # EP = ln(E / P^2) - (2/E) sum x^2 ln(|x|/P), scale-free
            ent = torch.log(safe_e) - 2.0 * torch.log(safe_p) - 2.0 * v["w"] / safe_e
            ent = torch.where(energy == 0.0, torch.full_like(energy, math.log(n)), ent).clamp(0.0, math.log(n))
        else:  # -sum x^2 ln x^2 with x = x_s / s: -(2 / s^2) (W + (ln P_s - ln s) E_s)
            ent = -2.0 * (v["w"] + (torch.log(safe_p) - torch.log(scale)) * energy) / (scale * scale)
        cols["entropy"] = ent
    elif plan.need_hist:
        cols["entropy"] = hist_entropy
    if plan.need_tkeo:
        if st.eop == "kurtosis":
            pm2 = v["t2"] / m
            pconst = pm2 <= (CONSTANT_RTOL * ps * ps) ** 2
            safe = torch.where(pconst, torch.ones_like(pm2), pm2)
            cols["operator_energy"] = torch.where(pconst, torch.zeros_like(pm2), (v["t4"] / m) / (safe * safe))
        else:
            cols["operator_energy"] = v["t1"] / m / (scale * scale)
    return torch.stack([cols[nm] for nm in plan.names], -1)


def _histogram_entropy(x: torch.Tensor, bins: int) -> torch.Tensor:
    """Shannon entropy (nats) of the equal-width amplitude histogram of each row of x [R, N].

    Bin index as ``numpy.histogram``: ``floor((x - lo) * bins / (hi - lo))``, the maximum in the
    last bin; a constant row puts everything in one bin (entropy 0).
    """
    x64 = x.to(torch.float64)
    lo = x64.amin(-1, keepdim=True)
    hi = x64.amax(-1, keepdim=True)
    span = hi - lo
    norm = bins / torch.where(span > 0.0, span, torch.ones_like(span))
    idx = ((x64 - lo) * norm).floor().clamp_(0, bins - 1).to(torch.int64)
    counts = torch.zeros(x.shape[0], bins, dtype=torch.float64, device=x.device)
    counts.scatter_add_(1, idx, torch.ones_like(x64))
    p = counts / x.shape[-1]
    return -torch.special.xlogy(p, p).sum(-1)


def check_indicator_names(names) -> tuple[str, ...]:
    """``names`` as a tuple of known indicator names (a ValueError names any unknown one)."""
    out = tuple(str(nm) for nm in names)
    unknown = [nm for nm in out if nm not in INDICATORS]
    if unknown or not out:
        raise ValueError(f"indicators must be a non-empty list of {list(INDICATORS)}, got {list(out)}")
    return out


def _tracing() -> bool:
    return torch.jit.is_tracing() or torch.jit.is_scripting() or torch.onnx.is_in_onnx_export()


def compute_indicators(
    x: torch.Tensor | np.ndarray,
    settings: IndicatorSettings | None = None,
    *,
    indicators: tuple[str, ...] | list[str] | None = None,
    chunk_size: int | None = None,
    workspace: IndicatorWorkspace | None = None,
    extremes: tuple[torch.Tensor, torch.Tensor] | None = None,
    **variants: Any,
) -> torch.Tensor | np.ndarray:
    """The 13 indicators of every (segment, channel): ``[batch, channels, samples] -> [batch, channels, 13]``.

    Parameters
    ----------
    x : signals, any real float dtype, on CPU or GPU (a numpy array is accepted too).
    settings : variant choices (default :class:`IndicatorSettings()`); keyword ``variants``
        (e.g. ``entropy="histogram"``) override single fields.
    indicators : names (of :data:`INDICATORS`) to compute, in the order of the output columns;
        default all 13.  Only the terms these need are formed (``gearnet predict`` and the exported
        pipeline compute just the model's inputs), with the same values as in the full set.
    chunk_size : rows (segment x channel) processed at a time; default about
        :data:`CHUNK_SAMPLES` samples per chunk (the scratch buffers stay in the L2/L3 cache).  Ignored while
        traced for export (one pass over the batch; the exported pipeline chunks the batch itself).
    workspace : :class:`IndicatorWorkspace` to reuse between calls (default: one per call).
    extremes : ``(max, min)`` of every window and channel ``[batch, channels]``, when the caller
        has them already (``gearnet predict`` finds them once for the peak and its flat check).

    Returns
    -------
    float64 tensor ``[batch, channels, len(indicators)]`` on ``x``'s device, columns in the order
    of ``indicators`` (float64 whatever the input dtype: the moments and the TKEO are formed in
    float64; the amplitude terms of float32 input in float32, summed by a cascade sum, ~1e-7
    relative).  A numpy input gives a numpy float64 array.
    """
    as_numpy = isinstance(x, np.ndarray)
    if as_numpy:
        x = torch.from_numpy(x)
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"x must be a torch tensor or numpy array, got {type(x).__name__}")
    if x.ndim != 3:
        raise ValueError(f"x must have shape [batch, channels, samples], got shape {tuple(x.shape)}")
    if x.dtype not in (torch.float32, torch.float64):
        x = x.to(torch.float64 if not x.dtype.is_floating_point else torch.float32)
    n = int(x.shape[-1])  # a constant when traced: the window length is fixed per checkpoint
    if n < MIN_SAMPLES:
        raise ValueError(f"segments need at least {MIN_SAMPLES} samples, got {n}")
    st = settings if settings is not None else IndicatorSettings()
    if not isinstance(st, IndicatorSettings):
        raise ValueError(f"settings must be an IndicatorSettings, got {type(st).__name__}")
    if variants:
        st = st.replace(**variants)
    plan = _Plan.of(INDICATORS if indicators is None else check_indicator_names(indicators), st)
    if chunk_size is not None and int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size!r}")
    b, ch = x.shape[0], x.shape[1]
    rows = x.reshape(b * ch, n)
    ext = None if extremes is None else tuple(torch.as_tensor(e).reshape(b * ch) for e in extremes)
    if _tracing():  # one pass over the batch, recorded as plain allocating ops
        rs = _row_scale(rows, ext)
        hist = _histogram_entropy(rows, st.entropy_bins) if plan.need_hist else None
        out = _finalize({**rs, **_row_sums(rows, rs, plan, st, _Scratch(None, 0, rows.dtype, rows.device), None)},
                        n, st, plan, hist)
    else:
        with torch.no_grad():
            out = _run(rows, plan, st, chunk_size, workspace, ext)
    out = out.reshape(b, ch, len(plan.names))
    return out.numpy() if as_numpy else out


def _run(rows: torch.Tensor, plan: _Plan, st: IndicatorSettings, chunk_size: int | None,
         workspace: IndicatorWorkspace | None, extremes: tuple[torch.Tensor, torch.Tensor] | None) -> torch.Tensor:
    """Eager, chunk by chunk: |x| and the peak of its rows (one pass over the chunk while it is in
    the cache, not a pass of its own over the whole batch), their scale and their sums into the
    chunk's tables, copied into the call's; then the indicators of every row at once (a few small
    ops per call, not per chunk)."""
    r_all, n = rows.shape
    ws = workspace if workspace is not None else IndicatorWorkspace()
    sum_keys = _sum_keys(plan, st)
    # the input-dtype table holds the peak (exact in it, as is its power-of-two scaling) and max x
    keys = (["ps"] + (["hi"] if st.peak == "max" else []) + [k for k in sum_keys if k in _WORK_SUMS],
            [k for k in sum_keys if k not in _WORK_SUMS])
    f64 = torch.float64
    calls = [torch.empty(max(1, len(ks)), r_all, dtype=dt, device=rows.device)
             for ks, dt in zip(keys, (rows.dtype, f64), strict=True)]
    table = {k: calls[j][i] for j, ks in enumerate(keys) for i, k in enumerate(ks)}
    scale = torch.ones(r_all, dtype=f64, device=rows.device)
    safe_lo, safe_hi = 2.0 ** -SAFE_EXP[rows.dtype], 2.0 ** (SAFE_EXP[rows.dtype] + 1)
    hist = torch.empty(r_all, dtype=f64, device=rows.device) if plan.need_hist else None
    step = int(chunk_size) if chunk_size is not None else max(1, CHUNK_SAMPLES // n)
    scratch: dict[int, _Scratch] = {}
    with np.errstate(divide="ignore", invalid="ignore"):  # ln 0 of a zero sample (left out of its sum)
        for i in range(0, r_all, step):
            chunk = rows[i : i + step]
            r = chunk.shape[0]
            sc = scratch.get(r)
            if sc is None:
                sc = scratch[r] = _Scratch(ws, r, rows.dtype, rows.device, keys)
                ps = sc.sums["ps"]  # what _row_sums reads of a chunk with every row as it is
                sc.plain = {"unscaled": True, "ps": ps, "ps_col": ps[:, None],
                            **({"abs": sc("a", n)} if extremes is None else {})}
            if extremes is None:
                a = torch.abs(chunk, out=sc("a", n))
                peak = torch.amax(a, -1, out=sc.sums["ps"])
                hi = torch.amax(chunk, -1, out=sc.sums["hi"]) if st.peak == "max" else None
            else:
                hi, lo = (e[i : i + r].to(rows.dtype) for e in extremes)
                peak, a = torch.maximum(hi, -lo, out=sc.sums["ps"]), None
                if st.peak == "max":
                    sc.sums["hi"].copy_(hi)
            lo_hi = torch.aminmax(peak)
            if safe_lo <= lo_hi.min.item() and lo_hi.max.item() < safe_hi:  # every row as it is (NaN: no)
                rs = sc.plain
            else:
                rs = _scale_of(peak, peak if hi is None else hi, rows.dtype)
                scale[i : i + r] = rs["scale"]
                peak.copy_(rs["ps"])  # P * 2^-k: exact in the input dtype
                rs["unscaled"] = False
                if a is not None:
                    rs["abs"] = a
            _row_sums(chunk, rs, plan, st, sc, sc.sums)
            for j, t in enumerate(sc.tables):
                calls[j][:, i : i + r] = t
            if hist is not None:
                hist[i : i + step] = _histogram_entropy(chunk, st.entropy_bins)
    return _finalize({"scale": scale, **table}, n, st, plan, hist)

"""The 13 indicators against independent numpy/scipy.stats computations and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gearnet.features import INDICATORS, IndicatorSettings, compute_indicators

COL = {name: i for i, name in enumerate(INDICATORS)}


def reference(x: np.ndarray, s: IndicatorSettings | None = None) -> np.ndarray:
    """Independent per-window computation with numpy / scipy.stats (float64)."""
    s = IndicatorSettings() if s is None else s
    x = np.asarray(x, dtype=np.float64)
    rms = np.sqrt(np.mean(x**2))
    a = np.mean(np.abs(x))
    p = np.max(np.abs(x)) if s.peak == "abs" else np.max(x)
    sr = np.mean(np.sqrt(np.abs(x))) ** 2
    psi = x[1:-1] ** 2 - x[:-2] * x[2:]
    if s.entropy == "energy":
        ep = scipy.stats.entropy(x**2)  # normalises p = x^2 / sum x^2, natural log
    elif s.entropy == "wentropy":
        nz = x[x != 0]
        ep = -np.sum(nz**2 * np.log(nz**2))
    else:
        counts, _ = np.histogram(x, bins=s.entropy_bins)
        ep = scipy.stats.entropy(counts)
    kt = scipy.stats.kurtosis(x, fisher=s.kurtosis_excess, bias=not s.bias_corrected)
    eop = scipy.stats.kurtosis(psi, fisher=False) if s.eop == "kurtosis" else np.mean(psi)
    return np.array([
        np.mean(x), np.std(x, ddof=s.std_ddof), scipy.stats.skew(x, bias=not s.bias_corrected),
        rms, kt, p / rms, ep, rms / a, eop, p / sr, p / a, sr, a,
    ])


def _signal(kind: str, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    if kind == "normal":
        x = rng.standard_normal(n)
    elif kind == "offset_normal":
        x = 5.0 + 0.3 * rng.standard_normal(n)
    elif kind == "uniform":
        x = rng.uniform(-2.0, 3.0, n)
    elif kind == "impulsive":
        x = 0.1 * rng.standard_normal(n)
        hits = rng.choice(n, size=max(1, n // 200), replace=False)
        x[hits] += rng.choice([-1, 1], hits.size) * rng.uniform(5, 20, hits.size)
    elif kind == "sine":  # non-integer number of periods, phase offset (TKEO not constant in float32)
        x = 1.7 * np.sin(2 * np.pi * 0.0137 * t + 0.3) + 0.01 * rng.standard_normal(n)
    else:
        raise AssertionError(kind)
    return x.astype(np.float32)  # the store holds float32


KINDS = ["normal", "offset_normal", "uniform", "impulsive", "sine"]
LENGTHS = [16, 2560, 31250]


def _assert_close(got: np.ndarray, ref: np.ndarray, x: np.ndarray, rtol=1e-6):
    scale = np.max(np.abs(x))
    # values that are ~0 by symmetry (mean, skewness) get an absolute floor far below their sampling error
    atol = np.full(ref.shape, 1e-9)
    atol[COL["mean"]] = 1e-9 * scale
    for i, name in enumerate(INDICATORS):
        np.testing.assert_allclose(got[i], ref[i], rtol=rtol, atol=atol[i], err_msg=name)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", LENGTHS)
def test_matches_numpy_scipy_reference(kind, n):
    x = np.stack([_signal(kind, n, seed) for seed in range(3)])[:, None, :]  # [3, 1, n]
    for dtype in (torch.float32, torch.float64):  # float32 input: float64 internally
        got = compute_indicators(torch.from_numpy(x).to(dtype))
        assert got.dtype == torch.float64 and got.shape == (3, 1, 13)
        for b in range(3):
            _assert_close(got[b, 0].numpy(), reference(x[b, 0]), x[b, 0])


VARIANTS = [
    IndicatorSettings(std_ddof=0),
    IndicatorSettings(bias_corrected=True),
    IndicatorSettings(kurtosis_excess=True),
    IndicatorSettings(kurtosis_excess=True, bias_corrected=True),
    IndicatorSettings(eop="mean"),
    IndicatorSettings(peak="max"),
    IndicatorSettings(entropy="wentropy"),
    IndicatorSettings(entropy="histogram", entropy_bins=32),
    IndicatorSettings(entropy="histogram", entropy_bins=64),
]


@pytest.mark.parametrize("variant", VARIANTS, ids=repr)
@pytest.mark.parametrize("kind", ["normal", "impulsive", "uniform"])
def test_variants_match_reference(variant, kind):
    x = np.stack([_signal(kind, 2000, s) for s in range(2)])[:, None, :]
    got = compute_indicators(x, variant)  # numpy in -> numpy out
    assert isinstance(got, np.ndarray)
    for b in range(2):
        _assert_close(got[b, 0], reference(x[b, 0], variant), x[b, 0])


def test_keyword_variants_and_multichannel_layout():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((4, 3, 500)).astype(np.float32)
    got = compute_indicators(torch.from_numpy(x), entropy="wentropy", chunk_size=5)
    for b in range(4):
        for c in range(3):
            _assert_close(got[b, c].numpy(), reference(x[b, c], IndicatorSettings(entropy="wentropy")), x[b, c])


def test_sine_closed_forms():
    """Integer number of periods, crest sampled: CF = sqrt 2, SF = pi/(2 sqrt 2), KT = 1.5;
    TKEO of A sin(W n) is the constant A^2 sin^2 W, so EOP (kurtosis) = 0 by the constant rule and
    the mean TKEO = A^2 sin^2 W."""
    amp, period, periods = 2.5, 4000, 5
    n = np.arange(period * periods)
    x = amp * np.sin(2 * np.pi * n / period)
    f = compute_indicators(torch.from_numpy(x)[None, None])[0, 0].numpy()
    assert f[COL["crest_factor"]] == pytest.approx(math.sqrt(2), rel=1e-12)
    assert f[COL["rms"]] == pytest.approx(amp / math.sqrt(2), rel=1e-12)
    assert f[COL["kurtosis"]] == pytest.approx(1.5, rel=1e-10)
    assert f[COL["skewness"]] == pytest.approx(0.0, abs=1e-10)
    # the discrete mean |sin| differs from 2/pi by O(1/period^2)
    assert f[COL["shape_factor"]] == pytest.approx(math.pi / (2 * math.sqrt(2)), rel=1e-6)
    assert f[COL["impulse_factor"]] == pytest.approx(math.pi / 2, rel=1e-6)
    assert f[COL["operator_energy"]] == 0.0
    w = 2 * np.pi / period
    f_mean = compute_indicators(torch.from_numpy(x)[None, None], eop="mean")[0, 0].numpy()
    assert f_mean[COL["operator_energy"]] == pytest.approx(amp**2 * np.sin(w) ** 2, rel=1e-9)


def test_gaussian_kurtosis_and_skewness_within_sampling_error():
    n = 200_000
    x = np.random.default_rng(11).standard_normal((4, 1, n)).astype(np.float32)
    f = compute_indicators(torch.from_numpy(x)).numpy()[:, 0]
    se_skew, se_kurt = math.sqrt(6 / n), math.sqrt(24 / n)  # asymptotic standard errors
    assert np.all(np.abs(f[:, COL["skewness"]]) < 4 * se_skew)
    assert np.all(np.abs(f[:, COL["kurtosis"]] - 3) < 4 * se_kurt)
    assert np.all(np.abs(f[:, COL["crest_factor"]] - f[:, COL["impulse_factor"]] / f[:, COL["shape_factor"]]) < 1e-12)
    # energy entropy of white Gaussian noise -> ln N - E[X ln X] / E[X], X = z^2 ~ chi2(1):
    # E[X ln X] = digamma(3/2) + ln 2 = 2 - gamma - ln 2, E[X] = 1
    expected = math.log(n) - (2 - np.euler_gamma - math.log(2))
    assert np.all(np.abs(f[:, COL["entropy"]] - expected) < 0.01)


def test_float32_long_window_keeps_accuracy():
    """A large offset makes a float32 moment computation lose digits; float64 internally does not."""
    n = 500_000
    rng = np.random.default_rng(5)
    x = (100.0 + rng.standard_normal(n) + 0.3 * rng.standard_normal(n) ** 3).astype(np.float32)
    got = compute_indicators(torch.from_numpy(x)[None, None])[0, 0].numpy()
    ref = reference(x)
    _assert_close(got, ref, x)
    # a one-pass float32 variance (raw moments) is far off here (so the test can fail)
    xt = torch.from_numpy(x)
    naive_var = ((xt * xt).mean() - xt.mean() ** 2).item()
    assert abs(naive_var - ref[COL["std"]] ** 2) > 1e-4 * ref[COL["std"]] ** 2


@pytest.mark.parametrize("seed", range(4))
def test_float32_spiky_windows_keep_accuracy(seed):
    """Few dominant spikes (some with a large neighbour): the TKEO kurtosis and the energy entropy
    are then dominated by a handful of samples, where float32 per-sample terms matter most."""
    rng = np.random.default_rng(100 + seed)
    rows = []
    for _ in range(6):
        x = 0.1 * rng.standard_normal(2560)
        pos = rng.choice(2560, rng.integers(1, 5), replace=False)
        x[pos] += rng.choice([-1, 1], pos.size) * 10 ** rng.uniform(0, 3, pos.size)
        x[max(pos[0] - 1, 0)] += 0.5 * x[pos[0]]
        rows.append(x)
    x = np.stack(rows).astype(np.float32)[:, None, :]
    got = compute_indicators(x)
    for b in range(x.shape[0]):
        _assert_close(got[b, 0], reference(x[b, 0]), x[b, 0])


@pytest.mark.parametrize("amplitude", [1e-30, 1e-6, 1e6, 1e30])
def test_float32_any_amplitude(amplitude):
    """Windows are scaled by a power of two internally: no over/underflow of x^4 or psi^2 in
    float32, ratios unchanged, amplitudes scale linearly (reference in float64)."""
    x = np.stack([_signal(k, 2560, 7) for k in KINDS]).astype(np.float64) * amplitude
    x = x.astype(np.float32)[:, None, :]
    got = compute_indicators(torch.from_numpy(x)).numpy()
    for b in range(x.shape[0]):
        ref = reference(x[b, 0])
        atol = np.full(13, 1e-9)
        atol[[COL["mean"], COL["std"], COL["rms"], COL["sr"], COL["s_alpha"]]] = 1e-9 * np.abs(x[b, 0]).max()
        for i, name in enumerate(INDICATORS):
            np.testing.assert_allclose(got[b, 0, i], ref[i], rtol=1e-6, atol=atol[i], err_msg=name)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_power_of_two_units_scale_the_sums_exactly(dtype):
    """Rows far outside the safe range are scaled by an exact power of two before the sums: the
    moment ratios come out bit for bit as for the row in ordinary units, the amplitudes exactly
    2^k times; sqrt|x| (of an odd power of two) and the entropy's log(E) only round differently."""
    x = np.stack([_signal(k, 2560, 4) for k in KINDS]).astype(dtype)[:, None, :]
    base = compute_indicators(x)
    exact = [COL[k] for k in ("skewness", "kurtosis", "crest_factor", "shape_factor", "operator_energy",
                              "impulse_factor")]
    amplitude = [COL[k] for k in ("mean", "std", "rms", "s_alpha")]
    rounded = [COL[k] for k in ("entropy", "sr", "clearance_factor")]
    for k in (-100, 70):
        got = compute_indicators((x * dtype(2.0**k)).astype(dtype))
        np.testing.assert_array_equal(got[..., exact], base[..., exact])
        np.testing.assert_array_equal(got[..., amplitude], base[..., amplitude] * 2.0**k)
        scale = np.ones(len(rounded))
        scale[1] = 2.0**k
        np.testing.assert_allclose(got[..., rounded], base[..., rounded] * scale,
                                   rtol=1e-7 if dtype == np.float32 else 1e-15)


def test_energy_entropy_of_one_dominant_sample():
    """EP -> 0 when one sample holds nearly all the energy; its float32 log term must vanish exactly."""
    x = np.full(64, 1e-3, dtype=np.float32)
    x[17] = 3.0
    got = compute_indicators(x[None, None])[0, 0, COL["entropy"]]
    ref = scipy.stats.entropy(x.astype(np.float64) ** 2)
    assert ref < 2e-4
    assert got == pytest.approx(ref, rel=1e-6)


def test_constant_and_zero_segments_give_documented_values():
    n = 64
    x = np.stack([np.zeros(n), np.full(n, 0.1), np.full(n, -3.0)])[:, None, :]
    f = compute_indicators(torch.from_numpy(x))[:, 0].numpy()
    assert np.isfinite(f).all()
    for row, c in zip(f, (0.0, 0.1, -3.0), strict=True):
        expected = {"mean": c, "std": 0.0, "skewness": 0.0, "rms": abs(c), "kurtosis": 0.0,
                    "crest_factor": 1.0, "entropy": math.log(n), "shape_factor": 1.0,
                    "operator_energy": 0.0, "clearance_factor": 1.0, "impulse_factor": 1.0,
                    "sr": abs(c), "s_alpha": abs(c)}
        for name, v in expected.items():
            assert row[COL[name]] == pytest.approx(v, rel=1e-12, abs=1e-300), name
    z = torch.zeros(1, 1, n)
    assert compute_indicators(z, kurtosis_excess=True)[0, 0, COL["kurtosis"]] == -3.0
    assert compute_indicators(z, bias_corrected=True)[0, 0, COL["kurtosis"]] == 0.0
    assert compute_indicators(z, entropy="histogram")[0, 0, COL["entropy"]] == 0.0
    assert compute_indicators(z, entropy="wentropy")[0, 0, COL["entropy"]] == 0.0
    assert compute_indicators(z, eop="mean")[0, 0, COL["operator_energy"]] == 0.0
    assert compute_indicators(z, peak="max")[0, 0, COL["crest_factor"]] == 1.0
    c = torch.full((1, 1, n), -3.0, dtype=torch.float64)
    value = compute_indicators(c, entropy="wentropy")[0, 0, COL["entropy"]]
    assert value == pytest.approx(-n * 9 * math.log(9), rel=1e-12)
    assert compute_indicators(c, entropy="histogram")[0, 0, COL["entropy"]] == 0.0


def test_nan_input_propagates_per_segment_only():
    x = torch.randn(3, 2, 100, generator=torch.Generator().manual_seed(0))
    x[1, 0, 7] = float("nan")
    x[2, 1, 0] = float("inf")
    f = compute_indicators(x)
    finite = torch.isfinite(f).all(-1)
    assert finite.tolist() == [[True, True], [False, True], [True, False]]


finite_floats = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False, width=32)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float32, st.integers(4, 300), elements=finite_floats))
def test_cross_identities(x):
    """IF = CF * SF, FJ = IF * A / S_r and S_r <= A <= RMS <= P (power-mean inequality)."""
    f = compute_indicators(torch.from_numpy(x)[None, None].double())[0, 0].numpy()
    assert np.isfinite(f).all()
    cf, sf, imp, fj = (f[COL[k]] for k in ("crest_factor", "shape_factor", "impulse_factor", "clearance_factor"))
    rms, a, sr = f[COL["rms"]], f[COL["s_alpha"]], f[COL["sr"]]
    p = np.max(np.abs(x.astype(np.float64)))
    if a > 0:
        assert imp == pytest.approx(cf * sf, rel=1e-9)
        assert fj == pytest.approx(imp * a / sr, rel=1e-9)
    tol = 1e-9 * max(p, 1e-300)
    assert sr <= a + tol and a <= rms + tol and rms <= p + tol
    assert cf >= 1 - 1e-9 and sf >= 1 - 1e-9 and imp >= 1 - 1e-9 and fj >= 1 - 1e-9
    assert 0 <= f[COL["entropy"]] <= math.log(x.size) + 1e-9


def test_bad_input_errors():
    with pytest.raises(ValueError, match=r"shape \[batch, channels, samples\]"):
        compute_indicators(torch.zeros(10))
    with pytest.raises(ValueError, match="at least 4 samples"):
        compute_indicators(torch.zeros(1, 1, 3))
    with pytest.raises(ValueError, match=r"entropy must be one of \['energy', 'histogram', 'wentropy'\]"):
        compute_indicators(torch.zeros(1, 1, 8), entropy="spectral")
    with pytest.raises(ValueError, match="unknown indicator variant"):
        IndicatorSettings.from_mapping({"entropyy": "energy"})
    with pytest.raises(ValueError, match="std_ddof must be 0 or 1"):
        IndicatorSettings(std_ddof=2)
    with pytest.raises(ValueError, match=r"eop must be one of \['kurtosis', 'mean'\]"):
        IndicatorSettings(eop="max")
    with pytest.raises(ValueError, match=r"unknown indicator variant\(s\) \['backend'\]"):
        compute_indicators(torch.zeros(1, 1, 8), backend="compiled")  # one path: no backends
    with pytest.raises(ValueError, match=r"indicators must be a non-empty list of \['mean'"):
        compute_indicators(torch.zeros(1, 1, 8), indicators=["rms", "peak"])


def test_settings_hashable_and_round_trip():
    s = IndicatorSettings(entropy="histogram", kurtosis_excess=True)
    assert hash(s) == hash(IndicatorSettings.from_mapping(s.to_dict()))
    assert {s: 1}[IndicatorSettings.from_mapping(s.to_dict())] == 1
    assert s != IndicatorSettings()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_gpu_matches_cpu():
    x = torch.from_numpy(np.stack([_signal(k, 2560, 0) for k in KINDS])[:, None])
    cpu = compute_indicators(x)
    gpu = compute_indicators(x.cuda())
    assert gpu.device.type == "cuda"
    torch.testing.assert_close(gpu.cpu(), cpu, rtol=1e-9, atol=1e-12)


VARIANT_SETS = [IndicatorSettings(), IndicatorSettings(peak="max", eop="mean", entropy="wentropy"),
                IndicatorSettings(entropy="histogram", bias_corrected=True, kurtosis_excess=True)]


@pytest.mark.parametrize("variant", VARIANT_SETS, ids=repr)
def test_any_subset_gives_the_columns_of_the_full_set(variant):
    """``indicators=`` computes only the terms the named columns need, with the same values."""
    x = torch.from_numpy(np.stack([_signal(k, 2560, s) for k in KINDS for s in range(2)])[:, None])
    full = compute_indicators(x, variant)
    for names in (["kurtosis", "crest_factor"], ["rms", "skewness"], ["std"], ["impulse_factor"],
                  ["mean"], ["sr", "entropy"], ["operator_energy", "s_alpha", "shape_factor"],
                  ["clearance_factor"], list(reversed(INDICATORS))):
        part = compute_indicators(x, variant, indicators=names)
        assert part.shape == (x.shape[0], 1, len(names))
        torch.testing.assert_close(part, full[..., [COL[nm] for nm in names]], rtol=0, atol=0)


def test_chunks_and_a_reused_workspace_give_the_same_values():
    from gearnet.features.indicators import IndicatorWorkspace

    rng = np.random.default_rng(9)
    x = torch.from_numpy(rng.standard_normal((7, 3, 700)).astype(np.float32))
    one = compute_indicators(x, chunk_size=10**6)
    ws = IndicatorWorkspace()
    for chunk in (1, 4, 5, 21):
        torch.testing.assert_close(compute_indicators(x, chunk_size=chunk, workspace=ws), one, rtol=0, atol=0)
    small = compute_indicators(x[:2, :, :100], workspace=ws)  # a smaller call reuses the larger buffers
    torch.testing.assert_close(small, compute_indicators(x[:2, :, :100]), rtol=0, atol=0)
    given = compute_indicators(x, extremes=(x.amax(-1), x.amin(-1)))  # max/min known to the caller
    torch.testing.assert_close(given, one, rtol=0, atol=0)


def test_chunks_mixing_scaled_and_plain_rows_and_zero_samples():
    """The row scale is found chunk by chunk: a chunk with rows far outside the float32 safe range
    beside ordinary ones, exact zero samples (their 0 ln 0 entropy terms) and an all-zero row give
    each row the values it has alone, and the reference's."""
    rng = np.random.default_rng(11)
    base = rng.standard_normal((6, 512))
    base[2, ::7] = 0.0  # exact zeros among ordinary samples
    base[3] = 0.0  # the all-zero row
    x = (base * np.array([1.0, 1e-33, 1.0, 1.0, 1e33, 3.0])[:, None]).astype(np.float32)[:, None, :]
    alone = np.concatenate([compute_indicators(torch.from_numpy(x[i : i + 1])).numpy() for i in range(6)])
    for chunk in (1, 2, 4, 6):
        got = compute_indicators(torch.from_numpy(x), chunk_size=chunk).numpy()
        np.testing.assert_array_equal(got, alone)
    for b in (0, 1, 2, 4, 5):
        _assert_close(alone[b, 0], reference(x[b, 0]), x[b, 0])
    np.testing.assert_allclose(alone[3, 0, [COL["crest_factor"], COL["impulse_factor"], COL["entropy"]]],
                               [1.0, 1.0, np.log(512)], rtol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_traced_graph_matches_eager(dtype):
    """The export traces the same operations as plain torch ops (torch's sqrt/log instead of
    NumPy's: the same IEEE sqrt, a log that may differ in the last bit).  float64 agrees to
    rounding; float32 amplitude terms are summed by torch's float32 cascade sum, whose last bits
    depend on how many rows one pass reduces (~1e-7 relative)."""
    x = torch.from_numpy(np.stack([_signal(k, 2560, s) for k in KINDS for s in range(2)])[:, None]).to(dtype)
    for variant in VARIANT_SETS[:2]:
        traced = torch.jit.trace(lambda t, v=variant: compute_indicators(t, v), (x[:2],), check_trace=False)
        rtol = 1e-12 if dtype == torch.float64 else 1e-6
        torch.testing.assert_close(traced(x), compute_indicators(x, variant), rtol=rtol, atol=1e-300)

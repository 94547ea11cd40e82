"""Angle-domain resampling, TSA and the 8 gear metrics against closed forms and a numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats

from gearnet.features.angle import (
    check_revolutions,
    estimate_shaft_hz,
    resample_to_angle,
    revolutions_in_window,
    synchronous_average,
)
from gearnet.features.gear_metrics import (
    GEAR_METRICS,
    GearSettings,
    compute_gear_metrics,
    gear_metrics_one_speed,
    gear_metrics_reference,
    metrics_from_tsa,
)

FS = 25600.0
COL = {name: i for i, name in enumerate(GEAR_METRICS)}


def mesh_signal(n: int, fs: float, shaft_hz: float, teeth: int = 19, phase: float = 0.3) -> np.ndarray:
    t = np.arange(n) / fs
    fm = teeth * shaft_hz
    return (np.sin(2 * np.pi * fm * t + phase) + 0.4 * np.sin(2 * np.pi * 2 * fm * t + 2 * phase)
            + 0.1 * np.sin(2 * np.pi * 3 * fm * t))


def removed_projection(L: int, n0: int, orders: list[int]) -> np.ndarray:
    """Hand-worked projection of a unit impulse at n0 onto DC + the given orders (cosine sums, no FFT)."""
    n = np.arange(L)
    return (1.0 + 2.0 * sum(np.cos(2 * np.pi * k * (n - n0) / L) for k in orders)) / L


# -- torch path == numpy/scipy reference ---------------------------------------------------------
def test_torch_metrics_match_the_numpy_reference_for_mixed_speeds_and_revolutions():
    rng = np.random.default_rng(1)
    st = GearSettings()
    n = 3000
    speeds = np.array([20.0, 20.0, 18.7, 23.3, 31.0, 17.9])  # 2.19 to 3.6 revolutions per window
    x = np.stack([mesh_signal(n, FS, hz) for hz in speeds])[:, None, :] + 0.2 * rng.normal(size=(6, 2, n))
    x[2, 0, ::int(FS / speeds[2])] += 3.0  # an impulse per revolution in one window
    got = compute_gear_metrics(x, FS, speeds, st)
    assert got.shape == (6, 2, 8)
    for b in range(6):
        for c in range(2):
            ref = gear_metrics_reference(x[b, c], FS, speeds[b], st)
            np.testing.assert_allclose(got[b, c], ref, rtol=1e-9, atol=1e-12)
    # batch independence: one window alone gives the same as in the batch
    np.testing.assert_allclose(compute_gear_metrics(x[3:4], FS, speeds[3:4], st)[0], got[3], rtol=1e-12)
    # the traceable one-speed path equals the general one
    one = gear_metrics_one_speed(torch.from_numpy(x[:2]), FS, 20.0, st).numpy()
    np.testing.assert_allclose(one, got[:2], rtol=1e-12)


# -- closed forms ----------------------------------------------------------------------------------
def test_fm4_na4_of_a_gaussian_residual_is_3_and_m6a_m8a_are_15_and_105():
    rng = np.random.default_rng(2)
    st = GearSettings()
    tsa = torch.from_numpy(rng.normal(size=(400, st.samples_per_rev)))
    F = metrics_from_tsa(tsa, st).numpy().mean(0)
    # standard error of the mean kurtosis over 400 windows of 1024: sqrt(24/1024)/20 = 0.008
    assert F[COL["fm4"]] == pytest.approx(3.0, abs=0.04)
    assert F[COL["na4"]] == pytest.approx(3.0, abs=0.04)
    assert F[COL["m6a"]] == pytest.approx(15.0, abs=0.6)    # Gaussian 6th standardised moment
    assert F[COL["m8a"]] == pytest.approx(105.0, abs=10.0)  # Gaussian 8th standardised moment


def test_once_per_revolution_impulse_gives_the_hand_worked_fm4_and_na4():
    st = GearSettings(samples_per_rev=1280)  # 25600 Hz / 20 Hz: the angle grid is the sample grid
    L, n0, amp = 1280, 321, 5.0
    x = mesh_signal(2 * L, FS, 20.0)
    x[[n0, n0 + L]] += amp
    F = compute_gear_metrics(x[None, None], FS, 20.0, st)[0, 0]
    # the regular mesh harmonics are removed exactly, leaving the impulse minus its projection
    d = amp * ((np.arange(L) == n0) - removed_projection(L, n0, st.regular_orders() + st.sideband_orders()))
    e = amp * ((np.arange(L) == n0) - removed_projection(L, n0, st.regular_orders()))
    assert F[COL["fm4"]] == pytest.approx(stats.kurtosis(d, fisher=False), rel=1e-8)
    assert F[COL["na4"]] == pytest.approx(stats.kurtosis(e, fisher=False), rel=1e-8)
    # hand-worked: removing r = 1 + 2 |K| real dimensions (DC and K orders) leaves the impulse with
    # energy amp^2 (1 - r/L) and peak amp (1 - r/L), so FM4 ~ L (1 - r/L)^2 (the spread-out rest is
    # ~amp/L per sample and adds O(1)): 906 for L = 1280, |K| = 101 -- far above Gaussian 3
    for col, orders in (("fm4", st.regular_orders() + st.sideband_orders()), ("na4", st.regular_orders())):
        r = 1 + 2 * len(orders)
        assert F[COL[col]] == pytest.approx(L * (1 - r / L) ** 2, rel=0.01)
    # without the impulse the difference signal vanishes: FM4 is the documented 0
    clean = compute_gear_metrics(mesh_signal(2 * L, FS, 20.0)[None, None], FS, 20.0, st)[0, 0]
    assert clean[COL["fm4"]] == 0.0


def test_impulse_in_noise_raises_fm4_by_the_moment_prediction():
    """FM4 of Gaussian noise g plus an impulse s: N(3N s_g^4 + 6 s_g^2 S2 + S4) / (N s_g^2 + S2)^2."""
    rng = np.random.default_rng(3)
    st = GearSettings(samples_per_rev=1280)
    L, n0, amp, sigma, R = 1280, 700, 4.0, 0.5, 2
    n_win = 60
    x = np.stack([mesh_signal(R * L, FS, 20.0) + sigma * rng.normal(size=R * L) for _ in range(n_win)])
    x[:, [n0, n0 + L]] += amp
    fm4 = compute_gear_metrics(x[:, None], FS, 20.0, st)[:, 0, COL["fm4"]].mean()
    removed = st.regular_orders() + st.sideband_orders()
    s = amp * ((np.arange(L) == n0) - removed_projection(L, n0, removed))
    S2, S4 = (s**2).sum(), (s**4).sum()
    var_g = sigma**2 / R * (1 - (2 * len(removed) + 1) / L)  # TSA of R revolutions, kept orders only
    predicted = L * (3 * L * var_g**2 + 6 * var_g * S2 + S4) / (L * var_g + S2) ** 2
    assert predicted > 5.0  # the impulse clearly raises FM4 above the Gaussian 3
    assert fm4 == pytest.approx(predicted, rel=0.05)


def test_fm0_er_slf_of_a_hand_built_tsa():
    st = GearSettings()
    L, z = st.samples_per_rev, st.teeth
    k = np.arange(L)
    reg = 2.0 * np.cos(2 * np.pi * z * k / L) + 1.0 * np.cos(2 * np.pi * 2 * z * k / L)
    side = 0.3 * np.cos(2 * np.pi * (z - 1) * k / L) + 0.1 * np.cos(2 * np.pi * (z + 1) * k / L)
    extra = 0.5 * np.cos(2 * np.pi * 7 * k / L)  # an order neither regular nor sideband
    t = reg + side + extra
    F = metrics_from_tsa(torch.from_numpy(t[None]), st).numpy()[0]
    assert F[COL["fm0"]] == pytest.approx(np.ptp(t) / (2.0 + 1.0), rel=1e-12)
    # ER = RMS(difference) / RMS(regular) = (0.5 / sqrt 2) / sqrt((4 + 1) / 2)
    assert F[COL["er"]] == pytest.approx((0.5 / math.sqrt(2)) / math.sqrt(2.5), rel=1e-12)
    # SLF = (A_{z-1} + A_{z+1}) / std(t), std from the amplitudes: sqrt(sum A^2 / 2)
    std = math.sqrt((4 + 1 + 0.09 + 0.01 + 0.25) / 2)
    assert F[COL["slf"]] == pytest.approx((0.3 + 0.1) / std, rel=1e-12)


def test_nb4_of_an_amplitude_modulated_mesh_tone_is_the_kurtosis_of_its_envelope():
    st = GearSettings()
    L, z = st.samples_per_rev, st.teeth
    k = np.arange(L)
    env = 1.0 + 0.5 * np.cos(2 * np.pi * 3 * k / L)  # sidebands at z +- 3, inside the NB4 band
    t = env * np.cos(2 * np.pi * z * k / L)
    F = metrics_from_tsa(torch.from_numpy(t[None]), st).numpy()[0]
    assert F[COL["nb4"]] == pytest.approx(stats.kurtosis(env, fisher=False), rel=1e-9)  # = 1.5 for a cosine


def test_degenerate_windows_give_the_documented_values():
    st = GearSettings()
    n = 2560
    const = np.full((1, 1, n), 3.7)
    zero = np.zeros((1, 1, n))
    F = compute_gear_metrics(np.concatenate([const, zero]), FS, 20.0, st)
    np.testing.assert_array_equal(F, 0.0)  # every metric of a constant window is 0
    # a TSA holding one tone at a non-mesh order: no regular part -> FM0 and ER are the documented 0
    st_ = GearSettings()
    k = np.arange(st_.samples_per_rev)
    tone = np.sin(2 * np.pi * 7 * k / st_.samples_per_rev)[None]
    G = metrics_from_tsa(torch.from_numpy(tone), st_).numpy()[0]
    assert np.isfinite(G).all()
    assert G[COL["fm0"]] == 0.0 and G[COL["er"]] == 0.0
    assert G[COL["fm4"]] == pytest.approx(1.5, rel=1e-9)  # kurtosis of a sine


# -- revolutions -----------------------------------------------------------------------------------
def test_short_windows_are_refused_naming_the_revolutions_needed():
    st = GearSettings(min_revolutions=3)
    with pytest.raises(ValueError, match=r"at least 3 whole revolutions \(3840 samples"):
        compute_gear_metrics(np.zeros((2, 1, 3000)), FS, 20.0, st)
    assert check_revolutions(3840, FS, 20.0, 3) == 3
    with pytest.raises(ValueError, match="at least 2 whole revolutions"):
        gear_metrics_reference(np.zeros(2000), FS, 20.0)
    assert revolutions_in_window(2560, FS, 20.0) == 2
    with pytest.raises(ValueError, match=r"one value or one per window \(2\), got 3"):
        compute_gear_metrics(np.zeros((2, 1, 2560)), FS, [20.0, 20.0, 20.0])
    np.testing.assert_array_equal(revolutions_in_window(2560, FS, np.array([19.9, 30.1])), [1, 3])


# -- resampling and TSA ------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [5, 400])  # 86.5 Hz and 6.9 kHz (0.27 fs)
def test_resampling_puts_a_shaft_order_tone_on_the_angle_grid(order):
    hz, L = 17.3, 2048  # 1479.8 samples per revolution: not an integer
    n = 4000
    t = np.arange(n) / FS
    x = torch.from_numpy(np.cos(2 * np.pi * order * hz * t + 0.4)[None, None])
    xa = resample_to_angle(x, FS, hz, L, 2).numpy()[0, 0]
    want = np.cos(2 * np.pi * order * np.arange(2 * L) / L + 0.4)
    err = np.abs(xa - want)
    # 16-tap Kaiser sinc: <= 2e-4 of the amplitude up to 0.3 fs away from the window's ends
    # (a linear interpolation would be off by (pi f / fs)^2 / 2 = 18 % at 0.27 fs)
    inner = slice(16, 2 * L - 16)  # 16 outputs = 11.6 input samples, past the 8-tap half kernel
    assert err[inner].max() < 2e-4
    assert err.max() < 0.1  # the mirrored ends
    assert synchronous_average(torch.from_numpy(xa[None, None]), L).shape == (1, 1, L)


def test_tsa_reduces_asynchronous_noise_by_the_number_of_revolutions():
    rng = np.random.default_rng(4)
    L, R = 1280, 8
    x = torch.from_numpy(rng.normal(size=(200, 1, R * L)))
    tsa = synchronous_average(resample_to_angle(x, FS, 20.0, L, R), L)
    assert tsa.var().item() == pytest.approx(1.0 / R, rel=0.03)


# -- speed from the spectrum ---------------------------------------------------------------------------
@pytest.mark.parametrize("true_hz", [18.3, 20.0, 24.71])
def test_shaft_speed_estimate_from_the_spectrum(true_hz):
    rng = np.random.default_rng(5)
    n = 25600  # 1 s: resolution fs / (N teeth) = 0.05 Hz
    x = mesh_signal(n, FS, true_hz) + 0.5 * rng.normal(size=n)
    est = estimate_shaft_hz(x, FS, 19, min_hz=15.0, max_hz=28.0)
    assert est == pytest.approx(true_hz, abs=0.02)


def test_shaft_speed_estimate_rejects_a_bad_range():
    with pytest.raises(ValueError, match="min_hz < max_hz"):
        estimate_shaft_hz(np.zeros(1000), FS, 19, min_hz=30.0, max_hz=20.0)


def test_gear_settings_reject_bad_values():
    with pytest.raises(ValueError, match="samples_per_rev"):
        GearSettings(samples_per_rev=50)
    with pytest.raises(ValueError, match="unknown features.gear key"):
        GearSettings.from_mapping({"teth": 19})


def test_an_angle_grid_coarser_than_the_time_grid_is_refused():
    with pytest.raises(ValueError,
                       match=r"samples_per_rev = 1024 is below the 1280.0 samples of one revolution.*>= 1280"):
        compute_gear_metrics(np.zeros((1, 1, 2560)), FS, 20.0, GearSettings(samples_per_rev=1024))

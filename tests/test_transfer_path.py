"""The transmission path to a housing sensor and the background vibration, against closed forms.

- a single housing mode driven by a harmonic force: the steady-state acceleration at the sensor
  equals the textbook SDOF response times the sensor's resonance (amplitude and phase);
- the digital sections against their continuous responses over the band;
- superposition over modes, inputs and sensors; a static load gives no acceleration;
- the output rate: the internal factor for any rate;
- background: a broadband level set and measured (RMS, and the spectrum's shape = the path's),
  shaft-order lines set and measured by a DFT at their order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from gearnet.physics.sensing.acquisition import (
    MIN_INTERNAL_RATE_HZ,
    PathRanges,
    StructuralPath,
    draw_path,
    internal_factor,
    mode_biquad,
    path_accelerance,
    path_response,
)
from gearnet.physics.sensing.background import (
    BackgroundSettings,
    ShaftLine,
    broadband,
    broadband_shape,
    shaft_lines,
    spectral_power,
)

FS = 102_400.0


def _steady_phasor(x: np.ndarray, f_hz: float, fs_hz: float) -> complex:
    """Complex amplitude of the f_hz component of x (least squares on cos/sin)."""
    t = np.arange(x.size) / fs_hz
    a = np.stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t)], axis=1)
    c, s = np.linalg.lstsq(a, x, rcond=None)[0]
    return complex(c, -s)  # x = Re(A exp(j w t))


def _sdof_accel(f_hz, fk, zk, p, f_s, z_s):
    """Textbook: m x'' + c x' + k x = F0 cos(w t), written per unit modal mass (p = 1/m):
    X = p F0 / (wk^2 - w^2 + 2 j zk wk w), acceleration -w^2 X; a seismic sensor of natural
    frequency w_s reads it times w_s^2 / (w_s^2 - w^2 + 2 j z_s w_s w)."""
    w, wk, ws = 2 * np.pi * f_hz, 2 * np.pi * fk, 2 * np.pi * f_s
    accel = -w * w * p / (wk * wk - w * w + 2j * zk * wk * w)
    return accel * ws * ws / (ws * ws - w * w + 2j * z_s * ws * w)


@pytest.mark.parametrize("f_hz", [200.0, 1500.0, 3000.0, 3590.0, 4200.0, 9000.0])
def test_single_mode_response_to_a_harmonic_force_is_the_closed_form(f_hz):
    fk, zk, p, f_s, z_s = 3590.0, 0.02, 0.25, 25_000.0, 0.02
    path = StructuralPath([fk], [zk], [[p, 0.0]], [[1.0]], [f_s], [z_s])
    n = int(0.25 * FS)  # 7 decay times 1/(z w) = 15.5 ms are 0.11 s: the rest is steady
    t = np.arange(n) / FS
    force = np.stack([3.0 * np.cos(2 * np.pi * f_hz * t), np.zeros(n)])  # 3 N at the pinion bearing
    out = path_response(force, path, FS)[0]
    tail = out[n // 2:]
    got = _steady_phasor(tail, f_hz, FS) * np.exp(-2j * np.pi * f_hz * (n // 2) / FS)
    want = 3.0 * _sdof_accel(f_hz, fk, zk, p, f_s, z_s)
    assert abs(got - want) / abs(want) < 1e-3
    # the closed form of the module says the same
    h = path_accelerance(path, [f_hz])[0, 0, 0]
    assert abs(3.0 * h - want) / abs(want) < 1e-12


@pytest.mark.parametrize("kind", ["mode", "sensor"])
@pytest.mark.parametrize("fk", [500.0, 3590.0, 8000.0, 25_000.0])
def test_digital_sections_follow_their_continuous_response_over_the_band(kind, fk):
    zk = 0.02
    b, a = mode_biquad(kind, fk, zk, FS)
    f = np.linspace(20.0, 0.1 * FS, 400)
    _, hd = scipy.signal.freqz(b, a, worN=f, fs=FS)
    s, wk = 2j * np.pi * f, 2 * np.pi * fk
    hc = (s * s if kind == "mode" else wk * wk) / (s * s + 2 * zk * wk * s + wk * wk)
    err = np.max(np.abs(hd - hc) / np.abs(hc))
    bound = {500.0: 1e-4, 3590.0: 2e-4, 8000.0: 1e-3, 25_000.0: 1e-2}[fk] if kind == "mode" else 1e-3
    assert err < bound


def test_bad_sections_are_refused():
    with pytest.raises(ValueError, match="Nyquist"):
        mode_biquad("mode", 60_000.0, 0.02, FS)
    with pytest.raises(ValueError, match="damping"):
        mode_biquad("sensor", 1000.0, 1.5, FS)
    with pytest.raises(ValueError, match="kind"):
        mode_biquad("other", 1000.0, 0.1, FS)


def test_path_superposes_modes_inputs_and_sensors():
    rng = np.random.default_rng(3)
    path = draw_path(rng, PathRanges(n_modes=3), n_channels=2)
    forces = rng.standard_normal((2, 4096))
    both = path_response(forces, path, FS)
    f, z, p, s, fs_, zs = path.arrays()
    total = np.zeros_like(both)
    for k in range(3):
        for i in range(2):
            one = StructuralPath([f[k]], [z[k]], [[p[k, 0], p[k, 1]]], s[:, k:k + 1], fs_, zs)
            fi = np.zeros_like(forces)
            fi[i] = forces[i]
            total += path_response(fi, one, FS)
    np.testing.assert_allclose(both, total, rtol=0, atol=1e-12 * np.abs(both).max())
    # leading axes are independent rows
    stacked = path_response(np.stack([forces, 2 * forces]), path, FS)
    np.testing.assert_allclose(stacked[1], 2 * both, rtol=1e-12, atol=1e-15)


def test_a_static_bearing_load_gives_no_acceleration():
    path = draw_path(np.random.default_rng(0), PathRanges(), n_channels=3)
    out = path_response(np.full((2, 2000), 385.0), path, FS)
    assert np.max(np.abs(out)) < 1e-9


def test_drawn_paths_stay_in_their_ranges_and_differ_between_installations():
    r = PathRanges(n_modes=6, freq_hz=(800.0, 6000.0), damping=(0.01, 0.03), modal_mass_kg=(2.0, 8.0))
    a = draw_path(np.random.default_rng(1), r, 4)
    b = draw_path(np.random.default_rng(2), r, 4)
    for path in (a, b):
        f, z, p, s, fs_, zs = path.arrays()
        assert np.all((f >= 800) & (f <= 6000)) and np.all(np.diff(f) >= 0)
        assert np.all((z >= 0.01) & (z <= 0.03))
        assert np.all(np.abs(p) <= 1 / 2.0) and np.all(np.abs(s) <= 1)
        assert np.all((fs_ >= 20e3) & (fs_ <= 30e3)) and s.shape == (4, 6)
    assert not np.allclose(a.arrays()[0], b.arrays()[0])
    # a path survives its own dict form (configs, store attributes)
    assert StructuralPath.from_mapping(a.to_dict()) == a


def test_path_ranges_and_shapes_are_checked():
    with pytest.raises(ValueError, match="freq_hz"):
        PathRanges(freq_hz=(5000.0, 100.0))
    with pytest.raises(ValueError, match="n_modes"):
        PathRanges(n_modes=0)
    with pytest.raises(ValueError, match="shape"):
        StructuralPath([1000.0], [0.02], [[1.0]], [[1.0]], [2e4], [0.02])  # one input, two names
    with pytest.raises(ValueError, match="unknown"):
        StructuralPath.from_mapping({"freq_hz": [1.0], "modes": 3})


def test_internal_factor_gives_any_output_rate():
    assert internal_factor(25_600.0) == 4
    assert internal_factor(430.2 * 30.0) == 8  # the rig's inferred 12.906 kHz: 103.2 kHz internal
    assert internal_factor(200_000.0) == 1
    for fs in (5_000.0, 12_906.0, 44_100.0, 51_200.0):
        q = internal_factor(fs)
        assert q * fs >= MIN_INTERNAL_RATE_HZ and (q - 1) * fs < MIN_INTERNAL_RATE_HZ
    with pytest.raises(ValueError, match="fs_hz"):
        internal_factor(0.0)


# -- background -------------------------------------------------------------------------------
def test_broadband_level_set_and_measured_and_its_spectrum_is_the_paths():
    path = draw_path(np.random.default_rng(5), PathRanges(n_modes=5, freq_hz=(1000.0, 5000.0)), 2)
    fs, n = 12_906.0, 1 << 20
    x = broadband(path, fs, n, [2.0, 0.5], np.random.default_rng(9))
    rms = np.sqrt(np.mean(x**2, axis=1))
    np.testing.assert_allclose(rms, [2.0, 0.5], rtol=0.02)
    # shape: Welch PSD over the closed-form G(f) = sum_i |H_ci|^2 is flat (one constant per sensor)
    f, p = scipy.signal.welch(x, fs=fs, nperseg=4096)
    g = np.sum(np.abs(path_accelerance(path, f)) ** 2, axis=1)
    band = (f > 200) & (f < 0.4 * fs)
    ratio = p[:, band] / g[:, band]
    ratio /= np.median(ratio, axis=1, keepdims=True)
    assert np.percentile(np.abs(np.log(ratio)), 90) < 0.15  # Welch with ~500 averages: +-1.1 dB
    shape = broadband_shape(path, fs, 4096)
    assert shape.shape == (2, 2049) and shape[:, 0].max() == 0.0


def test_impact_broadband_has_the_shot_noise_kurtosis_and_the_level_set():
    from gearnet.physics.sensing.background import shot_noise_kurtosis

    path = draw_path(np.random.default_rng(7), PathRanges(n_modes=4, freq_hz=(1500.0, 5000.0)), 2)
    fs, n = 12_906.0, 1 << 21
    for rate in (50.0, 400.0):
        x = broadband(path, fs, n, [1.0, 3.0], np.random.default_rng(11), impact_rate_hz=rate)
        np.testing.assert_allclose(np.sqrt(np.mean(x**2, axis=1)), [1.0, 3.0], rtol=0.05)
        k = np.mean(x**4, axis=1) / np.mean(x**2, axis=1) ** 2
        want = shot_noise_kurtosis(path, fs, rate)
        assert np.all(want > 3.2)
        np.testing.assert_allclose(k, want, rtol=0.1)
    # many impacts: Gaussian
    g = broadband(path, fs, 1 << 18, [1.0, 1.0], np.random.default_rng(1), impact_rate_hz=fs)
    assert np.all(np.abs(np.mean(g**4, axis=1) / np.mean(g**2, axis=1) ** 2 - 3.0) < 0.1)


def test_shaft_lines_level_set_and_measured():
    fs, n = 12_906.0, 1 << 16
    t = np.arange(n) / fs
    theta = {"pinion": 2 * np.pi * 30.0 * t, "gear": 2 * np.pi * 12.0 * t}
    lines = [ShaftLine("pinion", 1, [0.3, 0.1]), ShaftLine("pinion", 2, [0.2, 0.0]),
             ShaftLine("gear", 1, [0.05, 0.4])]
    x = shaft_lines(lines, theta, 2, np.random.default_rng(0))
    freqs = [(30.0 if line.shaft == "pinion" else 12.0) * line.order for line in lines]
    basis = np.concatenate([np.stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)], 1)
                            for f in freqs], axis=1)  # all tones fitted together: no leakage
    coef = np.linalg.lstsq(basis, x.T, rcond=None)[0]  # [2 L, C]
    amp = np.hypot(coef[0::2], coef[1::2])
    np.testing.assert_allclose(amp / math.sqrt(2), [line.rms for line in lines], atol=1e-9)
    power, _ = spectral_power(x, fs)
    np.testing.assert_allclose(power, [sum(ln.rms[c] ** 2 for ln in lines) for c in range(2)], rtol=5e-3)


def test_spectral_power_shares_add_up_and_find_a_tone():
    fs = 10_000.0
    t = np.arange(1 << 15) / fs
    x = np.sqrt(2) * np.cos(2 * np.pi * 1000.0 * t) + np.random.default_rng(0).normal(0, 1, t.size)
    power, shares = spectral_power(x, fs, [(990.0, 1010.0), (0.0, fs / 2)])
    assert abs(power - 2.0) < 0.05
    assert abs(shares[1] - 1.0) < 1e-12
    assert 0.45 < shares[0] < 0.52  # the tone's half of the power, plus a sliver of the noise


def test_background_settings_check_their_values():
    with pytest.raises(ValueError, match="shaft"):
        ShaftLine("motor", 1, [0.1])
    with pytest.raises(ValueError, match="order"):
        ShaftLine("pinion", -1, [0.1])
    bg = BackgroundSettings(lines=[{"shaft": "gear", "order": 2, "rms": [0.1, 0.2]}], broadband_rms=[1.0, 2.0])
    bg.check_channels(2)
    with pytest.raises(ValueError, match="one per sensor"):
        bg.check_channels(3)
    with pytest.raises(ValueError, match="unknown"):
        BackgroundSettings(lines=[{"shaft": "gear", "order": 2, "level": 1}])

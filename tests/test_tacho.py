"""Tachometer pulses and the TSA they drive (gearnet.features.tacho): pulse detection against
hand-worked crossing times, the clear errors, equality with the stored-speed TSA at a constant
speed, and a synthetic signal whose speed changes from revolution to revolution (the pulses
recover it, a mean speed smears it)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gearnet.features.angle import resample_to_angle
from gearnet.features.gear_metrics import GearSettings, compute_gear_metrics
from gearnet.features.tacho import (
    check_pulses,
    pulse_angle_positions,
    pulse_tsa,
    pulses_from_signal,
    resample_at_positions,
    window_revolutions,
)

FS = 25600.0


def kept_share(x_angle: np.ndarray, samples_per_rev: int) -> float:
    """Share of variance kept by the synchronous average of an angle-domain signal."""
    rev = x_angle.reshape(-1, samples_per_rev)
    resid = rev - rev.mean(0)
    return float(1.0 - resid.var() / rev.var())


def test_pulses_from_signal_hand_worked_crossings():
    """A 20 Hz sine crosses 0 upward at t = k / 20 s exactly; linear interpolation between the
    samples around each crossing is exact to O(dt^3) there.  Noise riding on the threshold does
    not make extra pulses (hysteresis)."""
    t = np.arange(int(0.5 * FS)) / FS
    x = np.sin(2 * np.pi * 20.0 * (t - 0.013))
    p = pulses_from_signal(x, FS, threshold=0.0, hysteresis=0.2)
    np.testing.assert_allclose(p, 0.013 + np.arange(10) / 20.0, atol=1e-9)
    noisy = x + 0.02 * np.random.default_rng(0).standard_normal(x.size)  # chatters on each edge
    q = pulses_from_signal(noisy, FS, threshold=0.0, hysteresis=0.2)
    assert q.size == 10
    np.testing.assert_allclose(q, p, atol=5e-4)  # noise / slope: 0.02 / (2 pi 20) = 1.6e-4 s
    assert pulses_from_signal(noisy, FS, threshold=0.0, hysteresis=0.0).size > 10  # no hysteresis: chatter
    square = (np.mod(t, 0.05) < 0.01).astype(float)  # a 0/1 pulse train, default threshold 0.5
    np.testing.assert_allclose(pulses_from_signal(square, FS)[:3], [0.05, 0.10, 0.15], atol=1.0 / FS)


def test_check_pulses_errors_name_where():
    with pytest.raises(ValueError, match=r"rec\.csv window 3.*1 pulse\(s\).*at least 2"):
        check_pulses([0.01], where="rec.csv window 3")
    lost = np.array([0.0, 0.05, 0.10, 0.20, 0.25])  # the pulse at 0.15 s is missing
    with pytest.raises(ValueError, match=r"rec\.csv window 0.*ratio 2 > 1\.5.*lost or spurious"):
        check_pulses(lost, where="rec.csv window 0")
    spurious = np.array([0.0, 0.05, 0.07, 0.10, 0.15])
    with pytest.raises(ValueError, match="ratio"):
        check_pulses(spurious, where="w")
    ok = 0.05 * np.arange(5) * (1 + 0.01 * np.arange(5))  # a rig's speed change passes
    np.testing.assert_array_equal(check_pulses(ok, where="w"), ok)


def test_constant_speed_pulses_give_the_stored_speed_tsa():
    """Pulses of a constant speed locate the same angle samples as that speed: the gear metrics
    agree to rounding (same kernel, same positions)."""
    rng = np.random.default_rng(1)
    speed, n = 19.7, 2560 * 2
    x = rng.standard_normal((1, 1, n))
    phase0 = 0.37  # rev: the first sample is 0.37 of a revolution after a mark
    pulses = (np.arange(-1, 12) - phase0) / speed
    st = GearSettings(min_revolutions=2)
    a = compute_gear_metrics(x, FS, speed, st)
    b = compute_gear_metrics(x, FS, None, st, pulses=[pulses])
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12)
    assert window_revolutions(pulses, n, FS) == math.floor(n * speed / FS)
    pos = pulse_angle_positions(pulses, FS, 1, 2048, 3)
    np.testing.assert_allclose(pos, np.arange(3 * 2048) * FS / (2048 * speed), atol=1e-8)
    xt = torch.from_numpy(x)
    np.testing.assert_allclose(resample_at_positions(xt, torch.from_numpy(pos)[None]).numpy(),
                               resample_to_angle(xt, FS, speed, 2048, 3).numpy(), atol=1e-12)


def test_speed_changing_per_revolution_is_recovered_by_the_pulses():
    """Synthetic gear signal with a known angle: the speed steps by 1 % each revolution
    (20 Hz -> 21.7 Hz over 9 revolutions); tooth-mesh harmonics of a 19-tooth gear plus a local
    fault at one angle.  Resampled between the pulses the signal is periodic in angle (the TSA keeps
    > 99 % of its variance); at the mean speed of the window it smears (< 20 %)."""
    f_rev = 20.0 * 1.01 ** np.arange(12)
    edges = np.concatenate([[0.0], np.cumsum(1.0 / f_rev)]) - 0.3 / f_rev[0]  # pulse times
    n = int(edges[10] * FS)
    t = np.arange(n) / FS
    phi = 2 * np.pi * (np.interp(t, edges, np.arange(edges.size)))  # angle, linear per revolution
    x = np.cos(19 * phi) + 0.5 * np.cos(38 * phi + 0.3) + np.exp(-((np.mod(phi, 2 * np.pi) - 2.0) / 0.05) ** 2)
    st = GearSettings(min_revolutions=2)
    xt = torch.from_numpy(x[None, None])
    revs = window_revolutions(edges, n, FS)
    assert revs == 9
    tsa_p = pulse_tsa(xt, FS, [edges], 1, st.samples_per_rev, revs)
    pos = pulse_angle_positions(edges, FS, 1, st.samples_per_rev, revs)
    xa = resample_at_positions(xt, torch.from_numpy(pos)[None]).numpy().reshape(-1)
    assert kept_share(xa, st.samples_per_rev) > 0.99
    mean_hz = 10 / (edges[10] - edges[0])
    xs = resample_to_angle(xt, FS, mean_hz, st.samples_per_rev, revs).numpy().reshape(-1)
    assert kept_share(xs, st.samples_per_rev) < 0.2
    # the TSA of the pulses is the one-revolution signal itself
    grid = 2 * np.pi * np.arange(st.samples_per_rev) / st.samples_per_rev
    phi0 = 2 * np.pi * (0.3 / 1.0)  # the angle at the window's first sample
    truth = (np.cos(19 * (grid + phi0)) + 0.5 * np.cos(38 * (grid + phi0) + 0.3)
             + np.exp(-((np.mod(grid + phi0, 2 * np.pi) - 2.0) / 0.05) ** 2))
    np.testing.assert_allclose(tsa_p[0, 0].numpy(), truth, atol=2e-3)

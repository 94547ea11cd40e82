"""model.input for the signal models (gearnet.features.signal_inputs): raw, angle, residual."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gearnet.features.angle import resample_to_angle, synchronous_average
from gearnet.features.gear_metrics import GearSettings, tsa_reference
from gearnet.features.signal_inputs import (
    InputTransform,
    compute_inputs,
    input_length,
    regular_basis,
    tsa_residual,
    whole_revolutions,
)

FS, N = 25600.0, 2560


def _windows(b=3, c=2, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FS
    x = rng.normal(size=(b, c, N)) * 0.2
    x += np.sin(2 * np.pi * 19 * 19.7 * t) + 0.3 * np.sin(2 * np.pi * 19.7 * t)  # mesh and shaft orders
    return x


def test_residual_equals_the_fft_definition_of_the_gear_metrics():
    st = GearSettings(samples_per_rev=256, teeth=19, shaft_harmonics=2)
    t = np.random.default_rng(1).normal(size=(4, st.samples_per_rev))
    T = np.fft.rfft(t, axis=-1)
    keep = np.zeros(T.shape[-1], bool)
    keep[st.regular_orders()] = True
    keep[0] = True  # the mean goes too
    expected = np.fft.irfft(np.where(keep, 0, T), n=st.samples_per_rev, axis=-1)
    got = tsa_residual(torch.as_tensor(t), regular_basis(st)).numpy()
    np.testing.assert_allclose(got, expected, atol=1e-12)
    B = regular_basis(st).numpy()
    np.testing.assert_allclose(B.T @ B, np.eye(B.shape[1]), atol=1e-12)  # orthonormal


def test_angle_input_is_the_gear_metrics_resampling_and_residual_its_tsa_residual():
    st = GearSettings()
    x = _windows()
    hz = np.array([19.7, 20.1, 19.9])
    a = compute_inputs(x, "angle", fs_hz=FS, shaft_hz=hz, gear=st, n_revs=1)
    ref = resample_to_angle(torch.as_tensor(x), FS, torch.as_tensor(hz), st.samples_per_rev, 1)
    torch.testing.assert_close(a, ref, rtol=0, atol=0)
    # numpy reference TSA of one window (np.sinc interpolation) for the residual
    r = compute_inputs(x, "residual", fs_hz=FS, shaft_hz=hz, gear=st, n_revs=1)
    tsa = tsa_reference(x[1, 0], FS, 20.1, st, 1)
    T = np.fft.rfft(tsa)
    T[[0, *st.regular_orders()]] = 0
    np.testing.assert_allclose(r[1, 0].numpy(), np.fft.irfft(T, n=st.samples_per_rev), atol=1e-9)
    assert torch.equal(compute_inputs(x, "raw"), torch.as_tensor(x))


@pytest.mark.parametrize("kind", ["raw", "angle", "residual"])
def test_the_traceable_transform_equals_the_batch_path_at_one_speed(kind):
    st = GearSettings(samples_per_rev=1536)
    x = _windows(4, 1)
    batch = compute_inputs(x, kind, fs_hz=FS, shaft_hz=19.7, gear=st, n_revs=1)
    module = InputTransform(kind, N, fs_hz=FS, shaft_hz=19.7, gear=st, n_revs=1)
    torch.testing.assert_close(module(torch.as_tensor(x)), batch, rtol=0, atol=1e-12)
    assert module.length == input_length(kind, N, 1536, 1) == batch.shape[-1]
    traced = torch.jit.trace(module, (torch.as_tensor(x[:2]),), check_trace=False)
    torch.testing.assert_close(traced(torch.as_tensor(x)), batch, rtol=0, atol=1e-12)  # any batch size


def test_windows_without_enough_revolutions_and_bad_kinds_are_refused():
    assert whole_revolutions(N, FS, np.array([20.0, 19.6])) == 1
    assert whole_revolutions(N, FS, np.array([20.0])) == 2
    with pytest.raises(ValueError, match="model.input=angle"):
        compute_inputs(_windows(), "angle", fs_hz=FS, shaft_hz=19.0, n_revs=2)
    with pytest.raises(ValueError, match="model.input must be one of"):
        compute_inputs(_windows(), "spectrum")
    with pytest.raises(ValueError, match="samples_per_rev"):
        InputTransform("angle", N, fs_hz=FS, shaft_hz=40.0, gear=GearSettings(samples_per_rev=512), n_revs=1)


def test_synchronous_average_of_the_angle_input_is_the_tsa():
    st = GearSettings(samples_per_rev=1536)
    x = _windows(2, 1)
    a = compute_inputs(x, "angle", fs_hz=FS, shaft_hz=20.5, gear=st, n_revs=2)  # 2.05 revolutions held
    assert a.shape[-1] == 2 * 1536
    np.testing.assert_allclose(synchronous_average(a, 1536)[0, 0].numpy(), tsa_reference(x[0, 0], FS, 20.5, st, 2),
                               atol=1e-9)

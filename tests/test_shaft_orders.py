"""gearnet.features.shafts order ratios (features.set=orders): against synthetic signals whose
order amplitudes are known, per shaft of a two-stage train from one tachometer, and their
invariance to a gain and to the speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gearnet.features.feature_sets import compute_feature_set, feature_names
from gearnet.features.gear_metrics import GearSettings, compute_gear_metrics
from gearnet.features.shafts import (
    ORDER_FEATURES,
    ShaftSpec,
    compute_shaft_metrics,
    kind_columns,
    orders_from_tsa,
    shaft_metric_names,
)

FS = 20000.0
PPR = 10
Z_IN, Z_IDLER_IN, Z_IDLER_OUT, Z_OUT = 31, 96, 48, 80
R_IDLER = Z_IN / Z_IDLER_IN
R_OUT = R_IDLER * Z_IDLER_OUT / Z_OUT
SHAFTS = [ShaftSpec("input", 1.0, (Z_IN,), 1024), ShaftSpec("idler", R_IDLER, (Z_IDLER_OUT, Z_IDLER_IN), 4096),
          ShaftSpec("output", R_OUT, (Z_OUT,), 8192)]
BASE = GearSettings(teeth=19, samples_per_rev=2048, min_revolutions=2)
# known order amplitudes of the input shaft (orders 1-3, mesh harmonics 1-3 and their sidebands)
SHAFT_AMPS = (0.2, 0.05, 0.01)
MESH_AMPS = (1.0, 0.5, 0.25)
SIDEBAND_AMPS = ((0.1, 0.3), (0.02, 0.08), (0.05, 0.05))  # (lower, upper) about each harmonic


def input_shaft_signal(f_in: float, seconds: float = 1.0, gain: float = 1.0) -> np.ndarray:
    """Orders of the input shaft at the amplitudes above, at ``f_in`` Hz (each with its own phase)."""
    phi = f_in * np.arange(int(seconds * FS)) / FS
    x = np.zeros_like(phi)
    rng = np.random.default_rng(3)
    terms = [(k, a) for k, a in zip((1, 2, 3), SHAFT_AMPS, strict=True)]
    for h, (am, (lo, up)) in enumerate(zip(MESH_AMPS, SIDEBAND_AMPS, strict=True), start=1):
        terms += [(h * Z_IN, am), (h * Z_IN - 1, lo), (h * Z_IN + 1, up)]
    for k, a in terms:
        x += a * np.cos(2 * np.pi * k * phi + rng.uniform(0, 2 * np.pi))
    return gain * x


def expected_orders() -> np.ndarray:
    o = [math.log(a / MESH_AMPS[0]) for a in SHAFT_AMPS]
    sb = [math.log((lo + up) / am) for am, (lo, up) in zip(MESH_AMPS, SIDEBAND_AMPS, strict=True)]
    return np.array(o + sb)


def pulses(f_in: float, seconds: float = 1.0) -> np.ndarray:
    p = np.arange(int(f_in * seconds * PPR) + 1) / (PPR * f_in)
    return p[p < seconds]


def test_order_ratios_of_a_tsa_are_the_known_amplitude_ratios():
    L, z = 1024, Z_IN
    th = 2 * np.pi * np.arange(L) / L
    t = sum(a * np.cos(k * th) for k, a in zip((1, 2, 3), SHAFT_AMPS, strict=True))
    for h, (am, (lo, up)) in enumerate(zip(MESH_AMPS, SIDEBAND_AMPS, strict=True), start=1):
        t = t + am * np.cos(h * z * th) + lo * np.cos((h * z - 1) * th) + up * np.sin((h * z + 1) * th)
    f = orders_from_tsa(torch.from_numpy(t)[None], GearSettings(teeth=z, samples_per_rev=L))
    assert f.shape == (1, len(ORDER_FEATURES))
    np.testing.assert_allclose(f[0, :6].numpy(), expected_orders(), atol=1e-8)
    # the kurtosis-type columns are NA4 and FM4 of the gear metrics
    from gearnet.features.gear_metrics import GEAR_METRICS, metrics_from_tsa

    g = metrics_from_tsa(torch.from_numpy(t)[None], GearSettings(teeth=z, samples_per_rev=L))
    np.testing.assert_allclose(f[0, 6:].numpy(), g[0, [GEAR_METRICS.index("na4"), GEAR_METRICS.index("fm4")]].numpy())


@pytest.mark.parametrize("f_in", [20.0, 31.3])
def test_order_ratios_from_the_tachometer_are_the_known_ratios_at_any_speed_and_gain(f_in):
    st = GearSettings(teeth=Z_IN, samples_per_rev=1024, min_revolutions=2)
    x = np.stack([input_shaft_signal(f_in), input_shaft_signal(f_in, gain=37.0)])[:, None, :]
    f = compute_gear_metrics(x, FS, None, st, pulses=[pulses(f_in)] * 2, pulses_per_rev=PPR,
                             from_tsa=orders_from_tsa, n_columns=len(ORDER_FEATURES))
    assert f.shape == (2, 1, len(ORDER_FEATURES))
    np.testing.assert_allclose(f[0, 0, :6], expected_orders(), atol=2e-3)
    np.testing.assert_allclose(f[1], f[0], rtol=1e-9, atol=1e-9)  # a gain cancels in every column
    # the same through features.set=orders (one shaft) and its names
    g = compute_feature_set(x, "orders", gear=st, fs_hz=FS, pulses=[pulses(f_in)] * 2, pulses_per_rev=PPR)
    np.testing.assert_allclose(g, f)
    assert feature_names("orders", st) == ORDER_FEATURES


def test_order_ratios_per_shaft_of_a_gear_train():
    f_in = 25.0
    x = input_shaft_signal(f_in, seconds=1.3)[None, None, :]
    p = pulses(f_in, 1.3)
    out = compute_shaft_metrics(x, FS, SHAFTS, BASE, pulses=[p], pulses_per_rev=PPR, kind="orders")
    names = shaft_metric_names(SHAFTS, "orders")
    assert out.shape == (1, 1, len(names)) == (1, 1, 3 * len(ORDER_FEATURES))
    assert names[:2] == ["input:o1", "input:o2"] and names[-1] == "output:fm4"
    np.testing.assert_allclose(out[0, 0, :6], expected_orders(), atol=2e-3)
    assert np.isfinite(out).all()
    by_speed = compute_shaft_metrics(x, FS, SHAFTS, BASE, shaft_hz=f_in, kind="orders")
    np.testing.assert_allclose(by_speed, out, rtol=1e-6, atol=1e-6)
    gear = GearSettings(teeth=19, samples_per_rev=2048, min_revolutions=2, shafts=tuple(SHAFTS))
    assert feature_names("orders", gear) == tuple(names)
    np.testing.assert_allclose(compute_feature_set(x, "orders", gear=gear, fs_hz=FS, pulses=[p], pulses_per_rev=PPR),
                               out)


def test_constant_window_and_missing_orders_are_finite():
    st = GearSettings(teeth=8, samples_per_rev=32)  # 2 x 8 + 1 = 17 > 16: sb2, sb3 above Nyquist -> 0
    zero = orders_from_tsa(torch.zeros(1, 32, dtype=torch.float64), st)
    np.testing.assert_array_equal(zero.numpy(), 0.0)
    mesh_only = torch.cos(8 * 2 * math.pi * torch.arange(32, dtype=torch.float64) / 32)[None]
    f = orders_from_tsa(mesh_only, st)
    assert torch.isfinite(f).all() and (f[0, :4] < -15).all() and (f[0, 4:6] == 0).all()


def test_unknown_kind_is_named():
    with pytest.raises(ValueError, match="kind must be one of"):
        kind_columns("spectra")

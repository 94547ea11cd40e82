"""gearnet.features.shafts: a TSA and gear metrics per shaft of a two-stage train from one
tachometer on the input shaft."""

from __future__ import annotations

import numpy as np
import pytest

from gearnet.features.gear_metrics import GearSettings, compute_gear_metrics, gear_metrics_reference
from gearnet.features.shafts import (
    ShaftSpec,
    compute_shaft_metrics,
    shaft_metric_names,
    shaft_pulses,
)

FS = 20000.0
F_IN = 25.0  # input shaft [Hz]
Z_IN, Z_IDLER_IN, Z_IDLER_OUT, Z_OUT = 31, 96, 48, 80  # 31/96 is not a whole ratio: the TSAs separate
R_IDLER = Z_IN / Z_IDLER_IN
R_OUT = R_IDLER * Z_IDLER_OUT / Z_OUT
PPR = 10
SHAFTS = [ShaftSpec("input", 1.0, (Z_IN,), 1024), ShaftSpec("idler", R_IDLER, (Z_IDLER_OUT, Z_IDLER_IN), 4096),
          ShaftSpec("output", R_OUT, (Z_OUT,), 8192)]
BASE = GearSettings(teeth=19, samples_per_rev=2048, min_revolutions=2)


def two_stage(fault: float, seconds: float = 1.3, seed: int = 1) -> np.ndarray:
    """Both meshes at unit amplitude and white noise; ``fault`` raises the idler 48T's mesh by
    ``2 fault`` at one tooth (a Gaussian bump of half a tooth pitch, once per idler revolution)."""
    t = np.arange(int(seconds * FS)) / FS
    phi_in = F_IN * t
    phi_idler = R_IDLER * phi_in
    bump = np.exp(-0.5 * ((np.mod(phi_idler, 1.0) - 0.3) / (0.5 / Z_IDLER_OUT)) ** 2)
    mesh1 = np.sin(2 * np.pi * Z_IN * phi_in)
    mesh2 = (1.0 + 2.0 * fault * bump) * np.sin(2 * np.pi * Z_IDLER_OUT * phi_idler)
    return mesh1 + mesh2 + 0.05 * np.random.default_rng(seed).standard_normal(t.size)


def input_pulses(seconds: float = 1.3) -> np.ndarray:
    p = np.arange(int(F_IN * seconds * PPR) + 1) / (PPR * F_IN)
    return p[p < seconds]


def test_shaft_marks_are_every_mth_pulse_for_a_whole_ratio_and_exact_at_constant_speed():
    p = input_pulses()
    np.testing.assert_allclose(shaft_pulses(p, PPR, 1 / 3), p[::3], rtol=0, atol=1e-15)
    # a ratio that is no whole fraction: marks at j / (PPR ratio F_IN), exact at a constant speed
    marks = shaft_pulses(p, PPR, R_IDLER)
    np.testing.assert_allclose(marks, np.arange(marks.size) / (PPR * R_IDLER * F_IN), rtol=0, atol=1e-12)
    assert marks[-1] <= p[-1] < marks[-1] + 1 / (PPR * R_IDLER * F_IN)
    np.testing.assert_array_equal(shaft_pulses(p, PPR, 1.0), p)


def test_pulse_tsa_of_each_shaft_equals_the_stored_speed_tsa_at_a_constant_speed():
    x = two_stage(0.0)[None, None, :]
    by_pulses = compute_shaft_metrics(x, FS, SHAFTS, BASE, pulses=[input_pulses()], pulses_per_rev=PPR)
    by_speed = compute_shaft_metrics(x, FS, SHAFTS, BASE, shaft_hz=F_IN)
    np.testing.assert_allclose(by_pulses, by_speed, rtol=1e-8)
    # each block is compute_gear_metrics at the shaft's own speed, gears and grid
    idler = compute_gear_metrics(x, FS, F_IN * R_IDLER, GearSettings(teeth=48, other_teeth=(96,), samples_per_rev=4096,
                                                                      min_revolutions=2))
    np.testing.assert_allclose(by_speed[..., 8:16], idler, rtol=1e-12)
    assert shaft_metric_names(SHAFTS)[8:10] == ["idler:fm0", "idler:fm4"]


def test_other_gears_on_the_shaft_count_as_regular_meshing():
    """A TSA holding only an 80T gear's mesh tone (order 80, no multiple of 48): with the 80T named
    on the shaft the residual is empty (NA4 = 0 by the degenerate-window rule); without it the
    residual is the tone, whose kurtosis is 1.5 (a sinusoid's)."""
    L, fs, hz = 4096, 40960.0, 10.0
    t = np.arange(int(3 * fs / hz)) / fs
    x = np.sin(2 * np.pi * 80 * hz * t)
    alone = GearSettings(teeth=48, samples_per_rev=L, min_revolutions=2)
    both = GearSettings(teeth=48, other_teeth=(80,), samples_per_rev=L, min_revolutions=2)
    na4 = 2
    assert gear_metrics_reference(x, fs, hz, both)[na4] == 0.0
    assert gear_metrics_reference(x, fs, hz, alone)[na4] == pytest.approx(1.5, rel=1e-6)
    np.testing.assert_allclose(compute_gear_metrics(x[None, None], fs, hz, both)[0, 0],
                               gear_metrics_reference(x, fs, hz, both), rtol=1e-9, atol=1e-12)
    assert both.mesh_orders()[:4] == [48, 80, 96, 144]
    assert GearSettings.from_mapping(both.to_dict()) == both


def test_a_fault_on_the_idler_gear_moves_the_idler_metrics_not_the_input_shafts():
    x = np.stack([two_stage(0.0), two_stage(1.0)])[:, None, :]
    m = compute_shaft_metrics(x, FS, SHAFTS, BASE, pulses=[input_pulses()] * 2, pulses_per_rev=PPR)
    names = shaft_metric_names(SHAFTS)
    na4 = {s.name: m[:, 0, names.index(f"{s.name}:na4")] for s in SHAFTS}
    healthy, faulty = {k: v[0] for k, v in na4.items()}, {k: v[1] for k, v in na4.items()}
    assert 2.5 < healthy["idler"] < 3.5 and 2.5 < healthy["input"] < 3.5  # a noise residual: ~3
    assert faulty["idler"] > 10 * healthy["idler"]
    assert faulty["input"] < 1.2 * healthy["input"]  # the input TSA averages the idler's tooth away
    # the output gear meshes with the faulty tooth, so its TSA sees part of it, not all
    assert faulty["idler"] / healthy["idler"] > 2 * faulty["output"] / healthy["output"]


def test_bad_shafts_are_named():
    with pytest.raises(ValueError, match=r"shafts\[idler\]\.ratio must be a number > 0"):
        ShaftSpec("idler", 0.0, (48,))
    with pytest.raises(ValueError, match="a shaft name must be a plain word"):
        ShaftSpec("idler shaft", 1.0, (48,))
    with pytest.raises(ValueError, match=r"shafts\[idler\].*samples_per_rev must be even and >= 4 x the most teeth"):
        compute_shaft_metrics(np.zeros((1, 1, 4000)), FS, [ShaftSpec("idler", R_IDLER, (48, 96), 256)], BASE,
                              shaft_hz=F_IN)
    with pytest.raises(ValueError, match="shaft names must differ"):
        compute_shaft_metrics(np.zeros((1, 1, 4000)), FS, [SHAFTS[0], SHAFTS[0]], BASE, shaft_hz=F_IN)
    with pytest.raises(ValueError, match=r"shaft 'output' .*whole revolutions"):
        compute_shaft_metrics(np.zeros((1, 1, 4000)), FS, [SHAFTS[2]], BASE, shaft_hz=F_IN)


def input_fault(fault: float, seconds: float = 1.3, seed: int = 2) -> np.ndarray:
    """As :func:`two_stage` without the idler's fault, with one of the input 31T's teeth raising
    its mesh by ``2 fault`` (once per input revolution)."""
    t = np.arange(int(seconds * FS)) / FS
    phi_in = F_IN * t
    bump = np.exp(-0.5 * ((np.mod(phi_in, 1.0) - 0.6) / (0.5 / Z_IN)) ** 2)
    mesh1 = (1.0 + 2.0 * fault * bump) * np.sin(2 * np.pi * Z_IN * phi_in)
    mesh2 = np.sin(2 * np.pi * Z_IDLER_OUT * R_IDLER * phi_in)
    return mesh1 + mesh2 + 0.05 * np.random.default_rng(seed).standard_normal(t.size)


def test_the_gear_set_with_shafts_moves_only_the_faulty_pinions_shaft():
    """``features.gear.shafts`` (mappings, as in a config) through the feature set: a chipped
    input pinion raises the input shaft's NA4 and FM4, not the idler's or the output's."""
    from gearnet.features.feature_sets import compute_feature_set, feature_names

    gear = GearSettings.from_mapping({"min_revolutions": 2, "shafts": [
        {"name": s.name, "ratio": s.ratio, "teeth": list(s.teeth), "samples_per_rev": s.samples_per_rev}
        for s in SHAFTS]})
    assert gear.shafts == tuple(SHAFTS) and GearSettings.from_mapping(gear.to_dict()) == gear
    names = list(feature_names("all", gear))
    assert names[13:] == shaft_metric_names(SHAFTS) and names[13 + 2] == "input:na4" and len(names) == 13 + 24
    x = np.stack([input_fault(0.0), input_fault(1.0)])[:, None, :]
    m = compute_feature_set(x, "all", None, gear, fs_hz=FS, pulses=[input_pulses()] * 2, pulses_per_rev=PPR)
    ratio = {n: m[1, 0, names.index(n)] / m[0, 0, names.index(n)] for n in names[13:] if n.endswith(("na4", "fm4"))}
    assert ratio["input:na4"] > 8 and ratio["input:fm4"] > 5  # a development run: 11.5x and 9.9x
    # the other shafts average the input tooth away: the idler over 10 of its revolutions, the
    # output over 6, less completely (a development run: idler 1.0x, output NA4 1.28x)
    for n, top in (("idler:na4", 1.25), ("idler:fm4", 1.25), ("output:na4", 1.5), ("output:fm4", 1.5)):
        assert 0.8 < ratio[n] < top, (n, ratio[n])
    with pytest.raises(ValueError, match=r"features\.gear\.shafts: a shaft has keys name, ratio, teeth"):
        GearSettings.from_mapping({"shafts": [{"name": "input", "teeth": [32]}]})
    with pytest.raises(ValueError, match="shaft names must differ"):
        GearSettings(shafts=(SHAFTS[0], SHAFTS[0]))

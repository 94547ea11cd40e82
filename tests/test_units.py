"""Physical gears as a unit of the dataset: a class holds ``data.units_per_class`` gear sets, each
with its own ISO 1328 deviations, over several runs; the store records ``unit_id``; two units
differ in their healthy TSA, two runs of one unit do not."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gearnet.features.tacho import pulse_tsa, shaft_angle
from gearnet.physics.dataset.generator import GeneratorConfig, build_plan, generate
from gearnet.store import SignalStore

DATA = {
    "kind": "simulated", "classes": {"healthy": {}, "chipped": {}}, "segments_per_class": 8,
    "segment_s": 0.05, "run_s": 0.05, "fs_hz": 25600, "oversample": 4, "speed_rpm": 1200.0,
    "load_nm": 11.0, "speed_jitter": 0.02, "load_jitter": 0.1, "iso_grade": 6, "units_per_class": 4,
    "noise_snr_db": None, "settle_time_constants": 3.0, "n_jobs": 1, "batch_runs": 64,
}
PHYS = {"name": "light", "stiffness_points_per_rev": 7600, "gear": {}, "mesh": "contact"}


def make(data=None, seed=5):
    return GeneratorConfig.from_config({**DATA, **(data or {})}, PHYS, seed)


def test_a_store_holds_units_per_class_distinct_units(tmp_path):
    path = tmp_path / "u.h5"
    generate(make(), path, progress=False)
    s = SignalStore(path)
    units, labels, runs = s.meta("unit_id"), s.labels, s.run_ids
    for c in (0, 1):
        assert np.unique(units[labels == c]).size == 4  # data.units_per_class = 4
    assert np.intersect1d(units[labels == 0], units[labels == 1]).size == 0  # one set, one class
    for r in np.unique(runs):  # a run is on one gear set
        assert np.unique(units[runs == r]).size == 1
    plan = build_plan(make())
    for u in np.unique(units):  # the runout belongs to the gear: one amplitude per unit
        ecc = {(p.ecc[0], p.ecc[2]) for p in plan if p.unit_id == u}
        assert len(ecc) == 1
    assert len({(p.ecc[0], p.ecc[2]) for p in plan}) == 8
    assert len({p.gear_offset for p in plan}) > 4  # the tooth alignment differs run to run


def test_units_are_independent_of_the_run_count():
    a, b = make().unit_deviations(1, 2), make({"segments_per_class": 16}).unit_deviations(1, 2)
    np.testing.assert_array_equal(a.pinion.pitch_m, b.pinion.pitch_m)
    np.testing.assert_array_equal(a.gear.slope_m, b.gear.slope_m)
    assert not np.array_equal(a.pinion.pitch_m, make().unit_deviations(1, 3).pinion.pitch_m)


def _sideband_tsa(store: SignalStore, rows, revs: int, spr: int = 1024) -> np.ndarray:
    """Noise-free TSA by the tachometer, from the pinion's angle 0 (its pulse), keeping the
    orders 20-199 that are not mesh harmonics (the sidebands that tooth-to-tooth deviations
    make; the mesh harmonics are common to every healthy gear)."""
    x = torch.from_numpy(store.read(rows).astype(np.float64))
    pulses = store.ragged("tacho_s", list(rows))
    tsa = pulse_tsa(x, store.fs_hz, pulses, 1, spr, revs)[:, 0].numpy()
    out = []
    n = np.arange(spr // 2 + 1)
    keep = (n >= 20) & (n < 200) & (n % 19 != 0)
    for k, p in enumerate(pulses):
        phi0 = shaft_angle(np.asarray(p), 2 * math.pi, np.array([0.0]))[0]  # first sample's angle
        spec = np.fft.rfft(tsa[k]) * np.exp(-1j * n * phi0)
        out.append(np.fft.irfft(np.where(keep, spec, 0.0), spr))
    return np.array(out)


def test_two_units_differ_in_their_healthy_tsa_two_runs_of_one_unit_do_not(tmp_path):
    """Healthy, 2 units x 3 runs at the default load (69.6 N m, half the design load), each run
    its own speed (+-2 %), load (+-10 %), start angle and gear tooth alignment, 48 pinion
    revolutions (19 x 48 meshes: every pinion tooth meets every gear tooth once, so the gear
    averages out of the pinion's TSA).  The TSAs' tooth-to-tooth part correlates >= 0.6 between
    runs of one unit and within +-0.3 between units.  Measured (seed 5): 0.71-0.99 within a unit,
    at most 0.15 between.  Before issue 29 (11 N m, every profile deviation per tooth) the
    within-unit figure was 0.88-0.98.  The cause of the drop is the load: +-10 % of the load
    moves each tooth's deflection by 10 % of it, 0.06 µm at 11 N m but 0.4 µm at 69.6 N m,
    against a fixed pattern of manufacturing deviations of the same order (development runs of
    this test: 0.23-0.98 at 69.6 N m and 0.88-1.00 at 11 N m with the whole profile tolerance
    drawn per tooth, on other gear draws).  Runs of one gear compare best at one load."""
    dur = 49.5 / 20.0
    path = tmp_path / "t.h5"
    generate(make({"classes": {"healthy": {}}, "segments_per_class": 6, "segment_s": dur,
                   "run_s": dur, "units_per_class": 2, "load_nm": 69.6}), path, progress=False)
    s = SignalStore(path)
    units = s.meta("unit_id")
    r = np.corrcoef(_sideband_tsa(s, np.arange(6), 48))
    same = units[:, None] == units[None, :]
    off = ~np.eye(6, dtype=bool)
    assert r[same & off].min() >= 0.6
    assert np.abs(r[~same]).max() <= 0.3
    assert np.unique(s.meta("speed_rpm")).size == 6  # the runs did differ


@pytest.mark.parametrize(("data", "match"), [
    ({"units_per_class": 9}, r"data.units_per_class = 9: a class has only 8 run\(s\).*expected units_per_class <= 8"),
    ({"units_per_class": 1, "protocol": "unit"}, r"data.units_per_class = 1 with data.protocol=unit"),
    ({"units_per_class": 2.5}, r"data.units_per_class = 2.5: expected an integer >= 1"),
])
def test_bad_units(data, match):
    with pytest.raises(ValueError, match=match):
        make(data)
    make({"units_per_class": 5})  # 5 units of 8 runs: blocks of 1-2 runs

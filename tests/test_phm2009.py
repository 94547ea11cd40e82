"""gearnet.io.phm2009: the PHM 2009 gearbox files as published, into a signal store; on small
files written in the published layout, and on the real folder where it exists."""

from __future__ import annotations

import pathlib
import zipfile

import numpy as np
import pytest

from gearnet.io.phm2009 import (
    CASES,
    FS_HZ,
    PULSES_PER_REV,
    PHM2009Settings,
    ensure_store,
    list_recordings,
    parse_name,
    window_samples,
)
from gearnet.store import SignalStore

REAL = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "phm2009-gearbox"


def published_text(n: int, speed_hz: float, seed: int) -> str:
    """``n`` rows of input, output accelerometer (V) and a 10-per-revolution tachometer (V)."""
    t = np.arange(n) / FS_HZ
    rng = np.random.default_rng(seed)
    tacho = np.where(np.mod(t * speed_hz * PULSES_PER_REV, 1.0) < 0.3, 4.9, 0.0)
    rows = np.stack([0.02 * rng.standard_normal(n), 0.01 * rng.standard_normal(n), tacho], axis=1)
    return "".join("".join(f"{v:16.7e}" for v in r) + "\r\n" for r in rows)


def write_case(folder: pathlib.Path, case: str, speed: int, load: str, n: int, seed: int) -> pathlib.Path:
    name = f"{case}_{speed}hz_{load}_1"
    path = folder / f"{name}.zip"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(f"{name}.txt", published_text(n, speed, seed))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> pathlib.Path:
    root = tmp_path_factory.mktemp("phm")
    n = 2 * window_samples(1, 30.0) + 100  # two one-revolution windows at 30 Hz
    for i, case in enumerate(("spur 1", "spur 2", "helical 1")):
        for speed in (30, 40):
            write_case(root, case, speed, "High" if i % 2 else "Low", n, seed=10 * i + speed)
    (root / "notes.txt").write_text("not a recording")
    return root


def test_names_say_case_class_speed_load_and_acquisition():
    r = parse_name("spur 4_50hz_High_2.zip")
    assert (r.case, r.label, r.speed_hz, r.load, r.acquisition) == ("spur 4", "eccentric_broken_bearing", 50.0,
                                                                   "High", 2)
    assert CASES["helical 2"].condition == "24T chipped"
    with pytest.raises(ValueError, match="not a PHM 2009 file name"):
        parse_name("spur 1-30hz.zip")
    with pytest.raises(ValueError, match=r"case 'spur 7' is not in the published table"):
        parse_name("spur 7_30hz_Low_1.zip")


def test_window_length_in_input_revolutions():
    # 10 revolutions at 30 Hz: 10 x 66 666.7 / 30 = 22 222.2 -> 22 223 samples
    assert window_samples(10, 30.0) == 22223
    assert window_samples(1, 50.0) == 1334


def test_settings_are_checked_once():
    with pytest.raises(ValueError, match=r"data\.root is required"):
        PHM2009Settings.from_mapping({"root": None})
    with pytest.raises(ValueError, match=r"data\.gearbox='worm': expected one of \['helical', 'spur'\]"):
        PHM2009Settings(root=".", gearbox="worm")
    with pytest.raises(ValueError, match=r"data\.window_revolutions=0\.5: expected a number >= 1"):
        PHM2009Settings(root=".", window_revolutions=0.5)
    s = PHM2009Settings.from_mapping({"root": "x", "speeds_hz": [30, 40], "kind": "phm2009"})
    assert s.speeds_hz == (30.0, 40.0) and s.gearbox == "spur"


def test_list_keeps_the_gearbox_and_speeds(folder):
    spur = list_recordings(folder, "spur")
    assert [r.path.name for r in spur] == ["spur 1_30hz_Low_1.zip", "spur 1_40hz_Low_1.zip",
                                           "spur 2_30hz_High_1.zip", "spur 2_40hz_High_1.zip"]
    assert [r.path.name for r in list_recordings(folder, "spur", [40.0])] == ["spur 1_40hz_Low_1.zip",
                                                                              "spur 2_40hz_High_1.zip"]
    with pytest.raises(FileNotFoundError, match="holds no PHM 2009 helical file at"):
        list_recordings(folder, "helical", [50.0])


def test_store_of_the_published_layout(folder, tmp_path):
    settings = PHM2009Settings(root=str(folder), window_revolutions=1, cache_dir=str(tmp_path))
    path = ensure_store(settings)
    with SignalStore(path) as st:
        assert st.channel_names == ["input", "output"] and st.fs_hz == pytest.approx(FS_HZ)
        assert st.class_names == ["healthy", "chipped_eccentric", "eccentric", "eccentric_broken_bearing"]
        assert st.segment_samples == window_samples(1, 30.0)
        assert len(st) == 4 * 2  # 4 spur files, 2 windows each
        src = list(st.meta("source"))
        assert sorted(set(src)) == [r.path.name for r in list_recordings(folder, "spur")]
        np.testing.assert_array_equal(st.meta("speed_rpm"), [60.0 * parse_name(s).speed_hz for s in src])
        labels = [st.class_names[i] for i in st.labels]
        assert labels == [parse_name(s).label for s in src]
        runs = st.run_ids
        assert all(len({s for s, r in zip(src, runs, strict=True) if r == run}) == 1 for run in set(runs))
        assert len(set(runs)) == 4  # one run per file: no file on both sides of a split
        assert st.attrs["tacho_pulses_per_rev"] == PULSES_PER_REV
        pulses = st.ragged("tacho_s", np.arange(len(st)))
        speed = np.array([parse_name(s).speed_hz for s in src])
        for p, hz in zip(pulses, speed, strict=True):  # pulses every 1 / (10 f) s, to a sample
            np.testing.assert_allclose(np.diff(p), 1.0 / (PULSES_PER_REV * hz), atol=1.5 / FS_HZ)
        np.testing.assert_allclose(st.read(0)[0].std(), 0.02, rtol=0.1)  # the input column, in volts
    assert ensure_store(settings) == path  # found again, not rebuilt
    with pytest.raises(ValueError, match="holds a store built from other settings"):
        ensure_store(PHM2009Settings(root=str(folder), window_revolutions=2, path=str(path)))


@pytest.mark.skipif(not REAL.is_dir(), reason="the PHM 2009 folder is not beside the checkout")
def test_the_real_folder(tmp_path):
    files = list_recordings(REAL, "spur")
    assert len(files) == 24 and {r.speed_hz for r in files} == {30.0, 40.0, 50.0}
    path = ensure_store(PHM2009Settings(root=str(REAL), cache_dir=str(tmp_path)))
    with SignalStore(path) as st:
        assert st.segment_samples == 22223 and len(st) == 24 * 11  # 266 656 samples: 11 windows a file
        assert sorted(np.bincount(st.labels).tolist()) == [66, 66, 66, 66]


def test_column_names_are_for_files_without_a_header(tmp_path):
    from gearnet.io.importer import load_signals

    named = tmp_path / "named.csv"
    named.write_text("a,b\n1,2\n3,4\n")
    with pytest.raises(ValueError, match=r"named\.csv: the file names its columns \['a', 'b'\]"):
        load_signals(named, fs_hz=1.0, column_names=["x", "y"])
    bare = tmp_path / "bare.txt"
    bare.write_text("1 2\n3 4\n")
    with pytest.raises(ValueError, match=r"bare\.txt: 2 columns, but column_names gives 3 names"):
        load_signals(bare, fs_hz=1.0, column_names=["x", "y", "z"])
    signals, names, _ = load_signals(bare, fs_hz=1.0, column_names=["x", "y"], channels=["y"])
    assert names == ["y"] and signals[:, 0].tolist() == [2.0, 4.0]


def test_leave_speeds_out_through_the_store_keeps_every_file_on_one_side(folder, tmp_path):
    from gearnet.training.data import prepare_data, segment_conditions
    from gearnet.training.prepare import PrepareSettings

    data = {"kind": "phm2009", "root": str(folder), "window_revolutions": 1, "cache_dir": str(tmp_path),
            "protocol": "leave_speeds_out", "val_fraction": 0.0}
    with SignalStore(ensure_store(PHM2009Settings.from_mapping(data))) as st:
        cond = segment_conditions(st)
        names = [parse_name(s) for s in st.meta("source")]
        np.testing.assert_array_equal(cond["speed_hz"], [r.speed_hz for r in names])
        assert cond["load"].tolist() == [r.load for r in names] and set(cond["acquisition"]) == {1}
        sources = np.asarray(st.meta("source"))
    for seed, held in ((0, 30.0), (1, 40.0)):
        cfg = {"data": data, "features": {"set": "paper", "k": 1, "cache": False},
               "task": {"name": "detection", "healthy_class": "healthy"}, "seed": seed}
        prep = prepare_data(PrepareSettings.from_mapping(cfg))
        train, test = set(sources[prep.split.train]), set(sources[prep.split.test])
        assert not train & test and len(train | test) == 4
        assert {parse_name(s).speed_hz for s in test} == {held}
        assert prep.split_record["conditions"]["test"]["speed_hz"] == [held]


def test_cases_pick_the_classes(folder, tmp_path):
    path = ensure_store(PHM2009Settings.from_mapping({"root": str(folder), "window_revolutions": 1,
                                                      "cache_dir": str(tmp_path), "cases": ["spur 1", "spur 2"]}))
    with SignalStore(path) as st:
        assert st.class_names == ["healthy", "chipped_eccentric"] and len(st) == 8
    with pytest.raises(ValueError, match=r"data\.cases=\['spur 2', 'helical 1'\]: expected two or more distinct "
                                         r"cases of the spur gearbox"):
        PHM2009Settings(root=".", cases=("spur 2", "helical 1"))

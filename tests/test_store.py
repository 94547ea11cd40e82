"""Signal store: round trip, atomic writes, multi-process reads, bad input."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch

from gearnet.store import SignalStore, SignalStoreWriter


def _write(path, n_runs=3, per_run=4, channels=2, samples=16, seed=0):
    rng = np.random.default_rng(seed)
    written = []
    with SignalStoreWriter(
        path, fs_hz=1000.0, class_names=["healthy", "broken"], channel_names=["a1", "a2"][:channels],
        segment_samples=samples, attrs={"seed": seed, "config_yaml": "x: 1\n"},
    ) as w:
        for run in range(n_runs):
            x = rng.standard_normal((per_run, channels, samples)).astype(np.float32)
            w.append(x, label=run % 2, fault=["healthy", "broken"][run % 2],
                     severity={"depth_m": 1e-3 * run}, run_id=run, speed_rpm=1200.0, load_nm=11.0)
            written.append(x)
    return np.concatenate(written)


def test_round_trip(tmp_path):
    path = tmp_path / "s.h5"
    x = _write(path)
    s = SignalStore(path)
    assert len(s) == 12 and s.fs_hz == 1000.0 and s.class_names == ["healthy", "broken"]
    np.testing.assert_array_equal(s.read(slice(None)), x)
    np.testing.assert_array_equal(s.read(5), x[5])
    np.testing.assert_array_equal(s.read([7, 2, 2, 11]), x[[7, 2, 2, 11]])
    np.testing.assert_array_equal(s.labels, np.repeat([0, 1, 0], 4))
    np.testing.assert_array_equal(s.run_ids, np.repeat([0, 1, 2], 4))
    assert json.loads(s.meta("severity")[4]) == {"depth_m": 1e-3}
    assert s.meta("fault")[4] == "broken"
    np.testing.assert_array_equal(s.meta("start_sample")[:4], [0, 16, 32, 48])
    assert s.attrs["seed"] == 0 and s.attrs["config_yaml"] == "x: 1\n"


def test_refuses_overwrite_and_keeps_existing(tmp_path):
    path = tmp_path / "s.h5"
    x = _write(path)
    with pytest.raises(FileExistsError, match="already exists"):
        _write(path, seed=1)
    np.testing.assert_array_equal(SignalStore(path).read(slice(None)), x)


def test_failed_write_leaves_no_file_and_old_file_intact(tmp_path):
    path = tmp_path / "s.h5"
    x = _write(path)
    with pytest.raises(KeyboardInterrupt):
        with SignalStoreWriter(path, fs_hz=1.0, class_names=["a"], channel_names=["c"],
                               segment_samples=4, overwrite=True) as w:
            w.append(np.zeros((2, 1, 4)), label=0, fault="a", run_id=0)
            raise KeyboardInterrupt
    np.testing.assert_array_equal(SignalStore(path).read(slice(None)), x)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.h5"]


def test_bad_shape_and_label(tmp_path):
    with SignalStoreWriter(tmp_path / "b.h5", fs_hz=1.0, class_names=["a"], channel_names=["c"],
                           segment_samples=4) as w:
        with pytest.raises(ValueError, match=r"shape \[n, 1, 4\]"):
            w.append(np.zeros((2, 1, 5)), label=0, fault="a", run_id=0)
        with pytest.raises(ValueError, match="label must be in"):
            w.append(np.zeros((2, 1, 4)), label=3, fault="a", run_id=0)


def test_missing_and_foreign_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        SignalStore(tmp_path / "nope.h5")
    import h5py

    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(ValueError, match="not a gearnet signal store"):
        SignalStore(tmp_path / "other.h5")


class _Segments(torch.utils.data.Dataset):
    def __init__(self, store):
        self.store = store

    def __len__(self):
        return len(self.store)

    def __getitem__(self, i):
        return torch.from_numpy(self.store.read(i))


def test_pickles_and_works_with_worker_processes(tmp_path):
    path = tmp_path / "s.h5"
    x = _write(path)
    s = SignalStore(path)
    s.read(0)  # open the handle in this process first
    s2 = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(s2.read(3), x[3])
    loader = torch.utils.data.DataLoader(_Segments(s), batch_size=5, num_workers=2)
    got = torch.cat(list(loader)).numpy()
    np.testing.assert_array_equal(got, x)


def test_ragged_tachometer_columns_round_trip_and_are_hashed(tmp_path):
    """Optional ragged columns (tachometer pulse times of any count per segment): read back as
    written, covered by the content hash, and required on every append once declared."""
    import h5py

    from gearnet.store import StoreError

    path = tmp_path / "t.h5"
    rows = [np.array([-0.01, 0.04, 0.09]), np.array([0.03]), np.array([-0.02, 0.03, 0.08, 0.13])]
    with SignalStoreWriter(path, fs_hz=1000.0, class_names=["healthy"], channel_names=["a1"], segment_samples=8,
                           ragged_fields=("tacho_s",)) as w:
        w.append(np.zeros((2, 1, 8)), label=0, fault="healthy", run_id=0, tacho_s=rows[:2])
        w.append(np.zeros((1, 1, 8)), label=0, fault="healthy", run_id=1, tacho_s=rows[2:])
        with pytest.raises(ValueError, match="ragged fields"):
            w.append(np.zeros((1, 1, 8)), label=0, fault="healthy", run_id=2)
    s = SignalStore(path)
    assert s.has_field("tacho_s") and not s.has_field("tacho_gear_s")
    for got, want in zip(s.ragged("tacho_s"), rows, strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(s.ragged("tacho_s", [2])[0], rows[2])
    assert s.verify()
    s.close()
    with h5py.File(path, "r+") as f:
        f["tacho_s"][1] = np.array([0.031])
    with pytest.raises(StoreError, match="'tacho_s' differs"):
        SignalStore(path)
    with pytest.raises(ValueError, match="ragged_fields"):
        SignalStoreWriter(tmp_path / "u.h5", fs_hz=1.0, class_names=["a"], channel_names=["x"], segment_samples=2,
                          ragged_fields=("pulses",))

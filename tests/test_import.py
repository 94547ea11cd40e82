"""Importing recordings into a signal store, the `gearnet import` CLI and the SpectraQuest config."""

from __future__ import annotations

import gzip
import pathlib

import numpy as np
import pytest

from gearnet.cli import main
from gearnet.io.importer import import_recordings
from gearnet.io.spectraquest import FILE_PATTERN, LABEL_MAP, ensure_store, resolve_config
from gearnet.store import SignalStore

ROOT = pathlib.Path(__file__).resolve().parents[1]
SQ_REAL = ROOT.parent / "shared" / "data" / "spectraquest-gfd"


def write_sq(path: pathlib.Path, data: np.ndarray) -> pathlib.Path:
    """A file in the SpectraQuest format: gzipped CSV, header a1..a4."""
    with gzip.open(path, "wt") as fh:
        fh.write("a1,a2,a3,a4\n")
        for row in data:
            fh.write(",".join(f"{v:.6g}" for v in row) + "\n")
    return path


def _parse(path: pathlib.Path) -> np.ndarray:
    """Independent reference reader of the generated files (numpy's loadtxt)."""
    return np.loadtxt(gzip.open(path, "rt"), delimiter=",", skiprows=1)


@pytest.fixture
def sq_dir(tmp_path) -> pathlib.Path:
    root = tmp_path / "sq"
    root.mkdir()
    rng = np.random.default_rng(1)
    for prefix, load, n in (("h", 0, 1100), ("b", 0, 1000), ("h", 50, 900), ("b", 50, 1250)):
        write_sq(root / f"{prefix}30hz{load}.csv.gz", rng.normal(size=(n, 4)) * (2.0 if prefix == "b" else 1.0))
    return root


def _pattern_import(files, out, **kw):
    kw.setdefault("fs_hz", 1000.0)
    kw.setdefault("segment_samples", 256)
    return import_recordings(files, out, label_pattern=FILE_PATTERN, label_map=LABEL_MAP,
                             class_names=["healthy", "broken"], **kw)


def test_import_windows_labels_and_metadata(sq_dir, tmp_path):
    files = sorted(sq_dir.iterdir())
    path = _pattern_import(files, tmp_path / "s.h5", channels=["a1", "a3"])
    store = SignalStore(path)
    assert store.channel_names == ["a1", "a3"] and store.fs_hz == 1000.0 and store.segment_samples == 256
    assert store.attrs["kind"] == "recorded"
    src = store.meta("source")
    for f in files:
        ref = _parse(f)
        sel = np.flatnonzero(src == f.name)
        assert sel.size == ref.shape[0] // 256  # non-overlapping windows, tail dropped
        starts = store.meta("start_sample")[sel]
        np.testing.assert_array_equal(starts, np.arange(sel.size) * 256)
        for k, s in zip(sel, starts, strict=True):
            np.testing.assert_array_equal(store.read(int(k)), ref[s : s + 256, [0, 2]].T.astype(np.float32))
        assert set(store.meta("load_pct")[sel]) == {float(f.name.split("hz")[1].split(".")[0])}
        assert set(store.meta("fault")[sel]) == {"healthy" if f.name[0] == "h" else "broken"}
        assert set(store.labels[sel]) == {0 if f.name[0] == "h" else 1}
    assert np.all(store.meta("speed_rpm") == 1800.0)  # 30 Hz shaft
    # without overlap every window is its own block, numbered across files
    np.testing.assert_array_equal(np.sort(store.run_ids), np.arange(len(store)))
    assert "segment_samples: 256" in store.attrs["config_yaml"]


def test_overlapping_windows_share_block_ids(sq_dir, tmp_path):
    f = sq_dir / "b30hz50.csv.gz"  # 1250 samples
    path = _pattern_import([f], tmp_path / "o.h5", overlap=0.5, block_samples=512)
    store = SignalStore(path)
    starts = store.meta("start_sample")
    # blocks [0,512), [512,1024), [1024,1250): windows at 0,128,256 | 512,640,768 | (none: 226 < 256)
    np.testing.assert_array_equal(starts, [0, 128, 256, 512, 640, 768])
    np.testing.assert_array_equal(store.run_ids, [0, 0, 0, 1, 1, 1])
    for i in range(len(store)):
        for j in range(len(store)):
            if abs(int(starts[i]) - int(starts[j])) < 256:  # windows share samples
                assert store.run_ids[i] == store.run_ids[j]


def test_manifest_labels_loads_and_unknown_label(tmp_path, sq_dir):
    m = tmp_path / "m.csv"
    m.write_text("file,label,load,speed_rpm\nsq/h30hz0.csv.gz,healthy,0,1500\nsq/b30hz0.csv.gz,broken,25,1500\n")
    store = SignalStore(import_recordings(manifest=m, out=tmp_path / "m.h5", fs_hz=500, segment_samples=200))
    assert store.class_names == ["healthy", "broken"]
    by_src = {s: store.meta("load_pct")[store.meta("source") == s] for s in set(store.meta("source"))}
    assert set(by_src["b30hz0.csv.gz"]) == {25.0} and by_src["h30hz0.csv.gz"].size == 1100 // 200
    assert np.all(store.meta("speed_rpm") == 1500.0)
    m.write_text("file,label\nsq/h30hz0.csv.gz,healthy\nsq/b30hz0.csv.gz,crakced\n")
    with pytest.raises(ValueError, match=r"m\.csv line 3: unknown label 'crakced' for file .*b30hz0.*"
                                         r"expected one of \['healthy', 'broken'\]"):
        import_recordings(manifest=m, out=tmp_path / "m2.h5", fs_hz=500, segment_samples=200,
                          class_names=["healthy", "broken"])
    m.write_text("file,lable\nsq/h30hz0.csv.gz,healthy\n")
    with pytest.raises(ValueError, match=r"unknown column\(s\) \['lable'\]"):
        import_recordings(manifest=m, out=tmp_path / "m3.h5", fs_hz=500, segment_samples=200)


def test_bad_files_are_errors_or_reported_skips(sq_dir, tmp_path):
    files = sorted(sq_dir.iterdir())
    trunc = sq_dir / "h30hz90.csv.gz"
    raw = gzip.compress(b"a1,a2,a3,a4\n" + b"1,2,3,4\n" * 5000)
    trunc.write_bytes(raw[: len(raw) - 40])
    files = files + [trunc]
    with pytest.raises(ValueError, match=r"h30hz90\.csv\.gz: truncated gzip"):
        _pattern_import(files, tmp_path / "a.h5")
    assert not (tmp_path / "a.h5").exists()
    with pytest.warns(UserWarning, match=r"skipped .*h30hz90\.csv\.gz: .*truncated"):
        path = _pattern_import(files, tmp_path / "b.h5", skip_bad=True)
    store = SignalStore(path)
    assert "h30hz90.csv.gz" not in set(store.meta("source")) and len(set(store.meta("source"))) == 4
    assert "h30hz90.csv.gz" in store.attrs["skipped_files"]


def test_nan_short_columns_and_missing_rate(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    x = np.random.default_rng(2).normal(size=(600, 4))
    x[300:304, 2] = np.nan
    write_sq(d / "h30hz0.csv.gz", x)
    with pytest.raises(ValueError, match=r"h30hz0\.csv\.gz: non-finite .* channel 'a3' at samples 300\.\.303"):
        _pattern_import([d / "h30hz0.csv.gz"], tmp_path / "n.h5")
    # NaN only in a channel that is not kept: fine
    assert SignalStore(_pattern_import([d / "h30hz0.csv.gz"], tmp_path / "n2.h5", channels=["a1"])).n_segments == 2
    write_sq(d / "b30hz0.csv.gz", x[:100])
    with pytest.raises(ValueError, match=r"b30hz0\.csv\.gz: 100 samples, shorter than one window \(256 samples\)"):
        _pattern_import([d / "b30hz0.csv.gz"], tmp_path / "s.h5")
    (d / "b30hz10.csv.gz").write_bytes(gzip.compress(b"a1,a2,a3\n" + b"1,2,3\n" * 300))
    write_sq(d / "h30hz10.csv.gz", np.ones((300, 4)))
    with pytest.raises(ValueError, match=r"b30hz10\.csv\.gz: 3 columns \['a1', 'a2', 'a3'\], expected 4"):
        _pattern_import([d / "h30hz10.csv.gz", d / "b30hz10.csv.gz"], tmp_path / "c.h5")
    with pytest.raises(ValueError, match=r"fs_hz is required: .*h30hz10\.csv\.gz"):
        _pattern_import([d / "h30hz10.csv.gz"], tmp_path / "f.h5", fs_hz=None)
    with pytest.raises(ValueError, match=r"x\.csv\.gz: file name does not match the label pattern"):
        write_sq(d / "x.csv.gz", np.ones((300, 4)))
        _pattern_import([d / "x.csv.gz"], tmp_path / "p.h5")


def test_cli_import_and_errors(sq_dir, tmp_path, capsys):
    out = tmp_path / "cli.h5"
    args = ["import", *map(str, sorted(sq_dir.iterdir())), "--out", str(out), "--fs-hz", "2000",
            "--channels", "a2", "--segment-samples", "300", "--label-pattern", FILE_PATTERN,
            "--label-map", "h=healthy,b=broken"]
    assert main(args) == 0
    assert "wrote" in capsys.readouterr().out
    store = SignalStore(out)
    assert store.channel_names == ["a2"] and len(store) == 1100 // 300 + 1000 // 300 + 900 // 300 + 1250 // 300
    assert main(args) == 2  # exists without --overwrite
    assert "already exists" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--segment-samples", "5000"]) == 2
    assert "shorter than one window" in capsys.readouterr().err


# -- SpectraQuest -----------------------------------------------------------------------------------
def test_spectraquest_config_errors(sq_dir):
    with pytest.raises(ValueError, match="data.root is required"):
        resolve_config({"root": None})
    with pytest.raises(ValueError, match="data.channels"):
        resolve_config({"root": str(sq_dir), "channels": ["a5"]})
    with pytest.raises(ValueError, match="data.protocol"):
        resolve_config({"root": str(sq_dir), "protocol": "random"})
    with pytest.raises(ValueError, match="data.test_loads"):
        resolve_config({"root": str(sq_dir), "protocol": "leave_loads_out"})


def test_spectraquest_store_names_encode_settings(sq_dir, tmp_path):
    base = {"root": str(sq_dir), "cache_dir": str(tmp_path / "cache")}
    p256 = ensure_store({**base, "window_samples": 256})
    p512 = ensure_store({**base, "window_samples": 512, "channels": ["a1"]})
    assert p256 != p512 and p256.exists() and p512.exists()
    assert "w256" in p256.name and "w512_a1_" in p512.name
    s = SignalStore(p512)
    assert s.class_names == ["healthy", "broken"] and s.channel_names == ["a1"]
    assert len(s) == sum(n // 512 for n in (1100, 1000, 900, 1250))
    assert s.fs_hz == 1.0 and s.attrs["fs_hz_known"] == 0  # unknown rate: time in samples
    mtime = p256.stat().st_mtime_ns
    assert ensure_store({**base, "window_samples": 256, "protocol": "train_low_test_high"}) == p256
    assert p256.stat().st_mtime_ns == mtime  # cached, protocol does not change the store
    explicit = tmp_path / "mine.h5"
    ensure_store({**base, "window_samples": 256, "path": str(explicit)})
    with pytest.raises(ValueError, match="holds a store built from other settings"):
        ensure_store({**base, "window_samples": 512, "path": str(explicit)})


def test_spectraquest_yaml_defaults_and_interpolation(sq_dir, tmp_path):
    from omegaconf import OmegaConf

    data = OmegaConf.load(ROOT / "configs" / "data" / "spectraquest.yaml")
    cfg = OmegaConf.create({"paths": {"data_dir": str(tmp_path / "ds")}, "data": data})
    assert cfg.data.kind == "spectraquest" and cfg.data.root is None and cfg.data.window_samples == 2048
    assert list(cfg.data.channels) == ["a1", "a2", "a3", "a4"] and cfg.data.overlap == 0
    with pytest.raises(ValueError, match="data.root is required"):
        ensure_store(OmegaConf.to_container(cfg.data, resolve=True))
    cfg.data.root = str(sq_dir)
    cfg.data.window_samples = 256
    # cache_dir: ${paths.data_dir}/spectraquest resolves from the root (the caller resolves)
    path = ensure_store(OmegaConf.to_container(cfg.data, resolve=True))
    assert path.parent == tmp_path / "ds" / "spectraquest" and SignalStore(path).segment_samples == 256


@pytest.mark.skipif(not SQ_REAL.is_dir(), reason="../shared/data/spectraquest-gfd not present")
def test_spectraquest_real_folder(tmp_path):
    path = ensure_store({"root": str(SQ_REAL), "cache_dir": str(tmp_path), "window_samples": 2048,
                         "channels": ["a1"]})
    s = SignalStore(path)
    src = s.meta("source")
    assert len(set(src)) == 16
    for name in ("h30hz0.csv.gz", "b30hz90.csv.gz"):
        n_rows = sum(1 for _ in gzip.open(SQ_REAL / name, "rt")) - 1  # minus the header
        assert (src == name).sum() == n_rows // 2048
        first = np.loadtxt(gzip.open(SQ_REAL / name, "rt"), delimiter=",", skiprows=1, max_rows=2048)
        np.testing.assert_array_equal(s.read(int(np.flatnonzero(src == name)[0]))[0], first[:, 0].astype(np.float32))
    assert sorted(set(s.meta("load_pct"))) == [0, 10, 20, 40, 50, 60, 80, 90]

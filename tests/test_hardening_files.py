"""Issue 13 (files, stores and imports): nothing lost, nothing silently wrong.

Each test names, in its docstring, the defect of issue 13 it covers; each failed on the code
before the fix (the behaviour it checks did not exist or was the reverse).
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from test_predict import S, synth, write_checkpoint, write_csv_gz

from gearnet.cli import main
from gearnet.io.importer import import_recordings
from gearnet.store import SignalStore, SignalStoreWriter, StoreError

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _write_store(path, n=40, samples=32, chunk=8, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, 1, samples)).astype(np.float32)
    with SignalStoreWriter(path, fs_hz=1000.0, class_names=["healthy", "broken"], channel_names=["a1"],
                           segment_samples=samples, chunk_segments=chunk) as w:
        w.append(x, label=np.arange(n) % 2, fault="x", run_id=np.arange(n) // 4, source="rec.csv")
    return x


def _leftovers(folder: pathlib.Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


# -- item 1: predict --out and import --out --------------------------------------------------------
@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> pathlib.Path:
    return write_checkpoint(tmp_path_factory.mktemp("ckpt") / "best.ckpt")


def test_predict_out_equal_to_an_input_is_refused_and_the_input_kept(tmp_path, ckpt, capsys):
    """Item 1: `predict --out F` with F one of the inputs truncated the recording to 0 bytes."""
    rec = write_csv_gz(tmp_path / "r.csv.gz", synth(3 * S, False, seed=1))
    before = rec.read_bytes()
    for extra in ([], ["--overwrite"]):
        assert main(["predict", "--checkpoint", str(ckpt), "--out", str(rec), *extra, str(rec)]) == 2
        assert "is also an input" in capsys.readouterr().err
        assert rec.read_bytes() == before
    # the checkpoint is an input too
    assert main(["predict", "--checkpoint", str(ckpt), "--out", str(ckpt), "--overwrite", str(rec)]) == 2
    assert "is also an input" in capsys.readouterr().err


def test_predict_existing_out_needs_overwrite_and_a_failed_run_keeps_it(tmp_path, ckpt, capsys):
    """Item 1: an existing --out was overwritten without asking, and a failed run left it empty."""
    rec = write_csv_gz(tmp_path / "r.csv.gz", synth(3 * S, False, seed=2))
    out = tmp_path / "pred.jsonl"
    out.write_text("old results\n")
    assert main(["predict", "--checkpoint", str(ckpt), "--out", str(out), str(rec)]) == 2
    assert "already exists" in capsys.readouterr().err and out.read_text() == "old results\n"
    short = write_csv_gz(tmp_path / "short.csv.gz", synth(S - 1, False, seed=3))
    assert main(["predict", "--checkpoint", str(ckpt), "--out", str(out), "--overwrite", str(short)]) == 2
    assert out.read_text() == "old results\n" and _leftovers(tmp_path) == []
    new = tmp_path / "new.jsonl"
    assert main(["predict", "--checkpoint", str(ckpt), "--out", str(new), str(short)]) == 2
    assert not new.exists() and _leftovers(tmp_path) == []
    assert main(["predict", "--checkpoint", str(ckpt), "--out", str(out), "--overwrite", str(rec)]) == 0
    assert len(out.read_text().splitlines()) == 3 + 1 and _leftovers(tmp_path) == []


def test_import_out_equal_to_an_input_is_refused(tmp_path, capsys):
    """Item 1: `import --out X --overwrite` with X one of the inputs replaced the recording by the store."""
    rec = write_csv_gz(tmp_path / "h.csv.gz", synth(3 * S, False, seed=4))
    before = rec.read_bytes()
    args = ["import", str(rec), "--out", str(rec), "--overwrite", "--fs-hz", "1000",
            "--segment-samples", str(S), "--label", "healthy"]
    assert main(args) == 2
    assert "is also an input" in capsys.readouterr().err and rec.read_bytes() == before
    manifest = tmp_path / "m.csv"
    manifest.write_text("file,label\nh.csv.gz,healthy\n")
    for target in (manifest, rec):  # the manifest, and a file it lists, are inputs
        with pytest.raises(ValueError, match="is also an input"):
            import_recordings(None, target, manifest=manifest, fs_hz=1000.0, segment_samples=S, overwrite=True)
    assert rec.read_bytes() == before


# -- item 12: checkpoints of unknown sampling rate ------------------------------------------------
def test_checkpoint_of_unknown_rate_accepts_recordings_without_one(tmp_path, ckpt, capsys):
    """Item 12: without --fs-hz predict said the checkpoint "was trained at 1 Hz" (a placeholder)."""
    rec = write_csv_gz(tmp_path / "r.csv.gz", synth(2 * S, False, seed=11))
    flagged = write_checkpoint(tmp_path / "u.ckpt", fs_hz=1.0, fs_hz_known=False)
    for c in (ckpt, flagged):  # placeholder rate of an older checkpoint, and the explicit flag
        assert main(["predict", "--checkpoint", str(c), str(rec)]) == 0
        assert len(capsys.readouterr().out.splitlines()) == 2 + 1
    known = write_checkpoint(tmp_path / "k.ckpt", fs_hz=25600.0)  # a real rate, no flag: known
    assert main(["predict", "--checkpoint", str(known), str(rec)]) == 2
    assert "give it with --fs-hz (the checkpoint was trained at 25600 Hz)" in capsys.readouterr().err


# -- item 4: store integrity ------------------------------------------------------------------------
def test_store_datasets_carry_fletcher32_and_a_content_hash(tmp_path):
    """Item 4: the store had no integrity check; every numeric dataset now has the checksum filter."""
    path = tmp_path / "s.h5"
    _write_store(path)
    with h5py.File(path) as f:
        numeric = [k for k in f if f[k].dtype.kind in "iuf"]
        assert sorted(numeric) == ["label", "load_nm", "load_pct", "run_id", "signals", "speed_rpm", "start_sample",
                                   "unit_id"]
        assert all(f[k].fletcher32 for k in numeric)
        assert "content_sha256" in f.attrs
    assert SignalStore(path, verify=True).verify() is True


@pytest.mark.parametrize("with_checksum", [False, True], ids=["data-only", "data-and-checksum"])
def test_a_zeroed_chunk_of_signals_is_detected(tmp_path, with_checksum):
    """Item 4: a zeroed chunk of `signals` was read and trained on without complaint.

    Zeroing only the data fails HDF5's Fletcher-32 check when the chunk is read; zeroing the
    chunk's checksum as well passes it (Fletcher-32 of zeros is zero) and is caught by the
    content hash when the store is opened.
    """
    path = tmp_path / "s.h5"
    _write_store(path)
    with h5py.File(path) as f:
        info = f["signals"].id.get_chunk_info(2)
    raw = bytearray(path.read_bytes())
    n = info.size if with_checksum else info.size - 4  # the filter's 4-byte checksum ends the chunk
    raw[info.byte_offset : info.byte_offset + n] = bytes(n)
    bad = tmp_path / "zeroed.h5"
    bad.write_bytes(bytes(raw))
    with pytest.raises(StoreError, match=r"zeroed\.h5 is damaged") as err:
        SignalStore(bad)
    assert "\n" not in str(err.value)
    # without the check on open, reading the chunk still fails when its checksum is intact
    if not with_checksum:
        store = SignalStore(bad, verify=False)
        store.read(slice(0, 8))
        with pytest.raises(StoreError, match="is damaged"):
            store.read(slice(16, 24))


def test_verify_command_checks_large_stores_on_request(tmp_path, monkeypatch, capsys):
    """Item 4: above the size checked on open, `gearnet verify` (or verify=True) finds the damage."""
    import gearnet.store.reader

    path = tmp_path / "s.h5"
    _write_store(path)
    assert main(["verify", str(path)]) == 0 and "ok (40 segments" in capsys.readouterr().out
    with h5py.File(path, "r+") as f:
        f["signals"][3] = 0.0  # rewritten in place: the chunk's checksum is updated, the hash is not
    monkeypatch.setattr(gearnet.store.reader, "VERIFY_ON_OPEN_BYTES", 100)  # "a large store"
    SignalStore(path)  # opening no longer reads the signals
    assert main(["verify", str(path)]) == 2
    assert "dataset 'signals' differs" in capsys.readouterr().err
    with pytest.raises(StoreError, match="'signals' differs"):
        SignalStore(path, verify=True)
    with h5py.File(path, "r+") as f:  # as a store written before the hashes existed
        del f.attrs["content_sha256"]
    assert main(["verify", str(path)]) == 3 and "no content hashes" in capsys.readouterr().err


def test_a_changed_metadata_column_is_detected(tmp_path):
    """Item 4: labels rewritten after the import (here: in place with h5py) are caught on open."""
    path = tmp_path / "s.h5"
    _write_store(path)
    with h5py.File(path, "r+") as f:
        f["label"][0] = 1 - f["label"][0]
    with pytest.raises(StoreError, match="dataset 'label' differs"):
        SignalStore(path)


# -- item 8: truncated or non-HDF5 store --------------------------------------------------------------
@pytest.mark.parametrize("damage", ["truncated", "text", "empty"])
def test_truncated_or_foreign_store_gives_one_line_error_naming_it(tmp_path, damage):
    """Item 8: a truncated or non-HDF5 store raised a raw h5py OSError that did not name the file."""
    path = tmp_path / "s.h5"
    _write_store(path)
    raw = path.read_bytes()
    path.write_bytes({"truncated": raw[: len(raw) // 2], "text": b"file,label\n", "empty": b""}[damage])
    with pytest.raises(StoreError) as err:
        SignalStore(path)
    msg = str(err.value)
    assert str(path) in msg and "not a readable HDF5 file" in msg and "\n" not in msg


# -- item 5: the same recording twice -------------------------------------------------------------------
def test_import_refuses_the_same_recording_twice(tmp_path):
    """Item 5: `import` accepted one file twice, or listed twice with conflicting labels."""
    rec = write_csv_gz(tmp_path / "h.csv.gz", synth(4 * S, False, seed=5))
    kw = dict(fs_hz=1000.0, segment_samples=S)
    (tmp_path / "sub").mkdir()
    same_path_spellings = [rec, tmp_path / "sub" / ".." / "h.csv.gz"]
    with pytest.raises(ValueError, match="listed twice"):
        import_recordings(same_path_spellings, tmp_path / "a.h5", label="healthy", **kw)
    os.symlink(rec, tmp_path / "link.csv.gz")
    with pytest.raises(ValueError, match="listed twice"):
        import_recordings([rec, tmp_path / "link.csv.gz"], tmp_path / "a.h5", label="healthy", **kw)
    copy = tmp_path / "copy.csv.gz"
    copy.write_bytes(rec.read_bytes())
    with pytest.raises(ValueError, match="identical contents"):
        import_recordings([rec, copy], tmp_path / "a.h5", label="healthy", **kw)
    manifest = tmp_path / "m.csv"
    manifest.write_text("file,label\nh.csv.gz,healthy\n./h.csv.gz,broken\n")
    with pytest.raises(ValueError,
                       match=r"listed twice with conflicting labels 'healthy' and 'broken'.*line 2.*line 3"):
        import_recordings(None, tmp_path / "a.h5", manifest=manifest, **kw)
    manifest.write_text("file,label\nh.csv.gz,healthy\ncopy.csv.gz,broken\n")
    with pytest.raises(ValueError, match="identical contents.*labelled 'healthy' and 'broken'"):
        import_recordings(None, tmp_path / "a.h5", manifest=manifest, **kw)
    assert not (tmp_path / "a.h5").exists() and _leftovers(tmp_path) == []
    # distinct recordings still import, and the store records each file's hash
    other = write_csv_gz(tmp_path / "b.csv.gz", synth(4 * S, True, seed=6))
    path = import_recordings([rec, other], tmp_path / "a.h5", label="healthy", **kw)
    import hashlib

    import yaml

    hashes = yaml.safe_load(SignalStore(path).attrs["config_yaml"])["file_sha256"]
    assert hashes[str(rec)] == hashlib.sha256(rec.read_bytes()).hexdigest()


# -- item 11: --skip-bad must not empty a class silently ---------------------------------------------
def test_skip_bad_emptying_a_class_is_an_error_naming_it(tmp_path):
    """Item 11: `--skip-bad` could drop every file of a declared class without a word."""
    good = write_csv_gz(tmp_path / "h30hz0.csv.gz", synth(4 * S, False, seed=7))
    x = synth(4 * S, True, seed=8)
    x[10, 0] = np.nan
    bad = write_csv_gz(tmp_path / "b30hz0.csv.gz", x)
    with pytest.warns(UserWarning, match="skipped"), \
            pytest.raises(ValueError, match=r"class 'broken': every one of its 1 file\(s\) was skipped"):
        import_recordings([good, bad], tmp_path / "s.h5", fs_hz=1000.0, segment_samples=S,
                          label_pattern=r"^(?P<label>[hb])30hz", label_map={"h": "healthy", "b": "broken"},
                          class_names=["healthy", "broken"], skip_bad=True)
    assert not (tmp_path / "s.h5").exists()


# -- item 10: interrupted and failed writes leave nothing behind ---------------------------------------
def _dead_pid() -> int:
    return int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True, check=True).stdout)


def test_stale_temporaries_of_dead_processes_are_removed_on_the_next_write(tmp_path, caplog):
    """Item 10: `*.tmp-PID` orphans of SIGKILLed writers (150 MB each) were never cleaned up."""
    path = tmp_path / "s.h5"
    dead = tmp_path / f"s.h5.tmp-{_dead_pid()}"
    alive = tmp_path / f"s.h5.tmp-{os.getppid()}"  # a running process: maybe still writing
    other = tmp_path / "t.h5.tmp-1"
    for p in (dead, alive, other):
        p.write_bytes(b"\0" * 1000)
    with caplog.at_level("WARNING", logger="gearnet.io"):
        _write_store(path)
    assert not dead.exists() and alive.exists() and other.exists()
    assert str(dead) in caplog.text and "no longer runs" in caplog.text


def test_failed_rename_onto_a_folder_leaves_nothing(tmp_path, capsys):
    """Item 10: a failed rename with --overwrite onto a folder left `X.tmp-PID` behind."""
    target = tmp_path / "x.h5"
    target.mkdir()
    with pytest.raises(IsADirectoryError, match="is a folder"):  # refused before writing
        _write_store(target)
    rec = write_csv_gz(tmp_path / "h.csv.gz", synth(2 * S, False, seed=9))
    assert main(["import", str(rec), "--out", str(target), "--overwrite", "--fs-hz", "1000",
                 "--segment-samples", str(S), "--label", "healthy"]) == 2
    assert "is a folder" in capsys.readouterr().err
    # a folder that appears while the store is written: the rename fails, the temporary goes
    late = tmp_path / "late.h5"
    w = SignalStoreWriter(late, fs_hz=1.0, class_names=["a"], channel_names=["c"], segment_samples=4)
    w.append(np.zeros((2, 1, 4)), label=0, fault="a", run_id=0)
    late.mkdir()
    with pytest.raises(OSError, match="the temporary file was removed"):
        w.close()
    assert late.is_dir() and not any(late.iterdir()) and _leftovers(tmp_path) == []


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "Ctrl-C"])
def test_sigterm_during_simulate_removes_the_temporary_quietly(tmp_path, signum):
    """Item 10: SIGTERM during `simulate` gave worker tracebacks and left the temporary file.

    SIGTERM goes to the main process only (as `kill PID` does); Ctrl-C (SIGINT) to the whole
    process group, workers included, as a terminal sends it.
    """
    out = tmp_path / "x.h5"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "gearnet.cli", "simulate", "--out", str(out), "--no-progress",
         "data.segments_per_class=4000", "data.n_jobs=2", "seed=3"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
        start_new_session=True,  # its own process group, with SIGINT at its default action
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while not _leftovers(tmp_path) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _leftovers(tmp_path), "simulate never started writing"
        time.sleep(3.0)  # the worker pool is running by now
        assert proc.poll() is None, "the simulation finished before it could be interrupted"
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)  # EOF only once the workers are gone too
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signum
    assert "Traceback" not in err and ("stopped by SIGTERM" if signum == signal.SIGTERM else "stopped by Ctrl-C") in err
    assert not out.exists() and _leftovers(tmp_path) == []


def test_mat_with_only_complex_data_says_so(tmp_path):
    """Item 11: a .mat holding only complex data gave "holds 0 numeric arrays []"."""
    import scipy.io

    from gearnet.io.readers import read_recording

    scipy.io.savemat(tmp_path / "c.mat", {"z": (np.arange(8) + 1j * np.arange(8)).reshape(-1, 1)})
    with pytest.raises(ValueError, match=r"c\.mat: no real-valued signal array; complex arrays \['z'\]"):
        read_recording(tmp_path / "c.mat")



def test_every_data_option_carves_out_the_same_validation_fraction():
    """Item 15: val_fraction was 0.1 for stores and (by omission) 0 for data=spectraquest."""
    from gearnet.config import compose

    fractions = {d: compose([f"data={d}"]).data.get("val_fraction")
                 for d in ("simulated", "simulated_noisy", "spectraquest", "store")}
    assert fractions == dict.fromkeys(fractions, 0.1)

"""Issue 23 (files, stores, recordings): nothing replaced behind a user's back, no lie in a store.

Each test names, in its docstring, the item of issue 23 it covers; each failed on the code
before the fix (the behaviour it checks did not exist or was the reverse).
"""

from __future__ import annotations

import errno
import os
import pathlib
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
from test_predict import S, synth, write_checkpoint, write_csv_gz

from gearnet.cli import main
from gearnet.io.readers import read_recording
from gearnet.store import SignalStore, SignalStoreWriter, StoreError
from gearnet.utils import atomic

ROOT = pathlib.Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}


def _write_store(path, n=12, samples=32, seed=0, overwrite=False, classes=("healthy", "broken")):
    x = np.random.default_rng(seed).standard_normal((n, 1, samples)).astype(np.float32)
    with SignalStoreWriter(path, fs_hz=1000.0, class_names=list(classes), channel_names=["a1"],
                           segment_samples=samples, overwrite=overwrite) as w:
        w.append(x, label=np.arange(n) % 2, fault="x", run_id=np.arange(n) // 2, source="rec.csv")
    return x


def _leftovers(folder: pathlib.Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


# -- item 1: two writers of one new output -----------------------------------------------------------
def test_second_writer_of_a_new_store_loses_and_the_first_result_is_kept(tmp_path, monkeypatch):
    """Item 1: both writers passed the existence check at the start and the later os.replace
    silently replaced the other's store."""
    import gearnet.store.writer

    out = tmp_path / "x.h5"
    first = SignalStoreWriter(out, fs_hz=1.0, class_names=["a"], channel_names=["c"], segment_samples=4)
    # the second writer as if in another (live) process: its own temporary file
    monkeypatch.setattr(gearnet.store.writer, "temporary_path", lambda p: atomic.temporary_path(p, os.getppid()))
    second = SignalStoreWriter(out, fs_hz=1.0, class_names=["a"], channel_names=["c"], segment_samples=4)
    monkeypatch.undo()
    first.append(np.ones((2, 1, 4)), label=0, fault="a", run_id=0)
    second.append(np.zeros((3, 1, 4)), label=0, fault="a", run_id=0)
    first.close()
    with pytest.raises(FileExistsError, match=f"{out} appeared while this process was writing it"):
        second.close()
    with SignalStore(out) as s:  # the first writer's store, intact
        assert len(s) == 2 and s.read(0)[0, 0] == 1.0
    assert _leftovers(tmp_path) == []
    # with overwrite the later writer replaces it, as asked
    _write_store(out, n=6, overwrite=True)
    assert len(SignalStore(out)) == 6


def test_exclusive_commit_without_hard_links(tmp_path, monkeypatch):
    """Item 1: the exclusive commit also holds on a file system without hard links (an O_EXCL
    placeholder reserves the name, then the content is moved onto it)."""

    def no_links(src, dst):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(atomic.os, "link", no_links)
    ok = tmp_path / "ok.jsonl"
    atomic.write_text(ok, "one\n", overwrite=False)
    assert ok.read_text() == "one\n"
    raced = tmp_path / "raced.jsonl"
    with pytest.raises(FileExistsError, match="appeared while this process was writing"):
        with atomic.atomic_text(raced) as fh:
            fh.write("mine\n")
            raced.write_text("someone else\n")  # another writer finishes first
    assert raced.read_text() == "someone else\n" and _leftovers(tmp_path) == []


def test_a_text_output_taken_meanwhile_is_not_replaced(tmp_path):
    """Item 1: every atomic writer (predict --out, reports, figures) commits exclusively: a file
    that appeared at the name while it was writing is kept, this result is refused."""
    out = tmp_path / "pred.jsonl"
    with pytest.raises(FileExistsError, match=f"{out} appeared while this process was writing it"):
        with atomic.atomic_text(out, what="--out") as fh:
            fh.write("mine\n")
            out.write_text("the other writer's\n")
    assert out.read_text() == "the other writer's\n" and _leftovers(tmp_path) == []
    with atomic.atomic_text(out, overwrite=True) as fh:  # --overwrite: replaced, as asked
        fh.write("mine\n")
    assert out.read_text() == "mine\n"


def test_two_concurrent_simulate_runs_exactly_one_succeeds(tmp_path):
    """Item 1 (what it must show): two `gearnet simulate --out X` started together both printed
    "wrote X"; now exactly one succeeds and the other exits non-zero naming X."""
    out = tmp_path / "x.h5"
    cmd = [sys.executable, "-m", "gearnet.cli", "simulate", "--out", str(out), "--no-progress",
           "data=simulated_ideal", "data.segments_per_class=26", "data.n_jobs=1"]
    procs = [subprocess.Popen([*cmd, f"seed={s}"], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for s in (1, 2)]
    results = [(p.wait(timeout=600), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert codes[0] == 0 and codes[1] != 0, results
    loser = next(r for r in results if r[0] != 0)
    assert str(out) in loser[2] and len(loser[2].strip().splitlines()) == 1, loser[2]
    winner = next(r for r in results if r[0] == 0)
    assert f"wrote {out}" in winner[2]
    seed = 1 if results[0][0] == 0 else 2
    assert f"seed: {seed}" in SignalStore(out).attrs["config_yaml"]  # the winner's store, kept
    assert _leftovers(tmp_path) == []


# -- item 2: attributes are covered by the content hash ---------------------------------------------
@pytest.mark.parametrize("attr,value", [("fs_hz", 12800.0), ("segment_samples", 16),
                                        ("class_names", '["broken", "healthy"]')])
def test_an_edited_store_attribute_is_detected(tmp_path, capsys, attr, value):
    """Item 2: swapping class_names or changing fs_hz/segment_samples passed `gearnet verify`."""
    path = tmp_path / "s.h5"
    _write_store(path)
    with h5py.File(path, "r+") as f:
        f.attrs[attr] = value
    with pytest.raises(StoreError, match=f"attribute '{attr}' differs from the value it was written with"):
        SignalStore(path)
    assert main(["verify", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"attribute '{attr}'" in err and len(err.strip().splitlines()) == 1


def test_an_added_or_removed_attribute_is_detected(tmp_path):
    """Item 2: the hash covers the set of attributes, not only their values."""
    path = tmp_path / "s.h5"
    _write_store(path)
    with h5py.File(path, "r+") as f:
        f.attrs["fs_hz_known"] = 0
    with pytest.raises(StoreError, match="attribute 'fs_hz_known' was added"):
        SignalStore(path)


# -- item 3 (and 12): names and shapes checked against each other on open ---------------------------------
def _unhashed(path):
    """Remove the hashes, as in a store written before they existed (read unchecked)."""
    with h5py.File(path, "r+") as f:
        del f.attrs["content_sha256"], f.attrs["attrs_sha256"]


@pytest.mark.parametrize("attr,value,message", [
    ("class_names", '["healthy"]', r"labels \[1\] have no class name: class_names lists 1"),
    ("channel_names", '["a1", "a2", "a3"]', r"1 channel\(s\) in signals but channel_names lists 3"),
    ("segment_samples", 64, "segments of 32 samples, but attribute segment_samples says 64"),
    ("class_names", '["healthy", "healthy"]', r"class_names names \['healthy'\] more than once"),
    ("class_names", "healthy,broken", "attribute class_names is not valid JSON"),
    ("fs_hz", "fast", "attribute fs_hz = 'fast'; expected a positive number"),
])
def test_store_attributes_that_contradict_the_data_are_refused(tmp_path, capsys, attr, value, message):
    """Items 3 and 12: class_names of 3 names for labels 0..5 (or 3 channel names for 1 channel)
    trained without complaint; a non-JSON class_names gave "Expecting value: line 1 column 1"
    and fs_hz="fast" "could not convert string to float"."""
    path = tmp_path / "s.h5"
    _write_store(path)
    _unhashed(path)
    with h5py.File(path, "r+") as f:
        f.attrs[attr] = value
    with pytest.raises(StoreError, match=message) as err:
        SignalStore(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    assert main(["verify", str(path)]) == 2
    assert message.split(" ")[0].strip("\\") in capsys.readouterr().err


def test_a_non_json_content_hash_is_one_line(tmp_path):
    """Item 12: a non-JSON content_sha256 attribute gave json's 'Expecting value: line 1 column 1'."""
    path = tmp_path / "s.h5"
    _write_store(path)
    with h5py.File(path, "r+") as f:
        del f.attrs["attrs_sha256"]
        f.attrs["content_sha256"] = "not json"
    with pytest.raises(StoreError, match=f"signal store {path}: attribute content_sha256 is not valid JSON"):
        SignalStore(path)


# -- items 7, 8: CSV headers, blank lines, dead sensors -------------------------------------------------
def test_duplicate_csv_column_names_are_refused(tmp_path, capsys):
    """Item 7: a header `p,p` gave channels [p, p] and `--channels p` took the first silently."""
    f = tmp_path / "dup.csv"
    f.write_text("p,p,q\n" + "\n".join(f"{i},{-i},{i % 3}" for i in range(300)) + "\n")
    with pytest.raises(ValueError, match=r"line 1: column name\(s\) \['p'\] appear more than once"):
        read_recording(f)
    assert main(["import", str(f), "--out", str(tmp_path / "s.h5"), "--fs-hz", "1000",
                 "--segment-samples", "100", "--label", "healthy", "--channels", "p"]) == 2
    assert "appear more than once" in capsys.readouterr().err and not (tmp_path / "s.h5").exists()


def test_a_blank_line_inside_csv_data_is_refused_but_trailing_ones_are_fine(tmp_path):
    """Item 8: a blank line inside the data was dropped, joining the samples across the gap."""
    rows = [f"{i},{2 * i}" for i in range(10)]
    gap = tmp_path / "gap.csv"
    gap.write_text("a,b\n" + "\n".join(rows[:4]) + "\n\n" + "\n".join(rows[4:]) + "\n")
    with pytest.raises(ValueError, match=r"gap\.csv: line 6 is blank, between data rows 5 and 7"):
        read_recording(gap)
    tail = tmp_path / "tail.csv"
    tail.write_text("\n".join(["a,b", *rows]) + "\n\n\n")
    np.testing.assert_array_equal(read_recording(tail).signals[:, 1], 2 * np.arange(10))


def test_a_dead_sensor_recording_imports_with_a_warning(tmp_path, capsys):
    """Item 8: a constant (dead-sensor) recording imported silently although predict flags it."""
    x = synth(4 * S, False, seed=3)
    x[:, 2] = 0.0                 # a3 dead for the whole recording
    x[S : 2 * S, 1] = 0.25        # a2 stuck in window 1
    f = write_csv_gz(tmp_path / "dead.csv.gz", x)
    assert main(["import", str(f), "--out", str(tmp_path / "s.h5"), "--fs-hz", "1000",
                 "--segment-samples", str(S), "--label", "healthy"]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "channel 'a3' is constant (flat) in the whole recording" in err
    assert "channel 'a2' is constant (flat) in 1 of 4 windows" in err
    assert "'a1'" not in err and "'a4'" not in err
    assert len(SignalStore(tmp_path / "s.h5")) == 4  # imported as it is


# -- items 9, 10: space ---------------------------------------------------------------------------------
_LIMITED = """
import resource, sys
resource.setrlimit(resource.RLIMIT_FSIZE, (200 * 1024, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
if sys.argv[1] == "no-precheck":  # the writer's own space check off: HDF5 itself meets the limit
    import gearnet.store.writer
    gearnet.store.writer.check_free_space = lambda *a, **k: None
from gearnet.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("mode", ["precheck", "no-precheck"])
def test_a_full_disk_during_import_is_one_line_and_keeps_the_old_store(tmp_path, mode):
    """Item 9: import into a full disk (ulimit -f 200) printed 112 lines of h5py __dealloc__
    tracebacks and died with a segmentation fault (exit 139)."""
    rec = tmp_path / "big.npy"
    np.save(rec, np.random.default_rng(0).standard_normal((100_000, 4)))
    out = tmp_path / "s.h5"
    _write_store(out)
    before = out.read_bytes()
    proc = subprocess.run([sys.executable, "-c", _LIMITED, mode, "import", str(rec), "--out", str(out),
                           "--overwrite", "--fs-hz", "1000", "--segment-samples", "256", "--label",
                           "healthy"], env=ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"gearnet import: error: signal store {out}"), proc.stderr[-2000:]
    assert ("file-size limit" in lines[0]) and "Traceback" not in proc.stderr
    assert out.read_bytes() == before and _leftovers(tmp_path) == []


def test_a_dataset_beyond_the_free_space_is_refused_before_any_work(tmp_path):
    """Item 10: `gearnet simulate data.segments_per_class=1000000000` (about 61 TB) started without a
    size check and still ran 2 minutes later (the timeout here only guards against that hang)."""
    out = tmp_path / "huge.h5"
    proc = subprocess.run([sys.executable, "-m", "gearnet.cli", "simulate", "--out", str(out),
                           "data.segments_per_class=1000000000"], env=ENV, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and f"signal store {out} needs about 62.4 TB" in err
    assert "data.segments_per_class=1000000000 x 6 classes x 2560 samples x 4 bytes" in err
    assert not out.exists() and _leftovers(tmp_path) == []


def test_free_space_counts_the_file_size_limit(tmp_path):
    """Items 9/10: the space check sees `ulimit -f` as well as the file system's free space."""
    script = textwrap.dedent("""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
        from gearnet.utils.atomic import check_free_space, free_bytes
        n, why = free_bytes(sys.argv[1])
        print(n, "ulimit -f" in why)
        check_free_space(sys.argv[1], 900_000)
        try:
            check_free_space(sys.argv[1], 900_000, written=200_000)
        except OSError as exc:
            print("refused:", exc)
    """)
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "x.h5")], env=ENV,
                          capture_output=True, text=True, timeout=60)
    out = proc.stdout.splitlines()
    assert out[0] == "1000000 True"
    assert out[1].startswith(f"refused: output {tmp_path / 'x.h5'} needs about 900 kB more")


# -- items 11, 13, 14: recordings that were not described well ------------------------------------------
def test_an_npy_header_claiming_more_than_the_file_holds_is_one_line(tmp_path):
    """Item 11: an .npy whose header claims 1e10 elements raised MemoryError."""
    f = tmp_path / "lie.npy"
    with open(f, "wb") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (10_000_000_000, 1)})
        fh.write(np.zeros(1000).tobytes())
    with pytest.raises(ValueError, match=r"header claims shape \[10000000000, 1\] of float64 \(80000000000 bytes\), "
                                         r"but the file holds 8000 bytes"):
        read_recording(f)


def test_a_transposed_npy_gets_a_hint_not_a_wall_of_names(tmp_path, capsys):
    """Item 13: a .npy stored as [channels, samples] gave "2 samples, shorter than one window" on
    import, and a 101 KB error listing 10,240 column names on predict."""
    f = tmp_path / "t.npy"
    np.save(f, np.random.default_rng(0).standard_normal((2, 10240)))
    assert main(["import", str(f), "--out", str(tmp_path / "s.h5"), "--fs-hz", "1000",
                 "--segment-samples", "256", "--label", "healthy"]) == 2
    err = capsys.readouterr().err
    assert "2 samples, shorter than one window" in err and "looks transposed" in err and "x.T" in err
    ckpt = write_checkpoint(tmp_path / "c.ckpt")
    assert main(["predict", "--checkpoint", str(ckpt), str(f)]) == 2
    err = capsys.readouterr().err
    assert "10240 columns" in err and "looks transposed" in err and len(err) < 800, len(err)


def test_utf16_csv_fifo_and_link_loop_are_named_for_what_they_are(tmp_path):
    """Item 14: a UTF-16 CSV gave "not a text file", /dev/stdin "file is empty (0 bytes)", a
    symlink loop "does not exist"."""
    f = tmp_path / "u16.csv"
    f.write_bytes("a1,a2\n1.5,2\n3,4.25\n".encode("utf-16"))
    rec = read_recording(f)
    assert rec.channel_names == ["a1", "a2"] and rec.signals.tolist() == [[1.5, 2.0], [3.0, 4.25]]
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match=r"pipe\.csv is a pipe .*not a regular file"):
        read_recording(fifo)
    loop = tmp_path / "loop.csv"
    os.symlink(loop, loop)
    with pytest.raises(ValueError, match=r"loop\.csv is a symbolic link loop"):
        read_recording(loop)
    dangling = tmp_path / "gone.csv"
    os.symlink(tmp_path / "nowhere.csv", dangling)
    with pytest.raises(FileNotFoundError,
                       match=r"gone\.csv is a symbolic link to .*nowhere\.csv, which does not exist"):
        read_recording(dangling)


def test_simulate_prints_a_rate_below_one_segment_per_second():
    """Item 14: the first `simulate` printed "(339.7 s, 0 segments/s)"."""
    from gearnet.commands.simulate import rate_text

    assert rate_text(120, 339.7) == "339.7 s, 0.353 segments/s"
    assert rate_text(3198, 40.0) == "40.0 s, 80 segments/s"


def test_a_link_loop_given_as_checkpoint_or_store_is_named(tmp_path, capsys):
    """Item 14: a symlink loop was reported as "does not exist" (checkpoints and stores too)."""
    loop = tmp_path / "loop.ckpt"
    os.symlink(loop, loop)
    rec = write_csv_gz(tmp_path / "r.csv.gz", synth(2 * S, False, seed=1))
    assert main(["predict", "--checkpoint", str(loop), str(rec)]) == 2
    assert "loop.ckpt is a symbolic link loop" in capsys.readouterr().err
    store = tmp_path / "loop.h5"
    os.symlink(store, store)
    assert main(["verify", str(store)]) == 2
    assert "loop.h5 is a symbolic link loop" in capsys.readouterr().err

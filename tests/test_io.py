"""Readers and windowing of recordings (gearnet.io.readers, gearnet.io.windowing)."""

from __future__ import annotations

import gzip
import pathlib

import h5py
import numpy as np
import pytest
import scipy.io
import scipy.io.wavfile
from hypothesis import given, settings
from hypothesis import strategies as st

from gearnet.io.readers import check_finite, read_recording, select_channels
from gearnet.io.windowing import block_windows, extract_windows, hop_samples, window_starts


def _write_csv(path: pathlib.Path, data: np.ndarray, header: list[str] | None, gz: bool = False) -> pathlib.Path:
    lines = ([",".join(header)] if header else []) + [",".join(repr(float(v)) for v in row) for row in data]
    text = "\n".join(lines) + "\n"
    if gz:
        with gzip.open(path, "wt") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return path


@pytest.fixture
def data() -> np.ndarray:
    return np.random.default_rng(0).normal(size=(50, 3))


# -- CSV ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("gz", [False, True])
def test_csv_with_header_round_trips(tmp_path, data, gz):
    path = _write_csv(tmp_path / ("r.csv.gz" if gz else "r.csv"), data, ["a1", "a2", "a3"], gz)
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.signals, data)
    assert rec.channel_names == ["a1", "a2", "a3"]
    assert rec.fs_hz is None


def test_csv_without_header_names_columns_by_index(tmp_path, data):
    rec = read_recording(_write_csv(tmp_path / "r.csv", data, None))
    np.testing.assert_array_equal(rec.signals, data)
    assert rec.channel_names == ["ch0", "ch1", "ch2"]


def test_csv_semicolon_and_whitespace_delimiters(tmp_path):
    (tmp_path / "s.csv").write_text("x;y\n1;2\n3;4\n")
    (tmp_path / "w.txt").write_text("1 2\n3   4\n")
    for name in ("s.csv", "w.txt"):
        np.testing.assert_array_equal(read_recording(tmp_path / name).signals, [[1, 2], [3, 4]])


def test_csv_ragged_row_names_file_and_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("a1,a2\n1,2\n3,4\n5\n7,8\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 4 has 1 columns, expected 2"):
        read_recording(path)


def test_csv_non_number_names_line_and_column(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("a1,a2\n1,2\n3,oops\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 3, column 2: 'oops' is not a number"):
        read_recording(path)


def test_empty_and_header_only_files(tmp_path):
    (tmp_path / "empty.csv").write_bytes(b"")
    (tmp_path / "head.csv").write_text("a1,a2\n")
    with pytest.raises(ValueError, match=r"empty\.csv: file is empty"):
        read_recording(tmp_path / "empty.csv")
    with pytest.raises(ValueError, match=r"head\.csv: no data rows"):
        read_recording(tmp_path / "head.csv")


def test_truncated_gzip_is_an_error_naming_the_file(tmp_path, data):
    path = _write_csv(tmp_path / "t.csv.gz", np.tile(data, (40, 1)), ["a", "b", "c"], gz=True)
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match=r"t\.csv\.gz: truncated gzip"):
        read_recording(path)
    path.write_bytes(b"not gzip at all")
    with pytest.raises(ValueError, match=r"t\.csv\.gz: unreadable"):
        read_recording(path)


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        read_recording(tmp_path / "nope.csv")
    (tmp_path / "x.xlsx").write_text("1")
    with pytest.raises(ValueError, match=r"x\.xlsx: unknown recording format"):
        read_recording(tmp_path / "x.xlsx")


# -- MATLAB / npy / WAV -----------------------------------------------------------------------------
def test_mat_v5_single_and_named_variable(tmp_path, data):
    scipy.io.savemat(tmp_path / "one.mat", {"vib": data})
    rec = read_recording(tmp_path / "one.mat")
    np.testing.assert_array_equal(rec.signals, data)
    assert rec.channel_names == ["vib[0]", "vib[1]", "vib[2]"]
    scipy.io.savemat(tmp_path / "two.mat", {"vib": data, "tach": data[:, 0], "fs": 2560.0})
    with pytest.raises(ValueError, match=r"two\.mat: holds 2 numeric arrays \['tach', 'vib'\]"):
        read_recording(tmp_path / "two.mat")
    rec = read_recording(tmp_path / "two.mat", variable="tach", fs_variable="fs")
    np.testing.assert_array_equal(rec.signals[:, 0], data[:, 0])  # MATLAB row vector -> one channel
    assert rec.signals.shape == (50, 1) and rec.fs_hz == 2560.0
    with pytest.raises(ValueError, match="no variable 'x'"):
        read_recording(tmp_path / "two.mat", variable="x")


def _write_mat73(path: pathlib.Path, arrays: dict[str, np.ndarray]) -> None:
    """A MATLAB v7.3 file: HDF5 with MATLAB's 512-byte header, arrays stored column-major."""
    with h5py.File(path, "w", userblock_size=512) as f:
        for name, arr in arrays.items():
            f[name] = np.asarray(arr).T  # MATLAB writes [samples, channels] as [channels, samples]
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 ."
    header = header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM"
    with open(path, "r+b") as fh:
        fh.write(header)


def test_mat_v73_through_h5py(tmp_path, data):
    path = tmp_path / "v73.mat"
    _write_mat73(path, {"acc": data})
    with pytest.raises(NotImplementedError):
        scipy.io.loadmat(path)  # the reason h5py is needed
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.signals, data)


def test_npy_1d_and_2d(tmp_path, data):
    np.save(tmp_path / "a.npy", data)
    np.save(tmp_path / "b.npy", data[:, 1])
    np.testing.assert_array_equal(read_recording(tmp_path / "a.npy").signals, data)
    rec = read_recording(tmp_path / "b.npy")
    assert rec.signals.shape == (50, 1) and rec.channel_names == ["ch0"]


@pytest.mark.filterwarnings("ignore::scipy.io.wavfile.WavFileWarning")
def test_wav_rate_and_pcm_scaling(tmp_path):
    pcm = np.array([[0, 16384], [-32768, 32767], [100, -100]], dtype=np.int16)
    scipy.io.wavfile.write(tmp_path / "r.wav", 48000, pcm)
    rec = read_recording(tmp_path / "r.wav")
    assert rec.fs_hz == 48000.0
    np.testing.assert_array_equal(rec.signals, pcm / 32768.0)
    (tmp_path / "bad.wav").write_bytes(b"RIFF1234WAVEjunk")
    with pytest.raises(ValueError, match=r"bad\.wav: unreadable WAV"):
        read_recording(tmp_path / "bad.wav")


# -- checks -----------------------------------------------------------------------------------------
def test_nan_run_names_channel_and_samples():
    x = np.zeros((20, 2))
    x[5:8, 1] = np.nan
    x[12, 0] = np.inf
    with pytest.raises(ValueError,
                       match=r"rec\.csv: non-finite .* channel 'b' at samples 5\.\.7 \(3 samples\); 4 samples"):
        check_finite(x, ["a", "b"], "rec.csv")
    check_finite(np.ones((3, 2)), ["a", "b"], "ok.csv")  # no error


def test_select_channels_by_name_and_index(data):
    from gearnet.io.readers import Recording

    rec = Recording(data, ["a1", "a2", "a3"], None)
    x, names = select_channels(rec, "a3,a1", "f")
    np.testing.assert_array_equal(x, data[:, [2, 0]])
    assert names == ["a3", "a1"]
    x, names = select_channels(rec, [1], "f")
    np.testing.assert_array_equal(x, data[:, [1]])
    with pytest.raises(ValueError, match=r"f: no channel 'a9'"):
        select_channels(rec, ["a9"], "f")
    with pytest.raises(ValueError, match="index 5 out of range"):
        select_channels(rec, [5], "f")


# -- windowing --------------------------------------------------------------------------------------
def test_window_starts_hand_worked():
    np.testing.assert_array_equal(window_starts(10, 4), [0, 4])
    np.testing.assert_array_equal(window_starts(10, 4, 0.5), [0, 2, 4, 6])
    assert window_starts(3, 4).size == 0
    assert hop_samples(2048, 0.75) == 512
    with pytest.raises(ValueError, match="overlap"):
        hop_samples(4, 1.0)


def test_block_windows_hand_worked():
    # blocks [0, 6) and [6, 10): windows of 4 with hop 2 -> block 0: 0, 2; block 1: 6
    starts, blocks = block_windows(10, 4, 0.5, block_samples=6)
    np.testing.assert_array_equal(starts, [0, 2, 6])
    np.testing.assert_array_equal(blocks, [0, 0, 1])
    # default without overlap: every window is its own block
    starts, blocks = block_windows(13, 4)
    np.testing.assert_array_equal(starts, [0, 4, 8])
    np.testing.assert_array_equal(blocks, [0, 1, 2])
    with pytest.raises(ValueError, match="block_samples"):
        block_windows(100, 8, 0.5, block_samples=4)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(0, 400),
    seg=st.integers(2, 40),
    overlap=st.sampled_from([0.0, 0.25, 0.5, 0.9]),
    extra=st.integers(0, 50),
)
def test_windows_of_different_blocks_never_share_samples(n, seg, overlap, extra):
    starts, blocks = block_windows(n, seg, overlap, block_samples=seg + extra)
    assert np.all(starts + seg <= n)
    assert np.all(np.diff(starts) > 0)
    for i in range(starts.size):
        for j in range(i + 1, starts.size):
            if blocks[i] != blocks[j]:
                assert starts[j] >= starts[i] + seg  # disjoint sample ranges
    # every window lies inside its block
    block = seg + extra
    assert np.all(starts // block == blocks) and np.all((starts + seg - 1) // block == blocks)


def test_extract_windows_matches_slicing(data):
    starts = np.array([0, 7, 30])
    w = extract_windows(data, starts, 10)
    assert w.shape == (3, 3, 10) and w.dtype == np.float32
    for k, s in enumerate(starts):
        np.testing.assert_array_equal(w[k], data[s : s + 10].T.astype(np.float32))

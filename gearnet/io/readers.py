"""Readers for recorded vibration signals.

Every reader returns a :class:`Recording` ``(signals, channel_names, fs_hz)``:

* ``signals`` -- float64 array ``[samples, channels]`` (columns are channels);
* ``channel_names`` -- one name per column (a CSV header, a MATLAB variable name, or ``ch0``,
  ``ch1``, ... where the file names none);
* ``fs_hz`` -- the sampling rate stored in the file (WAV, or a MATLAB variable named with
  ``fs_variable``), or ``None`` where the format carries none (CSV, ``.npy``, plain ``.mat``).
  A missing sampling rate is never guessed: the importer requires it from the user.

Supported formats (chosen from the file name): ``.csv``/``.txt`` and their gzipped forms
(``.csv.gz``), a ``.zip`` holding one such text file (as the PHM 2009 gearbox data is published:
whitespace-separated, no header), MATLAB ``.mat`` (v4/v5 through :func:`scipy.io.loadmat`, v7.3
through h5py), ``.npy`` and ``.wav``.  Every error names the file, and for text files the line.
"""

from __future__ import annotations

import codecs
import gzip
import io
import math
import os
import pathlib
import re
import zipfile
import zlib
from typing import NamedTuple

import numpy as np

from gearnet.utils.inputs import check_input_file

__all__ = [
    "FORMATS", "Recording", "detect_format", "read_recording", "read_csv", "read_mat", "read_npy",
    "transposed_hint", "read_wav", "check_finite", "FLAT_REL_TOL", "flat_channels", "flat_from_range",
    "select_channels",
]

FORMATS = ("csv", "mat", "npy", "wav")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*([eE][+-]?\d+)?|\.\d+([eE][+-]?\d+)?|nan|inf|infinity)$", re.I)


class Recording(NamedTuple):
    """A recording as read from disk: ``signals [samples, channels]``, names, rate (or None)."""

    signals: np.ndarray
    channel_names: list[str]
    fs_hz: float | None


def detect_format(path: str | os.PathLike) -> str:
    """The reader for ``path`` from its suffix: ``csv``, ``mat``, ``npy`` or ``wav``; a ``.zip``
    is read as the text file it holds (``csv``: :func:`zip_member` checks it when it is read)."""
    name = pathlib.Path(path).name.lower()
    if name.endswith(".gz"):
        name = name[:-3]
    for suffix, fmt in ((".csv", "csv"), (".txt", "csv"), (".zip", "csv"), (".mat", "mat"), (".npy", "npy"),
                        (".wav", "wav")):
        if name.endswith(suffix):
            return fmt
    raise ValueError(
        f"{path}: unknown recording format (expected a file ending in .csv, .csv.gz, .txt, .zip, .mat, "
        ".npy or .wav)"
    )


def zip_member(path: str | os.PathLike) -> tuple[str, bytes]:
    """The name and bytes of the one text file (``.txt`` or ``.csv``) a ``.zip`` holds.

    Parameters
    ----------
    path : str or path-like
        The archive.

    Returns
    -------
    tuple of (str, bytes)
        The member's name and its uncompressed bytes.

    Raises
    ------
    ValueError
        Not a zip archive, a corrupt one, no member or several (folders do not count), or a member
        that is not a ``.txt``/``.csv`` text file; the message names the archive and its members.
    """
    path = pathlib.Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            members = [m for m in zf.infolist() if not m.is_dir()]
            if len(members) != 1:
                names = [m.filename for m in members]
                shown = names if len(names) <= 6 else [*names[:5], f"... {len(names) - 5} more"]
                raise ValueError(f"{path}: a zip with {len(members)} members {shown}; expected exactly one "
                                 "recording (a .txt or .csv file) per archive")
            member = members[0]
            if not member.filename.lower().endswith((".txt", ".csv")):
                raise ValueError(f"{path}: the zip holds {member.filename!r}; expected a .txt or .csv text file")
            return member.filename, zf.read(member)
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: not a readable zip archive ({exc})") from exc
    except (EOFError, zlib.error) as exc:
        raise ValueError(f"{path}: truncated or corrupt zip archive ({exc})") from exc


def read_recording(
    path: str | os.PathLike,
    *,
    variable: str | None = None,
    fs_variable: str | None = None,
    delimiter: str | None = None,
) -> Recording:
    """Read one recording in any supported format (see the module docstring).

    ``variable`` selects the MATLAB variable (required when a ``.mat`` file holds several
    numeric arrays); ``fs_variable`` names a scalar MATLAB variable holding the sampling rate in
    Hz; ``delimiter`` overrides the CSV delimiter detection.
    """
    path = check_input_file(path, "recording")  # missing, link loop, folder, pipe: named as such
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: file is empty (0 bytes)")
    fmt = detect_format(path)
    if fmt == "csv":
        rec = read_csv(path, delimiter=delimiter)
    elif fmt == "mat":
        rec = read_mat(path, variable=variable, fs_variable=fs_variable)
    elif fmt == "npy":
        rec = read_npy(path)
    else:
        rec = read_wav(path)
    if rec.signals.shape[0] == 0:
        raise ValueError(f"{path}: recording holds no samples")
    return rec


# -- CSV ------------------------------------------------------------------------------------------
def _open_text(path: pathlib.Path) -> str:
    """The whole text of a (possibly gzipped, or zipped as one member) file; truncated or corrupt
    archives raise."""
    name = path.name.lower()
    try:
        if name.endswith(".zip"):
            raw = zip_member(path)[1]
        elif name.endswith(".gz"):
            with gzip.open(path, "rb") as fh:
                raw = fh.read()
        else:
            raw = path.read_bytes()
    except EOFError as exc:
        raise ValueError(f"{path}: truncated gzip file ({exc})") from exc
    except (gzip.BadGzipFile, zlib.error, OSError) as exc:
        raise ValueError(f"{path}: unreadable file ({exc})") from exc
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):  # "Unicode text" of spreadsheets
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: a UTF-16 text file (byte-order mark) that does not decode ({exc})") from exc
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        nul = raw[:4096].count(0)
        hint = ("; it holds NUL bytes, as UTF-16/UTF-32 text without a byte-order mark or a binary "
                "file does: save it as UTF-8 (or ASCII) text" if nul else "; save it as UTF-8 text")
        raise ValueError(f"{path}: not UTF-8 text ({exc}){hint}") from exc


def _sniff_delimiter(line: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return None  # whitespace


def _split(line: str, delimiter: str | None) -> list[str]:
    return [t.strip() for t in (line.split(delimiter) if delimiter else line.split())]


def read_csv(path: str | os.PathLike, *, delimiter: str | None = None) -> Recording:
    """Delimited text (optionally gzipped): one column per channel, an optional header row.

    The header is recognised as a first non-empty line with a non-numeric field.  The delimiter
    is ``,``, ``;``, tab or whitespace, detected from the first line unless given.
    """
    path = pathlib.Path(path)
    text = _open_text(path)
    lines = text.splitlines()
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        raise ValueError(f"{path}: file is empty (no text lines)")
    if delimiter is None:
        delimiter = _sniff_delimiter(lines[first])
    tokens = _split(lines[first], delimiter)
    has_header = not all(_NUMBER.match(t) for t in tokens)
    n_cols = len(tokens)
    if has_header:
        names = tokens
        if any(not t for t in names):
            raise ValueError(f"{path}: line {first + 1}: empty column name in header {names}")
        twice = sorted({t for t in names if names.count(t) > 1})
        if twice:  # a channel picked by name would silently be the first of them
            raise ValueError(f"{path}: line {first + 1}: column name(s) {twice} appear more than once "
                             f"in the header {names[:12]}; give every channel its own name")
        data_start = first + 1
    else:
        names = [f"ch{i}" for i in range(n_cols)]
        data_start = first
    _refuse_gaps(path, lines, data_start)
    body = "\n".join(lines[data_start:])
    if not body.strip():
        raise ValueError(f"{path}: no data rows after the header (line {first + 1})")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=delimiter, ndmin=2, dtype=np.float64)
    except ValueError:
        _raise_csv_error(path, lines, data_start, delimiter, n_cols)
        raise  # pragma: no cover - _raise_csv_error always raises
    if data.shape[1] != n_cols:
        raise ValueError(
            f"{path}: data rows have {data.shape[1]} columns but line {first + 1} has {n_cols}"
        )
    return Recording(data, list(names), None)


def _refuse_gaps(path, lines: list[str], data_start: int) -> None:
    """Refuse a blank line between data rows: dropping it would join the samples on either side
    as if they were contiguous (trailing blank lines are fine)."""
    end = len(lines)
    while end > data_start and not lines[end - 1].strip():
        end -= 1
    for i in range(data_start, end):
        if not lines[i].strip():
            raise ValueError(
                f"{path}: line {i + 1} is blank, between data rows {i} and {i + 2}: a gap in the recording? "
                "Its samples would be joined across it; remove the blank line if the recording is "
                "continuous, or split the file there"
            )


def _raise_csv_error(path, lines, data_start, delimiter, n_cols) -> None:
    """Locate the first bad line of a CSV and raise a message naming it."""
    for i in range(data_start, len(lines)):
        line = lines[i]
        if not line.strip():
            continue
        tokens = _split(line, delimiter)
        if len(tokens) != n_cols:
            raise ValueError(
                f"{path}: line {i + 1} has {len(tokens)} columns, expected {n_cols} "
                f"(a truncated or malformed row?): {line[:80]!r}"
            )
        for j, t in enumerate(tokens):
            if not _NUMBER.match(t):
                raise ValueError(
                    f"{path}: line {i + 1}, column {j + 1}: {t!r} is not a number"
                )
    raise ValueError(f"{path}: could not parse the numeric data")


# -- MATLAB ---------------------------------------------------------------------------------------
def _as_2d(arr: np.ndarray, path, what: str) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.dtype.kind not in "fiub":
        raise ValueError(f"{path}: {what} has non-numeric dtype {arr.dtype}")
    arr = np.squeeze(arr) if arr.ndim > 2 else arr
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"{path}: {what} has shape {arr.shape}, expected [samples] or [samples, channels]")
    if arr.shape[0] == 1 and arr.shape[1] > 1:  # a MATLAB row vector: one channel
        arr = arr.T
    return arr.astype(np.float64)


def read_mat(
    path: str | os.PathLike, *, variable: str | None = None, fs_variable: str | None = None
) -> Recording:
    """A MATLAB file; the array's columns are channels (MATLAB's usual ``[samples, channels]``)."""
    import scipy.io

    path = pathlib.Path(path)
    try:
        contents = scipy.io.loadmat(path)
        v73 = False
    except NotImplementedError:  # MATLAB v7.3 = HDF5
        v73 = True
    except Exception as exc:  # scipy raises ValueError/TypeError/OSError on damaged files
        raise ValueError(f"{path}: unreadable MATLAB file ({exc})") from exc
    if v73:
        contents = _read_mat73(path)
    arrays = {
        k: v
        for k, v in contents.items()
        if not k.startswith("__") and isinstance(v, np.ndarray) and v.dtype.kind in "fiu" and v.size > 1
    }
    if variable is None:
        complex_arrays = sorted(k for k, v in contents.items() if not k.startswith("__")
                                and isinstance(v, np.ndarray) and v.dtype.kind == "c")
        if not arrays and complex_arrays:
            raise ValueError(
                f"{path}: no real-valued signal array; complex arrays {complex_arrays} are not "
                "accelerometer signals (store their real part or magnitude, e.g. real(z) in MATLAB)"
            )
        if len(arrays) != 1:
            raise ValueError(
                f"{path}: holds {len(arrays)} numeric arrays {sorted(arrays)}; choose one with "
                "variable=... (CLI: --variable)"
            )
        variable = next(iter(arrays))
    if variable not in contents:
        names = sorted(k for k in contents if not k.startswith("__"))
        raise ValueError(f"{path}: no variable {variable!r}; variables: {names}")
    data = _as_2d(contents[variable], path, f"variable {variable!r}")
    fs_hz = None
    if fs_variable is not None:
        if fs_variable not in contents:
            raise ValueError(f"{path}: no sampling-rate variable {fs_variable!r}")
        fs = np.asarray(contents[fs_variable], dtype=np.float64).ravel()
        if fs.size != 1 or not np.isfinite(fs[0]) or fs[0] <= 0:
            raise ValueError(f"{path}: {fs_variable!r} is not a positive scalar sampling rate")
        fs_hz = float(fs[0])
    if data.shape[1] == 1:
        names = [variable]
    else:
        names = [f"{variable}[{i}]" for i in range(data.shape[1])]
    return Recording(data, names, fs_hz)


def _read_mat73(path: pathlib.Path) -> dict[str, np.ndarray]:
    import h5py

    out: dict[str, np.ndarray] = {}
    try:
        with h5py.File(path, "r") as f:
            for k, ds in f.items():
                if isinstance(ds, h5py.Dataset) and ds.dtype.kind in "fiu":
                    # h5py sees MATLAB's column-major arrays transposed
                    out[k] = np.asarray(ds[()]).T
    except OSError as exc:
        raise ValueError(f"{path}: unreadable MATLAB v7.3 (HDF5) file ({exc})") from exc
    return out


# -- NumPy / WAV ----------------------------------------------------------------------------------
def read_npy(path: str | os.PathLike) -> Recording:
    """A ``.npy`` array ``[samples]`` or ``[samples, channels]`` (no pickles)."""
    path = pathlib.Path(path)
    _check_npy_header(path)
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: unreadable .npy file ({exc})") from exc
    except MemoryError:
        raise ValueError(f"{path}: the .npy array does not fit in memory ({path.stat().st_size} bytes on "
                         "disk)") from None
    data = _as_2d(arr, path, "array")
    return Recording(data, [f"ch{i}" for i in range(data.shape[1])], None)


def _check_npy_header(path: pathlib.Path) -> None:
    """Refuse a ``.npy`` whose header claims more data than the file holds (before allocating it)."""
    fmt = np.lib.format
    try:
        with open(path, "rb") as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = fmt.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = fmt.read_array_header_2_0(fh)
            else:
                return  # a newer header version: np.load below checks it
            offset = fh.tell()
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: unreadable .npy file ({exc})") from exc
    if dtype.hasobject:
        raise ValueError(f"{path}: the .npy array holds Python objects ({dtype}); expected numbers "
                         "(pickled objects are never loaded)")
    need = math.prod(shape) * dtype.itemsize
    have = path.stat().st_size - offset
    if need > have:
        raise ValueError(f"{path}: the .npy header claims shape {list(shape)} of {dtype} ({need} bytes), "
                         f"but the file holds {have} bytes of data: truncated or damaged")


def transposed_hint(signals: np.ndarray) -> str:
    """A hint for an array that looks stored as [channels, samples] (fewer rows than columns)."""
    rows, cols = signals.shape[:2]
    if rows < cols:
        return (f"; the array looks transposed: {rows} row(s) x {cols} column(s) read as {rows} samples of "
                f"{cols} channels; recordings are [samples, channels], so save it transposed (e.g. "
                "numpy: np.save(path, x.T))")
    return ""


def read_wav(path: str | os.PathLike) -> Recording:
    """A WAV file; integer PCM is scaled to [-1, 1) (divided by 2^(bits-1)), the rate is the file's."""
    import scipy.io.wavfile

    path = pathlib.Path(path)
    try:
        rate, data = scipy.io.wavfile.read(path)
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: unreadable WAV file ({exc})") from exc
    if data.dtype.kind == "i":
        data = data.astype(np.float64) / float(2 ** (8 * data.dtype.itemsize - 1))
    elif data.dtype == np.uint8:
        data = (data.astype(np.float64) - 128.0) / 128.0
    data = _as_2d(data, path, "audio data")
    return Recording(data, [f"ch{i}" for i in range(data.shape[1])], float(rate))


# -- checks shared by import and predict -------------------------------------------------------------
def check_finite(signals: np.ndarray, channel_names, path) -> None:
    """Raise naming the file, channel and sample range of the first run of NaN/inf values."""
    bad = ~np.isfinite(signals)
    if not bad.any():
        return
    rows, cols = np.nonzero(bad)
    first = int(rows.min())
    col = int(cols[rows == first][0])
    column = bad[:, col]
    end = first
    while end + 1 < column.size and column[end + 1]:
        end += 1
    total = int(bad.any(axis=1).sum())
    raise ValueError(
        f"{path}: non-finite values (NaN/inf) in channel {channel_names[col]!r} at samples "
        f"{first}..{end} ({end - first + 1} samples); {total} samples with NaN/inf in total"
    )


#: a channel is flat when peak-to-peak <= FLAT_REL_TOL * max |x| (0 for an all-zero window)
FLAT_REL_TOL = 1e-9


def flat_channels(windows: np.ndarray) -> np.ndarray:
    """``[B, C]`` bool: the channel is constant within the window (see :data:`FLAT_REL_TOL`)."""
    w = np.asarray(windows, dtype=np.float64)
    return flat_from_range(w.max(axis=-1), w.min(axis=-1))


def flat_from_range(hi: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """:func:`flat_channels` from each channel's largest and smallest sample ``[B, C]``
    (max |x| = max(hi, -lo): no pass over the samples beyond the two reductions)."""
    hi, lo = np.asarray(hi, dtype=np.float64), np.asarray(lo, dtype=np.float64)
    return hi - lo <= FLAT_REL_TOL * np.maximum(hi, -lo)


def select_channels(
    rec: Recording, channels, path
) -> tuple[np.ndarray, list[str]]:
    """Columns of ``rec`` picked by name (or by 0-based index); ``None`` keeps all of them."""
    if channels is None:
        return rec.signals, list(rec.channel_names)
    if isinstance(channels, str):
        channels = [c.strip() for c in channels.split(",") if c.strip()]
    idx = []
    for c in channels:
        if isinstance(c, str) and c in rec.channel_names:
            idx.append(rec.channel_names.index(c))
        elif isinstance(c, (int, np.integer)) or (isinstance(c, str) and c.isdigit()):
            i = int(c)
            if not 0 <= i < len(rec.channel_names):
                raise ValueError(
                    f"{path}: channel index {i} out of range; the file has "
                    f"{len(rec.channel_names)} columns {rec.channel_names}"
                )
            idx.append(i)
        else:
            raise ValueError(
                f"{path}: no channel {c!r}; the file has {len(rec.channel_names)} columns "
                f"{rec.channel_names} (channels are picked by name or 0-based index)"
            )
    if len(set(idx)) != len(idx):
        raise ValueError(f"channels: {list(channels)} names a column twice")
    return rec.signals[:, idx], [rec.channel_names[i] for i in idx]

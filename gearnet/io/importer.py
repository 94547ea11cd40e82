"""Turn recordings into a gearnet signal store (``gearnet import``).

Each file is read (:mod:`gearnet.io.readers`), its channels are selected, it is checked (sampling
rate, column count, NaN/inf runs, at least one window long), cut into blocks and windows
(:mod:`gearnet.io.windowing`) and streamed into a :class:`gearnet.store.SignalStoreWriter`.
One store ``run_id`` per recording block, numbered across all files; ``start_sample`` is the
window's first sample in its recording; ``source`` is the file name; ``fault`` is the label.

Labels come from one of

* a **manifest** CSV with a header and the columns ``file``, ``label`` and optionally
  ``load_pct`` (alias ``load``), ``load_nm``, ``speed_rpm`` (alias ``speed``); relative file paths
  are taken relative to the manifest's folder;
* a **label pattern**: a regular expression searched in each file *name*; its named group
  ``label`` (or else its first group) is the label, and the optional named groups ``load_pct``
  (or ``load``), ``load_nm``, ``speed_rpm`` (or ``speed``) and ``speed_hz`` (shaft frequency,
  stored as ``60 * speed_hz`` rpm) give the operating point; ``label_map`` translates matched
  tokens (e.g. ``{"h": "healthy"}``);
* a constant ``label`` for every file.

A tachometer channel (``tacho_column``, CLI ``--tacho-column``) is taken out of the signals and
stored as pulse times beside them (store field ``tacho_s``, attributes ``tacho_pulses_per_rev``,
``tacho_column``; :mod:`gearnet.io.tacho`).

A bad file stops the import with an error naming it, unless ``skip_bad=True``: then it is
reported through ``on_skip`` (default: a :class:`UserWarning`) and listed in the store attribute
``skipped_files``; never skipped silently.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import pathlib
import re
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from gearnet.io.readers import (
    check_finite,
    detect_format,
    flat_channels,
    read_recording,
    select_channels,
    transposed_hint,
)
from gearnet.io.windowing import block_windows, extract_windows, hop_samples, resolve_block_samples
from gearnet.store import SignalStoreWriter
from gearnet.utils.atomic import check_output
from gearnet.utils.inputs import check_input_file

__all__ = [
    "FileSpec", "read_manifest", "label_from_pattern", "file_sha256", "refuse_duplicates", "load_signals",
    "import_recordings",
]

MANIFEST_COLUMNS = {
    "file": "file",
    "label": "label",
    "load_pct": "load_pct",
    "load": "load_pct",
    "load_nm": "load_nm",
    "speed_rpm": "speed_rpm",
    "speed": "speed_rpm",
}
_NUMERIC_GROUPS = {"load_pct": "load_pct", "load": "load_pct", "load_nm": "load_nm",
                   "speed_rpm": "speed_rpm", "speed": "speed_rpm"}


@dataclasses.dataclass
class FileSpec:
    """One recording to import and its labels/operating point."""

    path: pathlib.Path
    label: str
    load_pct: float = math.nan
    load_nm: float = math.nan
    speed_rpm: float = math.nan
    where: str = ""  # e.g. "manifest m.csv line 3", for messages


# -- labelling ------------------------------------------------------------------------------------
def read_manifest(manifest: str | os.PathLike) -> list[FileSpec]:
    """Parse a manifest CSV (see the module docstring); errors name the manifest line."""
    manifest = check_input_file(manifest, "manifest")
    with open(manifest, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"manifest {manifest} is empty; "
                             "expected a header 'file,label[,load_pct,speed_rpm,load_nm]'") from None
        unknown = [h for h in header if h not in MANIFEST_COLUMNS]
        if unknown:
            raise ValueError(
                f"manifest {manifest}: unknown column(s) {unknown}; valid: {sorted(MANIFEST_COLUMNS)}"
            )
        if "file" not in header or "label" not in header:
            raise ValueError(f"manifest {manifest}: header {header} must contain 'file' and 'label'")
        specs = []
        for row in reader:
            line = reader.line_num
            if not any(c.strip() for c in row):
                continue
            if len(row) != len(header):
                raise ValueError(
                    f"manifest {manifest} line {line}: {len(row)} fields, expected {len(header)} ({header})"
                )
            rec = {MANIFEST_COLUMNS[h]: c.strip() for h, c in zip(header, row, strict=True)}
            if not rec["file"] or not rec["label"]:
                raise ValueError(f"manifest {manifest} line {line}: empty 'file' or 'label'")
            path = pathlib.Path(rec["file"])
            if not path.is_absolute():
                path = manifest.parent / path
            spec = FileSpec(path=path, label=rec["label"], where=f"manifest {manifest} line {line}")
            for key in ("load_pct", "load_nm", "speed_rpm"):
                if rec.get(key):
                    try:
                        setattr(spec, key, float(rec[key]))
                    except ValueError:
                        raise ValueError(
                            f"manifest {manifest} line {line}: {key} {rec[key]!r} is not a number"
                        ) from None
            specs.append(spec)
    if not specs:
        raise ValueError(f"manifest {manifest} lists no files")
    seen: dict[str, FileSpec] = {}
    for spec in specs:
        first = seen.setdefault(os.path.realpath(spec.path), spec)
        if first is not spec:
            conflict = (f" with conflicting labels {first.label!r} and {spec.label!r}"
                        if first.label != spec.label else "")
            raise ValueError(f"manifest {manifest}: {spec.path} is listed twice{conflict} "
                             f"({first.where} and {spec.where}); list each recording once")
    return specs


def label_from_pattern(path: pathlib.Path, pattern: re.Pattern, label_map: Mapping[str, str] | None) -> FileSpec:
    """A :class:`FileSpec` from a file name matched against ``pattern``."""
    m = pattern.search(path.name)
    if m is None:
        raise ValueError(f"{path}: file name does not match the label pattern {pattern.pattern!r}")
    groups = m.groupdict()
    if groups.get("label") is not None:
        token = groups["label"]
    elif m.re.groups >= 1 and m.group(1) is not None:
        token = m.group(1)
    else:
        raise ValueError(f"label pattern {pattern.pattern!r} has no 'label' group (or first group)")
    if label_map:
        if token not in label_map:
            raise ValueError(
                f"{path}: label {token!r} from the file name is not in label_map {dict(label_map)}"
            )
        token = label_map[token]
    spec = FileSpec(path=path, label=token, where=f"file name {path.name}")
    for group, key in _NUMERIC_GROUPS.items():
        if groups.get(group) is not None:
            setattr(spec, key, float(groups[group]))
    if groups.get("speed_hz") is not None:
        spec.speed_rpm = 60.0 * float(groups["speed_hz"])
    return spec


def _plan(files, manifest, label_pattern, label_map, label) -> list[FileSpec | tuple[pathlib.Path, Exception]]:
    given = sum(x is not None for x in (manifest, label_pattern, label))
    if given != 1:
        raise ValueError(
            "labels: give exactly one of manifest (--manifest), label_pattern (--label-pattern) "
            f"or label (--label); got {given}"
        )
    files = [pathlib.Path(f) for f in (files or [])]
    if manifest is not None:
        specs = read_manifest(manifest)
        if not files:
            return list(specs)
        by_path = {os.path.realpath(s.path): s for s in specs}
        by_name: dict[str, list[FileSpec]] = {}
        for s in specs:
            by_name.setdefault(s.path.name, []).append(s)
        out = []
        for f in files:
            s = by_path.get(os.path.realpath(f))
            if s is None and len(by_name.get(f.name, [])) == 1:
                s = by_name[f.name][0]
            if s is None:
                raise ValueError(f"{f}: not listed in manifest {manifest}")
            out.append(dataclasses.replace(s, path=f))
        return out
    if not files:
        raise ValueError("files: no recordings given")
    if label is not None:
        return [FileSpec(path=f, label=str(label), where="label option") for f in files]
    pattern = re.compile(label_pattern)
    out: list = []
    for f in files:
        try:
            out.append(label_from_pattern(f, pattern, label_map))
        except ValueError as exc:
            out.append((f, exc))
    return out


def _class_names(specs: list[FileSpec], class_names: Sequence[str] | None) -> list[str]:
    if class_names is not None:
        names = list(class_names)
        for s in specs:
            if s.label not in names:
                raise ValueError(
                    f"{s.where}: unknown label {s.label!r} for file {s.path}; expected one of {names}"
                )
        return names
    found = sorted({s.label for s in specs})
    if "healthy" in found:  # healthy first: index 0 is the reference state
        found.remove("healthy")
        found.insert(0, "healthy")
    return found


def file_sha256(path: pathlib.Path) -> str:
    """SHA-256 of a file's bytes."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def refuse_duplicates(planned: Sequence[FileSpec | tuple[pathlib.Path, Exception]]) -> dict[str, str]:
    """Refuse a recording given twice: the same resolved path, or identical contents.

    The same windows would otherwise be stored twice (possibly under two labels) and could land
    on both sides of a split.  Returns ``{str(path): sha256}`` of the files that could be read
    (unreadable ones are left to the import's own error or skip report).
    """
    by_real: dict[str, FileSpec] = {}
    by_hash: dict[str, FileSpec] = {}
    hashes: dict[str, str] = {}
    for spec in planned:
        if not isinstance(spec, FileSpec):
            continue
        real = os.path.realpath(spec.path)
        first = by_real.get(real)
        if first is not None:
            labels = (f" with conflicting labels {first.label!r} and {spec.label!r}"
                      if first.label != spec.label else "")
            raise ValueError(
                f"{spec.path} is listed twice{labels} (as {_describe(first)} and as {_describe(spec)}); "
                "each recording may be imported once"
            )
        by_real[real] = spec
        try:
            digest = file_sha256(spec.path)
        except OSError:
            continue
        hashes[str(spec.path)] = digest
        first = by_hash.get(digest)
        if first is not None:
            labels = (f", labelled {first.label!r} and {spec.label!r}" if first.label != spec.label else "")
            raise ValueError(
                f"{spec.path} and {first.path} have identical contents (SHA-256 {digest[:12]}...{labels}); "
                "each recording may be imported once"
            )
        by_hash[digest] = spec
    return hashes


def _describe(spec: FileSpec) -> str:
    return f"{spec.path}" + (f" in {spec.where}" if spec.where.startswith("manifest") else "")


def _refuse_emptied_classes(specs: Sequence[FileSpec], skipped: Sequence[dict[str, str]],
                            names: Sequence[str]) -> None:
    """With skip_bad: refuse an import whose skips removed every file of a class."""
    skipped_files = {s["file"] for s in skipped}
    for name in names:
        of_class = [str(s.path) for s in specs if s.label == name]
        if of_class and all(f in skipped_files for f in of_class):
            raise ValueError(
                f"class {name!r}: every one of its {len(of_class)} file(s) was skipped as bad "
                f"({', '.join(of_class)}); the store would hold no {name!r} windows. Fix or remove "
                "those files (or drop the class)"
            )


def _warn_flat(path, windows: np.ndarray, names: Sequence[str], warn: Callable[[str], None]) -> None:
    """Report channels that are constant in some windows (what predict flags as a sensor fault)."""
    flat = flat_channels(windows)
    for c in np.flatnonzero(flat.any(axis=0)):
        k, n = int(flat[:, c].sum()), flat.shape[0]
        where = "the whole recording" if k == n else f"{k} of {n} windows"
        warn(f"{path}: channel {names[c]!r} is constant (flat) in {where}: a dead or disconnected "
             "sensor? Imported as it is; gearnet predict flags such windows as sensor faults")


# -- reading one file -----------------------------------------------------------------------------
def load_signals(
    path: pathlib.Path,
    *,
    channels=None,
    fs_hz: float | None = None,
    min_samples: int = 1,
    variable: str | None = None,
    fs_variable: str | None = None,
    expect_channels: Sequence[str] | None = None,
    tacho_column: str | int | None = None,
    column_names: Sequence[str] | None = None,
):
    """Read, select channels, check rate/columns/finite values/length; ``[samples, C]``, names, fs.

    ``column_names``: names for the columns of a file that names none (a text file without a
    header row, ``.npy``, WAV: ``ch0``, ``ch1``, ... otherwise), one per column, before the
    tachometer column and ``channels`` are picked (by these names or by position).

    ``expect_channels``: the channel names every file must yield (the first file's), so a file
    with a different column count or layout is refused with a message naming it.
    ``tacho_column``: a tachometer channel, taken out of the columns (``channels`` then pick among
    the others); the result is then ``(signals, names, fs, tacho [samples])``.
    """
    rec = read_recording(path, variable=variable, fs_variable=fs_variable)
    if column_names is not None:
        given = [str(c) for c in column_names]
        unnamed = [f"ch{i}" for i in range(len(rec.channel_names))]
        if list(rec.channel_names) != unnamed:
            raise ValueError(f"{path}: the file names its columns {list(rec.channel_names)}; column_names "
                             f"{given} are for files without a header")
        if len(given) != len(unnamed) or len(set(given)) != len(given):
            raise ValueError(f"{path}: {len(unnamed)} columns, but column_names gives {len(given)} names "
                             f"{given}; expected {len(unnamed)} distinct names")
        rec = rec._replace(channel_names=given)
    tacho = None
    if tacho_column is not None:
        from gearnet.io.tacho import tacho_index

        i = tacho_index(list(rec.channel_names), tacho_column, path)
        tacho = np.asarray(rec.signals[:, i], dtype=np.float64)
        check_finite(tacho[:, None], [rec.channel_names[i]], path)
        keep = [j for j in range(len(rec.channel_names)) if j != i]
        rec = rec._replace(signals=rec.signals[:, keep], channel_names=[rec.channel_names[j] for j in keep])
    if channels is None and expect_channels is not None and len(rec.channel_names) != len(expect_channels):
        raise ValueError(
            f"{path}: {len(rec.channel_names)} columns {rec.channel_names}, expected "
            f"{len(expect_channels)} ({list(expect_channels)}) like the other recordings"
        )
    signals, names = select_channels(rec, channels, path)
    if expect_channels is not None and names != list(expect_channels):
        raise ValueError(f"{path}: channels {names} differ from the other recordings' {list(expect_channels)}")
    if rec.fs_hz is not None and fs_hz is not None and not math.isclose(rec.fs_hz, fs_hz, rel_tol=1e-9):
        raise ValueError(f"{path}: the file's sampling rate is {rec.fs_hz:g} Hz but fs_hz={fs_hz:g} was given")
    fs = rec.fs_hz if rec.fs_hz is not None else fs_hz
    if fs is None:
        raise ValueError(
            f"fs_hz is required: {path} ({detect_format(path)}) does not store a sampling rate; give "
            "it explicitly (CLI: --fs-hz); it is never guessed"
        )
    if not math.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs_hz must be a positive number, got {fs!r}")
    check_finite(signals, names, path)
    if signals.shape[0] < min_samples:
        raise ValueError(
            f"{path}: {signals.shape[0]} samples, shorter than one window ({min_samples} samples)"
            + transposed_hint(rec.signals)
        )
    return (signals, names, float(fs)) if tacho is None else (signals, names, float(fs), tacho)


# -- the import -----------------------------------------------------------------------------------
def import_recordings(
    files: Sequence[str | os.PathLike] | None = None,
    out: str | os.PathLike | None = None,
    *,
    segment_samples: int,
    fs_hz: float | None = None,
    channels: Sequence[str | int] | str | None = None,
    overlap: float = 0.0,
    block_samples: int | None = None,
    manifest: str | os.PathLike | None = None,
    label_pattern: str | None = None,
    label_map: Mapping[str, str] | None = None,
    label: str | None = None,
    class_names: Sequence[str] | None = None,
    variable: str | None = None,
    fs_variable: str | None = None,
    skip_bad: bool = False,
    overwrite: bool = False,
    on_skip: Callable[[pathlib.Path, Exception], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
    extra_config: Mapping[str, Any] | None = None,
    extra_attrs: Mapping[str, Any] | None = None,
    tacho_column: str | int | None = None,
    pulses_per_rev: int = 1,
    tacho_threshold: float | None = None,
    max_pulse_jump: float | None = None,
    column_names: Sequence[str] | None = None,
) -> pathlib.Path:
    """Import recordings into the signal store ``out``; returns its path.

    Parameters
    ----------
    files : recordings (any supported format); optional with a manifest (then all listed files).
    out : destination ``.h5`` store.
    segment_samples : window length in samples.
    fs_hz : sampling rate in Hz, required unless every file stores one (WAV); must match it.
    channels : channel names or 0-based column indices to keep (None: all).
    overlap : window overlap as a fraction in [0, 1).
    block_samples : contiguous block length for split grouping (see :mod:`gearnet.io.windowing`).
    manifest / label_pattern (+ label_map) / label : where labels come from (exactly one).
    class_names : class order; labels outside it are errors (default: sorted, "healthy" first).
    variable, fs_variable : MATLAB variable names for the signals / the sampling rate.
    skip_bad : report and skip unreadable or invalid files instead of stopping.
    overwrite : replace an existing store.
    on_skip : called with (path, error) for each skipped file (default: a UserWarning).
    on_warning : called with a one-line message for each file imported with a doubt (a channel
        that is constant in some windows: a dead sensor?); default: a UserWarning.
    extra_config, extra_attrs : added to the stored ``config_yaml`` / to the file attributes.
    tacho_column : a tachometer channel of every file (name or index), stored as pulse times per
        window (``tacho_s``) with ``pulses_per_rev`` marks per revolution, found at
        ``tacho_threshold`` (default: mid-range), checked against ``max_pulse_jump``
        (:mod:`gearnet.io.tacho`).
    column_names : names for the columns of files that name none (no header row; ``.npy``, WAV),
        one per column, the tachometer's included; ``channels`` and ``tacho_column`` may then use
        them.
    """
    if out is None:
        raise ValueError("out: the destination store path is required")
    out = pathlib.Path(out)
    listed = [pathlib.Path(f) for f in (files or [])] + ([pathlib.Path(manifest)] if manifest is not None else [])
    check_output(out, inputs=listed, overwrite=overwrite, what="--out")
    hop = hop_samples(segment_samples, overlap)
    block = resolve_block_samples(segment_samples, overlap, block_samples)
    if isinstance(channels, str):
        channels = [c.strip() for c in channels.split(",") if c.strip()]
    if on_skip is None:
        def on_skip(path, exc):
            warnings.warn(f"skipped {path}: {exc}", UserWarning, stacklevel=3)

    if on_warning is None:
        def on_warning(message):
            warnings.warn(message, UserWarning, stacklevel=3)

    skipped: list[dict[str, str]] = []

    def bad(path, exc):
        if not skip_bad:
            raise exc
        skipped.append({"file": str(path), "error": str(exc)})
        on_skip(path, exc)

    planned = _plan(files, manifest, label_pattern, label_map, label)
    check_output(out, inputs=[p.path if isinstance(p, FileSpec) else p[0] for p in planned],
                 overwrite=overwrite, what="--out")
    file_sha256 = refuse_duplicates(planned)
    specs: list[FileSpec] = []
    for item in planned:
        if isinstance(item, tuple):
            bad(*item)
        else:
            specs.append(item)
    names = _class_names(specs, class_names)
    settings = {
        "files": [str(s.path) for s in specs],
        "file_sha256": {str(s.path): file_sha256[str(s.path)] for s in specs if str(s.path) in file_sha256},
        "segment_samples": int(segment_samples),
        "fs_hz": fs_hz,
        "channels": list(channels) if channels is not None else None,
        "overlap": float(overlap),
        "hop_samples": hop,
        "block_samples": block,
        "manifest": str(manifest) if manifest is not None else None,
        "label_pattern": label_pattern,
        "label_map": dict(label_map) if label_map else None,
        "label": label,
        "class_names": names,
        "variable": variable,
        "fs_variable": fs_variable,
        "skip_bad": bool(skip_bad),
    }
    if column_names is not None:
        settings["column_names"] = [str(c) for c in column_names]
    if tacho_column is not None:
        from gearnet.utils.pulses import MAX_PULSE_JUMP

        if isinstance(pulses_per_rev, bool) or not isinstance(pulses_per_rev, (int, np.integer)) or pulses_per_rev < 1:
            raise ValueError(f"pulses_per_rev (--pulses-per-rev) = {pulses_per_rev!r}: expected an integer >= 1")
        if tacho_threshold is not None and not math.isfinite(float(tacho_threshold)):
            raise ValueError(f"tacho_threshold (--tacho-threshold) = {tacho_threshold!r}: expected a finite number "
                             "(the pulse channel's units)")
        max_pulse_jump = MAX_PULSE_JUMP if max_pulse_jump is None else float(max_pulse_jump)
        if not max_pulse_jump > 1.0:
            raise ValueError(f"max_pulse_jump (--max-pulse-jump) = {max_pulse_jump!r}: expected a ratio > 1")
        settings.update(tacho_column=tacho_column, pulses_per_rev=int(pulses_per_rev),
                        tacho_threshold=tacho_threshold, max_pulse_jump=max_pulse_jump)
    if extra_config:
        settings.update(extra_config)

    writer: SignalStoreWriter | None = None
    store_channels: list[str] | None = None
    store_fs: float | None = None
    next_run = 0
    try:
        for spec in specs:
            try:
                loaded = load_signals(
                    spec.path,
                    channels=channels,
                    fs_hz=fs_hz if fs_hz is not None else store_fs,
                    min_samples=int(segment_samples),
                    variable=variable,
                    fs_variable=fs_variable,
                    expect_channels=store_channels,
                    tacho_column=tacho_column,
                    column_names=column_names,
                )
                signals, ch_names, fs = loaded[:3]
                starts, blocks = block_windows(signals.shape[0], segment_samples, overlap, block)
                tacho = {}
                if tacho_column is not None:
                    from gearnet.io.tacho import window_tacho_pulses

                    tacho["tacho_s"] = window_tacho_pulses(loaded[3], fs, starts, int(segment_samples), spec.path,
                                                           threshold=tacho_threshold, max_jump=max_pulse_jump)
            except (ValueError, OSError) as exc:
                bad(spec.path, exc)
                continue
            if writer is None:
                store_channels, store_fs = ch_names, fs
                settings["fs_hz"] = fs
                settings["channels"] = ch_names
                writer = SignalStoreWriter(
                    out,
                    fs_hz=fs,
                    class_names=names,
                    channel_names=ch_names,
                    segment_samples=int(segment_samples),
                    overwrite=overwrite,
                    attrs={"kind": "recorded", **dict(extra_attrs or {}),
                           **({} if tacho_column is None else {
                               "tacho_pulses_per_rev": int(pulses_per_rev), "tacho_column": str(tacho_column),
                               "tacho_shaft": "the monitored gear's"})},
                    ragged_fields=tuple(tacho),
                )
            windows = extract_windows(signals, starts, int(segment_samples))
            _warn_flat(spec.path, windows, ch_names, on_warning)
            writer.append(
                windows,
                label=names.index(spec.label),
                fault=spec.label,
                run_id=next_run + blocks,
                load_pct=spec.load_pct,
                load_nm=spec.load_nm,
                speed_rpm=_speed_rpm(spec.speed_rpm, tacho.get("tacho_s"), pulses_per_rev),
                start_sample=starts,
                source=spec.path.name,
                **tacho,
            )
            next_run += int(blocks.max()) + 1
        _refuse_emptied_classes(specs, skipped, names)
        if writer is None:
            raise ValueError(
                f"no recording could be imported ({len(skipped)} skipped: "
                + "; ".join(f"{s['file']}: {s['error']}" for s in skipped)
                + ")"
            )
        settings["skipped_files"] = skipped
        writer.set_attrs(
            config_yaml=yaml.safe_dump(settings, sort_keys=False),
            skipped_files=json.dumps(skipped),
            block_samples=block,
            hop_samples=hop,
            overlap=float(overlap),
        )
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    return writer.close()


def _speed_rpm(given: float, pulses, pulses_per_rev: int):
    """A window's shaft speed [rpm]: the manifest's, else (a tachometer column) its pulses'
    mean speed, else NaN.  With it a checkpoint knows its training speeds (``gearnet predict``
    flags windows at none of them)."""
    from gearnet.utils.pulses import pulse_speed_hz

    if np.isfinite(given) or pulses is None:
        return given
    return np.array([60.0 * pulse_speed_hz(p, pulses_per_rev) for p in pulses])

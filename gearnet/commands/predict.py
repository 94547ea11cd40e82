"""``gearnet predict``: class probabilities per window of new recordings, from a checkpoint."""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from collections import Counter
from typing import Any

import numpy as np

DESCRIPTION = """\
Read recordings (CSV, gzipped CSV, .mat, .npy, WAV), cut them into windows of the checkpoint's
length (non-overlapping by default) and write one JSON line per window
  {"file", "window", "start_sample", "prediction", "probabilities": {class: p}}
then one summary line per file
  {"file", "summary": {"windows", "majority", "share", "counts"}}.
Channels are matched by name (CSV header) or, for files without names, by position. A recording
whose sampling rate, channel count or length does not fit the checkpoint is refused.

example: gearnet predict --checkpoint best.ckpt --fs-hz 1 new/h30hz70.csv.gz
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "predict", help="predict classes of new recordings with a checkpoint",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="recordings")
    p.add_argument("--checkpoint", required=True, help="training checkpoint (.ckpt)")
    p.add_argument("--fs-hz", type=float, default=None,
                   help="sampling rate of the recordings in Hz (required unless a file stores it); must equal the checkpoint's")
    p.add_argument("--shaft-hz", type=float, default=None,
                   help="shaft speed in Hz for checkpoints with features.set=gear|all (default: the checkpoint's training speed)")
    p.add_argument("--overlap", type=float, default=0.0, help="window overlap fraction in [0, 1) (default 0)")
    p.add_argument("--variable", default=None, help="MATLAB variable holding the signals")
    p.add_argument("--skip-bad", action="store_true", help="report and skip files that cannot be used")
    p.add_argument("--out", default=None, help="write the JSON lines to this file instead of stdout")
    return p


def match_channels(signals: np.ndarray, names: list[str], pipeline, path) -> np.ndarray:
    """The columns of a recording that feed the model, in the checkpoint's channel order."""
    want = pipeline.channels
    store = pipeline.store_channels or want
    known = set(want) | set(store)
    if all(c in names for c in want):
        return signals[:, [names.index(c) for c in want]]
    if not known.intersection(names):  # no usable names (headerless CSV, .npy, WAV): by position
        if len(names) == len(want):
            return signals
        if pipeline.channel_indices is not None and len(names) == len(store):
            return signals[:, pipeline.channel_indices]
    expect = f"{len(want)} channels {want}"
    if store != want:
        expect += f" (or {len(store)} columns {store} as in the training store)"
    raise ValueError(f"{path}: {len(names)} columns {names}; the checkpoint expects {expect}")


def predict_recording(pipeline, path, *, fs_hz: float | None = None, overlap: float = 0.0,
                      variable: str | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per-window records and the per-file summary for one recording."""
    from gearnet.io.readers import check_finite, read_recording
    from gearnet.io.windowing import extract_windows, window_starts

    path = pathlib.Path(path)
    rec = read_recording(path, variable=variable)
    if rec.fs_hz is not None and fs_hz is not None and not math.isclose(rec.fs_hz, fs_hz, rel_tol=1e-9):
        raise ValueError(f"{path}: the file's sampling rate is {rec.fs_hz:g} Hz but --fs-hz {fs_hz:g} was given")
    fs = rec.fs_hz if rec.fs_hz is not None else fs_hz
    if fs is None:
        raise ValueError(
            f"{path}: the file stores no sampling rate; give it with --fs-hz (the checkpoint was "
            f"trained at {pipeline.fs_hz:g} Hz)"
        )
    if not math.isclose(fs, pipeline.fs_hz, rel_tol=1e-9):
        raise ValueError(
            f"{path}: sampling rate {fs:g} Hz does not fit the checkpoint, trained at {pipeline.fs_hz:g} Hz "
            f"(windows of {pipeline.segment_samples} samples); resample the recording first"
        )
    x = match_channels(rec.signals, list(rec.channel_names), pipeline, path)
    check_finite(x, pipeline.channels, path)
    S = pipeline.segment_samples
    if x.shape[0] < S:
        raise ValueError(f"{path}: {x.shape[0]} samples, shorter than one window of the checkpoint ({S} samples)")
    starts = window_starts(x.shape[0], S, overlap)
    proba = pipeline.predict_proba(extract_windows(x, starts, S).astype(np.float64))
    classes = pipeline.class_names
    pred = proba.argmax(axis=1)
    records = [
        {
            "file": str(path),
            "window": k,
            "start_sample": int(s),
            "prediction": classes[int(pred[k])],
            "probabilities": {c: float(proba[k, j]) for j, c in enumerate(classes)},
        }
        for k, s in enumerate(starts)
    ]
    counts = Counter(classes[int(i)] for i in pred)
    majority, n_major = max(counts.items(), key=lambda kv: (kv[1], -classes.index(kv[0])))
    summary = {
        "file": str(path),
        "summary": {
            "windows": len(records),
            "majority": majority,
            "share": n_major / len(records),
            "counts": {c: counts.get(c, 0) for c in classes},
        },
    }
    return records, summary


def run(args) -> int:
    from gearnet.inference import GearnetPipeline

    pipeline = GearnetPipeline.from_checkpoint(args.checkpoint)
    pipeline.set_shaft_hz(args.shaft_hz)
    out = open(args.out, "w") if args.out else sys.stdout  # noqa: SIM115
    n_ok, skipped = 0, []
    try:
        for f in args.files:
            try:
                records, summary = predict_recording(
                    pipeline, f, fs_hz=args.fs_hz, overlap=args.overlap, variable=args.variable
                )
            except (ValueError, FileNotFoundError, OSError) as exc:
                if not args.skip_bad:
                    raise
                skipped.append(f)
                print(f"gearnet predict: skipped {f}: {exc}", file=sys.stderr)
                continue
            for r in records:
                out.write(json.dumps(r) + "\n")
            out.write(json.dumps(summary) + "\n")
            n_ok += 1
    finally:
        if args.out:
            out.close()
    if n_ok == 0:
        raise ValueError(f"no recording could be used ({len(skipped)} skipped)")
    return 0

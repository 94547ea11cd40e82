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
  {"file", "window", "start_sample", "prediction", "probabilities": {class: p},
   "out_of_range", "sensor_fault"}
then one summary line per file
  {"file", "summary": {"windows", "majority", "share", "counts", "out_of_range", "sensor_fault"}}.
A window whose features lie outside the training distribution stored in the checkpoint (z-scores
beyond the training range +- 3 training standard deviations) has "out_of_range": true and
"out_of_range_features": {feature: z}; one with a constant channel has "sensor_fault": true and
"flat_channels". Such windows are counted in the summary and warned about on stderr; --strict
refuses the file instead.
With --labels MANIFEST (a CSV "file,label", as for gearnet import) each summary also holds the
file's "label" and "accuracy", and a last line {"labels", "score": {"files", "windows",
"accuracy", "macro_f1", "class_names", "confusion_matrix"}} scores all windows (rows: true class,
columns: predicted). For a detection checkpoint every label other than "healthy" is "faulty".
Channels are matched by name (CSV header) or, for files without names, by position. A recording
whose sampling rate, channel count or length does not fit the checkpoint is refused. --out is
written to a temporary file and renamed at the end: an output that is one of the inputs, or
exists without --overwrite, is refused, and a failed run leaves nothing behind.

exit status: 0 all files predicted; 2 error (nothing usable, bad option, unreadable checkpoint);
3 with --skip-bad, some files were skipped (the others were predicted and written).

--tacho-column NAME names a tachometer (pulse) column of the recordings, as for gearnet import:
it is not a model channel; the TSA of a features.set=gear|all checkpoint then resamples each
revolution between its pulses (--pulses-per-rev, default the checkpoint's or 1), and a window with
fewer than two pulses in and around it, or a pulse interval that jumps by more than
--max-pulse-jump (1.5) against its neighbour, is an error naming the file and window.

--fs-hz is needed for files that store no rate, unless the checkpoint's own rate is unknown
(trained on a store with fs_hz_known = 0, e.g. data=spectraquest): then windows are counted in
samples and no rate is checked.

example: gearnet predict --checkpoint best.ckpt --fs-hz 25600 new/h30hz70.csv.gz
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "predict", help="predict classes of new recordings with a checkpoint",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="*", metavar="FILE", help="recordings (with --labels and no FILE: every file the manifest lists)")
    p.add_argument("--checkpoint", required=True, help="training checkpoint (.ckpt)")
    p.add_argument("--fs-hz", type=float, default=None,
                   help="sampling rate of the recordings in Hz (required unless a file stores it); must equal the checkpoint's")
    p.add_argument("--shaft-hz", type=float, default=None,
                   help="shaft speed in Hz for checkpoints with features.set=gear|all (default: the checkpoint's training speed)")
    p.add_argument("--tacho-column", default=None, metavar="NAME",
                   help="tachometer (pulse) column, name or 0-based index: the gear metrics' TSA uses its pulses")
    p.add_argument("--pulses-per-rev", type=int, default=None,
                   help="tachometer marks per revolution (default: the checkpoint's, else 1)")
    p.add_argument("--tacho-threshold", type=float, default=None,
                   help="pulse threshold (default: midway between the channel's 1st and 99th percentiles)")
    p.add_argument("--max-pulse-jump", type=float, default=None,
                   help="largest ratio of consecutive pulse intervals (default 1.5)")
    p.add_argument("--overlap", type=float, default=0.0, help="window overlap fraction in [0, 1) (default 0)")
    p.add_argument("--variable", default=None, help="MATLAB variable holding the signals")
    p.add_argument("--skip-bad", action="store_true", help="report and skip files that cannot be used")
    p.add_argument("--labels", default=None, metavar="MANIFEST",
                   help="CSV with columns file,label (as for gearnet import): score the predictions (accuracy, confusion matrix)")
    p.add_argument("--strict", action="store_true",
                   help="refuse a file with windows outside the training distribution or with a flat (dead) channel")
    p.add_argument("--out", default=None, help="write the JSON lines to this file instead of stdout")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


EXIT_SKIPPED = 3  # --skip-bad skipped at least one file (the others were predicted)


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
    from gearnet.io.readers import transposed_hint

    expect = f"{len(want)} channels {want}"
    if store != want:
        expect += f" (or {len(store)} columns {store} as in the training store)"
    shown = names if len(names) <= 8 else [*names[:6], f"... {len(names) - 6} more"]
    raise ValueError(f"{path}: {len(names)} columns {shown}; the checkpoint expects {expect}"
                     + transposed_hint(signals))


def predict_recording(pipeline, path, *, fs_hz: float | None = None, overlap: float = 0.0,
                      variable: str | None = None, strict: bool = False,
                      timer=None, tacho: dict[str, Any] | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per-window records and the per-file summary for one recording (``strict``: refuse windows
    the domain guard flags, see :mod:`gearnet.deploy.domain_guard`; ``tacho``: ``column``,
    ``pulses_per_rev``, ``threshold``, ``max_jump`` of a tachometer column).  ``timer``: a
    :class:`gearnet.utils.timing.StageTimer` that gets the seconds of each stage (read, windowing,
    indicators, scaling, model, flat check, guard, records)."""
    from gearnet.deploy.domain_guard import guard_recording, summary_counts
    from gearnet.io.readers import check_finite, read_recording
    from gearnet.io.windowing import extract_windows, window_starts
    from gearnet.utils.timing import stage

    path = pathlib.Path(path)
    with stage(timer, "read"):
        rec = read_recording(path, variable=variable)
    if rec.fs_hz is not None and fs_hz is not None and not math.isclose(rec.fs_hz, fs_hz, rel_tol=1e-9):
        raise ValueError(f"{path}: the file's sampling rate is {rec.fs_hz:g} Hz but --fs-hz {fs_hz:g} was given")
    fs = rec.fs_hz if rec.fs_hz is not None else fs_hz
    rate_known = getattr(pipeline, "fs_hz_known", True)
    if fs is None and rate_known:
        raise ValueError(
            f"{path}: the file stores no sampling rate; give it with --fs-hz (the checkpoint was "
            f"trained at {pipeline.fs_hz:g} Hz)"
        )
    # a checkpoint trained on a store of unknown rate: windows are counted in samples, any rate fits
    if rate_known and not math.isclose(fs, pipeline.fs_hz, rel_tol=1e-9):
        raise ValueError(
            f"{path}: sampling rate {fs:g} Hz does not fit the checkpoint, trained at {pipeline.fs_hz:g} Hz "
            f"(windows of {pipeline.segment_samples} samples); resample the recording first"
        )
    with stage(timer, "windowing"):
        tacho_signal = None
        if tacho is not None:
            from gearnet.io.tacho import tacho_index

            names = list(rec.channel_names)
            i = tacho_index(names, tacho["column"], path)
            tacho_signal = np.asarray(rec.signals[:, i], dtype=np.float64)
            keep = [j for j in range(len(names)) if j != i]
            rec = rec._replace(signals=rec.signals[:, keep], channel_names=[names[j] for j in keep])
        x = match_channels(rec.signals, list(rec.channel_names), pipeline, path)
        check_finite(x, pipeline.channels, path)
        S = pipeline.segment_samples
        if x.shape[0] < S:
            raise ValueError(f"{path}: {x.shape[0]} samples, shorter than one window of the checkpoint ({S} samples)")
        starts = window_starts(x.shape[0], S, overlap)
        windows = extract_windows(x, starts, S).astype(np.float64)
        pulses = None
        if tacho_signal is not None:
            from gearnet.io.tacho import window_tacho_pulses
            from gearnet.utils.pulses import MAX_PULSE_JUMP

            check_finite(tacho_signal[:, None], [str(tacho["column"])], path)
            jump = MAX_PULSE_JUMP if tacho.get("max_jump") is None else float(tacho["max_jump"])
            pulses = window_tacho_pulses(tacho_signal, float(fs if fs is not None else pipeline.fs_hz), starts, S,
                                         path, threshold=tacho.get("threshold"), max_jump=jump)
    # features once, for the model and the guard (with each channel's flat flag)
    out = pipeline.predict_windows(windows, timer=timer, pulses=pulses,
                                   pulses_per_rev=int((tacho or {}).get("pulses_per_rev") or 1))
    proba = out.proba
    with stage(timer, "guard"):  # out-of-range / flat windows
        checks = guard_recording(pipeline, None, out.inputs, path, strict=strict, flat=out.flat)
    with stage(timer, "records"):
        classes = pipeline.class_names
        pred = proba.argmax(axis=1).tolist()
        rows = proba.tolist()
        name = str(path)
        records = [
            {
                "file": name,
                "window": k,
                "start_sample": s,
                "prediction": classes[pred[k]],
                "probabilities": dict(zip(classes, rows[k], strict=True)),
                **checks[k].as_json(),
            }
            for k, s in enumerate(starts.tolist())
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
            **summary_counts(checks),
        },
    }
    return records, summary


def _in_training(path, trained_on: set[str]) -> bool:
    """Whether the recording's bytes are those of one the checkpoint was trained on."""
    if not trained_on:
        return False
    from gearnet.io.importer import file_sha256

    try:
        return file_sha256(pathlib.Path(path)) in trained_on
    except OSError:
        return False


def run(args, timer=None) -> int:
    """The command; ``timer`` (a :class:`gearnet.utils.timing.StageTimer`, used by ``make bench``)
    gets the seconds of each stage of :func:`predict_recording` and of ``output`` (JSON lines out)."""
    from gearnet.deploy.checkpoints import check_checkpoint_file
    from gearnet.utils.atomic import check_output, output_stream
    from gearnet.utils.timing import stage

    if not args.files and not args.labels:
        raise ValueError("no recordings given: name them (FILE ...) or give --labels MANIFEST to use its files")
    check_checkpoint_file(args.checkpoint)  # before torch is imported: a wrong path fails at once
    from gearnet.deploy.scoring import LabelScorer
    from gearnet.deploy.signal_pipeline import load_pipeline

    inputs = [*args.files, args.checkpoint] + ([args.labels] if args.labels else [])
    if args.out:  # refuse a bad --out before any work
        check_output(args.out, inputs=inputs, overwrite=args.overwrite, what="--out")
    pipeline = load_pipeline(args.checkpoint)  # indicator models, or model=cnn_anfis / cnn
    scorer = LabelScorer.from_manifest(args.labels, pipeline.class_names) if args.labels else None
    files = args.files or scorer.files
    for f in files if scorer is not None else ():
        scorer.label_of(f)  # every file has a label, checked before anything is written
    pipeline.set_shaft_hz(args.shaft_hz)
    trained_on = set(getattr(pipeline, "training_sha256", None) or [])
    tacho = None
    if args.tacho_column is not None:
        ppr = args.pulses_per_rev or pipeline.tacho_pulses_per_rev or 1
        if int(ppr) < 1:
            raise ValueError(f"--pulses-per-rev must be an integer >= 1, got {ppr!r}")
        tacho = {"column": args.tacho_column, "pulses_per_rev": int(ppr), "threshold": args.tacho_threshold,
                 "max_jump": args.max_pulse_jump}
    elif pipeline.speed_source == "tachometer" and pipeline.feature_set != "paper":
        print(f"gearnet predict: this checkpoint's TSA was trained on tachometer pulses; without --tacho-column "
              f"the gear metrics use the shaft speed {pipeline.shaft_hz:g} Hz", file=sys.stderr)
    n_ok, skipped = 0, []
    with output_stream(args.out, inputs=[*files, *inputs], overwrite=args.overwrite, default=sys.stdout) as out:
        for f in files:
            try:
                records, summary = predict_recording(
                    pipeline, f, fs_hz=args.fs_hz, overlap=args.overlap, variable=args.variable,
                    strict=args.strict, timer=timer, tacho=tacho,
                )
            except (ValueError, FileNotFoundError, OSError) as exc:
                if not args.skip_bad:
                    raise
                skipped.append(f)
                print(f"gearnet predict: skipped {f}: {exc}", file=sys.stderr)
                continue
            with stage(timer, "output"):
                out.write("".join(json.dumps(r) + "\n" for r in records))
            if scorer is not None:
                scorer.add(f, records, summary)
                if _in_training(f, trained_on):  # a score on training data is no test score
                    summary["summary"]["in_training_data"] = True
                    print(f"gearnet predict: warning: {f} is one of the recordings this checkpoint was "
                          "trained on (same SHA-256): its accuracy is not a test accuracy", file=sys.stderr)
            out.write(json.dumps(summary) + "\n")
            n_ok += 1
        if n_ok == 0:  # inside the block: a failed run writes no --out file
            raise ValueError(f"no recording could be used ({len(skipped)} skipped)")
        if scorer is not None:
            score = scorer.result()
            out.write(json.dumps(score) + "\n")
            print(f"gearnet predict: accuracy {score['score']['accuracy']:.4f} over {score['score']['windows']} "
                  f"windows of {score['score']['files']} file(s) labelled in {args.labels}", file=sys.stderr)
    if skipped:
        print(f"gearnet predict: {len(skipped)} of {len(files)} file(s) skipped "
              f"(exit status {EXIT_SKIPPED})", file=sys.stderr)
        return EXIT_SKIPPED
    return 0

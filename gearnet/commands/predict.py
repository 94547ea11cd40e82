"""``gearnet predict``: class probabilities per window of new recordings, from a checkpoint."""

from __future__ import annotations

import argparse
import json
import math
import sys

__all__ = ["DESCRIPTION", "EXIT_SKIPPED", "add_parser", "run"]

DESCRIPTION = """\
Read recordings (CSV, .txt, gzipped, a .zip of one text file, .mat, .npy, WAV), cut them into windows of the \
checkpoint's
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

A checkpoint trained on imported files (data=phm2009, gearnet import) carries how they were read:
their column names (for files without a header), tachometer column, pulses per revolution and,
for a published data set, the rate: `gearnet predict --checkpoint CKPT "spur 1_30hz_High_1.zip"`
needs no other flag; a flag given overrides the stored value, and a file that does not fit (a
column count, a rate) is refused in one line naming it.  With a tachometer, each window's record
holds its input speed ("speed_hz") and "speed_unseen": true where it is within 5 % of no training
speed (a speed the model never saw: warned about on stderr, refused with --strict).

--fs-hz is needed for files that store no rate, unless the checkpoint carries it or its own rate is unknown
(trained on a store with fs_hz_known = 0, e.g. data=spectraquest): then windows are counted in
samples and no rate is checked.

example: gearnet predict --checkpoint best.ckpt --fs-hz 25600 new/h30hz70.csv.gz
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet predict`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.

    Returns
    -------
    argparse.ArgumentParser
        The ``predict`` parser.
    """
    p = subparsers.add_parser(
        "predict", help="predict classes of new recordings with a checkpoint",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="*", metavar="FILE",
                   help="recordings (with --labels and no FILE: every file the manifest lists)")
    p.add_argument("--checkpoint", required=True, help="training checkpoint (.ckpt)")
    p.add_argument("--fs-hz", type=float, default=None,
                   help="sampling rate of the recordings in Hz (required unless a file stores it); "
                        "must equal the checkpoint's")
    p.add_argument("--shaft-hz", type=float, default=None,
                   help="shaft speed in Hz for checkpoints with features.set=gear|all "
                        "(default: the checkpoint's training speed)")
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
                   help="CSV with columns file,label (as for gearnet import): "
                        "score the predictions (accuracy, confusion matrix)")
    p.add_argument("--strict", action="store_true",
                   help="refuse a file with windows outside the training distribution or with a flat (dead) channel")
    p.add_argument("--out", default=None, help="write the JSON lines to this file instead of stdout")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


EXIT_SKIPPED = 3  # --skip-bad skipped at least one file (the others were predicted)


def _warn(message: str) -> None:
    """A domain-guard warning of :func:`gearnet.deploy.recording.predict_recording`, on stderr."""
    print(f"gearnet predict: warning: {message}", file=sys.stderr)


def run(args, timer=None) -> int:
    """The command: arguments checked, the pipeline loaded, then each file through
    :func:`gearnet.deploy.recording.predict_recording` and its lines written; ``timer`` (a
    :class:`gearnet.utils.timing.StageTimer`, used by ``make bench``) gets the seconds of each stage
    and of ``output`` (JSON lines out).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.
    timer : gearnet.utils.timing.StageTimer, optional
        Collects the seconds per stage.

    Returns
    -------
    int
        The exit status: 0, or :data:`EXIT_SKIPPED` when ``--skip-bad`` skipped a file.

    Raises
    ------
    ValueError
        No recordings, a bad checkpoint or ``--out``, a file that does not fit the checkpoint
        (without ``--skip-bad``), or no file usable at all.
    """
    from gearnet.deploy.checkpoints import check_checkpoint_file
    from gearnet.utils.atomic import check_output, output_stream
    from gearnet.utils.timing import stage

    if not args.files and not args.labels:
        raise ValueError("no recordings given: name them (FILE ...) or give --labels MANIFEST to use its files")
    for flag, value in (("--fs-hz", args.fs_hz), ("--shaft-hz", getattr(args, "shaft_hz", None))):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{flag} = {value:g}: expected a finite number > 0 (Hz)")
    check_checkpoint_file(args.checkpoint)  # before torch is imported: a wrong path fails at once
    from gearnet.deploy.recording import TachoOptions, in_training_data, predict_recording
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
    # the training files' tachometer (the checkpoint's), each flag given overriding its value
    tacho = TachoOptions.from_checkpoint(pipeline, column=args.tacho_column, pulses_per_rev=args.pulses_per_rev,
                                         threshold=args.tacho_threshold, max_jump=args.max_pulse_jump)
    if tacho is None and pipeline.speed_source == "tachometer" and pipeline.feature_set != "paper":
        print(f"gearnet predict: this checkpoint's TSA was trained on tachometer pulses; without --tacho-column "
              f"the gear metrics use the shaft speed {pipeline.shaft_hz:g} Hz", file=sys.stderr)
    n_ok, skipped = 0, []
    with output_stream(args.out, inputs=[*files, *inputs], overwrite=args.overwrite, default=sys.stdout) as out:
        for f in files:
            try:
                records, summary = predict_recording(
                    pipeline, f, fs_hz=args.fs_hz, overlap=args.overlap, variable=args.variable,
                    strict=args.strict, timer=timer, tacho=tacho, warn=_warn,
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
                if in_training_data(f, pipeline.training_sha256):  # a score on training data is no test score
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

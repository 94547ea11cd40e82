"""``gearnet import``: recordings (CSV, .txt, gzipped, a .zip of one text file, .mat, .npy, WAV) -> a signal store."""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run"]

DESCRIPTION = """\
Import accelerometer recordings into a gearnet HDF5 signal store. Each file is cut into
contiguous blocks and windows; every window of a block shares a run_id, so splits grouped on it
never put overlapping windows on both sides. Labels come from a manifest CSV (columns file,label
and optionally load_pct, load_nm, speed_rpm), from a regular expression on the file names, or are
one constant label. The sampling rate is required unless the files store it (WAV).

example: gearnet import rec/*.csv.gz --out datasets/mine.h5 --fs-hz 5000 --channels a1,a2 \\
           --segment-samples 2048 --label-pattern '^(?P<label>[hb])30hz(?P<load_pct>\\d+)' \\
           --label-map h=healthy,b=broken
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet import`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    p = subparsers.add_parser(
        "import",
        help="import recordings into a signal store",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="*", metavar="FILE", help="recordings (all manifest files if omitted)")
    p.add_argument("--out", required=True, help="destination store (.h5)")
    p.add_argument("--fs-hz", type=float, default=None, help="sampling rate in Hz (required unless the files store it)")
    p.add_argument("--channels", default=None,
                   help="comma-separated channel names or 0-based column indices (default: all)")
    p.add_argument("--segment-samples", type=int, required=True, help="window length in samples")
    p.add_argument("--overlap", type=float, default=0.0, help="window overlap fraction in [0, 1) (default 0)")
    p.add_argument("--block-samples", type=int, default=None,
                   help="split-grouping block length in samples (default: one window without overlap, 8 windows with)")
    labels = p.add_mutually_exclusive_group(required=True)
    labels.add_argument("--manifest", default=None, help="CSV with columns file,label[,load_pct,load_nm,speed_rpm]")
    labels.add_argument("--label-pattern", default=None,
                        help="regex on file names; group 'label' (or the first group) is the label; "
                             "optional groups load_pct, load_nm, speed_rpm, speed_hz")
    labels.add_argument("--label", default=None, help="one label for every file")
    p.add_argument("--label-map", default=None, help="token=class pairs for --label-pattern, e.g. h=healthy,b=broken")
    p.add_argument("--class-names", default=None, help="comma-separated class order; other labels are errors")
    p.add_argument("--variable", default=None, help="MATLAB variable holding the signals")
    p.add_argument("--fs-variable", default=None, help="MATLAB scalar variable holding the sampling rate in Hz")
    p.add_argument("--tacho-column", default=None, metavar="NAME",
                   help="a tachometer (pulse) channel, name or 0-based index: removed from the signals and stored as "
                        "pulse times per window, which the TSA of features.set=gear|all then uses")
    p.add_argument("--pulses-per-rev", type=int, default=1, help="tachometer marks per revolution (default 1)")
    p.add_argument("--tacho-threshold", type=float, default=None,
                   help="pulse threshold (default: midway between the channel's 1st and 99th percentiles)")
    p.add_argument("--max-pulse-jump", type=float, default=None,
                   help="largest ratio of consecutive pulse intervals (default 1.5): beyond it a window is an error "
                        "(a lost or spurious pulse)")
    p.add_argument("--skip-bad", action="store_true", help="report and skip bad files instead of stopping")
    p.add_argument("--overwrite", action="store_true", help="replace an existing store")
    return p


def _parse_map(text: str | None) -> dict[str, str] | None:
    if not text:
        return None
    out = {}
    for pair in text.split(","):
        if "=" not in pair:
            raise ValueError(f"--label-map: {pair!r} is not token=class (e.g. h=healthy,b=broken)")
        k, v = pair.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def run(args) -> int:
    """Run ``gearnet import``: recordings windowed into a signal store; a file that
    cannot be read is skipped with a message on stderr.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        The exit status (0 on success).
    """
    from gearnet.io.importer import import_recordings
    from gearnet.store import SignalStore

    def on_skip(path, exc):
        print(f"gearnet import: skipped {path}: {exc}", file=sys.stderr)

    def on_warning(message):
        print(f"gearnet import: warning: {message}", file=sys.stderr)

    path = import_recordings(
        args.files,
        args.out,
        segment_samples=args.segment_samples,
        fs_hz=args.fs_hz,
        channels=args.channels,
        overlap=args.overlap,
        block_samples=args.block_samples,
        manifest=args.manifest,
        label_pattern=args.label_pattern,
        label_map=_parse_map(args.label_map),
        label=args.label,
        class_names=[c.strip() for c in args.class_names.split(",")] if args.class_names else None,
        variable=args.variable,
        fs_variable=args.fs_variable,
        skip_bad=args.skip_bad,
        overwrite=args.overwrite,
        on_skip=on_skip,
        on_warning=on_warning,
        tacho_column=args.tacho_column,
        pulses_per_rev=args.pulses_per_rev,
        tacho_threshold=args.tacho_threshold,
        max_pulse_jump=args.max_pulse_jump,
    )
    with SignalStore(path) as store:
        n_files = len(set(store.meta("source")))
        print(
            f"wrote {path}: {store.n_segments} windows from {n_files} file(s), channels "
            f"{store.channel_names}, {store.segment_samples} samples at {store.fs_hz:g} Hz, "
            f"{len(set(store.run_ids))} blocks, classes {store.class_names}"
        )
    return 0

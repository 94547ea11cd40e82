"""``gearnet detectability``: the fault-size detectability study (configs/detectability.yaml)."""

from __future__ import annotations

import argparse
import datetime
import pathlib

__all__ = ["DESCRIPTION", "add_parser", "run"]

DESCRIPTION = """\
For every fault a severity grid (configs/detectability.yaml, study.faults) crossed with SNR levels
(study.snr_db) and feature sets (study.feature_sets: paper = the 13 indicators, gear = the 8 TSA
gear metrics): detection of healthy vs that fault at that size, as mean and t-based 95 % CI over
repeated grouped splits; plus six-class diagnosis at one SNR with two sets on the same splits.
Writes a table (md + csv), the smallest severity detected at >= 90 %, one plot per fault and the
resolved config into study.out_dir/<date_time>/ (or --out).

examples:
  gearnet detectability                                  # the default study (~10 min on 2 cores)
  gearnet detectability study.repeats=3 'study.snr_db=[null,20]' data.segments_per_class=20
  gearnet detectability 'study.loads_nm=[11,69.6,139.2]'  # the load axis: the study at each load
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet detectability`` and its arguments on ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``gearnet`` command's sub-parsers.

    Returns
    -------
    argparse.ArgumentParser
        The sub-command's parser.
    """
    p = subparsers.add_parser(
        "detectability", help="fault-size detectability curves (severity x SNR x feature set)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=pathlib.Path, default=None, help="output folder (default: study.out_dir/<date_time>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("overrides", nargs="*", help="Hydra overrides of configs/detectability.yaml (key=value)")
    return p


def run(args) -> int:
    """Compose configs/detectability.yaml with the overrides, validate it once, run the study into
    ``--out`` (default ``study.out_dir/<date_time>``) and print its tables.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        0.

    Raises
    ------
    ValueError
        A bad override or setting (the message names the key).
    FileExistsError
        An ``--out`` folder that exists and is not empty.
    """
    from omegaconf import open_dict

    from gearnet.config import compose, plain
    from gearnet.studies.detectability import DetectabilitySettings, run_study

    try:
        cfg = compose(list(args.overrides), config_name="detectability")
    except Exception as exc:  # Hydra override/compose errors -> one-line message
        if exc.__class__.__module__.startswith(("hydra", "omegaconf")):
            raise ValueError(f"bad override(s) {list(args.overrides)}: {exc}" if args.overrides else
                             f"the configuration does not compose: {exc}") from None
        raise
    if args.no_progress:
        with open_dict(cfg):
            cfg.study.progress = False
    out = args.out
    if out is None:
        stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        out = pathlib.Path(cfg.study.out_dir) / stamp
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} exists and is not empty; choose another --out")
    settings = DetectabilitySettings.from_mapping(plain(cfg))  # validated once, before any simulation
    if settings.loads_nm is not None:
        from gearnet.studies.detectability_loads import run_load_study

        summary = run_load_study(settings, out, settings.loads_nm)
        print((out / "min_severity_by_load.md").read_text())
        if (out / "diagnosis_by_load.md").exists():
            print((out / "diagnosis_by_load.md").read_text())
        print(f"[gearnet] detectability at {len(settings.loads_nm)} loads in {summary['wall_s']:.0f} s -> {out}")
        return 0
    summary = run_study(settings, out)
    print((out / "min_severity.md").read_text())
    if summary["diagnosis"]:
        print((out / "diagnosis.md").read_text())
    print(f"[gearnet] detectability: {summary['cells']} cells in {summary['wall_s']:.0f} s -> {out}")
    return 0

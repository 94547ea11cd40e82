"""``gearnet report MULTIRUN_DIR``: README-ready tables (markdown + CSV) and one plot from a sweep."""

from __future__ import annotations

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    """Register ``gearnet report`` and its arguments on ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``gearnet`` command's sub-parsers.
    """
    p = subparsers.add_parser(
        "report",
        help="summarise a sweep: mean ± CI tables, paired ANFIS-vs-baseline differences, plot",
        description="Collect every run's metrics.json under MULTIRUN_DIR and write report.md, "
        "report.csv and report.png there (or in --out). Every cell is the mean over the runs' "
        "outer repeats ± the half-width of its Student-t confidence interval; for a sweep over "
        "models, ANFIS minus each baseline is paired over repeats on identical test splits and "
        "called a tie where its interval contains 0 (docs/evaluation.md).",
    )
    p.add_argument("sweep_dir", metavar="MULTIRUN_DIR")
    p.add_argument("--out", default=None, help="folder for the report files (default: MULTIRUN_DIR)")
    p.add_argument("--ci-level", type=float, default=0.95, help="confidence level of the intervals (default 0.95)")


def run(args) -> int:
    """Write the sweep's report (``report.md``, ``report.csv``, ``report.png``) and print it.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        0.
    """
    from gearnet.training.reports.sweep import write_report

    result = write_report(args.sweep_dir, args.out, level=args.ci_level)
    print(result["markdown"], end="")
    for path in result["paths"]:
        print(f"wrote {path}")
    return 0

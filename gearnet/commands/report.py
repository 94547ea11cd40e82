"""``gearnet report MULTIRUN_DIR``: one table (markdown + CSV) and one plot from a sweep."""

from __future__ import annotations


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "report",
        help="summarise a sweep: table (markdown, CSV) and accuracy-vs-k plot",
        description="Collect every run's metrics.json under MULTIRUN_DIR and write report.md, "
        "report.csv and report.png there (or in --out).",
    )
    p.add_argument("sweep_dir", metavar="MULTIRUN_DIR")
    p.add_argument("--out", default=None, help="folder for the report files (default: MULTIRUN_DIR)")


def run(args) -> int:
    from gearnet.training.report import write_report

    result = write_report(args.sweep_dir, args.out)
    print(result["markdown"], end="")
    for path in result["paths"]:
        print(f"wrote {path}")
    return 0

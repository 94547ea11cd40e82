"""Paste the tables of ``make results`` into README.md, so that no figure there is typed by hand.

README.md marks each pasted table with a pair of comments::

    <!-- results: BLOCK | TITLE [| COL,COL,...] -->
    ...table written by this script...
    <!-- /results -->

``BLOCK`` is a folder under the results directory (``logs/results``). With ``TITLE`` the table is
the one under the line of ``BLOCK/report.md`` (``gearnet report``) that starts with ``TITLE``,
optionally cut to the named columns; with a file name instead (``BLOCK | min_severity.md``) it is
that whole file (the detectability study's tables).  Everything outside the markers, the reading
of the figures included, is left as it is.

Usage: ``python scripts/readme_results.py [RESULTS_DIR] [README] [--only BLOCK]`` (``make results``
runs it; ``--only`` pastes one block's tables, after that block was rerun on its own).
"""

from __future__ import annotations

import pathlib
import re
import sys

MARKER = re.compile(r"<!-- results: (?P<spec>.+?) -->\n(?P<body>.*?)<!-- /results -->", re.S)


def report_tables(text: str) -> dict[str, list[str]]:
    """``{title line: table lines}`` of a ``gearnet report`` markdown file."""
    out: dict[str, list[str]] = {}
    title, table = None, []
    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        if title is not None and table:
            out[title] = table
        if line.strip():
            title, table = line.strip(), []
    if title is not None and table:
        out[title] = table
    return out


def select_columns(table: list[str], columns: list[str]) -> list[str]:
    """The markdown table ``table`` cut to ``columns`` (names of its header), in that order."""
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in table]
    header = rows[0]
    missing = [c for c in columns if c not in header]
    if missing:
        raise ValueError(f"columns {missing} not in the table's header {header}")
    idx = [header.index(c) for c in columns]
    return ["| " + " | ".join(r[i] for i in idx) + " |" for r in rows]


def render(spec: str, results: pathlib.Path) -> str:
    parts = [p.strip() for p in spec.split("|")]
    block = results / parts[0]
    if len(parts) < 2:
        raise ValueError(f"README marker '{spec}': expected 'BLOCK | TITLE' or 'BLOCK | FILE.md'")
    if parts[1].endswith(".md"):
        path = block / parts[1]
        if not path.is_file():
            raise FileNotFoundError(f"README marker '{spec}': {path} does not exist (run make results)")
        return path.read_text().strip() + "\n"
    path = block / "report.md"
    if not path.is_file():
        raise FileNotFoundError(f"README marker '{spec}': {path} does not exist (run make results)")
    tables = report_tables(path.read_text())
    match = [t for t in tables if t.startswith(parts[1])]
    if len(match) != 1:
        raise ValueError(f"README marker '{spec}': {len(match)} tables of {path} start with "
                         f"'{parts[1]}' (titles: {list(tables)})")
    table = tables[match[0]]
    if len(parts) > 2:
        table = select_columns(table, [c.strip() for c in parts[2].split(",")])
    return "\n".join(table) + "\n"


def update(readme: pathlib.Path, results: pathlib.Path, only: str | None = None) -> int:
    """Paste every marked table (``only``: those of one block) from ``results`` into ``readme``."""
    text = readme.read_text()
    n = 0

    def fill(m: re.Match) -> str:
        nonlocal n
        if only is not None and m["spec"].split("|")[0].strip() != only:
            return m.group(0)
        n += 1
        return f"<!-- results: {m['spec']} -->\n{render(m['spec'], results)}<!-- /results -->"

    new = MARKER.sub(fill, text)
    tmp = readme.with_name(readme.name + ".tmp")
    tmp.write_text(new)
    tmp.replace(readme)
    return n


def main(argv: list[str]) -> int:
    only = None
    if "--only" in argv:  # --only BLOCK: paste one block's tables (a block rerun on its own)
        i = argv.index("--only")
        only = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    results = pathlib.Path(argv[1] if len(argv) > 1 else "logs/results")
    readme = pathlib.Path(argv[2] if len(argv) > 2 else "README.md")
    n = update(readme, results, only)
    print(f"{readme}: {n} result tables pasted from {results}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

"""Paste the tables of ``make results`` into docs/results.md, and the README's summary of them, so
that no figure in either is typed by hand.

docs/results.md marks each pasted table with a pair of comments::

    <!-- results: BLOCK | TITLE [| COL,COL,...] -->
    ...table written by this script...
    <!-- /results -->

``BLOCK`` is a folder under the results directory (``logs/results``). With ``TITLE`` the table is
the one under the line of ``BLOCK/report.md`` (``gearnet report``) that starts with ``TITLE``,
optionally cut to the named columns; with a file name instead (``BLOCK | min_severity.md``) it is
that whole file (the detectability study's tables).  Everything outside the markers, the reading
of the figures included, is left as it is.

README.md holds one summary table, one row per results block, between::

    <!-- results-summary -->
    ...table written by this script...
    <!-- /results-summary -->

Its rows are specified once, in ``SUMMARY`` below: what was tested, and which cells of which pasted
table give the headline figure (a table named as in the markers, a row picked by ``column=value``
pairs, the columns to show); the link to the block is made from docs/results.md's heading that
starts with the block's id.  The cells are read from the reports (after ``make results``) or from
the tables already pasted into docs/results.md (``--from-docs``), which are verbatim copies of the
reports' tables, so the summary cannot drift from them.

Usage::

    python scripts/readme_results.py [RESULTS_DIR] [DOCS] [README] [--only BLOCK]
    python scripts/readme_results.py --from-docs [DOCS] [README]

The first form (``make results``) pastes every marked table of ``DOCS`` (default docs/results.md)
from ``RESULTS_DIR`` (default logs/results) and renders the README summary from the same reports;
``--only BLOCK`` pastes one block's tables (``--only A,B``: several blocks'), after that block was
rerun on its own, and renders the
summary from the updated ``DOCS``.  The second form renders only the README summary, from ``DOCS``.
Both files are written through a temporary file renamed into place, and only once every table and
cell has been found.
"""

from __future__ import annotations

import pathlib
import re
import sys
from typing import NamedTuple

MARKER = re.compile(r"<!-- results: (?P<spec>.+?) -->\n(?P<body>.*?)<!-- /results -->", re.S)
SUMMARY_OPEN, SUMMARY_CLOSE = "<!-- results-summary -->", "<!-- /results-summary -->"
SUMMARY_MARKER = re.compile(re.escape(SUMMARY_OPEN) + r"\n(?P<body>.*?)" + re.escape(SUMMARY_CLOSE), re.S)
HEADING = re.compile(r"^(#{2,6}) +(?P<title>.+?) *$", re.M)
USAGE = ("usage: readme_results.py [RESULTS_DIR] [DOCS] [README] [--only BLOCK]\n"
         "       readme_results.py --from-docs [DOCS] [README]")


class Figure(NamedTuple):
    """One headline figure: ``columns`` of the one row of table ``spec`` (a marker spec of
    docs/results.md) whose cells equal ``where``; shown as ``label: value`` (one column) or
    ``label: column value, column value`` (several)."""

    label: str
    spec: str
    where: dict[str, str]
    columns: tuple[str, ...]


class Row(NamedTuple):
    """One row of the README summary: the block's id (the start of its heading in
    docs/results.md, e.g. ``1a``), what was tested, under which conditions, and its figures."""

    block: str
    tested: str
    figures: tuple[Figure, ...]


_PAPER_ACC = "paper | Test accuracy by model"
_UNTUNED_ACC = "paper_untuned | Test accuracy by model"
_DEFAULT_BAL = "default | Test balanced accuracy by model"
_SQ_ACC = "spectraquest | Test accuracy by model"
_TRANSFER = "transfer | paper/transfer.md"
_DIAG6 = "six-class accuracy (mean, 95 % CI)"
_MIN_SEV = ("fault (severity)", "SNR (dB)")
_MONITOR = "monitor | monitor.md"
_MONITOR_COLS = ("failed units alarmed before failure", "false alarms per healthy inspection", "severity R²",
                 "α-λ (α 0.2, λ 0.5)")


def _min_severity(block: str, label: str, fault: str, columns: tuple[str, ...]) -> Figure:
    return Figure(label, f"{block} | min_severity.md", dict(zip(_MIN_SEV, (fault, "20"), strict=True)), columns)


def _six_class(block: str, feature_set: str) -> Figure:
    return Figure(f"six-class accuracy, `{feature_set}`, 20 dB", f"{block} | diagnosis.md",
                  {"set": feature_set}, (_DIAG6,))


_LOADS = ("11", "69.6", "139.2")


def _min_severity_by_load(block: str, label: str, fault: str, feature_set: str) -> Figure:
    return Figure(label, f"{block} | min_severity_by_load.md", dict(zip(_MIN_SEV, (fault, "20"), strict=True)),
                  tuple(f"{load} N·m {feature_set}" for load in _LOADS))


def _six_class_at(block: str, feature_set: str, load: str) -> Figure:
    return Figure(f"six-class accuracy, `{feature_set}`, 20 dB, {load} N·m", f"{block} | diagnosis_by_load.md",
                  {"load (N·m)": load, "set": feature_set}, (_DIAG6,))


SUMMARY: tuple[Row, ...] = (
    Row("1a", "the paper's setup (linear mesh, missing tooth, no noise or jitter), 11 N·m, 0.1 s "
              "segments, `stratified`, every model tuned",
        (Figure("diagnosis accuracy", _PAPER_ACC, {"task": "diagnosis"}, ("anfis", "svm")),)),
    Row("1b", "1a untuned, plain z-scoring (`standard`) against the default `quantile` map",
        (Figure("diagnosis, `standard`", _UNTUNED_ACC, {"task": "diagnosis", "scaling": "standard"},
                ("anfis", "svm")),
         Figure("`quantile`", _UNTUNED_ACC, {"task": "diagnosis", "scaling": "quantile"}, ("anfis", "svm")))),
    Row("1c", "1a with one feature instead of three, diagnosis, tuned",
        (Figure("k = 1, accuracy", "features_k | Test accuracy by model", {"k": "1"}, ("anfis", "svm")),)),
    Row("2", "the default dataset: contact physics, grade-6 gears (4 sets per class), 69.6 N·m ± 10 % (half the "
             "design load), 20 dB, 0.1 s segments, test gear sets unseen (`unit`), tuned, the 13 indicators",
        (Figure("balanced accuracy, detection", _DEFAULT_BAL,
                {"task": "detection", "feature_set": "paper", "protocol": "unit"}, ("anfis", "svm", "cnn_anfis")),
         Figure("diagnosis", _DEFAULT_BAL,
                {"task": "diagnosis", "feature_set": "paper", "protocol": "unit"}, ("anfis", "svm", "cnn_anfis")))),
    Row("3a", "smallest fault detected at ≥ 90 % (healthy vs one fault; RF, 8 grouped splits by gear "
              "set), real gears, 0.1 s segments (2 revolutions), at 11, 69.6 and 139.2 N·m (± 10 %)",
        (_min_severity_by_load("detectability", "smallest crack, 20 dB, `gear`", "crack (depth_m)", "gear"),
         _min_severity_by_load("detectability", "smallest break (face width lost), 20 dB, `paper`",
                               "broken (loss_fraction)", "paper"),
         _six_class_at("detectability", "all", "69.6"))),
    Row("3b", "3a on 0.5 s segments (10 revolutions), at the default 69.6 N·m only",
        (_min_severity("detectability_10rev", "smallest crack, 20 dB", "crack (depth_m)", ("paper", "gear")),
         _six_class("detectability_10rev", "all"))),
    Row("3c", "3b on perfect gears (`data.iso_grade=null`)",
        (_min_severity("detectability_perfect", "smallest crack, 20 dB", "crack (depth_m)", ("paper", "gear")),
         _six_class("detectability_perfect", "all"), _six_class("detectability_perfect", "paper"))),
    Row("3d", "3a on perfect gears (0.1 s segments, three loads)",
        (_min_severity_by_load("detectability_perfect_2rev", "smallest crack, 20 dB, `gear`", "crack (depth_m)",
                               "gear"),
         _six_class_at("detectability_perfect_2rev", "all", "69.6"))),
    Row("4", "the SpectraQuest recording (healthy vs one broken tooth), channel a1, 2048-sample windows, "
             "trained on loads ≤ 50 %, tested on 60–90 %, tuned",
        (Figure("accuracy", _SQ_ACC,
                {"protocol": "train_low_test_high", "segment_samples": "2048", "scaling": "quantile"},
                ("anfis", "svm", "cnn_anfis")),)),
    Row("6", "detectors trained on a twin calibrated from the rig's healthy files alone, tested on "
             "every load of the rig (0–90 %), 2048-sample windows; the 13 indicators, untuned, one fit (no CI)",
        (Figure("mean balanced accuracy, SVM on a1, trained on the twin", _TRANSFER,
                {"trained on": "twin", "model": "svm", "channel": "a1"}, ("mean",)),
         Figure("on the rig's other loads", _TRANSFER,
                {"trained on": "real", "model": "svm", "channel": "a1"}, ("mean",)))),
    Row("7", "the PHM 2009 spur gearbox, detection (spur 1 vs 2–4), tested on input speeds never seen in "
             "training, 16-revolution windows, both channels, untuned",
        (Figure("balanced accuracy, per-shaft gear metrics", "phm2009 | Test balanced accuracy by model",
                {"task": "detection", "feature_set": "gear", "protocol": "leave_speeds_out"}, ("anfis", "svm", "rf")),
         Figure("the 13 indicators", "phm2009 | Test balanced accuracy by model",
                {"task": "detection", "feature_set": "paper", "protocol": "leave_speeds_out"},
                ("anfis", "svm", "rf")),
         Figure("raw windows", "phm2009 | Test balanced accuracy by model",
                {"task": "detection", "feature_set": "paper", "protocol": "leave_speeds_out"},
                ("cnn_anfis", "cnn")))),
    Row("7b", "PHM 2009 spur 2 against spur 3 (the chipped 32T alone, both with the eccentric 48T), "
              "unseen input speeds, as 7",
        (Figure("balanced accuracy, per-shaft gear metrics", "phm2009_chip | Test balanced accuracy by model",
                {"feature_set": "gear"}, ("anfis", "svm", "rf")),
         Figure("the 13 indicators", "phm2009_chip | Test balanced accuracy by model",
                {"feature_set": "paper"}, ("anfis", "svm", "rf")))),
    Row("8", "degradation histories: 24 grade-6 units (crack, spall, wear; 6 never failing), 69.6 N·m ± 10 %, "
             "20 dB, 2.5 s inspections every 0.1 h, test units unseen; each unit against its own baseline "
             "beside the population classifier, one split (no CI)",
        (Figure("monitor", _MONITOR, {"approach": "each unit against its own baseline"}, _MONITOR_COLS),
         Figure("population classifier", _MONITOR, {"approach": "population classifier"}, _MONITOR_COLS))),
)


# --- pasting the tables into docs/results.md -----------------------------------------------------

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
    rows = [_cells(line) for line in table]
    header = rows[0]
    missing = [c for c in columns if c not in header]
    if missing:
        raise ValueError(f"columns {missing} not in the table's header {header}")
    idx = [header.index(c) for c in columns]
    return ["| " + " | ".join(r[i] for i in idx) + " |" for r in rows]


def render(spec: str, results: pathlib.Path) -> str:
    """The text that goes between the markers of ``spec``, from the reports under ``results``."""
    parts = [p.strip() for p in spec.split("|")]
    block = results / parts[0]
    if len(parts) < 2:
        raise ValueError(f"results marker '{spec}': expected 'BLOCK | TITLE' or 'BLOCK | FILE.md'")
    if parts[1].endswith(".md"):
        path = block / parts[1]
        if not path.is_file():
            raise FileNotFoundError(f"results marker '{spec}': {path} does not exist (run make results)")
        return path.read_text().strip() + "\n"
    path = block / "report.md"
    if not path.is_file():
        raise FileNotFoundError(f"results marker '{spec}': {path} does not exist (run make results)")
    tables = report_tables(path.read_text())
    match = [t for t in tables if t.startswith(parts[1])]
    if len(match) != 1:
        raise ValueError(f"results marker '{spec}': {len(match)} tables of {path} start with "
                         f"'{parts[1]}' (titles: {list(tables)})")
    table = tables[match[0]]
    if len(parts) > 2:
        table = select_columns(table, [c.strip() for c in parts[2].split(",")])
    return "\n".join(table) + "\n"


def block_of(spec: str) -> str:
    return spec.split("|")[0].strip()


def paste(text: str, results: pathlib.Path, only: str | None = None, name: str = "docs") -> tuple[str, int]:
    """``text`` with every marked table (``only``: those of one block, or of several blocks named
    with commas) pasted from ``results``."""
    n = 0
    chosen = None if only is None else set(only.split(","))

    def fill(m: re.Match) -> str:
        nonlocal n
        if chosen is not None and block_of(m["spec"]) not in chosen:
            return m.group(0)
        n += 1
        return f"<!-- results: {m['spec']} -->\n{render(m['spec'], results)}<!-- /results -->"

    new = MARKER.sub(fill, text)
    if not MARKER.search(text):
        raise ValueError(f"{name}: no '<!-- results: BLOCK | TITLE -->' marker (the pasted tables live in "
                         f"docs/results.md; {USAGE.splitlines()[0]})")
    if only is not None and n == 0:
        blocks = sorted({block_of(m["spec"]) for m in MARKER.finditer(text)})
        raise ValueError(f"{name}: --only {only}: no marker of that block (blocks: {blocks})")
    return new, n


def write_atomic(path: pathlib.Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def update(doc: pathlib.Path, results: pathlib.Path, only: str | None = None) -> int:
    """Paste every marked table (``only``: those of one block) from ``results`` into ``doc``."""
    new, n = paste(doc.read_text(), results, only, name=str(doc))
    write_atomic(doc, new)
    return n


# --- the README summary --------------------------------------------------------------------------

def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def table_lines(text: str, where: str) -> list[str]:
    """The one markdown table of a pasted block's text (its title lines dropped)."""
    tables: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.startswith("|"):
            tables[-1].append(line)
        elif tables[-1]:
            tables.append([])
    tables = [t for t in tables if t]
    if len(tables) != 1:
        raise ValueError(f"{where}: expected one markdown table, found {len(tables)}")
    return tables[0]


def pick(table: list[str], figure: Figure, where: str) -> list[str]:
    """The cells ``figure.columns`` of the one row of ``table`` that matches ``figure.where``."""
    header = _cells(table[0])
    body = [_cells(line) for line in table[1:] if not re.fullmatch(r"[\s|:-]*", line)]
    missing = [c for c in (*figure.where, *figure.columns) if c not in header]
    if missing:
        raise ValueError(f"{where}: columns {missing} not in the table's header {header}")
    rows = [r for r in body if all(r[header.index(k)] == v for k, v in figure.where.items())]
    if len(rows) != 1:
        raise ValueError(f"{where}: {len(rows)} rows with {figure.where} (expected exactly one; "
                         f"header {header})")
    return [rows[0][header.index(c)] for c in figure.columns]


def docs_tables(text: str, name: str = "docs/results.md") -> dict[str, str]:
    """``{marker spec: pasted text}`` of docs/results.md."""
    out: dict[str, str] = {}
    for m in MARKER.finditer(text):
        spec = " | ".join(p.strip() for p in m["spec"].split("|"))
        if spec in out:
            raise ValueError(f"{name}: marker '{m['spec']}' appears twice")
        out[spec] = m["body"]
    return out


def slug(title: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but ``-`` and ``_`` dropped, spaces to ``-``."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def anchor(docs_text: str, block: str, name: str = "docs/results.md") -> str:
    """The anchor of the heading of docs/results.md that starts with ``block.``, e.g. ``1a.``."""
    titles = [m["title"] for m in HEADING.finditer(docs_text) if m["title"].startswith(f"{block}. ")]
    if len(titles) != 1:
        raise ValueError(f"{name}: {len(titles)} headings start with '{block}. ' (expected exactly one, "
                         f"for the README summary row of block {block})")
    return slug(titles[0])


def render_summary(pasted, docs_text: str, rows: tuple[Row, ...] | None = None,
                   docs_link: str = "docs/results.md", docs_name: str = "docs/results.md") -> str:
    """The README summary table of ``rows`` (default ``SUMMARY``); ``pasted(spec)`` gives the text
    between a marker pair, from the reports (``from_reports``) or from docs/results.md (``from_docs``)."""
    out = ["| block | what was tested | headline figures (95 % CI) |", "|---|---|---|"]
    for row in SUMMARY if rows is None else rows:
        shown = []
        for fig in row.figures:
            where = f"README summary row {row.block}, table '{fig.spec}'"
            values = pick(table_lines(pasted(fig.spec), where), fig, where)
            if len(values) == 1:
                shown.append(f"{fig.label}: {values[0]}")
            else:
                shown.append(f"{fig.label}: " + ", ".join(f"{c} {v}" for c, v in zip(fig.columns, values, strict=True)))
        link = f"[{row.block}]({docs_link}#{anchor(docs_text, row.block, docs_name)})"
        out.append(f"| {link} | {row.tested} | {'; '.join(shown)} |")
    return "\n".join(out) + "\n"


def from_docs(docs_text: str, name: str = "docs/results.md"):
    """``pasted(spec)`` reading docs/results.md's pasted tables."""
    tables = docs_tables(docs_text, name)

    def pasted(spec: str) -> str:
        if spec not in tables:
            raise ValueError(f"{name}: no '<!-- results: {spec} -->' marker (markers: {list(tables)})")
        return tables[spec]

    return pasted


def from_reports(results: pathlib.Path):
    """``pasted(spec)`` reading the reports under ``results``."""
    return lambda spec: render(spec, results)


def put_summary(readme_text: str, summary: str, name: str = "README.md") -> str:
    found = SUMMARY_MARKER.findall(readme_text)
    if len(found) != 1:
        raise ValueError(f"{name}: expected one '{SUMMARY_OPEN}' ... '{SUMMARY_CLOSE}' pair, found {len(found)}")
    return SUMMARY_MARKER.sub(lambda m: f"{SUMMARY_OPEN}\n{summary}{SUMMARY_CLOSE}", readme_text)


def summary_of(readme_text: str, name: str = "README.md") -> str:
    """The summary table now between the README's markers."""
    found = SUMMARY_MARKER.findall(readme_text)
    if len(found) != 1:
        raise ValueError(f"{name}: expected one '{SUMMARY_OPEN}' ... '{SUMMARY_CLOSE}' pair, found {len(found)}")
    return found[0]


def update_all(results: pathlib.Path | None, docs: pathlib.Path, readme: pathlib.Path,
               only: str | None = None, rows: tuple[Row, ...] | None = None) -> int:
    """Paste into ``docs`` from ``results`` (None: paste nothing) and render the README summary;
    nothing is written unless every table and cell was found.  Returns the tables pasted."""
    docs_text, n = docs.read_text(), 0
    if results is not None:
        docs_text, n = paste(docs_text, results, only, name=str(docs))
    pasted = from_reports(results) if results is not None and only is None else from_docs(docs_text, str(docs))
    readme_text = put_summary(readme.read_text(), render_summary(pasted, docs_text, rows, docs_name=str(docs)),
                              name=str(readme))
    if results is not None:
        write_atomic(docs, docs_text)
    write_atomic(readme, readme_text)
    return n


def main(argv: list[str]) -> int:
    args = list(argv[1:])
    only = None
    if "--only" in args:  # --only BLOCK: paste one block's tables (a block rerun on its own)
        i = args.index("--only")
        if i + 1 >= len(args):
            print(f"readme_results.py: --only needs a block name\n{USAGE}", file=sys.stderr)
            return 2
        only = args[i + 1]
        args = args[:i] + args[i + 2:]
    docs_only = "--from-docs" in args
    args = [a for a in args if a != "--from-docs"]
    if (docs_only and (only is not None or len(args) > 2)) or len(args) > 3 or any(a.startswith("-") for a in args):
        print(f"readme_results.py: bad arguments {argv[1:]}\n{USAGE}", file=sys.stderr)
        return 2
    if docs_only:
        results, args = None, [None, *args]
    else:
        results = pathlib.Path(args[0] if args else "logs/results")
    docs = pathlib.Path(args[1] if len(args) > 1 else "docs/results.md")
    readme = pathlib.Path(args[2] if len(args) > 2 else "README.md")
    for path in (docs, readme):
        if not path.is_file():
            print(f"readme_results.py: {path} does not exist\n{USAGE}", file=sys.stderr)
            return 2
    try:
        n = update_all(results, docs, readme, only)
    except (ValueError, FileNotFoundError) as exc:
        print(f"readme_results.py: error: {exc}", file=sys.stderr)
        return 1
    if results is not None:
        print(f"{docs}: {n} result tables pasted from {results}")
    print(f"{readme}: summary of {len(SUMMARY)} blocks rendered from "
          f"{docs if results is None or only is not None else results}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

"""scripts/readme_results.py: docs/results.md's tables and the README's summary of them are pasted
from the reports, never typed."""

from __future__ import annotations

import importlib.util
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "readme_results.py"
spec = importlib.util.spec_from_file_location("readme_results", SCRIPT)
readme_results = importlib.util.module_from_spec(spec)
spec.loader.exec_module(readme_results)
Figure, Row = readme_results.Figure, readme_results.Row

README = ROOT / "README.md"
DOCS = ROOT / "docs" / "results.md"

# The marker set: every results table that README.md held before issue 28 moved them to
# docs/results.md (an independent list, not read from either file).
MARKER_SET = {
    "paper | Test accuracy by model", "paper | Test balanced accuracy by model",
    "paper | All runs | task,model,features,best_params", "paper_untuned | Test accuracy by model",
    "features_k | Test accuracy by model",
    "default | Test accuracy by model", "default | Test balanced accuracy by model",
    "default | ANFIS minus each baseline, balanced accuracy", "default | cnn_anfis minus each other model, accuracy",
    "default | All runs | task,model,feature_set,protocol,features,best_params",
    "detectability | min_severity_by_load.md", "detectability | diagnosis_by_load.md",
    "detectability_10rev | min_severity.md", "detectability_10rev | diagnosis.md",
    "detectability_perfect | min_severity.md", "detectability_perfect | diagnosis.md",
    "detectability_perfect_2rev | min_severity_by_load.md", "detectability_perfect_2rev | diagnosis_by_load.md",
    "spectraquest | Test accuracy by model", "spectraquest | ANFIS minus each baseline, accuracy",
    "spectraquest | cnn_anfis minus each other model, accuracy",
    "transfer | twin_vs_rig.md", "transfer | paper/transfer.md", "transfer | gear/transfer.md",
    "transfer | paper_baseline/transfer.md", "transfer | gear_baseline/transfer.md",
    "phm2009 | Test balanced accuracy by model", "phm2009_chip | Test balanced accuracy by model",
    "monitor | monitor.md",
}

REPORT = """Test accuracy by model (mean ± half-width of the 95 % CI over repeats):

| task | k | anfis | svm |
|---|---|---|---|
| detection | 3 | 0.834 ± 0.005 | 0.833 ± 0.012 |
| diagnosis | 3 | 0.412 ± 0.050 | 0.425 ± 0.071 |

All runs:

| task | model | accuracy | features |
|---|---|---|---|
| detection | anfis | 0.834 ± 0.005 | rms std |
"""
STUDY = ("Smallest severity:\n\n| fault | SNR (dB) | gear |\n|---|---|---|\n| crack | 20 | 1.17 mm |\n"
         "| crack | 10 | — |\n")

DOCS_TEXT = """# Results

## 1. The paper's block (`paper`)

<!-- results: paper | Test accuracy by model -->
old figure 0.5
<!-- /results -->

**Reading.** prose that stays.

<!-- results: paper | All runs | model,features -->
<!-- /results -->

## 2. A study (`study`)

<!-- results: study | min.md -->
x
<!-- /results -->
end
"""
README_TEXT = "intro\n<!-- results-summary -->\nold summary 0.9\n<!-- /results-summary -->\noutro\n"
ROWS = (
    Row("1", "the paper's block", (Figure("diagnosis", "paper | Test accuracy by model", {"task": "diagnosis"},
                                          ("anfis", "svm")),)),
    Row("2", "a study", (Figure("crack at 20 dB", "study | min.md", {"fault": "crack", "SNR (dB)": "20"},
                                ("gear",)),)),
)


def hand_made(tmp_path):
    (tmp_path / "res" / "paper").mkdir(parents=True)
    (tmp_path / "res" / "paper" / "report.md").write_text(REPORT)
    (tmp_path / "res" / "study").mkdir()
    (tmp_path / "res" / "study" / "min.md").write_text(STUDY)
    docs, readme = tmp_path / "results.md", tmp_path / "README.md"
    docs.write_text(DOCS_TEXT)
    readme.write_text(README_TEXT)
    return tmp_path / "res", docs, readme


def test_tables_are_pasted_between_markers_and_the_rest_is_kept(tmp_path):
    results, docs, _ = hand_made(tmp_path)
    assert readme_results.update(docs, results) == 3
    text = docs.read_text()
    assert "old figure" not in text
    assert "| detection | 3 | 0.834 ± 0.005 | 0.833 ± 0.012 |" in text
    assert "| model | features |\n| --- | --- |\n| anfis | rms std |" in text
    assert "| crack | 20 | 1.17 mm |" in text
    assert text.startswith("# Results\n") and "\n**Reading.** prose that stays.\n" in text and text.endswith("end\n")


def test_both_files_are_pasted_from_a_results_folder(tmp_path):
    results, docs, readme = hand_made(tmp_path)
    assert readme_results.update_all(results, docs, readme, rows=ROWS) == 3
    assert "| diagnosis | 3 | 0.412 ± 0.050 | 0.425 ± 0.071 |" in docs.read_text()
    assert readme.read_text() == (
        "intro\n<!-- results-summary -->\n"
        "| block | what was tested | headline figures (95 % CI) |\n|---|---|---|\n"
        "| [1](docs/results.md#1-the-papers-block-paper) | the paper's block | "
        "diagnosis: anfis 0.412 ± 0.050, svm 0.425 ± 0.071 |\n"
        "| [2](docs/results.md#2-a-study-study) | a study | crack at 20 dB: 1.17 mm |\n"
        "<!-- /results-summary -->\noutro\n")
    assert not list(tmp_path.glob("*.tmp"))


def test_the_summary_from_the_reports_equals_the_one_from_the_pasted_docs(tmp_path):
    results, docs, _ = hand_made(tmp_path)
    readme_results.update(docs, results)
    pasted = docs.read_text()
    assert (readme_results.render_summary(readme_results.from_reports(results), pasted, ROWS)
            == readme_results.render_summary(readme_results.from_docs(pasted), pasted, ROWS))


def reports_from_docs(docs_text: str, out: pathlib.Path) -> None:
    """A results folder whose reports hold docs/results.md's pasted tables (what make results wrote)."""
    reports: dict[pathlib.Path, list[str]] = {}
    for spec_, body in readme_results.docs_tables(docs_text).items():
        parts = [p.strip() for p in spec_.split("|")]
        if parts[1].endswith(".md"):
            (out / parts[0] / parts[1]).parent.mkdir(parents=True, exist_ok=True)
            (out / parts[0] / parts[1]).write_text(body)
        else:
            reports.setdefault(out / parts[0] / "report.md", []).append(f"{parts[1]} (as pasted):\n\n{body}")
    for path, tables in reports.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(tables))


def test_the_real_summary_reads_the_same_from_reports_and_from_docs(tmp_path):
    docs_text = DOCS.read_text()
    reports_from_docs(docs_text, tmp_path / "res")
    from_reports = readme_results.render_summary(readme_results.from_reports(tmp_path / "res"), docs_text)
    assert from_reports == readme_results.render_summary(readme_results.from_docs(docs_text), docs_text)
    # and pasting those reports into docs/results.md changes nothing: its tables are verbatim copies
    assert readme_results.paste(docs_text, tmp_path / "res")[0] == docs_text


def test_the_readme_summary_is_what_the_script_renders_from_docs():
    """The no-drift test: fails if a figure of the README summary (or of docs/results.md) is edited
    by hand; `python scripts/readme_results.py --from-docs` re-renders it."""
    docs_text = DOCS.read_text()
    rendered = readme_results.render_summary(readme_results.from_docs(docs_text), docs_text)
    assert readme_results.summary_of(README.read_text()) == rendered


def test_every_results_block_is_in_docs_and_none_in_the_readme():
    docs_specs = set(readme_results.docs_tables(DOCS.read_text()))
    assert docs_specs == MARKER_SET
    assert not readme_results.MARKER.search(README.read_text())
    assert "<!-- /results -->" not in README.read_text()
    # one summary row per results block
    summary_blocks = [{readme_results.block_of(f.spec) for f in row.figures} for row in readme_results.SUMMARY]
    assert all(len(b) == 1 for b in summary_blocks)
    assert sorted(b.pop() for b in summary_blocks) == sorted({readme_results.block_of(s) for s in MARKER_SET})


def test_the_readme_fits_in_250_lines():
    n = len(README.read_text().splitlines())
    assert n <= 250, f"README.md has {n} lines (at most 250)"


def test_every_reading_is_at_most_8_lines_and_every_block_has_one():
    text = DOCS.read_text()
    readings = list(re.finditer(r"^\*\*Reading\.\*\*.*?(?=\n\n|\Z)", text, re.S | re.M))
    assert len(readings) >= 10
    for m in readings:
        lines = m.group(0).splitlines()
        where = f"docs/results.md:{text[:m.start()].count(chr(10)) + 1}"
        assert len(lines) <= 8, f"{where}: reading of {len(lines)} lines (at most 8)"
        assert max(map(len, lines)) <= 100, f"{where}: a reading's line is longer than 100 characters"
        assert "Conditions" in m.group(0), f"{where}: the reading names no conditions"
    # every section holding pasted tables has a reading after its last table
    sections = re.split(r"^#{2,3} ", text, flags=re.M)
    for sec in sections:
        if readme_results.MARKER.search(sec):
            assert "**Reading.**" in sec.rsplit("<!-- /results -->", 1)[1], f"no reading after {sec[:60]!r}"


def test_missing_report_or_title_names_it(tmp_path):
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "report.md").write_text(REPORT)
    with pytest.raises(FileNotFoundError, match="nothere/report.md"):
        readme_results.render("nothere | Test accuracy", tmp_path)
    with pytest.raises(ValueError, match="0 tables .* start with 'Nope'"):
        readme_results.render("paper | Nope", tmp_path)
    with pytest.raises(ValueError, match=r"columns \['bad'\] not in"):
        readme_results.render("paper | All runs | bad", tmp_path)


@pytest.mark.parametrize("row, match", [
    (Row("1", "x", (Figure("f", "paper | Test accuracy by model", {"task": "nope"}, ("anfis",)),)),
     r"row 1, table 'paper \| Test accuracy by model': 0 rows with \{'task': 'nope'\}"),
    (Row("1", "x", (Figure("f", "paper | Test accuracy by model", {"k": "3"}, ("anfis",)),)),
     r"2 rows with \{'k': '3'\} \(expected exactly one"),
    (Row("1", "x", (Figure("f", "paper | Test accuracy by model", {"task": "detection"}, ("rf",)),)),
     r"columns \['rf'\] not in the table's header"),
    (Row("1", "x", (Figure("f", "paper | Nope", {"task": "detection"}, ("anfis",)),)),
     r"no '<!-- results: paper \| Nope -->' marker"),
    (Row("9", "x", (Figure("f", "paper | Test accuracy by model", {"task": "detection"}, ("anfis",)),)),
     r"0 headings start with '9. '"),
])
def test_a_bad_summary_row_names_what_is_wrong(tmp_path, row, match):
    results, docs, readme = hand_made(tmp_path)
    readme_results.update(docs, results)
    before = (docs.read_text(), readme.read_text())
    with pytest.raises(ValueError, match=match):
        readme_results.update_all(None, docs, readme, rows=(row,))
    assert (docs.read_text(), readme.read_text()) == before  # nothing written


def test_bad_files_name_what_was_expected(tmp_path):
    results, docs, readme = hand_made(tmp_path)
    readme.write_text("no summary markers\n")
    with pytest.raises(ValueError, match="README.md: expected one '<!-- results-summary -->'"):
        readme_results.update_all(results, docs, readme, rows=ROWS)
    assert "old figure 0.5" in docs.read_text()  # nothing pasted either
    # the former call (readme_results.py logs/results README.md): the README holds no markers now
    with pytest.raises(ValueError, match=r"no '<!-- results: BLOCK \| TITLE -->' marker .*docs/results.md"):
        readme_results.update(readme, results)
    with pytest.raises(ValueError, match=r"--only nothere: no marker of that block \(blocks: \['paper', 'study'\]\)"):
        readme_results.update(docs, results, only="nothere")


def test_only_one_block_then_the_summary_from_docs(tmp_path):
    results, docs, readme = hand_made(tmp_path)
    (results / "study" / "min.md").unlink()  # only the paper block was rerun
    docs.write_text(DOCS_TEXT.replace("x\n<!-- /results -->", STUDY + "<!-- /results -->"))
    assert readme_results.update_all(results, docs, readme, only="paper", rows=ROWS) == 2
    assert "0.412 ± 0.050" in docs.read_text() and "crack at 20 dB: 1.17 mm" in readme.read_text()


def test_the_command_line(tmp_path, capsys, monkeypatch):
    results, docs, readme = hand_made(tmp_path)
    assert readme_results.main(["readme_results.py", str(results), str(docs), str(readme)]) == 1
    assert f"error: {docs}: 0 headings start with '1a. '" in capsys.readouterr().err  # the real rows
    assert "old figure 0.5" in docs.read_text()
    monkeypatch.setattr(readme_results, "SUMMARY", ROWS)
    rc = readme_results.main(["readme_results.py", str(results), str(docs), str(readme)])
    assert rc == 0 and "3 result tables pasted" in capsys.readouterr().out
    readme.write_text(README_TEXT)
    assert readme_results.main(["readme_results.py", "--from-docs", str(docs), str(readme)]) == 0
    assert "crack at 20 dB: 1.17 mm" in readme.read_text()
    assert readme_results.main(["readme_results.py", "--from-docs", "--only", "x"]) == 2
    assert readme_results.main(["readme_results.py", str(results), str(tmp_path / "none.md")]) == 2
    assert "does not exist" in capsys.readouterr().err

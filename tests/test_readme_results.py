"""scripts/readme_results.py: README tables are pasted from the reports, never typed."""

from __future__ import annotations

import importlib.util
import pathlib

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "readme_results.py"
spec = importlib.util.spec_from_file_location("readme_results", SCRIPT)
readme_results = importlib.util.module_from_spec(spec)
spec.loader.exec_module(readme_results)

REPORT = """Test accuracy by model (mean ± half-width of the 95 % CI over repeats):

| task | k | anfis | svm |
|---|---|---|---|
| detection | 3 | 0.834 ± 0.005 | 0.833 ± 0.012 |

All runs:

| task | model | accuracy | features |
|---|---|---|---|
| detection | anfis | 0.834 ± 0.005 | rms std |
"""


def test_tables_are_pasted_between_markers_and_the_rest_is_kept(tmp_path):
    (tmp_path / "res" / "paper").mkdir(parents=True)
    (tmp_path / "res" / "paper" / "report.md").write_text(REPORT)
    (tmp_path / "res" / "study").mkdir()
    (tmp_path / "res" / "study" / "min.md").write_text("| a |\n|---|\n| 1 |\n")
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results: paper | Test accuracy -->\nold figure 0.5\n<!-- /results -->\n"
                      "reading\n<!-- results: paper | All runs | model,features -->\n<!-- /results -->\n"
                      "<!-- results: study | min.md -->\nx\n<!-- /results -->\nend\n")
    assert readme_results.update(readme, tmp_path / "res") == 3
    text = readme.read_text()
    assert "old figure" not in text
    assert "| detection | 3 | 0.834 ± 0.005 | 0.833 ± 0.012 |" in text
    assert "| model | features |\n| --- | --- |\n| anfis | rms std |" in text
    assert "| a |\n|---|\n| 1 |" in text
    assert text.startswith("intro\n") and "\nreading\n" in text and text.endswith("end\n")


def test_missing_report_or_title_names_it(tmp_path):
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "report.md").write_text(REPORT)
    with pytest.raises(FileNotFoundError, match="nothere/report.md"):
        readme_results.render("nothere | Test accuracy", tmp_path)
    with pytest.raises(ValueError, match="0 tables .* start with 'Nope'"):
        readme_results.render("paper | Nope", tmp_path)
    with pytest.raises(ValueError, match=r"columns \['bad'\] not in"):
        readme_results.render("paper | All runs | bad", tmp_path)

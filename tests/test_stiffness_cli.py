"""`gearnet stiffness` command line (issue 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gearnet.cli import main
from gearnet.physics import FAULT_NAMES, mesh_stiffness


def test_json_output_parses_and_names_six_conditions(capsys):
    assert main(["stiffness", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert list(data) == list(FAULT_NAMES)
    for name, stats in data.items():
        k = mesh_stiffness(name).k_n_per_m
        assert stats == {"min": pytest.approx(k.min()), "mean": pytest.approx(k.mean()),
                         "max": pytest.approx(k.max())}
    assert data["broken"]["min"] == 0.0
    assert data["healthy"]["mean"] == pytest.approx(8.860e8, rel=0.02)
    assert data["wear"]["mean"] < data["healthy"]["mean"]


def test_json_with_foundation_is_lower(capsys):
    assert main(["stiffness", "--json", "--foundation", "--points-per-rev", "1900"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert main(["stiffness", "--json", "--points-per-rev", "1900"]) == 0
    plain = json.loads(capsys.readouterr().out)
    for name in FAULT_NAMES:
        assert found[name]["mean"] < plain[name]["mean"]


def test_plot_writes_png_and_prints_table(tmp_path, capsys):
    out = tmp_path / "k.png"
    assert main(["stiffness", "--plot", str(out), "--points-per-rev", "1900"]) == 0
    text = capsys.readouterr().out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in FAULT_NAMES:
        assert name in text
    healthy_line = next(line for line in text.splitlines() if line.startswith("healthy"))
    values = [float(v) for v in healthy_line.split()[1:4]]
    k = mesh_stiffness("healthy", points_per_rev=1900).k_n_per_m
    np.testing.assert_allclose(values, [k.min(), k.mean(), k.max()], rtol=1e-4)


def test_bad_points_per_rev_is_a_one_line_error(capsys):
    assert main(["stiffness", "--points-per-rev", "5"]) == 2
    err = capsys.readouterr().err
    assert "points_per_rev" in err and len(err.strip().splitlines()) == 1


def test_plot_into_missing_directory_fails_cleanly(tmp_path, capsys):
    assert main(["stiffness", "--plot", str(tmp_path / "nope" / "k.png")]) == 2
    assert "does not exist" in capsys.readouterr().err

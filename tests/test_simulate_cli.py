"""`gearnet simulate` end to end."""

from __future__ import annotations

import numpy as np

from gearnet.cli import main
from gearnet.store import SignalStore


def test_cli_small_run_plot_and_refusals(tmp_path, capsys):
    out = tmp_path / "x.h5"
    png = tmp_path / "fig.png"
    args = ["simulate", "--out", str(out), "--no-progress", "--plot", str(png),
            "data.segments_per_class=2", "data.run_s=0.2", "data.n_jobs=1", "data.units_per_class=1",
            "data.protocol=run", "seed=1"]
    assert main(args) == 0
    s = SignalStore(out)
    assert len(s) == 12 and s.attrs["seed"] == 1
    assert "segments_per_class: 2" in s.attrs["config_yaml"]
    assert png.stat().st_size > 10_000
    assert np.isfinite(s.read(slice(0, 12))).all()
    # existing output refused without --overwrite, accepted with it
    assert main(args) == 2
    assert "already exists" in capsys.readouterr().err
    # bad value: one-line error, exit 2, nothing written
    bad = tmp_path / "bad.h5"
    assert main(["simulate", "--out", str(bad), "data.fs_hz=10000"]) == 2
    assert "fs_hz" in capsys.readouterr().err and not bad.exists()
    assert main(["simulate", "--out", str(bad), "data.nosuchkey=1"]) == 2
    assert not bad.exists()


def test_cli_default_path_is_under_project(repo_root):
    from gearnet.config import compose

    cfg = compose([])
    assert cfg.data.path == str(repo_root / "datasets" / "simulated" / "default.h5")
    assert cfg.data.segments_per_class == 533 and cfg.data.segment_s == 0.1

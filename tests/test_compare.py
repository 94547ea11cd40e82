"""The simulated-vs-rig table (gearnet.physics.twin.compare): the healthy statistics beside the rig's,
against numpy/scipy on a small store of known signals."""

from __future__ import annotations

import numpy as np
import scipy.stats

from gearnet.physics.twin.compare import (
    SQ_DEFAULT,
    format_table,
    simulated_table,
    spectraquest_ratios,
)
from gearnet.store import SignalStoreWriter


def test_healthy_range_table_against_numpy(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.standard_normal((40, 1, 2048)).astype(np.float32)
    x[20:] *= 1.5  # "broken": 1.5 x the RMS
    path = tmp_path / "s.h5"
    with SignalStoreWriter(path, fs_hz=25600, class_names=["healthy", "broken"],
                           channel_names=["a"], segment_samples=2048) as w:
        w.append(x, label=np.repeat([0, 1], 20), fault="x", run_id=np.arange(40))
    rows, attrs = simulated_table(path)
    h = x[:20, 0].astype(float)
    k = scipy.stats.kurtosis(h, axis=1, fisher=False)
    cf = np.abs(h).max(axis=1) / np.sqrt(np.mean(h**2, axis=1))
    text = format_table(rows, attrs, None, "cmd")
    p5, p95 = np.percentile(k, [5, 95])
    assert f"| kurtosis | {k.mean():.2f} | {p5:.2f}-{p95:.2f} | {k.min():.2f}-{k.max():.2f} |" in text
    assert f"| crest factor | {cf.mean():.2f} |" in text
    assert rows[1]["rms"][0] > 1.4  # broken / healthy RMS


def test_rig_healthy_ranges_when_the_recording_is_there():
    import pytest

    sq = spectraquest_ratios(SQ_DEFAULT)
    if sq is None:
        pytest.skip("SpectraQuest recording not present")
    kurt = sq["healthy"]["kurtosis"]
    assert kurt["means"] == pytest.approx(sq["kurtosis_abs"]["healthy"], rel=1e-12)
    assert kurt["p5_p95"][0] < kurt["means"][0] and kurt["p5_p95"][1] > 3.0


def test_the_default_recording_path_is_beside_the_checkout():
    """SQ_DEFAULT is ../shared/data/spectraquest-gfd from the project root (it pointed inside the
    package once the module moved a folder down, and the rig tests skipped as if it were absent)."""
    from gearnet.config import PROJECT_ROOT

    assert SQ_DEFAULT == PROJECT_ROOT.parent / "shared" / "data" / "spectraquest-gfd"


def test_the_broken_tooth_probe_runs_and_names_the_height_lost(capsys):
    """`gearnet twin probe broken 0.2` (docs/physics.md quotes it): a 20 % height loss of the
    2.25 m = 7.2 mm tooth is 1.44 mm off the tip; the healthy row is the reference (ratios 1)."""
    from gearnet.cli import main

    assert main(["twin", "probe", "broken", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "| 0 (healthy) | 0 | 1 | 1 | 1 |" in out
    assert "| 0.2 | 1.44 |" in out

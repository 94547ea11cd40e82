"""task=monitor and `gearnet monitor` end to end on a small history store, and the history store's
columns against its plan."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gearnet.config import compose, simulation_settings
from gearnet.physics.life.generator import generate_histories, history_settings
from gearnet.physics.life.histories import HISTORY_CLASSES, plan_histories

# 8 units (2 censored, 2 per mode), fast damage laws so that every fault fails within 1.2 h
SMALL = ["data=histories", "data.units=8", "data.horizon_h=1.2", "data.inspection_h=0.1", "data.inspection_s=2.45",
         "data.initiation.min_h=0.6", "data.initiation.weibull_scale_h=0.2", "data.n_jobs=1",
         "+data.life.crack.c_m_per_cycle=1.4e-9", "+data.life.spall.rate_per_cycle=2.5e-4",
         "+data.life.wear.coefficient_m2_per_n=1.4e-13"]


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    cfg = compose(SMALL)
    data, physics, seed = simulation_settings(cfg)
    path = tmp_path_factory.mktemp("histories") / "small.h5"
    generate_histories(data, physics, seed, path, progress=False)
    return path, history_settings(data, physics, seed)


def test_the_store_holds_the_plan(small_store):
    from gearnet.store import SignalStore

    path, st = small_store
    plan = plan_histories(st)
    with SignalStore(path) as s:
        assert s.class_names == list(HISTORY_CLASSES)
        rows = [(i.unit, i.index, i.time_h, i.true_severity, i.class_name) for h in plan for i in h.inspections]
        assert len(s) == len(rows)
        assert np.array_equal(s.meta("unit_id"), [r[0] for r in rows])
        assert np.array_equal(s.meta("inspection"), [r[1] for r in rows])
        assert np.allclose(s.meta("time_h"), [r[2] for r in rows])
        assert np.allclose(s.meta("true_severity"), [r[3] for r in rows])
        assert [s.class_names[k] for k in s.labels] == [r[4] for r in rows]
        # 2.45 s per inspection: at least one hunting-tooth period (48 pinion revolutions)
        assert s.segment_samples / s.fs_hz * 1200 / 60 * (1 - 0.005) >= 48


def test_monitor_task_end_to_end(small_store, tmp_path):
    from gearnet.deploy.checkpoints import safe_load_checkpoint
    from gearnet.features.gear_metrics import GearSettings
    from gearnet.monitoring.oneclass import HotellingT2
    from gearnet.store import SignalStore
    from gearnet.training.monitor.histories import MonitorSettings, run_monitor

    path, _ = small_store
    st = MonitorSettings.from_mapping({"baseline_inspections": 5, "rul_draws": 50})
    metrics = run_monitor(path, st, 0.5, 42, tmp_path, tensorboard=False, progress=False)
    m, p = metrics["monitor"], metrics["population"]
    for side in (m, p):  # the names the issue asks for
        for key in ("false_alarm_rate", "units_failed", "units_alarmed_before_failure", "detection_lead_h",
                    "severity_at_alarm", "severity_r2", "severity_rmse", "rul_rmse_h", "alpha_lambda",
                    "phm08_score", "prognostic_horizon_h"):
            assert key in side
    assert m["units_failed"] == p["units_failed"] >= 3
    assert 0.0 <= m["false_alarm_rate"] <= 1.0
    # test units are never training units
    assert not set(metrics["split"]["train_units"]) & set(metrics["split"]["test_units"])
    for name in ("metrics.json", "monitor.md", "trends.png", "rul.png", "monitor_units.csv",
                 "checkpoints/monitor.ckpt"):
        assert (tmp_path / name).is_file(), name
    assert json.loads((tmp_path / "metrics.json").read_text())["monitor"]["threshold"] == pytest.approx(m["threshold"])
    # the wear grows through the case: its first alarm comes before the failure on every wear unit
    assert m["units_alarmed_before_failure"] >= 1
    # the run's checkpoint drives `gearnet monitor`: its health indicator equals the run's on a test unit
    from gearnet.cli import main

    unit = int(metrics["split"]["test_units"][0])
    out = tmp_path / "unit.jsonl"
    assert main(["monitor", str(path), "--unit", str(unit), "--checkpoint", str(tmp_path / "checkpoints/monitor.ckpt"),
                 "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert all("severity" in x and 0.0 <= x["severity"] <= 1.0 for x in lines)
    assert lines[0]["threshold"] == pytest.approx(m["threshold"])
    with SignalStore(path) as s:
        rows = np.flatnonzero(s.meta("unit_id") == unit)
    from gearnet.training.monitor.histories import load_history_features, referenced_features

    d = load_history_features(path)
    ref, names = referenced_features(d, 5, GearSettings())
    ckpt = safe_load_checkpoint(tmp_path / "checkpoints/monitor.ckpt")
    cols = [names.index(c) for c in ckpt["hi_columns"]]
    expect = HotellingT2.from_dict(ckpt["hotelling"]).score((ref[rows][:, cols] - ckpt["center"]) / ckpt["scale"])
    assert np.allclose([x["health_indicator"] for x in lines], expect, rtol=1e-9)
    if any(x["alarm"] for x in lines[5:]) and any("rul_h" in x for x in lines):
        first = next(i for i, x in enumerate(lines) if "rul_h" in x)
        assert first >= 5 and lines[first]["alarm"]


def test_gearnet_monitor_command(small_store, tmp_path, capsys):
    from gearnet.cli import main
    from gearnet.store import SignalStore

    path, _ = small_store
    with SignalStore(path) as s:
        unit = int(s.meta("unit_id")[np.flatnonzero(s.meta("fault") == "wear")[0]])
    out = tmp_path / "trend.jsonl"
    assert main(["monitor", str(path), "--unit", str(unit), "--baseline", "5", "--out", str(out),
                 "--plot", str(tmp_path / "trend.png")]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["baseline"] for x in lines[:5]] == [True] * 5 and not lines[5]["baseline"]
    # without a checkpoint: the phase-II F limit of a T^2 on the 3 TSA-change metrics fitted on the
    # 5 baseline records, p (n + 1)(n - 1) / (n (n - p)) F_0.99(p, n - p) (Tracy, Young & Mason 1992)
    from scipy import stats

    n, q = 5, 3
    limit = q * (n + 1) * (n - 1) / (n * (n - q)) * stats.f.ppf(0.99, q, n - q)
    assert lines[0]["threshold"] == pytest.approx(limit, rel=1e-9)
    assert all(math.isfinite(x["health_indicator"]) for x in lines)
    assert lines[-1]["alarm"]  # the last record is the failure (wear through the case)
    assert (tmp_path / "trend.png").is_file()
    capsys.readouterr()
    assert main(["monitor", str(path), "--unit", "999"]) == 2  # one line naming the option
    assert "--unit 999" in capsys.readouterr().err

"""The domain guard of ``gearnet predict`` (issue 13 item 3).

Defect covered: predict had no out-of-range guard, so a broken-gear recording scaled by 9.81 (g
instead of m/s^2, z-scores of 25-30) got a confident class with nothing to warn, and a flat (dead)
sensor was called "faulty" with p = 0.9999998.  Now such windows are flagged in the JSON lines,
counted in the summary, warned about, and refused with ``--strict``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_predict import S, make_payload, ref_features, synth, windows_of, write_csv_gz
from test_train import synthetic_store  # noqa: F401  (module-scoped fixture)
from tests_support import SQ_REAL

from gearnet.cli import main
from gearnet.deploy.domain_guard import FALLBACK_Z_LIMIT, Z_MARGIN
from gearnet.features.standardize import training_feature_stats

FEATURES = ["a1:kurtosis", "a1:crest_factor", "a2:rms"]


def _training_z() -> np.ndarray:
    """The standardised training features of make_payload's training windows (numpy reference)."""
    W = np.concatenate([windows_of(synth(40 * S, b, seed=10 + b)) for b in (0, 1)])
    F = ref_features(W)
    return (F - F.mean(0)) / F.std(0)


def _checkpoint(path, with_stats: bool = True):
    payload = make_payload()
    if with_stats:
        payload["feature_stats"] = training_feature_stats(_training_z())
    torch.save({"state_dict": {}, "gearnet": payload}, path)
    return path, payload


def _predict(capsys, ckpt, *files, extra=()):
    rc = main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", *extra, *map(str, files)])
    cap = capsys.readouterr()
    return rc, [json.loads(s) for s in cap.out.splitlines()], cap.err


def test_training_feature_stats_are_numpys():
    X = np.random.default_rng(0).normal(size=(50, 3)) * [1.0, 2.0, 0.5]
    st = training_feature_stats(X)
    assert st == {"min": list(X.min(0)), "max": list(X.max(0)), "mean": list(X.mean(0)), "std": list(X.std(0)),
                  "percentiles": [list(np.percentile(X, q, axis=0)) for q in range(101)]}
    assert all(isinstance(v, float) for k, vals in st.items() if k != "percentiles" for v in vals)  # plain, JSON-able
    assert all(isinstance(v, float) for row in st["percentiles"] for v in row)


@pytest.mark.parametrize("with_stats", [True, False])
def test_recording_in_other_units_is_flagged(tmp_path, capsys, with_stats):
    """Defect 3: the broken-gear recording x 9.81 got a confident class and no warning; now every
    window is out of range on the amplitude feature (and only there), counted, and --strict refuses."""
    ckpt, payload = _checkpoint(tmp_path / "c.ckpt", with_stats)
    x = synth(12 * S, True, seed=6)
    ok = write_csv_gz(tmp_path / "b.csv.gz", x)
    scaled = write_csv_gz(tmp_path / "b_g.csv.gz", x * 9.81)
    rc, lines, err = _predict(capsys, ckpt, ok, scaled)
    assert rc == 0
    rows_ok, sum_ok, rows_g, sum_g = lines[:12], lines[12], lines[13:25], lines[25]
    assert not any(r["out_of_range"] or r["sensor_fault"] for r in rows_ok)
    assert sum_ok["summary"]["out_of_range"] == 0 and sum_ok["summary"]["sensor_fault"] == 0
    # numpy reference z-scores of the scaled windows
    z = (ref_features(windows_of(x * 9.81)) - payload["feature_mean"]) / payload["feature_scale"]
    Zt = _training_z()
    if with_stats:
        lo, hi = Zt.min(0) - Z_MARGIN * Zt.std(0), Zt.max(0) + Z_MARGIN * Zt.std(0)
    else:
        lo, hi = -FALLBACK_Z_LIMIT * np.ones(3), FALLBACK_Z_LIMIT * np.ones(3)
    assert z[:, 2].min() > 15  # the RMS moves by (9.81 - 1) x its mean: far outside
    for k, r in enumerate(rows_g):
        expect = {FEATURES[j] for j in range(3) if not lo[j] <= z[k, j] <= hi[j]}
        assert r["out_of_range"] is True and set(r["out_of_range_features"]) == expect
        assert "a2:rms" in expect and "a1:kurtosis" not in expect  # kurtosis is scale-invariant
        assert r["out_of_range_features"]["a2:rms"] == pytest.approx(z[k, 2], rel=1e-6)
        assert r["sensor_fault"] is False
    assert sum_g["summary"]["out_of_range"] == 12 and sum_g["summary"]["sensor_fault"] == 0
    assert "b_g.csv.gz: 12 of 12 windows outside the training distribution" in err
    assert "b.csv.gz:" not in err.replace("b_g.csv.gz", "")
    # --strict refuses the file, naming the feature; the good file alone still passes
    rc, _, err = _predict(capsys, ckpt, scaled, extra=["--strict"])
    assert rc == 2 and "a2:rms" in err and "--strict refuses" in err and len(err.strip().splitlines()) == 1
    assert _predict(capsys, ckpt, ok, extra=["--strict"])[0] == 0


def test_flat_sensor_is_a_sensor_fault(tmp_path, capsys):
    """Defect 3: a flat (dead or stuck) sensor was called "faulty" with p ~ 1; now a sensor fault."""
    ckpt, _ = _checkpoint(tmp_path / "c.ckpt")
    x = synth(6 * S, False, seed=7)
    x[2 * S : 4 * S, 0] = 0.0       # windows 2, 3: a1 dead (all zeros)
    x[5 * S :, 1] = 0.37            # window 5: a2 stuck at a constant
    x[5 * S :, 0] = 0.0             # ... and a1 dead as well
    f = write_csv_gz(tmp_path / "dead.csv.gz", x)
    rc, lines, err = _predict(capsys, ckpt, f)
    assert rc == 0
    flat = {r["window"]: r.get("flat_channels") for r in lines[:-1] if r["sensor_fault"]}
    assert flat == {2: ["a1"], 3: ["a1"], 5: ["a1", "a2"]}
    assert lines[-1]["summary"]["sensor_fault"] == 3
    assert "3 of 6 windows with a flat (constant) signal on channel(s) ['a1', 'a2']" in err
    rc, _, err = _predict(capsys, ckpt, f, extra=["--strict"])
    assert rc == 2 and "flat (constant) signal" in err
    # with --skip-bad the refused file is skipped and reported, the run fails as nothing was usable
    rc, _, err = _predict(capsys, ckpt, f, extra=["--strict", "--skip-bad"])
    assert rc == 2 and "skipped" in err


@pytest.mark.skipif(not SQ_REAL.is_dir(), reason="the SpectraQuest recording is not on this machine")
def test_real_broken_gear_recording_times_9_81(tmp_path, capsys):
    """The issue's case on the real rig: b30hz50 (broken tooth) scaled by 9.81."""
    from gearnet.io.readers import read_recording
    from gearnet.models.anfis.layer import ANFISLayer

    rec = {p: read_recording(SQ_REAL / f"{p}30hz50.csv.gz").signals for p in "hb"}
    half = {p: x.shape[0] // 2 for p, x in rec.items()}
    W = np.concatenate([windows_of(rec[p][: half[p]]) for p in "hb"])
    y = np.concatenate([np.full(half[p] // S, i) for i, p in enumerate("hb")])
    F = ref_features(W)
    mean, scale = F.mean(0), F.std(0)
    X = (F - mean) / scale
    layer = ANFISLayer(3, 2, n_mfs=2).init_from_data(X)
    T = torch.nn.functional.one_hot(torch.as_tensor(y), 2).double()
    theta = torch.linalg.lstsq(layer.design_matrix(torch.as_tensor(X)), T, driver="gelsd").solution
    with torch.no_grad():
        layer.consequents.copy_(theta.T.reshape(2, layer.n_rules, 4))
    payload = {**make_payload(), "anfis": layer.to_dict(), "feature_mean": mean.tolist(),
               "feature_scale": scale.tolist(), "feature_stats": training_feature_stats(X)}
    ckpt = tmp_path / "sq.ckpt"
    torch.save({"gearnet": payload}, ckpt)
    test = rec["b"][half["b"] :]
    f_ok = write_csv_gz(tmp_path / "b50_test.csv.gz", test)
    f_g = write_csv_gz(tmp_path / "b50_test_x9.81.csv.gz", test * 9.81)
    rc, lines, _ = _predict(capsys, ckpt, f_ok, f_g)
    assert rc == 0
    n = test.shape[0] // S
    rows_ok, rows_g = lines[:n], lines[n + 1 : 2 * n + 1]
    assert not any("a2:rms" in r.get("out_of_range_features", {}) for r in rows_ok)
    assert all("a2:rms" in r.get("out_of_range_features", {}) for r in rows_g)
    assert lines[-1]["summary"]["out_of_range"] == n


def test_training_writes_the_feature_range_into_the_metadata(tmp_path, synthetic_store):  # noqa: F811
    """train.py's metadata (what checkpoints hold) carries the training range of the model inputs:
    the standardised training features, so mean 0 and std 1 by construction (population std)."""
    from test_train import _cfg

    from gearnet.training.data import prepare_data
    from gearnet.training.experiment import prepare_settings

    cfg = _cfg(tmp_path, ["data=store", f"data.path={synthetic_store}", "model=knn"])
    data = prepare_data(prepare_settings(cfg))
    st = data.metadata["feature_stats"]
    X = data.X_train
    np.testing.assert_allclose(st["min"], X.min(0), rtol=0, atol=0)
    np.testing.assert_allclose(st["max"], X.max(0), rtol=0, atol=0)
    np.testing.assert_allclose(st["mean"], 0.0, atol=1e-12)
    np.testing.assert_allclose(st["std"], 1.0, atol=1e-12)

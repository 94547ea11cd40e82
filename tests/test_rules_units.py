"""Issue 23 item 17: rules and membership functions in the features' own units, the training range
drawn, and TensorBoard's "after training" figure and rules from the checkpoint that is kept.

`gearnet rules` said its values were "in features' units" while they were the 0-1 values of the
default quantile scaling (crest factor 0.0999/1.026 where the raw crest factor is about 3.2), and
the "after training" figure and rules came from the last epoch although best.ckpt was another.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from gearnet.cli import main
from gearnet.features.standardize import (
    SCALINGS,
    FeatureScaler,
    feature_units,
    training_feature_stats,
)
from gearnet.models.anfis.layer import ANFISLayer
from gearnet.models.anfis.rules_text import format_rules


def _raw(seed=0, n=400):
    """Two raw features: a crest factor near 3.2 and an RMS spanning a decade (both > 0)."""
    rng = np.random.default_rng(seed)
    return np.column_stack([3.2 + 0.3 * rng.standard_normal(n), np.exp(rng.uniform(-1.0, 1.3, n))])


@pytest.mark.parametrize("kind", SCALINGS)
def test_inverse_transform_maps_model_inputs_back_to_the_features(kind):
    """The inverse of every scaling, against the raw data it was fitted on."""
    F = _raw()
    sc = FeatureScaler(kind).fit(F, ["crest_factor", "rms"])
    back = sc.inverse_transform(sc.transform(F))
    np.testing.assert_allclose(back, F, rtol=1e-9, atol=1e-12)
    assert sc.affine == (kind in ("standard", "robust"))


def _quantile_payload(n_mfs=2):
    F = _raw()
    sc = FeatureScaler("quantile").fit(F, ["crest_factor", "rms"])
    Z = sc.transform(F)
    layer = ANFISLayer(2, 2, n_mfs=n_mfs).init_from_data(Z)  # grid: MFs from the min to the max of z
    return F, {"anfis": layer.to_dict(), "feature_names": ["crest_factor", "rms"],
               "feature_mean": sc.center_.tolist(), "feature_scale": sc.scale_.tolist(),
               "scaling": sc.state_dict(), "feature_stats": training_feature_stats(Z),
               "class_names": ["healthy", "faulty"], "output_mode": "classification"}


def _g(v: float) -> str:
    return f"{v:.4g}"


def test_rules_of_a_quantile_scaled_model_are_in_the_features_units():
    """With the default quantile scaling the outer MFs sit at the training extremes of z, so in
    the features' units they are the raw minimum and maximum (numpy), not 0 and 1."""
    F, payload = _quantile_payload()
    to_units, train_range = feature_units(payload)
    text = format_rules(payload, to_units=to_units, train_range=train_range)
    lo, hi = F.min(0), F.max(0)
    assert f"crest_factor: low (centre {_g(lo[0])}, -+1 sigma" in text
    assert f"high (centre {_g(hi[0])}, -+1 sigma" in text
    assert f"training range: crest_factor {_g(lo[0])}..{_g(hi[0])}; rms {_g(lo[1])}..{_g(hi[1])}" in text
    assert "mapped back through features.scaling=quantile" in text and "z(crest_factor)" in text
    centres = [float(v) for v in re.findall(r"crest_factor: low \(centre ([\d.]+)", text)]
    assert 2.0 < centres[0] < 3.2  # raw crest-factor units, not a CDF value in [0, 1]
    # without the inverse the printout says plainly that its values are scaled
    assert "scaled units z (features.scaling=quantile), not the features' own" in format_rules(payload)


def test_gearnet_rules_prints_the_features_units(tmp_path, capsys):
    """The rules command maps the checkpoint's scaling back (predict-style checkpoint metadata)."""
    F, payload = _quantile_payload()
    ckpt = tmp_path / "q.ckpt"
    torch.save({"state_dict": {}, "gearnet": payload}, ckpt)
    assert main(["rules", str(ckpt)]) == 0
    out = capsys.readouterr().out
    assert f"training range: crest_factor {_g(F[:, 0].min())}..{_g(F[:, 0].max())}" in out
    assert f"low (centre {_g(F[:, 0].min())}" in out


def test_membership_figure_is_drawn_in_the_features_units_with_the_training_range():
    """The TensorBoard MF figure: x axis in raw units, the training range shaded."""
    from gearnet.models.plots import plot_membership_functions

    F, payload = _quantile_payload()
    to_units, train_range = feature_units(payload)
    fig = plot_membership_functions(ANFISLayer.from_dict(payload["anfis"]), ["crest_factor", "rms"],
                                    to_units=to_units, train_range=train_range)
    ax = fig.axes[0]
    xs = np.concatenate([line.get_xdata() for line in ax.get_lines()])
    assert xs.min() == pytest.approx(F[:, 0].min()) and xs.max() == pytest.approx(F[:, 0].max())
    span = [p for p in ax.patches]
    assert span and span[0].get_x() == pytest.approx(F[:, 0].min())
    assert span[0].get_width() == pytest.approx(np.ptp(F[:, 0]))


def test_tensorboard_after_training_comes_from_the_kept_checkpoint(tmp_path):
    """The "after training" rules and figure are those of best.ckpt, logged at its epoch."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from test_train import _cfg

    from gearnet.deploy.checkpoints import safe_load_checkpoint
    from gearnet.training.experiment import run

    store = _store(tmp_path)
    cfg = _cfg(tmp_path, ["data=store", f"data.path={store}", "trainer.max_epochs=12"])
    run(cfg, tmp_path)
    ckpt = safe_load_checkpoint(tmp_path / "checkpoints" / "best.ckpt")
    ea = EventAccumulator(str(next((tmp_path / "tensorboard").rglob("events.out.tfevents.*")).parent),
                          size_guidance={"images": 0, "tensors": 0})
    ea.Reload()
    rules = ea.Tensors("anfis/rules/text_summary")
    assert len(rules) == 1 and rules[0].step == ckpt["epoch"]
    text = rules[0].tensor_proto.string_val[0].decode()
    assert f"best checkpoint best.ckpt, epoch {ckpt['epoch'] + 1} of 12" in text
    to_units, train_range = feature_units(ckpt["gearnet"])
    assert format_rules(ckpt["gearnet"], to_units=to_units, train_range=train_range) in text
    after = ea.Images("anfis/membership_functions_after")
    assert len(after) == 1 and after[0].step == ckpt["epoch"]


def _store(tmp_path):
    """Two classes whose RMS overlaps, so validation loss is not monotone and best != last."""
    from gearnet.store import SignalStoreWriter

    path = tmp_path / "s.h5"
    rng = np.random.default_rng(1)
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=["healthy", "broken", "crack"],
                           channel_names=["y1"], segment_samples=256) as w:
        for c in range(3):
            for r in range(8):
                x = rng.standard_normal((5, 1, 256)) * (1 + 0.2 * c) + (c == 1) * (rng.random((5, 1, 256)) > 0.98) * 3
                w.append(x, label=c, fault="x", run_id=c * 8 + r, speed_rpm=1200.0, load_nm=11.0)
    return path

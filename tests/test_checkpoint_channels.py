"""A checkpoint asks only for the channels its selected features read (issue 34 item 10).

`python train.py task=detection data=spectraquest_twin` ranked five channels, the twin's pinion
signal among them, and `gearnet predict` on the rig's four-channel files then refused with "the
checkpoint expects 5 channels", even when every selected feature was on a1.  Now the twin preset's
candidates are the rig's channels a1..a4, and a feature checkpoint keeps only the channels its mask
reads (a signal model keeps all it was trained on).
"""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest
import torch
from test_train import _cfg
from tests_support import SQ_REAL

from gearnet.cli import main
from gearnet.config import compose
from gearnet.deploy.pipeline import GearnetPipeline
from gearnet.store import SignalStore, SignalStoreWriter

TWIN = ["task=detection", "data=spectraquest_twin", "data.segments_per_class=32", "data.units_per_class=2",
        "data.protocol=run", "model=svm"]


def test_the_twin_preset_ranks_only_the_rigs_channels():
    cfg = compose(["data=spectraquest_twin"])
    assert list(cfg.features.channels) == ["a1", "a2", "a3", "a4"]  # the real rig's four accelerometers
    assert compose([]).features.channels is None  # elsewhere: every channel of the store


@pytest.fixture(scope="module")
def twin_run(tmp_path_factory):
    from gearnet.training.experiment import run

    root = tmp_path_factory.mktemp("twin")
    cfg = _cfg(root, [*TWIN, f"data.path={root / 'twin.h5'}"])
    run(cfg, root)
    return root


def test_a_twin_detector_asks_for_the_channels_its_features_read(twin_run, tmp_path):
    ckpt = twin_run / "checkpoints" / "best.ckpt"
    payload = torch.load(ckpt, map_location="cpu", weights_only=False)["gearnet"]
    store = SignalStore(twin_run / "twin.h5")
    assert store.channel_names[0] == "pinion_accel_y_m_per_s2"  # the store still holds the pinion signal
    used = {name.split(":")[0] for name in payload["feature_names"]}
    assert "pinion_accel_y_m_per_s2" not in used
    # exactly the channels read, in store order, with their store columns
    assert payload["channels"] == [c for c in store.channel_names if c in used]
    assert payload["channel_indices"] == [store.channel_names.index(c) for c in payload["channels"]]
    assert sorted({c for c, _ in payload["mask"]}) == list(range(len(payload["channels"])))
    # the pipeline computes what training computed, from those columns alone
    pipe = GearnetPipeline.from_checkpoint(ckpt)
    x = store.read(np.arange(8)).astype(np.float64)
    from gearnet.features import compute_split_features

    F = compute_split_features(store, np.arange(8), cache=False)
    mask = [[payload["channel_indices"][c], j] for c, j in payload["mask"]]
    ref = (F[:, [c for c, _ in mask], [j for _, j in mask]] - np.asarray(payload["feature_mean"])) \
        / np.asarray(payload["feature_scale"])
    got = pipe.raw_inputs(torch.from_numpy(x[:, payload["channel_indices"]])).numpy()
    np.testing.assert_allclose((got - np.asarray(payload["feature_mean"])) / np.asarray(payload["feature_scale"]),
                               ref, rtol=1e-6, atol=1e-9)
    # a file with the rig's four columns only (no pinion column) is predicted
    rec = tmp_path / "rig.csv.gz"
    sig = store.read(np.arange(8))[:, 1:, :].transpose(1, 0, 2).reshape(4, -1).T
    with gzip.open(rec, "wt") as fh:
        fh.write("a1,a2,a3,a4\n")
        np.savetxt(fh, sig, delimiter=",", fmt="%.9g")
    out = tmp_path / "p.jsonl"
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", str(store.fs_hz), "--out", str(out), str(rec)]) == 0
    summary = json.loads(out.read_text().splitlines()[-1])["summary"]
    assert summary["windows"] == 8


@pytest.mark.skipif(not SQ_REAL.is_dir(), reason="the SpectraQuest recording is not on this machine")
def test_a_twin_detector_predicts_the_real_spectraquest_files(twin_run, tmp_path):
    ckpt = twin_run / "checkpoints" / "best.ckpt"
    files = [str(SQ_REAL / "h30hz0.csv.gz"), str(SQ_REAL / "b30hz0.csv.gz")]
    out = tmp_path / "real.jsonl"
    # the publisher states no rate: the twin's inferred 12 906 Hz is given
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "12906", "--out", str(out), *files]) == 0
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert {ln["file"] for ln in lines if "summary" in ln} == set(files)


def test_a_signal_model_keeps_every_training_channel(tmp_path):
    """The pruning is the feature chain's: a CNN reads every channel it was trained on."""
    from gearnet.training.experiment import run

    path = tmp_path / "two.h5"
    rng = np.random.default_rng(0)
    with SignalStoreWriter(path, fs_hz=2560.0, class_names=["healthy", "broken"], channel_names=["p", "a1"],
                           segment_samples=1024) as w:
        for r in range(12):
            x = rng.standard_normal((4, 2, 1024))
            x[:, 1, ::32] += 6.0 * (r % 2)  # only a1 differs between the classes
            w.append(x, label=r % 2, fault=["healthy", "broken"][r % 2], run_id=r, speed_rpm=1200.0, load_nm=1.0)
    run(_cfg(tmp_path / "f", ["task=detection", "model=knn", "data=store", f"data.path={path}", "features.k=2"]),
        tmp_path / "f")
    feat = torch.load(tmp_path / "f" / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=False)["gearnet"]
    assert feat["channels"] == ["a1"] and feat["channel_indices"] == [1]  # p's features are not selected
    cnn = ["task=detection", "model=cnn", "data=store", f"data.path={path}", "trainer.max_epochs=1"]
    run(_cfg(tmp_path / "c", cnn), tmp_path / "c")
    sig = torch.load(tmp_path / "c" / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=False)["gearnet"]
    assert sig["channels"] == ["p", "a1"] and sig["channel_indices"] == [0, 1]

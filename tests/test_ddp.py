"""Training on several processes (docs/cluster.md): ``trainer.strategy=ddp trainer.devices=2``
(CPU, gloo) trains ``cnn_anfis`` and ``cnn`` to an accuracy inside the interval of the same run
in one process, on the same store and splits; ``model=anfis`` refuses it in one line."""

from __future__ import annotations

import numpy as np
import pytest
from test_train import _cfg

from gearnet.store import SignalStoreWriter
from gearnet.training.experiment import run

CLASSES = ["healthy", "broken", "crack"]
N = 2560


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Three classes (amplitude, a once-per-revolution impulse, noise), 8 runs x 4 windows each."""
    path = tmp_path_factory.mktemp("ddpstore") / "sig.h5"
    rng = np.random.default_rng(3)
    t = np.arange(N) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=CLASSES, channel_names=["y1"], segment_samples=N) as w:
        for c in range(3):
            for r in range(8):
                x = ((1 + 0.2 * c) * np.sin(2 * np.pi * 380 * t)[None, None, :]
                     + rng.standard_normal((4, 1, N)) * 0.1 * (1 + c))
                if c == 1:
                    x[:, :, 300::1280] += 4.0
                w.append(x, label=c, fault=CLASSES[c], run_id=c * 8 + r, speed_rpm=1200.0, load_nm=11.0)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("model", ["cnn_anfis", "cnn"])
def test_ddp_on_two_processes_reaches_the_one_process_accuracy(tmp_path, store, model):
    common = [f"model={model}", "data=store", f"data.path={store}", "trainer.max_epochs=20", "evaluation.repeats=2"]
    one = run(_cfg(tmp_path / "one", common), tmp_path / "one")
    two = run(_cfg(tmp_path / "two", [*common, "trainer.strategy=ddp", "trainer.devices=2"]), tmp_path / "two")
    assert two["strategy"] == {"strategy": "ddp", "devices": 2} and one["strategy"]["strategy"] == "auto"
    assert two["epochs_run"] == 20 and two["epoch_s"] > 0 and one["epoch_s"] > 0
    assert (tmp_path / "two" / two["best_checkpoint"]).is_file()
    lo, hi = one["summary"]["accuracy_ci95"] or [one["summary"]["accuracy_mean"]] * 2
    assert one["summary"]["accuracy_mean"] > 0.6  # the store is learnable: the comparison means something
    assert lo - 1e-9 <= two["summary"]["accuracy_mean"] <= hi + 1e-9, (one["summary"], two["summary"])


def test_anfis_refuses_ddp_in_one_line(tmp_path, store):
    cfg = _cfg(tmp_path, ["model=anfis", "data=store", f"data.path={store}", "trainer.strategy=ddp",
                          "trainer.devices=2"])
    with pytest.raises(ValueError, match=r"trainer.strategy='ddp': only the signal models"):
        run(cfg, tmp_path)


def test_a_bad_strategy_names_the_key(tmp_path, store):
    cfg = _cfg(tmp_path, ["model=cnn", "data=store", f"data.path={store}", "trainer.strategy=fsdp"])
    with pytest.raises(ValueError, match=r"trainer.strategy='fsdp': expected auto"):
        run(cfg, tmp_path)

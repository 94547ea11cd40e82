"""``model=cnn_anfis`` and ``model=cnn`` in one process against ``trainer.strategy=ddp
trainer.devices=N`` (CPU, gloo): test accuracy (mean and 95 % interval over the repeats) and
time per epoch, on the same synthetic store and splits (docs/cluster.md, "Training on several
processes").

    python scripts/ddp_compare.py --out /tmp/ddp --devices 2 --repeats 3 --epochs 40

The store: 3 classes (amplitude, a once-per-revolution impulse, noise level ``--noise x (1 +
class)``) x ``--runs`` runs x 4 windows of 2560 samples (0.1 s at 25.6 kHz).  One process uses
``trainer.num_threads`` = 1; each DDP process one thread too, so ``N`` processes use ``N`` cores.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CLASSES = ["healthy", "broken", "crack"]
N = 2560


def make_store(path: pathlib.Path, runs: int, noise: float) -> pathlib.Path:
    from gearnet.store import SignalStoreWriter

    rng = np.random.default_rng(3)
    t = np.arange(N) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=CLASSES, channel_names=["y1"],
                           segment_samples=N, overwrite=True) as w:
        for c in range(3):
            for r in range(runs):
                x = ((1 + 0.2 * c) * np.sin(2 * np.pi * 380 * t)[None, None, :]
                     + rng.standard_normal((4, 1, N)) * noise * (1 + c))
                if c == 1:
                    x[:, :, 300::1280] += 4.0
                w.append(x, label=c, fault=CLASSES[c], run_id=c * runs + r, speed_rpm=1200.0, load_nm=11.0)
    return path


def train(store: pathlib.Path, out: pathlib.Path, model: str, repeats: int, epochs: int, extra=()) -> dict:
    """One ``train.py`` run (composed here, as tests/test_train.py does); its metrics."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from gearnet.config import compose
    from gearnet.training.experiment import run

    cfg = compose(["debug=fast", f"model={model}", "data=store", f"data.path={store}", f"trainer.max_epochs={epochs}",
                   f"evaluation.repeats={repeats}", *extra], return_hydra_config=True)
    with open_dict(cfg):
        cfg.paths.output_dir = str(out)
        cfg.hydra.runtime.output_dir = str(out)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    return run(cfg, out)


def summary(metrics: dict) -> dict:
    """Accuracy mean and interval over the repeats; the last epoch's wall time of repeat 0 and its
    whole fit (the DDP processes' start included)."""
    s = metrics["summary"]
    return {"accuracy_mean": s["accuracy_mean"], "accuracy_ci95": [float(v) for v in s["accuracy_ci95"] or []],
            "epoch_s": metrics["epoch_s"], "fit_s": metrics["train_time_s"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--devices", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--runs", type=int, default=12, help="runs per class")
    p.add_argument("--models", default="cnn_anfis,cnn")
    p.add_argument("--noise", type=float, default=0.1, help="noise RMS of the healthy class (x (1 + class))")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    store = make_store(args.out / "store.h5", args.runs, args.noise)
    rows = {}
    for model in args.models.split(","):
        for label, extra in (("1 process", []),
                             (f"ddp x {args.devices}", ["trainer.strategy=ddp", f"trainer.devices={args.devices}"])):
            m = train(store, args.out / f"{model}-{label.replace(' ', '')}", model, args.repeats, args.epochs, extra)
            rows[f"{model}, {label}"] = summary(m)
            r = rows[f"{model}, {label}"]
            print(f"{model:9s} {label:10s} accuracy {r['accuracy_mean']:.3f} (95 % CI {r['accuracy_ci95']}), "
                  f"{r['epoch_s']:.3f} s per epoch, fit {r['fit_s']:.1f} s", flush=True)
    (args.out / "ddp_compare.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""train.py end to end on the real configs, shrunk (lightning-hydra-template style)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict

from gearnet.config import compose
from gearnet.store import SignalStoreWriter
from gearnet.training.experiment import run

CLASSES = ["healthy", "broken", "crack", "chipped", "pitting", "wear"]


@pytest.fixture(scope="module")
def synthetic_store(tmp_path_factory):
    """Six classes whose amplitude, impulsiveness and noise differ; 6 runs x 5 segments each."""
    path = tmp_path_factory.mktemp("store") / "syn.h5"
    rng = np.random.default_rng(0)
    t = np.arange(512) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=CLASSES, channel_names=["y1"],
                           segment_samples=512) as w:
        for c in range(6):
            for run_i in range(6):
                x = (1 + 0.15 * c) * np.sin(2 * np.pi * 380 * t)[None, None, :]
                x = x + rng.standard_normal((5, 1, 512)) * 0.05 * (1 + c)
                if c == 1:
                    x[:, :, ::128] += 4.0
                w.append(x, label=c, fault=CLASSES[c], run_id=c * 6 + run_i, speed_rpm=1200.0,
                         load_nm=11.0 + run_i % 3)
    return path


def _cfg(tmp_path, overrides):
    cfg = compose(["debug=fast", *overrides], return_hydra_config=True)
    with open_dict(cfg):
        cfg.paths.output_dir = str(tmp_path)
        cfg.hydra.runtime.output_dir = str(tmp_path)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):  # as in a real run, the task function sees no `hydra` node
        del cfg["hydra"]
    return cfg


@pytest.mark.parametrize("task", ["detection", "diagnosis"])
@pytest.mark.parametrize("model", ["anfis", "svm", "knn", "rf"])
def test_every_task_and_model_runs_and_writes_its_run_directory(tmp_path, synthetic_store, task, model):
    cfg = _cfg(tmp_path, [f"task={task}", f"model={model}", "data=store", f"data.path={synthetic_store}"])
    metrics = run(cfg, tmp_path)
    for name in ("config_resolved.yaml", "metrics.json", "fisher_ranking.csv", "confusion_matrix.csv",
                 "confusion_matrix.png", "split.json"):
        assert (tmp_path / name).is_file(), name
    assert list((tmp_path / "tensorboard").glob("events.out.tfevents.*"))
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(metrics))
    n_classes = 2 if task == "detection" else 6
    cm = np.array(saved["test"]["confusion_matrix"])
    assert cm.shape == (n_classes, n_classes) and cm.sum() == saved["n_test"]
    assert saved["test"]["accuracy"] == pytest.approx(np.trace(cm) / cm.sum())
    assert len(saved["selected_features"]) == 3
    # The split is grouped by run and saved.
    split = json.loads((tmp_path / "split.json").read_text())
    from gearnet.store import SignalStore

    runs = SignalStore(synthetic_store).run_ids
    assert not set(runs[split["train"]]) & set(runs[split["test"]])
    if model == "anfis":
        from gearnet.deploy.checkpoints import safe_load_checkpoint

        # what Lightning writes passes the restricted loader's allow-list
        ckpt = safe_load_checkpoint(tmp_path / "checkpoints" / "best.ckpt")
        meta = ckpt["gearnet"]
        for key in ("feature_names", "channels", "mask", "feature_mean", "feature_scale", "class_names",
                    "fs_hz", "segment_samples", "indicator_settings", "anfis"):
            assert key in meta, key
        assert meta["class_names"] == saved["class_names"]


def test_features_k_out_of_range_fails_before_training(tmp_path, synthetic_store):
    cfg = _cfg(tmp_path, ["data=store", f"data.path={synthetic_store}", "features.k=14"])
    with pytest.raises(ValueError, match=r"features.k=14 is out of range.*\[1, 13\]"):
        run(cfg, tmp_path)
    assert not (tmp_path / "metrics.json").exists()


def test_detection_needs_a_healthy_class(tmp_path, synthetic_store):
    cfg = _cfg(tmp_path, ["task=detection", "task.healthy_class=normal", "data=store", f"data.path={synthetic_store}"])
    with pytest.raises(ValueError, match="needs the healthy class"):
        run(cfg, tmp_path)


def test_grid_rule_explosion_is_reported_before_training(tmp_path, synthetic_store):
    # every one of the 13 candidates (the plain top k: the redundancy guard would leave fewer than 13)
    cfg = _cfg(tmp_path, ["data=store", f"data.path={synthetic_store}", "features.k=13", "model.n_mfs=3",
                          "features.redundancy=none"])
    with pytest.raises(ValueError, match="rules='cluster'"):
        run(cfg, tmp_path)
    assert not (tmp_path / "metrics.json").exists()


def test_cli_sweep_and_report(tmp_path, synthetic_store, repo_root):
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, str(repo_root / "train.py"), "-m", "debug=fast", "data=store",
           f"data.path={synthetic_store}", "model=anfis,knn", "features.k=1,2", f"hydra.sweep.dir={sweep}",
           "trainer.max_epochs=2"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    runs = sorted(sweep.glob("*/metrics.json"))
    assert len(runs) == 4
    rep = subprocess.run([sys.executable, "-m", "gearnet.cli", "report", str(sweep)], capture_output=True,
                         text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr
    pivot_md, runs_md = (sweep / "report.md").read_text().split("All runs:")
    pivot = [ln for ln in pivot_md.split("ANFIS minus")[0].splitlines() if ln.startswith("| ")]
    assert pivot[0].startswith("| k | anfis | knn |")
    assert len(pivot) == 1 + 2  # header + one row per k
    lines = [ln for ln in runs_md.splitlines() if ln.startswith("| ")]
    assert len(lines) == 1 + 4  # header + model x k
    assert (sweep / "report.png").stat().st_size > 0
    import csv

    rows = list(csv.DictReader(open(sweep / "report.csv")))
    accs = {(r["model"], int(r["k"])): float(r["accuracy"]) for r in rows}
    for path in runs:
        m = json.loads(path.read_text())
        assert accs[(m["model"], len(m["selected_features"]))] == pytest.approx(m["test"]["accuracy"])


def test_unknown_group_option_is_hydras_error(repo_root):
    res = subprocess.run([sys.executable, str(repo_root / "train.py"), "task=diagnosys"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode != 0
    assert "diagnosys" in res.stderr and "diagnosis" in res.stderr


def _sq_folder(tmp_path_factory):
    """The real SpectraQuest folder where it exists (CI, sessions), else a small file set in its format."""
    from tests_support import SQ_REAL

    if SQ_REAL.is_dir():
        return SQ_REAL
    import gzip

    root = tmp_path_factory.mktemp("sq")
    rng = np.random.default_rng(2)
    for prefix in ("h", "b"):
        for load in (0, 50, 90):
            x = rng.normal(size=(8 * 2048, 4)) * (1.0 + 0.01 * load)
            if prefix == "b":  # one impact per 512 samples on a1
                x[::512, 0] += 8.0
            with gzip.open(root / f"{prefix}30hz{load}.csv.gz", "wt") as fh:
                fh.write("a1,a2,a3,a4\n")
                np.savetxt(fh, x, delimiter=",", fmt="%.5g")
    return root


@pytest.fixture(scope="module")
def sq_root(tmp_path_factory):
    return _sq_folder(tmp_path_factory)


@pytest.mark.parametrize(
    "protocol, extra",
    [("stratified", []), ("leave_loads_out", ["data.test_loads=[50]"]),
     ("train_low_test_high", ["data.load_threshold=50"])],
)
@pytest.mark.parametrize("model", ["anfis", "knn"])
def test_spectraquest_detection_protocols(tmp_path, sq_root, protocol, extra, model):
    cfg = _cfg(tmp_path, ["task=detection", "data=spectraquest", f"data.root={sq_root}", f"model={model}",
                          "data.channels=[a1,a2]", f"data.cache_dir={tmp_path / 'cache'}",
                          f"data.protocol={protocol}", *extra])
    metrics = run(cfg, tmp_path)
    assert metrics["protocol"] == protocol
    assert metrics["class_names"] == ["healthy", "faulty"]
    assert metrics["channels"] == ["a1", "a2"]
    # two channels give channel x indicator candidates
    import csv

    rows = list(csv.DictReader(open(tmp_path / "fisher_ranking.csv")))
    assert len(rows) == 26 and {r["channel"] for r in rows} == {"a1", "a2"}
    from gearnet.store import SignalStore

    store = SignalStore(metrics["store"])
    split = json.loads((tmp_path / "split.json").read_text())
    loads = store.meta("load_pct")
    if protocol == "leave_loads_out":
        assert set(loads[split["test"]]) == {50.0} and 50.0 not in set(loads[split["train"]])
    if protocol == "train_low_test_high":
        assert loads[split["train"]].max() <= 50 < loads[split["test"]].min()
    assert not set(store.run_ids[split["train"]]) & set(store.run_ids[split["test"]])


def test_model_that_cannot_train_on_the_task_fails_before_training(tmp_path, synthetic_store):
    # The paper's regression encoding with two codes cannot represent six classes.
    cfg = _cfg(tmp_path, ["task=diagnosis", "task.output_mode=regression", "task.class_codes=[2,10]",
                          "data=store", f"data.path={synthetic_store}"])
    with pytest.raises(ValueError, match="class_codes"):
        run(cfg, tmp_path)
    assert not (tmp_path / "metrics.json").exists()


def test_missing_dataset_without_generation_prints_the_command(tmp_path):
    missing = tmp_path / "none.h5"
    cfg = _cfg(tmp_path, [f"data.path={missing}", "data.generate_if_missing=false"])
    with pytest.raises(FileNotFoundError, match=r"gearnet simulate --out .*none\.h5"):
        run(cfg, tmp_path)


def test_simulated_store_made_with_other_settings(tmp_path):
    """Issue 13 item 13: a store at the path derived from data.name that was made with other
    settings is refused (the run was about to generate that file); a store named with
    data.path=X is used as it is, and its own settings are recorded in the run folder."""
    import shutil

    derived = [f"paths.data_dir={tmp_path / 'datasets'}", "data.name=sim"]
    first = _cfg(tmp_path, derived)
    path = pathlib.Path(first.data.path)
    metrics = run(first, tmp_path / "run1")  # debug=fast: 26 per class, generated
    assert path.exists() and metrics["n_train"] + metrics["n_test"] == 6 * 26
    # other settings derive another file name (issue 23 item 18); a file put at that name by
    # hand, made with other settings, is still refused
    for override, message in (("data.segments_per_class=39", r"segments_per_class: file 26, config 39"),
                              ("seed=7", r"seed: file 42, config 7")):
        other = _cfg(tmp_path, [*derived, override])
        assert other.data.path != str(path)
        shutil.copy(path, other.data.path)
        with pytest.raises(ValueError, match=message):
            run(other, tmp_path / f"run-{override}")
    named = _cfg(tmp_path, [f"data.path={path}", "data.segments_per_class=39"])
    metrics = run(named, tmp_path / "run4")
    assert metrics["n_train"] + metrics["n_test"] == 6 * 26  # the file's 26 per class, not 39
    assert "segments_per_class: 26" in (tmp_path / "run4" / "store_config.yaml").read_text()

def test_unknown_model_name_is_refused(tmp_path, synthetic_store):
    """Issue 13 item 11: model.name=foo trained ANFIS and labelled the run "foo"."""
    cfg = _cfg(tmp_path, ["model.name=foo", "data=store", f"data.path={synthetic_store}"])
    with pytest.raises(ValueError, match=r"model.name 'foo' is not a model option of kind 'anfis'; valid: \['anfis'\]"):
        run(cfg, tmp_path)
    assert not (tmp_path / "metrics.json").exists()


def test_console_block_shows_the_baselines_and_warns_at_the_majority_rate():
    """Issue 23 item 15: `python train.py task=detection` printed `test accuracy 0.8336`, below the
    majority rate 0.8367, with not one healthy gear recognised (confusion [[0,104],[2,531]])."""
    from gearnet.training.console import result_block

    cm = np.array([[0, 104], [2, 531]])
    test = {"accuracy": 531 / 637, "balanced_accuracy": (0 + 531 / 533) / 2, "macro_f1": 0.4545}
    lines = result_block("detection/anfis", test, ["healthy", "faulty"], cm)
    text = "\n".join(lines)
    assert "accuracy 0.8336 | balanced accuracy 0.4981 | macro-F1 0.4545" in text
    assert 'majority rate 0.8367 (always "faulty") | chance level 0.5000 (1/2)' in text
    assert "recall per class: healthy 0.000 (0/104), faulty 0.996 (531/533)" in text
    assert 'warning: the model is no better than always answering "faulty"' in text
    assert "class(es) ['healthy'] never recognised" in text
    # a model above the majority rate that recognises every class: no warning
    good = result_block("diagnosis/svm", {"accuracy": 0.9, "balanced_accuracy": 0.9, "macro_f1": 0.9},
                        ["a", "b"], np.array([[45, 5], [5, 45]]))
    assert not any("warning" in line for line in good) and len(good) == 4


def test_a_run_prints_balanced_accuracy_majority_rate_and_recalls(tmp_path, synthetic_store, capsys):
    """Issue 23 item 15 (what it must show): a detection run prints the balanced accuracy and the
    majority rate next to the accuracy, and metrics.json holds the chance level and recalls."""
    cfg = _cfg(tmp_path, ["task=detection", "model=knn", "data=store", f"data.path={synthetic_store}"])
    metrics = run(cfg, tmp_path)
    out = capsys.readouterr().out
    assert "balanced accuracy" in out and "majority rate" in out and "chance level 0.5000" in out
    assert "recall per class: healthy" in out
    t = metrics["test"]
    cm = np.array(t["confusion_matrix"])
    assert t["chance_level"] == 0.5 and t["majority_class"] == "faulty"
    assert t["recall"]["healthy"] == pytest.approx(cm[0, 0] / cm[0].sum())
    assert t["majority_rate"] == pytest.approx(cm[1].sum() / cm.sum())


def test_a_test_split_of_one_run_per_class_is_reported(tmp_path, synthetic_store, capsys):
    """Issue 23 item 18: a split that leaves one run per class in the test set went unmentioned."""
    cfg = _cfg(tmp_path, ["model=knn", "data=store", f"data.path={synthetic_store}", "data.test_fraction=0.1"])
    run(cfg, tmp_path)
    err = capsys.readouterr().err
    assert "warning: the test split holds one run of class(es) ['healthy', 'broken', 'crack'" in err
    assert "runs per class: {'healthy': 1," in err

"""Every config group combination the README mentions composes and resolves."""

from __future__ import annotations

import itertools

import pytest
from omegaconf import OmegaConf, open_dict

from gearnet.config import CONFIG_DIR, compose

GROUPS = {
    "task": ["detection", "diagnosis", "monitor", "novelty"],
    "data": ["histories", "simulated", "simulated_ideal", "simulated_noisy", "simulated_rig_load", "simulated_sensors",
             "spectraquest", "spectraquest_twin", "phm2009", "store"],
    "physics": ["default", "paper", "recalled"],
    "model": ["anfis", "svm", "knn", "rf", "cnn_anfis", "cnn"],
    "cluster": ["default"],
}
#: the classifier tasks and data composed with every option of the other groups; the one-class
#: tasks and the histories data are composed on their own below (the full product takes minutes)
PRODUCT = {**GROUPS, "task": ["detection", "diagnosis"], "data": [d for d in GROUPS["data"] if d != "histories"]}


def test_every_readme_group_option_exists():
    for group, options in GROUPS.items():
        assert sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml")) == sorted(options), group


@pytest.mark.parametrize("debug", [None, "fast"])
def test_all_combinations_compose_and_resolve(tmp_path, debug):
    for combo in itertools.product(*PRODUCT.values()):
        if combo[3] in ("cnn_anfis", "cnn") and combo[2] != "default":
            continue  # the physics options compose the same way with every model: once is enough
        overrides = [f"{g}={o}" for g, o in zip(PRODUCT, combo, strict=True)]
        if debug:
            overrides.append(f"debug={debug}")
        if "data=spectraquest" in overrides:
            overrides.append(f"data.root={tmp_path}")
        if "data=store" in overrides:
            overrides.append(f"data.path={tmp_path / 'x.h5'}")
        cfg = compose(overrides, return_hydra_config=True)
        with open_dict(cfg):
            cfg.hydra.runtime.output_dir = str(tmp_path)
            del cfg["hydra"]
            cfg.paths.output_dir = str(tmp_path)
        resolved = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
        assert resolved["task"]["name"] == combo[0]
        assert resolved["model"]["name"] == combo[3]
        assert resolved["features"]["k"] == 3  # the paper's setup is the default
        if combo[3] in ("cnn_anfis", "cnn"):  # the signal models select trainer=signal (40 epochs)
            assert resolved["model"]["kind"] == "signal" and resolved["model"]["input"] == "raw"
            assert resolved["trainer"]["max_epochs"] == (5 if debug else 40)
        else:
            assert resolved["trainer"]["max_epochs"] == (5 if debug else 200)
        if combo[3] == "anfis":
            assert resolved["model"]["n_mfs"] == 2 and resolved["model"]["learning"] == "hybrid"


@pytest.mark.parametrize("task,data", [("monitor", "histories"), ("novelty", "simulated"), ("novelty", "phm2009"),
                                       ("novelty", "spectraquest"), ("diagnosis", "histories")])
def test_the_one_class_tasks_and_histories_compose(task, data, tmp_path):
    overrides = [f"task={task}", f"data={data}"] + ([f"data.root={tmp_path}"] if data == "spectraquest" else [])
    cfg = compose(overrides, return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(tmp_path)
        del cfg["hydra"]
        cfg.paths.output_dir = str(tmp_path)
    resolved = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    assert resolved["task"]["name"] == task and resolved["data"]["kind"] == data
    if task == "monitor":
        assert resolved["task"]["monitor"]["false_alarm_rate"] == 0.01
        assert resolved["data"]["units"] >= 24 and resolved["data"]["inspection_s"] * 1200 / 60 >= 48


def test_paper_defaults():
    cfg = compose([])
    assert cfg.task.name == "diagnosis" and cfg.model.name == "anfis" and cfg.data.kind == "simulated"
    assert cfg.data.segments_per_class == 533 and len(cfg.data.classes) == 6
    # simulated data: test gears never seen in training, 4 gear sets per class of ISO grade 6
    assert cfg.data.test_fraction == 0.2 and cfg.data.protocol == "unit"
    assert cfg.data.units_per_class == 4 and cfg.data.iso_grade == 6
    ideal = compose(["data=simulated_ideal"])  # the paper's setup: perfect gears, split by run
    assert ideal.data.protocol == "stratified" and ideal.data.iso_grade is None
    det = compose(["task=detection"])
    assert list(det.task.class_codes) == [2, 10]  # paper: 2 = healthy, 10 = faulty
    # paths never depend on the working directory
    assert OmegaConf.to_container(cfg.paths, resolve=False)["root_dir"] == "${gearnet_root:}"
    assert cfg.paths.root_dir == str(CONFIG_DIR.parent)

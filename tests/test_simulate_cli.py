"""`gearnet simulate` end to end."""

from __future__ import annotations

import pathlib
import re

import numpy as np
import pytest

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
    path = pathlib.Path(cfg.data.path)
    assert path.parent == repo_root / "datasets" / "simulated"
    assert re.fullmatch(r"default-[0-9a-f]{8}\.h5", path.name), path.name
    assert cfg.data.segments_per_class == 533 and cfg.data.segment_s == 0.1


def test_the_default_store_name_follows_the_settings_that_make_it():
    """Issue 23 item 18: `python train.py -m features.k=1,2 data.segments_per_class=20` was refused
    until data.name=... was added, because the default store's name ignored its settings."""
    from gearnet.config import compose

    def path(*o):
        return compose(list(o)).data.path

    base = path()
    assert path("data.segments_per_class=20") != base
    for changed in ("seed=1", "physics.backlash_um=5", "data.noise_snr_db=10", "data.classes.broken.loss_fraction=0.3"):
        assert path(changed) != base, changed
    for same in ("data.n_jobs=1", "data.batch_runs=8", "data.test_fraction=0.3", "data.val_fraction=0.2",
                 "data.generate_if_missing=false", "features.k=2", "model=svm"):
        assert path(same) == base, same  # split, parallelism and the model do not change the signals
    assert path("data.segments_per_class=20", "features.k=1") == path("data.segments_per_class=20", "features.k=2")


def test_first_use_says_that_the_contact_solver_compiles(tmp_path, monkeypatch, caplog):
    """Issue 23 item 16: after "generating the simulated dataset" nothing was printed for about a
    minute (six on a loaded machine) while numba compiled the contact solver."""
    import os
    import subprocess
    import sys

    import pytest

    # a fresh cache folder: nothing compiled there yet
    from tests_support import ROOT

    from gearnet.config import compose, simulation_settings
    from gearnet.physics.contact import fast as contact_fast
    from gearnet.physics.dataset import generator

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PYTHONPATH": str(ROOT)}
    probe = subprocess.run([sys.executable, "-c", "from gearnet.physics.contact.fast import solver_is_compiled; "
                            "print(solver_is_compiled())"], env=env, capture_output=True, text=True, timeout=120)
    assert probe.stdout.strip() == "False", probe.stderr

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(contact_fast, "solver_is_compiled", lambda: False)
    monkeypatch.setattr(generator, "noise_level", stop)  # the first simulation: stop right there
    cfg = compose(["data.segments_per_class=52", "data.n_jobs=1"])  # one run of each of the 4 gear sets
    with caplog.at_level("WARNING", logger="gearnet"), pytest.raises(Stop):  # the logger says it
        generator.generate_from_settings(*simulation_settings(cfg), tmp_path / "x.h5", progress=False)
    assert "compiling the contact solver once, about two minutes" in caplog.text
    caplog.clear()
    monkeypatch.setattr(contact_fast, "solver_is_compiled", lambda: True)
    with caplog.at_level("WARNING", logger="gearnet"), pytest.raises(Stop):
        generator.generate_from_settings(*simulation_settings(cfg), tmp_path / "x.h5", progress=False)
    assert "compiling" not in caplog.text


@pytest.mark.parametrize("overrides, name", [([], "train"), (["data=spectraquest_twin"], "train"),
                                             (["physics.drive=constant_torque", "seed=7"], "train"),
                                             ([], "detectability")])
def test_store_records_are_written_as_omegaconf_wrote_them(overrides, name):
    """The store's config_yaml (and the study's config.yaml) are written without OmegaConf now
    (physics takes plain settings): byte for byte what ``OmegaConf.to_yaml`` wrote before."""
    from omegaconf import OmegaConf

    from gearnet.config import compose, plain, simulation_settings
    from gearnet.physics.dataset.generator import GeneratorConfig, settings_yaml

    cfg = compose(overrides, config_name=name)
    if name == "detectability":  # the study's config.yaml: the whole config
        assert settings_yaml(plain(cfg)) == OmegaConf.to_yaml(cfg, resolve=True)
    data, physics, seed = simulation_settings(cfg)
    record = {"data": data, "physics": physics, "seed": seed,
              "generator": GeneratorConfig.from_config(data, physics, seed).resolved()}
    assert settings_yaml(record) == OmegaConf.to_yaml(OmegaConf.create(record))
    assert settings_yaml({"s": ["1.5", "yes", "x", "007", "1e3"], "t": (1, 2.5)}) == OmegaConf.to_yaml(
        OmegaConf.create({"s": ["1.5", "yes", "x", "007", "1e3"], "t": [1, 2.5]}))

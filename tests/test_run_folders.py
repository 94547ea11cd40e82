"""train.py run folders: unique per run, one-line configuration errors, nothing left by a failed run.

Issue 13 items 2 (two runs started in the same second shared one folder: the name had one-second
resolution, metrics were lost, checkpoints renamed best-v1.ckpt, TensorBoard events interleaved)
and 9 (configuration errors came inside Hydra's traceback, and a run that failed before training
still left a run folder in logs/).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from test_train import synthetic_store  # noqa: F401  (module-scoped fixture)


def _env():
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("HYDRA_FULL_ERROR", None)
    return env


def _train(repo_root, *overrides, env=None):
    flags = [o for o in overrides if o == "-m"]
    overrides = [o for o in overrides if o != "-m"]
    return subprocess.Popen([sys.executable, str(repo_root / "train.py"), *flags, "debug=fast", *overrides],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env or _env())


def test_concurrent_runs_and_sweeps_get_their_own_folders(tmp_path, synthetic_store, repo_root):  # noqa: F811
    """Defect 2: two runs and two sweeps started together each keep their own folder and metrics."""
    logs = tmp_path / "logs"
    common = ["data=store", f"data.path={synthetic_store}", f"paths.log_dir={logs}"]
    procs = [_train(repo_root, *common, "model=knn", f"seed={s}") for s in (1, 2)]
    procs += [_train(repo_root, "-m", *common, "model=knn", f"seed={s}") for s in (3, 4)]
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
    runs = sorted((logs / "diagnosis" / "runs").iterdir())
    assert len(runs) == 2
    assert sorted(json.loads((r / "metrics.json").read_text())["seed"] for r in runs) == [1, 2]
    sweeps = sorted((logs / "diagnosis" / "multiruns").iterdir())
    assert len(sweeps) == 2
    assert sorted(json.loads((s / "0" / "metrics.json").read_text())["seed"] for s in sweeps) == [3, 4]


@pytest.mark.parametrize("overrides, key, expected", [
    (["features.k=abc"], "features.k='abc'", "expected an integer >= 1"),
    (["data.protocol=leave_loads_out", "data.test_loads=abc"], "data.test_loads='abc'", "expected a list of loads"),
    (["data.protocol=leave_loads_out", "data.test_loads=[99]"], "data.test_loads [99] not in the data",
     "available loads"),
    (["data=simulated", "data.path=MISSING", "data.generate_if_missing=false"], "data.path", "gearnet simulate --out"),
])
def test_config_errors_are_one_line_and_leave_no_run_folder(tmp_path, synthetic_store, repo_root,  # noqa: F811
                                                            overrides, key, expected):
    """Defect 9: one line naming the key and what was expected; no traceback; no run folder."""
    logs = tmp_path / "logs"
    overrides = [o.replace("MISSING", str(tmp_path / "none.h5")) for o in overrides]
    store = [] if overrides[0].startswith("data=") else ["data=store", f"data.path={synthetic_store}"]
    p = _train(repo_root, *store, "model=knn", f"paths.log_dir={logs}", *overrides)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("train.py: error: ") and key in lines[0] and expected in lines[0]
    assert "Traceback" not in err
    runs = logs / "diagnosis" / "runs"
    assert not runs.exists() or not list(runs.iterdir())


def test_full_error_shows_the_traceback_and_a_used_folder_is_kept(tmp_path, synthetic_store, repo_root):  # noqa: F811
    run_dir = tmp_path / "mine"
    run_dir.mkdir()
    (run_dir / "notes.txt").write_text("keep me")
    env = dict(_env(), HYDRA_FULL_ERROR="1")
    p = _train(repo_root, "data=store", f"data.path={synthetic_store}", "features.k=abc",
               f"hydra.run.dir={run_dir}", env=env)
    _, err = p.communicate(timeout=300)
    assert p.returncode != 0
    assert "Traceback" in err and "features.k='abc'" in err
    assert (run_dir / "notes.txt").read_text() == "keep me"  # a folder that held other files stays


def test_failed_sweep_leaves_no_sweep_folder(tmp_path, synthetic_store, repo_root):  # noqa: F811
    logs = tmp_path / "logs"
    p = _train(repo_root, "-m", "data=store", f"data.path={synthetic_store}", "model=knn",
               f"paths.log_dir={logs}", "features.k=abc,1")
    _, err = p.communicate(timeout=300)
    assert p.returncode == 2 and "features.k='abc'" in err
    sweeps = logs / "diagnosis" / "multiruns"
    assert not sweeps.exists() or not list(sweeps.iterdir())

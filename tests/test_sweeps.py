"""Parallel Hydra sweeps (docs/cluster.md): ``hydra/launcher=joblib`` runs the jobs of a
``train.py -m`` sweep in parallel processes, each with the metrics of the same sweep run one job
after the other by Hydra's basic launcher."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from test_train import synthetic_store  # noqa: F401  (module-scoped fixture)

pytest.importorskip("hydra_plugins.hydra_joblib_launcher")


def _sweep(repo_root, logs, *extra):
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(repo_root))
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run([sys.executable, str(repo_root / "train.py"), "-m", "debug=fast", *extra,
                           f"paths.log_dir={logs}"], capture_output=True, text=True, env=env, timeout=900)


def _metrics(logs) -> dict[int, dict]:
    (sweep,) = sorted((logs / "diagnosis" / "multiruns").iterdir())
    return {int(j.name): json.loads((j / "metrics.json").read_text()) for j in sweep.iterdir()
            if (j / "metrics.json").is_file()}


@pytest.mark.slow
def test_joblib_launcher_runs_a_two_job_sweep_as_the_basic_one(tmp_path, synthetic_store, repo_root):  # noqa: F811
    common = ["data=store", f"data.path={synthetic_store}", "model=knn", "seed=1,2"]
    joblib = _sweep(repo_root, tmp_path / "joblib", *common, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    assert joblib.returncode == 0, joblib.stderr[-3000:]
    assert "Joblib.Parallel(n_jobs=2" in joblib.stdout + joblib.stderr  # the launcher's own first line
    basic = _sweep(repo_root, tmp_path / "basic", *common)
    assert basic.returncode == 0, basic.stderr[-3000:]
    par, ref = _metrics(tmp_path / "joblib"), _metrics(tmp_path / "basic")
    assert sorted(par) == sorted(ref) == [0, 1]
    assert sorted(m["seed"] for m in par.values()) == [1, 2]
    for job in (0, 1):
        assert par[job]["seed"] == ref[job]["seed"]
        assert par[job]["test"] == ref[job]["test"]  # accuracy, F1, confusion matrix
        assert par[job]["summary"] == ref[job]["summary"]
        assert par[job]["selected_features"] == ref[job]["selected_features"]

"""Generation on a Dask cluster (docs/cluster.md): a real ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1 write a store equal, array for array and by content hash, to the one-machine
store of the same settings; a worker killed mid-task has its task re-run elsewhere; an unreachable
scheduler is one line before any work; an interrupted run leaves nothing behind and no task queued."""

from __future__ import annotations

import os
import pathlib
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from gearnet.cli import main
from gearnet.store import SignalStore
from gearnet.utils.cluster import ClusterError, ClusterSettings, task_executor

distributed = pytest.importorskip("distributed")

ROOT = pathlib.Path(__file__).resolve().parents[1]
DASK = pathlib.Path(sys.executable).with_name("dask")
#: a small linear-mesh dataset (the paper's physics), one run per task: 24 tasks
SMALL = ["physics=paper", "data.segments_per_class=4", "data.segment_s=0.1", "data.run_s=0.2",
         "data.units_per_class=1", "data.protocol=run", "data.batch_runs=1", "data.iso_grade=null",
         "data.speed_jitter=0.02", "data.noise_snr_db=20", "data.n_jobs=1", "seed=3"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalDask:
    """``dask scheduler`` and ``dask worker`` subprocesses on 127.0.0.1 (no nanny: a killed worker
    stays dead), stopped by their own process ids."""

    def __init__(self, n_workers: int) -> None:
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
        self.procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                        "--no-dashboard"], **quiet)]
        for i in range(n_workers):
            self.procs.append(subprocess.Popen([str(DASK), "worker", self.address, "--nthreads", "1", "--no-nanny",
                                                "--no-dashboard", "--name", f"w{i}"], **quiet))
        self.client = distributed.Client(self.address, timeout=60, set_as_default=False)
        self.client.wait_for_workers(n_workers, timeout=120)

    def worker_pids(self) -> dict[str, int]:
        return self.client.run(os.getpid)

    def close(self) -> None:
        self.client.close()
        for p in self.procs[1:] + self.procs[:1]:  # the workers, then the scheduler
            if p.poll() is None:
                p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture(scope="module")
def dask_cluster():
    c = LocalDask(2)
    yield c
    c.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The one-machine store of SMALL (this process, n_jobs=1)."""
    out = tmp_path_factory.mktemp("ref") / "one.h5"
    assert main(["simulate", "--out", str(out), "--no-progress", *SMALL]) == 0
    return out


def assert_same_store(a: pathlib.Path, b: pathlib.Path) -> None:
    """Every array and every attribute of the two files equal (the content hashes among them),
    read with h5py, not through the store's own reader."""
    import h5py

    assert SignalStore(b, verify=True).verify()  # the reader and `gearnet verify` accept it
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        assert fa.attrs["content_sha256"] == fb.attrs["content_sha256"]
        assert sorted(fa.attrs) == sorted(fb.attrs)
        for k in fa.attrs:
            assert str(fa.attrs[k]) == str(fb.attrs[k]), k
        assert sorted(fa) == sorted(fb) and "signals" in fa and len(fa["signals"]) > 0
        for name in fa:
            x, y = fa[name][()], fb[name][()]
            assert x.shape == y.shape and x.dtype == y.dtype, name
            if x.dtype == object:
                for u, v in zip(x, y, strict=True):
                    np.testing.assert_array_equal(u, v, err_msg=name)
            else:
                np.testing.assert_array_equal(x, y, err_msg=name)


def leftovers(folder: pathlib.Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def test_settings_are_checked_in_one_line():
    assert ClusterSettings.from_mapping(None).address is None
    assert ClusterSettings.from_mapping({"address": "local:3"}).local_workers == 3
    assert ClusterSettings.from_mapping({"address": "tcp://10.0.0.5:8786"}).local_workers is None
    for bad in ("local:0", "local", "127.0.0.1:8786", "tcp://host", "http://h:1"):
        with pytest.raises(ValueError, match=rf"cluster.address = '{bad}': expected null"):
            ClusterSettings.from_mapping({"address": bad})
    with pytest.raises(ValueError, match="cluster.connect_timeout_s = 0: expected a number of seconds > 0"):
        ClusterSettings.from_mapping({"address": None, "connect_timeout_s": 0})
    with pytest.raises(ValueError, match="cluster.adress: no such key"):
        ClusterSettings.from_mapping({"adress": "local:2"})


def test_unreachable_scheduler_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    import gearnet.physics.dataset.generator as gen

    def no_work(*a, **k):
        raise AssertionError("work started before the cluster was reached")

    monkeypatch.setattr(gen, "simulate_runs", no_work)  # the noise reference would run first
    monkeypatch.setattr(gen, "noise_level", no_work)
    port = free_port()  # nothing listens there
    out = tmp_path / "x.h5"
    t0 = time.perf_counter()
    assert main(["simulate", "--out", str(out), "--no-progress", *SMALL, f"cluster.address=tcp://127.0.0.1:{port}",
                 "cluster.connect_timeout_s=1"]) == 2
    assert time.perf_counter() - t0 < 30
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"gearnet simulate: error: cluster.address = 'tcp://127.0.0.1:{port}': no Dask "
                             f"scheduler answered (tried to connect to tcp://127.0.0.1:{port} for 1 s")
    assert leftovers(tmp_path, set()) == []


def test_tcp_scheduler_two_workers_store_equals_one_machine(dask_cluster, reference, tmp_path, capsys):
    out = tmp_path / "cluster.h5"
    assert main(["simulate", "--out", str(out), *SMALL, f"cluster.address={dask_cluster.address}"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines()[0] == f"cluster {dask_cluster.address}: 2 workers"  # first line names it
    assert "simulate: 100%" in err and err.count("24/24") >= 1  # one bar over the cluster's work
    assert_same_store(reference, out)
    assert leftovers(tmp_path, {"cluster.h5"}) == []


def test_histories_on_the_cluster_equal_one_machine(dask_cluster, tmp_path):
    from gearnet.config import compose, simulation_settings
    from gearnet.physics.life.generator import generate_histories

    cfg = compose(["data=histories", "data.units=2", "data.horizon_h=0.3", "data.inspection_h=0.1",
                   "data.inspection_s=0.5", "data.n_jobs=1", "data.censored_fraction=0.0", "data.batch_runs=1",
                   "data.initiation.min_h=0.1", "data.initiation.weibull_scale_h=0.1"])
    data, physics, seed = simulation_settings(cfg)
    generate_histories(data, physics, seed, tmp_path / "one.h5", progress=False)
    generate_histories(data, physics, seed, tmp_path / "two.h5", progress=False,
                       cluster={"address": dask_cluster.address})
    assert_same_store(tmp_path / "one.h5", tmp_path / "two.h5")
    assert len(SignalStore(tmp_path / "two.h5")) == 8
    assert leftovers(tmp_path, {"one.h5", "two.h5"}) == []


def test_interrupt_leaves_no_output_and_no_task(dask_cluster, tmp_path, monkeypatch):
    import gearnet.physics.dataset.generator as gen
    from gearnet.store import SignalStoreWriter

    calls = []
    real = SignalStoreWriter.append

    def append_then_stop(self, *a, **k):  # Ctrl-C at the third run written
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(SignalStoreWriter, "append", append_then_stop)
    out = tmp_path / "x.h5"
    data, physics, seed = _settings()
    with pytest.raises(KeyboardInterrupt):
        gen.generate_from_settings(data, physics, seed, out, progress=False,
                                   cluster={"address": dask_cluster.address})
    assert leftovers(tmp_path, set()) == []  # no store, no temporary

    def n_tasks(dask_scheduler):
        return len(dask_scheduler.tasks)

    deadline = time.monotonic() + 20
    while dask_cluster.client.run_on_scheduler(n_tasks) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert dask_cluster.client.run_on_scheduler(n_tasks) == 0  # the queued tasks were cancelled


def _settings():
    from gearnet.config import compose, simulation_settings

    return simulation_settings(compose(SMALL))


def test_local_cluster_is_started_and_stopped(reference, tmp_path, caplog):
    import logging

    out = tmp_path / "local.h5"
    data, physics, seed = _settings()
    from gearnet.physics.dataset.generator import generate_from_settings

    with caplog.at_level(logging.INFO, logger="gearnet.cluster"):  # without progress: the line is logged
        generate_from_settings(data, physics, seed, out, progress=False, cluster={"address": "local:2"})
    lines = [r.getMessage() for r in caplog.records if r.name == "gearnet.cluster"]
    assert len(lines) == 1 and lines[0].startswith("cluster local:2 (tcp://127.0.0.1:")
    assert lines[0].endswith("): 2 workers")
    assert_same_store(reference, out)
    # stopped: nothing of it listens any more
    address = lines[0].split("(", 1)[1].split(")", 1)[0]
    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    with pytest.raises(OSError):
        socket.create_connection((host, int(port)), timeout=2).close()


def test_a_worker_lost_mid_task_has_its_tasks_rerun(reference, tmp_path):
    import gearnet.physics.dataset.generator as gen

    c = LocalDask(2)
    try:
        data, physics, seed = _settings()
        out = tmp_path / "lost.h5"
        killed: list[str] = []
        errors: list[BaseException] = []

        def run():
            try:
                gen.generate_from_settings(data, physics, seed, out, progress=False, cluster={"address": c.address})
            except BaseException as exc:  # noqa: B036 -- handed to the test thread
                errors.append(exc)

        t = threading.Thread(target=run)
        t.start()
        pids = c.worker_pids()
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline and t.is_alive():
            busy = [w for w, tasks in c.client.processing().items() if tasks]
            if busy:  # a task is on this worker now: kill it there
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])
            time.sleep(0.01)
        t.join(timeout=300)
        assert killed, "no worker was busy to be killed"
        assert not errors, errors
        assert len(c.worker_pids()) == 1  # one worker is gone, the other did its tasks
        assert_same_store(reference, out)
        assert leftovers(tmp_path, {"lost.h5"}) == []
    finally:
        c.close()


def test_serial_and_pool_yield_in_order():
    for settings, n_jobs in ((None, 1), (None, 2)):
        with task_executor(settings, n_jobs, 4, announce=None) as ex:
            assert list(ex.map(abs, [-3, 1, -2, 5])) == [3, 1, 2, 5]
            assert ex.kind == ("serial" if n_jobs == 1 else "pool")


def test_missing_dask_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ClusterError, match=r"cluster.address = 'local:2' needs Dask distributed: install "
                                           r"gearnet\[cluster\]"):
        with task_executor(ClusterSettings("local:2")):
            pass


@pytest.mark.slow
def test_detectability_cells_on_the_cluster_equal_one_machine(dask_cluster, tmp_path):
    import dataclasses

    from gearnet.config import compose, plain
    from gearnet.studies.detectability import DetectabilitySettings, run_study

    cfg = plain(compose(["study.repeats=2", "study.n_folds=2", "data.segments_per_class=10", "data.run_s=0.4",
                         "data.units_per_class=2", "study.snr_db=[null,10]", "~study.faults.chipped",
                         "~study.faults.pitting", "~study.faults.wear", "~study.faults.broken",
                         "study.faults.crack.values=[2.34e-3,3.5e-3]", "study.diagnosis.enabled=false",
                         "study.classifier.n_estimators=10", "study.progress=false", "physics=paper",
                         "data.iso_grade=null"], config_name="detectability"))
    one = DetectabilitySettings.from_mapping(cfg)
    assert one.cluster == {"address": None, "connect_timeout_s": 10, "worker_timeout_s": 60}
    two = dataclasses.replace(one, cluster={"address": dask_cluster.address})
    a, b = run_study(one, tmp_path / "one"), run_study(two, tmp_path / "two")
    assert a["cells"] == b["cells"] == 2 * 2 * 2  # severities x SNRs x feature sets
    assert a["min_severity"] == b["min_severity"]
    assert (tmp_path / "one" / "detectability.csv").read_text() == (tmp_path / "two" / "detectability.csv").read_text()


def test_ctrl_c_of_gearnet_simulate_on_the_cluster_writes_nothing(dask_cluster, tmp_path):
    out = tmp_path / "x.h5"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "gearnet.cli", "simulate", "--out", str(out), *SMALL,
                          "data.segments_per_class=40", f"cluster.address={dask_cluster.address}"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any(dask_cluster.client.processing().values()):
        time.sleep(0.02)  # until the cluster works on its tasks
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-2000:]
    assert f"stopped by Ctrl-C; nothing written to {out}" in err and "Traceback" not in err
    assert leftovers(tmp_path, set()) == []

    def n_tasks(dask_scheduler):
        return len(dask_scheduler.tasks)

    deadline = time.monotonic() + 20
    while dask_cluster.client.run_on_scheduler(n_tasks) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert dask_cluster.client.run_on_scheduler(n_tasks) == 0  # its tasks were stopped on the cluster


@pytest.mark.slow  # two train.py sweeps and a 10 s connect timeout: about 35 s
def test_a_results_block_as_a_cluster_task_equals_one_machine(dask_cluster, tmp_path):
    """`CLUSTER=tcp://... make results` runs each block's command as a task (scripts/cluster_task.py):
    a two-job `train.py -m` sweep run there writes the metrics of the same sweep run here."""
    import json

    from gearnet.store import SignalStoreWriter

    store = tmp_path / "s.h5"
    rng = np.random.default_rng(0)
    t = np.arange(512) / 25600.0
    with SignalStoreWriter(store, fs_hz=25600.0, class_names=["healthy", "broken"], channel_names=["y1"],
                           segment_samples=512) as w:
        for r in range(12):
            x = np.sin(2 * np.pi * 380 * t)[None, None, :] + rng.standard_normal((5, 1, 512)) * 0.1
            if r % 2:
                x[:, :, ::128] += 3.0
            w.append(x, label=r % 2, fault=["healthy", "broken"][r % 2], run_id=r, speed_rpm=1200.0, load_nm=11.0)
    sweep = [sys.executable, "train.py", "-m", "task=detection", "model=knn,svm", "data=store", f"data.path={store}",
             "trainer.enable_progress_bar=false", "~logger"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    here = subprocess.run([*sweep, f"hydra.sweep.dir={tmp_path / 'here'}"], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    assert here.returncode == 0, here.stderr[-2000:]
    there = subprocess.run([sys.executable, "scripts/cluster_task.py", dask_cluster.address, "--", *sweep,
                            f"hydra.sweep.dir={tmp_path / 'there'}"], cwd=ROOT, env=env, capture_output=True,
                           text=True)
    assert there.returncode == 0, there.stderr[-2000:]
    assert f"cluster {dask_cluster.address}: 2 workers" in there.stderr.splitlines()[0]
    for job in ("0", "1"):
        a = json.loads((tmp_path / "here" / job / "metrics.json").read_text())
        b = json.loads((tmp_path / "there" / job / "metrics.json").read_text())
        for key in ("model", "selected_features", "n_train", "n_test", "test", "seed"):
            assert a[key] == b[key], (job, key)
    # an unreachable scheduler: one line, exit 2, nothing run
    script = str(ROOT / "scripts" / "cluster_task.py")
    gone = subprocess.run([sys.executable, script, f"tcp://127.0.0.1:{free_port()}", "--", sys.executable, "-c",
                           "open('ran', 'w')"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert gone.returncode == 2 and "no Dask scheduler answered" in gone.stderr and not (tmp_path / "ran").exists()

"""ANFIS: gearnet's hybrid learning against peer libraries (protocol of ANFIS_PEERS.md §1).

    make bench BENCH=anfis                    # or: .venv/bin/python benchmarks/bench_anfis.py
    .venv/bin/python benchmarks/bench_anfis.py --full   # peers at the full epoch budget too

Tasks: (a) Jang's sinc (16 rules, 250 epochs, training RMSE); (b) Mackey-Glass (16 rules,
500 epochs, test RMSE / NDEI); (c1) iris (16 rules, 200 epochs, test accuracy); (c2) gearbox
(SpectraQuest a1, 2048-sample windows, rms/std/kurtosis, 27 rules, 200 epochs; skipped when the
data folder is absent) and (c2') the de-duplicated features rms/kurtosis/crest factor.
Everything runs on one thread (torch and BLAS).

gearnet is timed at the full budget (median of 5 fits, fixed set-up cost included) and, for
the same protocol as the peers, by the 20/80-epoch difference (median of 5 fits each).  Before
the first task, one short fit loads (or, on a machine without numba's on-disk cache, compiles)
the compiled kernels of the grid epoch; its time is printed and kept out of the figures.  Peers run in the separate
environment ``.venv-bench`` (``benchmarks/peers/setup_env.sh``) through ``benchmarks/peers/harness.py``; their
epochs/s is measured as (E2 - E1) / (t(E2) - t(E1)) from two short fits (E1 = 20, E2 = 80) after a
discarded 3-epoch warm-up fit, which removes fixed set-up cost; with ``--full`` they also run the full budget once for
their accuracy.
Without the peer environment the reference figures of ANFIS_PEERS.md (another machine) are shown.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gearnet.models import ANFISClassifier, ANFISRegressor  # noqa: E402
from gearnet.models import benchdata as bd  # noqa: E402

PEER_PYTHON = ROOT / ".venv-bench" / "bin" / "python"
HARNESS = ROOT / "benchmarks" / "peers" / "harness.py"
PEERS = ["torchanfis", "sanfis", "anfis-toolbox", "xanfis"]
SPANS = (20, 80)
PEER_REPEATS = 3  # fits per span and peer; the median is taken (benchmarks/peers/harness.py)
WARMUP = 3  # epochs of a discarded first fit (imports, allocator, lazy init)
# ANFIS_PEERS.md §2, single-process [q] medians (other machine; shown when peers are absent)
REFERENCE_FASTEST = {"sinc": ("torchanfis", 276.2), "mg": ("pyanfis", 74.1),
                     "gear": ("sanfis", 104.8)}
REFERENCE_BEST = {"sinc": "xanfis train RMSE 0.0296", "mg": "xanfis test RMSE 0.00172 / NDEI 0.0076",
                  "iris": "pyanfis/sanfis/neuro-fuzzy-toolbox 1.000", "gear": "several 1.000",
                  "gear_dedup": "anfis-toolbox/pyanfis/sanfis 1.000"}


def _limit_threads():
    torch.set_num_threads(1)
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(1)
    except ImportError:  # pragma: no cover
        return None


def build_tasks() -> dict:
    from sklearn.datasets import load_iris
    from sklearn.model_selection import train_test_split

    tasks = {}
    X, z = bd.sinc_grid()
    tasks["sinc"] = dict(Xtr=X, ytr=z, Xte=X, yte=z, nmfs=4, kind="regression", epochs=250)
    Xtr, ytr, Xte, yte = bd.mackey_glass_pairs()
    tasks["mg"] = dict(Xtr=Xtr, ytr=ytr, Xte=Xte, yte=yte, nmfs=2, kind="regression", epochs=500)

    def zsplit(X, y):
        Xtr, Xte, ytr, yte = train_test_split(X, y, test_size=0.2, stratify=y, random_state=0)
        m, s = Xtr.mean(0), Xtr.std(0)
        return (Xtr - m) / s, ytr, (Xte - m) / s, yte

    X, y = load_iris(return_X_y=True)
    a, b, c, d = zsplit(X, y)
    tasks["iris"] = dict(Xtr=a, ytr=b, Xte=c, yte=d, nmfs=2, kind="classification", epochs=200)
    try:
        F, lab, names = bd.gearbox_windows()
    except FileNotFoundError as exc:
        print(f"gearbox task skipped: {exc} (the SpectraQuest CSVs are not on this machine)")
    else:
        print(f"gearbox: {len(lab)} windows ({int((lab == 0).sum())} healthy, "
              f"{int((lab == 1).sum())} broken), r(rms, std) = {np.corrcoef(F[:, 0], F[:, 1])[0, 1]:.10f}")
        for key, cols in (("gear", [0, 1, 2]), ("gear_dedup", [0, 2, 3])):
            a, b, c, d = zsplit(F[:, cols], lab)
            tasks[key] = dict(Xtr=a, ytr=b, Xte=c, yte=d, nmfs=3, kind="classification",
                              epochs=200, features=[names[i] for i in cols])
    return tasks


def warm_up_kernels() -> None:
    """One short fit: loads numba's cached kernels (or compiles them) before any timing."""
    from gearnet.models.anfis import hybrid

    if hybrid.numba_kernels is None:
        print("numba not installed: the NumPy epoch runs")
        return
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 2))
    t0 = time.perf_counter()
    ANFISRegressor(n_mfs=2, epochs=2, standardize=False).fit(X, np.sin(X.sum(1)))
    print(f"compiled kernels (numba) ready after the first fit: {time.perf_counter() - t0:.2f} s "
          f"(loaded from numba's cache; about 3 s to compile where there is none)")


def run_gearnet(task: dict, repeats: int = 5, spans: bool = False, **kw) -> dict:
    if task["kind"] == "regression":
        make = lambda: ANFISRegressor(n_mfs=task["nmfs"], epochs=task["epochs"],  # noqa: E731
                                      standardize=False, **kw)
    else:
        make = lambda: ANFISClassifier(n_mfs=task["nmfs"], epochs=task["epochs"],  # noqa: E731
                                       standardize=False, **kw)
    times, est = [], None
    for _ in range(repeats):
        est = make()
        t0 = time.perf_counter()
        est.fit(task["Xtr"], task["ytr"])
        times.append(time.perf_counter() - t0)
    dt = float(np.median(times))
    res = {"fit_s": dt, "epochs_per_s": task["epochs"] / dt}
    if spans:
        # the peers' protocol: (E2 - E1) / (t(E2) - t(E1)), median of `repeats` fits per span
        t_span = {}
        for e in SPANS:
            ts = []
            for _ in range(repeats):
                est_e = make()
                est_e.set_params(epochs=e)
                t0 = time.perf_counter()
                est_e.fit(task["Xtr"], task["ytr"])
                ts.append(time.perf_counter() - t0)
            t_span[e] = float(np.median(ts))
        e1, e2 = SPANS
        res["span_epochs_per_s"] = (e2 - e1) / (t_span[e2] - t_span[e1])
    if task["kind"] == "regression":
        res["train_rmse"] = float(np.sqrt(np.mean((est.predict(task["Xtr"]) - task["ytr"]) ** 2)))
        res["test_rmse"] = float(np.sqrt(np.mean((est.predict(task["Xte"]) - task["yte"]) ** 2)))
        res["test_ndei"] = res["test_rmse"] / float(np.std(task["yte"]))
    else:
        res["test_acc"] = float(est.score(task["Xte"], task["yte"]))
    return res


def run_peers(tasks: dict, full: bool) -> dict:
    """{peer: {task: result}}; empty when the peer environment is absent."""
    if not PEER_PYTHON.exists():
        for p in PEERS:
            print(f"peer {p} not installed — run benchmarks/peers/setup_env.sh")
        return {}
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "tasks.npz"
        arrays = {}
        for name, t in tasks.items():
            for k in ("Xtr", "ytr", "Xte", "yte", "nmfs", "kind"):
                arrays[f"{name}_{k}"] = np.asarray(t[k])
        np.savez(path, **arrays)
        for peer in PEERS:
            specs = []
            for name, t in tasks.items():
                spans = [WARMUP, *SPANS] + ([t["epochs"]] if full else [])
                specs.append(f"{name}:{','.join(str(s) for s in spans)}")
            # PEER_REPEATS: each span fit timed as the median of 3 fits, as gearnet's are (median of 5)
            env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
                       OPENBLAS_NUM_THREADS="1", PEER_REPEATS=str(PEER_REPEATS))
            try:
                proc = subprocess.run([str(PEER_PYTHON), str(HARNESS), str(path), peer, *specs],
                                      capture_output=True, text=True, env=env, timeout=1800)
            except subprocess.TimeoutExpired:
                print(f"peer {peer}: timed out")
                continue
            rows = [json.loads(line) for line in proc.stdout.splitlines()
                    if line.startswith("{")]
            if not rows:
                tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
                print(f"peer {peer} not usable: {tail[0]}")
                continue
            per_task: dict = {}
            for r in rows:
                per_task.setdefault(r["task"], []).append(r)
            for name, rs in per_task.items():
                errs = [r for r in rs if "error" in r]
                if errs:
                    out.setdefault(peer, {})[name] = {"error": errs[0]["error"]}
                    continue
                by_ep = {r["epochs"]: r for r in rs}
                e1, e2 = SPANS
                dt = by_ep[e2]["fit_s"] - by_ep[e1]["fit_s"]
                res = {"epochs_per_s": (e2 - e1) / dt if dt > 0 else float("inf")}
                if full:
                    res.update({k: v for k, v in by_ep[tasks[name]["epochs"]].items()
                                if k not in ("peer", "task", "epochs", "fit_s")})
                out.setdefault(peer, {})[name] = res
    return out


def _metric(task: dict, r: dict) -> str:
    if "error" in r:
        return f"error: {r['error'][:60]}"
    if task["kind"] == "regression":
        if "train_rmse" not in r:
            return "-"
        return (f"train RMSE {r['train_rmse']:.5f}  test RMSE {r['test_rmse']:.5f}  "
                f"NDEI {r['test_ndei']:.4f}")
    return f"test acc {r['test_acc']:.3f}" if "test_acc" in r else "-"


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    full = "--full" in argv
    limits = _limit_threads()
    print(f"threads: torch {torch.get_num_threads()}, BLAS 1; torch {torch.__version__}")
    warm_up_kernels()
    tasks = build_tasks()
    results = {}
    for name, t in tasks.items():
        results[name] = {"adam": run_gearnet(t, spans=True), "matlab": run_gearnet(t, repeats=1,
                                                                        step_rule="matlab")}
    peers = run_peers(tasks, full)
    print()
    ratios: dict = {}
    for name, t in tasks.items():
        feats = f" ({', '.join(t['features'])})" if "features" in t else ""
        print(f"--- {name}{feats}: {t['epochs']} epochs")
        g = results[name]["adam"]
        print(f"  gearnet hybrid (adam lr 0.1)  {g['epochs_per_s']:9.1f} epochs/s  {_metric(t, g)}")
        print(f"    same, peers' protocol ({SPANS[1]}-{SPANS[0]} epoch difference) "
              f"{g['span_epochs_per_s']:9.1f} epochs/s")
        gm = results[name]["matlab"]
        print(f"  gearnet hybrid (MATLAB rule)  {gm['epochs_per_s']:9.1f} epochs/s  {_metric(t, gm)}")
        fastest = None
        for peer in PEERS:
            if peer not in peers or name not in peers[peer]:
                continue
            r = peers[peer][name]
            eps = r.get("epochs_per_s", float("nan"))
            print(f"  {peer:28s}  {eps:9.1f} epochs/s  {_metric(t, r)}")
            if "error" not in r and (fastest is None or eps > fastest[1]):
                fastest = (peer, eps)
        if fastest is not None:
            ratios[name] = g["epochs_per_s"] / fastest[1]
            print(f"  ratio gearnet / fastest peer ({fastest[0]}, same run): "
                  f"{g['epochs_per_s'] / fastest[1]:.1f}x full fits, "
                  f"{g['span_epochs_per_s'] / fastest[1]:.1f}x peers' protocol  (target >= 10x)")
        elif name in REFERENCE_FASTEST:
            p, eps = REFERENCE_FASTEST[name]
            print(f"  ratio vs ANFIS_PEERS.md figure for {p} ({eps} epochs/s, other machine): "
                  f"{g['epochs_per_s'] / eps:.1f}x")
        if name in REFERENCE_BEST:
            print(f"  best peer accuracy in ANFIS_PEERS.md: {REFERENCE_BEST[name]}")
    if ratios:
        print("\nratios gearnet (full fits) / fastest peer, this run: "
              + ", ".join(f"{k} {v:.1f}x" for k, v in ratios.items()) + "  (target >= 10x)")
    if not full and peers:
        print("\n(peer accuracies at the full budget: run with --full)")
    del limits


if __name__ == "__main__":
    main()

"""Peer-ANFIS harness, run with the peer environment's interpreter (``.venv-bench/bin/python``).

    .venv-bench/bin/python benchmarks/peers/harness.py DATA.npz PEER TASK:EPOCHS[,EPOCHS] ...

DATA.npz (written by ``benchmarks/bench_anfis.py``) holds ``{TASK}_Xtr``, ``{TASK}_ytr``,
``{TASK}_Xte``, ``{TASK}_yte``, ``{TASK}_nmfs`` and ``{TASK}_kind`` (regression /
classification).  Prints one JSON line per task and epoch count: fit wall time and the task metric.  Torch and BLAS
run on one thread.  Protocol of ANFIS_PEERS.md §1: grid of Gaussian MFs where the peer accepts one,
the peer's own hybrid/default recipe, Adam lr 0.01 where it takes a torch optimiser; regression-only
peers classify by the label-regression hack (regress the class index, round, clip).
"""

from __future__ import annotations

import json
import os
import sys
import time

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[var] = "1"

import warnings  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)
warnings.filterwarnings("ignore")


def grid_mfs(X, m):
    """Centres evenly spaced over each input's range, sigma = spacing / 2.3548."""
    out = []
    for i in range(X.shape[1]):
        lo, hi = float(X[:, i].min()), float(X[:, i].max())
        c = np.linspace(lo, hi, m)
        s = (hi - lo) / max(m - 1, 1) / 2.3548
        out.append((c.tolist(), [s] * m))
    return out


def run_torchanfis(Xtr, ytr, Xte, m, epochs, kind):
    from torchanfis import ANFISRegressor

    torch.manual_seed(0)
    model = ANFISRegressor(n_mfs=m, n_rules=m ** Xtr.shape[1], training="hybrid",
                           epochs=epochs, lr=0.01)
    t0 = time.perf_counter()
    model.fit(Xtr, ytr)
    dt = time.perf_counter() - t0
    return dt, np.asarray(model.predict(Xtr)), np.asarray(model.predict(Xte))


def run_sanfis(Xtr, ytr, Xte, m, epochs, kind):
    from sanfis import SANFIS

    torch.manual_seed(0)
    membfuncs = [{"function": "gaussian", "n_memb": m,
                  "params": {"mu": {"value": c, "trainable": True},
                             "sigma": {"value": s, "trainable": True}}}
                 for c, s in grid_mfs(Xtr, m)]
    model = SANFIS(membfuncs=membfuncs, n_input=Xtr.shape[1])
    X = torch.tensor(Xtr, dtype=torch.float32)
    y = torch.tensor(ytr, dtype=torch.float32).reshape(-1, 1)
    opt = torch.optim.Adam(model.parameters(), lr=0.01)
    t0 = time.perf_counter()
    model.fit([X, y], [X, y], optimizer=opt, loss_function=torch.nn.MSELoss(),
              batch_size=len(X), epochs=epochs, patience=10**9, disable_output=True)
    dt = time.perf_counter() - t0
    with torch.no_grad():
        ptr = model.predict(X).numpy().ravel()
        pte = model.predict(torch.tensor(Xte, dtype=torch.float32)).numpy().ravel()
    return dt, ptr, pte


def run_anfis_toolbox(Xtr, ytr, Xte, m, epochs, kind):
    from anfis_toolbox import ANFISRegressor

    model = ANFISRegressor(n_mfs=m, mf_type="gaussian", init="grid", optimizer="hybrid",
                           epochs=epochs, random_state=0, verbose=False)
    t0 = time.perf_counter()
    model.fit(Xtr, ytr)
    dt = time.perf_counter() - t0
    return dt, np.asarray(model.predict(Xtr)).ravel(), np.asarray(model.predict(Xte)).ravel()


def run_xanfis(Xtr, ytr, Xte, m, epochs, kind):
    from xanfis import AnfisClassifier, AnfisRegressor

    rules = m ** Xtr.shape[1]
    common = dict(num_rules=rules, mf_class="Gaussian", vanishing_strategy="prod", epochs=epochs,
                  batch_size=len(Xtr), optim="Adam", optim_params={"lr": 0.01},
                  early_stopping=False, valid_rate=0.1, seed=0, verbose=False)
    if kind == "classification":
        model = AnfisClassifier(**common)
    else:
        model = AnfisRegressor(**common)
    t0 = time.perf_counter()
    model.fit(Xtr, ytr)
    dt = time.perf_counter() - t0
    return dt, np.asarray(model.predict(Xtr)).ravel(), np.asarray(model.predict(Xte)).ravel()


PEERS = {"torchanfis": run_torchanfis, "sanfis": run_sanfis,
         "anfis-toolbox": run_anfis_toolbox, "xanfis": run_xanfis}
NATIVE_CLASSIFIER = {"xanfis"}
#: fits of at most this many epochs (the timing spans) are repeated PEER_REPEATS times
SHORT_EPOCHS = 100


def run_one(d, peer, task, epochs):
    Xtr, ytr, Xte, yte = (d[f"{task}_{k}"] for k in ("Xtr", "ytr", "Xte", "yte"))
    m, kind = int(d[f"{task}_nmfs"]), str(d[f"{task}_kind"])
    y_fit = ytr.astype(int) if (kind == "classification" and peer in NATIVE_CLASSIFIER) else (
        ytr.astype(np.float64))
    dt, ptr, pte = PEERS[peer](Xtr, y_fit, Xte, m, epochs, kind)
    res = {"peer": peer, "task": task, "epochs": epochs, "fit_s": dt}
    if kind == "regression":
        res["train_rmse"] = float(np.sqrt(np.mean((ptr - ytr) ** 2)))
        res["test_rmse"] = float(np.sqrt(np.mean((pte - yte) ** 2)))
        res["test_ndei"] = res["test_rmse"] / float(np.std(yte))
    else:
        k = int(ytr.max())
        lab = np.clip(np.rint(pte), 0, k).astype(int)  # label-regression hack (native: no-op)
        res["test_acc"] = float(np.mean(lab == yte.astype(int)))
    return res


def main(argv):
    """harness.py DATA.npz PEER TASK:EPOCHS[,EPOCHS...] [TASK:EPOCHS ...]"""
    path, peer = argv[0], argv[1]
    if peer not in PEERS:
        print(json.dumps({"peer": peer, "error": f"unknown peer (known: {sorted(PEERS)})"}))
        return 2
    d = np.load(path)
    repeats = max(1, int(os.environ.get("PEER_REPEATS", "1")))
    for spec in argv[2:]:
        task, spans = spec.split(":")
        for epochs in spans.split(","):
            try:
                # the span fits (short) `repeats` times, their median time: one fit per span let a
                # single disturbed fit on a shared machine halve or double a peer's rate
                runs = [run_one(d, peer, task, int(epochs))
                        for _ in range(repeats if int(epochs) <= SHORT_EPOCHS else 1)]
                res = runs[-1]
                res["fit_s"] = float(np.median([r["fit_s"] for r in runs]))
                res["fits"] = len(runs)
            except Exception as exc:  # report and go on: a peer failing is a result too
                res = {"peer": peer, "task": task, "epochs": int(epochs), "error": repr(exc)}
            print(json.dumps(res), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

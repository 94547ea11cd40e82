"""Reference data sets of the ANFIS literature (used by tests and ``benchmarks/bench_anfis.py``).

* :func:`sinc_grid` -- Jang's two-input sinc, z = sin(x)/x * sin(y)/y on an 11 x 11 grid over
  [-10, 10]^2 (121 points).
* :func:`mackey_glass` / :func:`mackey_glass_pairs` -- the Mackey-Glass delay equation
  dx/dt = 0.2 x(t-tau) / (1 + x(t-tau)^10) - 0.1 x(t), tau = 17, x(0) = 1.2, x(t) = 0 for t < 0,
  integrated with ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-10, atol 1e-12, max step 0.5) by the
  method of steps (one segment per tau, the delayed term from the previous segment's dense output)
  and sampled at integer t; pairs for t = 118..1117 with inputs x(t-18), x(t-12), x(t-6), x(t) and
  target x(t+6); the first 500 pairs train, the last 500 test.
* :func:`gearbox_windows` -- the SpectraQuest gear-fault CSVs (channel a1, non-overlapping
  2048-sample windows, features rms, std, kurtosis, crest factor), when that folder is present.
"""

from __future__ import annotations

import gzip
import pathlib

import numpy as np

__all__ = ["sinc_grid", "mackey_glass", "mackey_glass_pairs", "gearbox_windows"]


def sinc_grid(n: int = 11, half_range: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """X [n*n, 2] and z [n*n] of Jang's two-input sinc (sin(0)/0 taken as 1)."""
    g = np.linspace(-half_range, half_range, n)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    X = np.column_stack([xx.ravel(), yy.ravel()])
    z = np.sinc(X[:, 0] / np.pi) * np.sinc(X[:, 1] / np.pi)
    return X, z


def mackey_glass(
    t_end: float = 1200.0, tau: float = 17.0, x0: float = 1.2
) -> tuple[np.ndarray, np.ndarray]:
    """Mackey-Glass series sampled at integer t in [0, t_end]; returns ``(t, x)``."""
    from scipy.integrate import solve_ivp

    if tau <= 0:
        raise ValueError(f"tau: got {tau!r}; expected > 0")
    segments: list = []  # dense outputs of the segments so far

    def history(s: float) -> float:
        if s < 0:
            return 0.0
        if not segments:  # s == 0 exactly, at the end of the first segment
            return x0
        k = min(int(s // tau), len(segments) - 1)
        return float(segments[k](s)[0])

    t0, state = 0.0, np.array([x0])
    while t0 < t_end:
        t1 = min(t0 + tau, t_end)

        def rhs(t, x):
            xd = history(t - tau)
            return [0.2 * xd / (1.0 + xd**10) - 0.1 * x[0]]

        sol = solve_ivp(
            rhs, (t0, t1), state, method="RK45", rtol=1e-10, atol=1e-12, max_step=0.5,
            dense_output=True,
        )
        if not sol.success:  # pragma: no cover - scipy failure
            raise RuntimeError(f"Mackey-Glass integration failed: {sol.message}")
        segments.append(sol.sol)
        state = sol.y[:, -1]
        t0 = t1
    t = np.arange(0, int(t_end) + 1, dtype=float)
    x = np.array([history(s) for s in t])
    x[0] = x0
    return t, x


def mackey_glass_pairs() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``X_train, y_train, X_test, y_test`` (500 + 500 pairs, t = 118..1117)."""
    _, x = mackey_glass(t_end=1124.0)
    t = np.arange(118, 1118)
    X = np.column_stack([x[t - 18], x[t - 12], x[t - 6], x[t]])
    y = x[t + 6]
    return X[:500], y[:500], X[500:], y[500:]


GEARBOX_DIR = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / (
    "spectraquest-gfd"
)


def gearbox_windows(
    folder: str | pathlib.Path = GEARBOX_DIR, window: int = 2048, channel: str = "a1"
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Features [n_windows, 4] (rms, std, kurtosis (Pearson, not excess), crest factor) and labels
    (0 healthy, 1 broken tooth).

    Raises ``FileNotFoundError`` when ``folder`` holds no ``h30hz*.csv.gz`` / ``b30hz*.csv.gz``.
    """
    from scipy.stats import kurtosis

    folder = pathlib.Path(folder)
    files = sorted(folder.glob("[hb]30hz*.csv.gz"))
    if not files:
        raise FileNotFoundError(f"{folder}: no SpectraQuest files h30hz*.csv.gz / b30hz*.csv.gz")
    feats, labels = [], []
    for path in files:
        with gzip.open(path, "rt") as fh:
            header = fh.readline().strip().split(",")
            if channel not in header:
                raise ValueError(f"{path}: no column {channel!r} (columns {header})")
            col = header.index(channel)
            data = np.loadtxt(fh, delimiter=",", usecols=[col])
        n_win = data.size // window
        w = data[: n_win * window].reshape(n_win, window)
        rms = np.sqrt((w * w).mean(axis=1))
        crest = np.abs(w).max(axis=1) / rms
        feats.append(np.column_stack([rms, w.std(axis=1), kurtosis(w, axis=1, fisher=False),
                                      crest]))
        labels.append(np.full(n_win, 0 if path.name.startswith("h") else 1))
    return np.vstack(feats), np.concatenate(labels), ["rms", "std", "kurtosis", "crest_factor"]

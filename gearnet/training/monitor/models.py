"""The monitor's models (``task=monitor``, :mod:`.histories`): the health indicator's columns, the
severity regressors (ANFIS, SVR, k-NN, random forest) and their choice out of fold, the population
classifier of the reference, and the two remaining-life estimators (the exponential degradation
model with a Bayesian update, and a random forest).  Every function takes arrays, the history
data (:class:`~gearnet.training.monitor.histories.HistoryData`, read by attribute) and the
``task.monitor`` settings."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gearnet.monitoring.rul import ExponentialDegradation, track_rul_draws

__all__ = ["SEVERITY_MODELS", "SEVERITY_OFFSET", "fit_severity", "choose_severity", "hi_columns", "population_alarm",
           "bayes_rul", "learned_draws"]

SEVERITY_MODELS = ("anfis", "svr", "knn", "rf")
#: the history data (:class:`~gearnet.training.monitor.histories.HistoryData`) and the
#: ``task.monitor`` settings (:class:`~gearnet.training.monitor.histories.MonitorSettings`); not
#: imported here: histories.py imports this module
HistoryData = Any
MonitorSettings = Any


def _severity_models(seed: int) -> dict:
    from sklearn.ensemble import RandomForestRegressor
    from sklearn.neighbors import KNeighborsRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVR

    return {"svr": make_pipeline(StandardScaler(), SVR(C=1.0, epsilon=0.02)),
            "knn": make_pipeline(StandardScaler(), KNeighborsRegressor(n_neighbors=5)),
            "rf": RandomForestRegressor(n_estimators=200, min_samples_leaf=2, random_state=seed, n_jobs=1)}


def _top_correlated(x: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
    """Columns of ``x`` most correlated (|Pearson r|) with ``y``; constant columns last."""
    xc, yc = x - x.mean(0), y - y.mean()
    den = np.sqrt((xc**2).sum(0) * (yc**2).sum())
    r = np.where(den > 0, np.abs(xc.T @ yc) / np.where(den > 0, den, 1.0), -1.0)
    return np.argsort(-r, kind="stable")[: min(k, x.shape[1])]


def fit_severity(x_tr: np.ndarray, y_tr: np.ndarray, x_te: np.ndarray, st: MonitorSettings, seed: int,
                 fitted: dict | None = None) -> dict:
    """Severity predictions on ``x_te`` of every model of :data:`SEVERITY_MODELS` (clipped to the
    severity's range [0, 1]), each fitted on ``(x_tr, y_tr)``; the fitted scikit-learn models go
    into ``fitted`` when given."""
    from gearnet.models.estimators import ANFISRegressor

    out = {}
    cols = _top_correlated(x_tr, y_tr, st.anfis_inputs)
    anfis = ANFISRegressor(epochs=100, random_state=seed).fit(x_tr[:, cols], y_tr)
    out["anfis"] = np.clip(anfis.predict(x_te[:, cols]).reshape(-1), 0.0, 1.0)
    for name, model in _severity_models(seed).items():
        out[name] = np.clip(model.fit(x_tr, y_tr).predict(x_te), 0.0, 1.0)
        if fitted is not None:
            fitted[name] = model
    return out


#: the exponential model's intercept on the estimated severity is -SEVERITY_OFFSET, so that an
#: estimate of 0 still has ``S - phi > 0`` (a stated choice, small against the failure level 1)
SEVERITY_OFFSET = 0.05


def hi_columns(R, d, tr_rows, healthy, k, fisher_scores) -> np.ndarray:
    """The health indicator's columns: for each fault mode of the training units, the referenced
    features that best separate their healthy inspections from that mode's faulty ones (Fisher
    score), ``ceil(k / modes)`` per mode, their union (a pooled ranking would serve only the mode
    whose change is largest)."""
    modes = sorted({m for u, m in d.modes.items() if m is not None and u in set(d.unit[tr_rows].tolist())})
    per = -(-k // max(len(modes), 1))
    h = tr_rows[healthy[tr_rows]]
    cols: list[int] = []
    for mode in modes:
        units = [u for u, m in d.modes.items() if m == mode]
        f = tr_rows[~healthy[tr_rows] & np.isin(d.unit[tr_rows], units)]
        rows = np.concatenate([h, f])
        y = np.concatenate([np.zeros(h.size, int), np.ones(f.size, int)])
        order = np.argsort(-np.nan_to_num(fisher_scores(R[rows], y), nan=-1.0), kind="stable")
        cols += [int(c) for c in order if int(c) not in cols][:per]
    return np.array(sorted(cols[:k]) if cols else range(min(k, R.shape[1])))


def choose_severity(x: np.ndarray, d: HistoryData, tr_rows: np.ndarray, st: MonitorSettings,
                     seed: int) -> tuple[str, dict]:
    """``(model name, out-of-fold predictions per model on tr_rows)``: 3 folds by training unit;
    the name is ``st.severity_model`` unless it is ``auto`` (then the best out-of-fold R^2)."""
    from sklearn.metrics import r2_score
    from sklearn.model_selection import GroupKFold

    y = d.true_severity[tr_rows]
    oof = {m: np.empty(tr_rows.size) for m in SEVERITY_MODELS}
    for fit_i, val_i in GroupKFold(n_splits=3).split(tr_rows, y, d.unit[tr_rows]):
        pred = fit_severity(x[tr_rows[fit_i]], y[fit_i], x[tr_rows[val_i]], st, seed)
        for m in SEVERITY_MODELS:
            oof[m][val_i] = pred[m]
    if st.severity_model != "auto":
        return st.severity_model, oof
    return max(SEVERITY_MODELS, key=lambda m: r2_score(y, oof[m])), oof


def population_alarm(x_tr, y_tr, x_te: Sequence[np.ndarray], st: MonitorSettings, seed: int) -> list[np.ndarray]:
    """Today's population classifier: healthy (0) vs faulty (1) on the plain features (its Fisher
    top ``anfis_inputs`` for ANFIS), fitted once on the training units; per array of ``x_te``,
    True where it says faulty."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    from gearnet.features.fisher import fisher_scores

    if st.population_model == "anfis":
        from gearnet.models.estimators import ANFISClassifier

        cols = np.argsort(-np.nan_to_num(fisher_scores(x_tr, y_tr)), kind="stable")[: st.anfis_inputs]
        model = ANFISClassifier(epochs=100, random_state=seed).fit(x_tr[:, cols], y_tr)
        return [model.predict(x[:, cols]).astype(bool) for x in x_te]
    models = {"rf": RandomForestClassifier(n_estimators=200, random_state=seed, n_jobs=1),
              "svm": make_pipeline(StandardScaler(), SVC()),
              "knn": make_pipeline(StandardScaler(), KNeighborsClassifier(5))}
    model = models[st.population_model].fit(x_tr, y_tr)
    return [model.predict(x).astype(bool) for x in x_te]


def _learned_rul(x_tr, y_tr, x_te, seed: int) -> np.ndarray:
    """Random-forest RUL draws ``[n_te, trees]`` (each tree's prediction)."""
    from sklearn.ensemble import RandomForestRegressor

    rf = RandomForestRegressor(n_estimators=200, min_samples_leaf=2, random_state=seed, n_jobs=1).fit(x_tr, y_tr)
    return np.stack([t.predict(x_te) for t in rf.estimators_], axis=1)


def bayes_rul(d, hi, train_rows, test_rows, det_train, det_test, st, seed, phi, level=None):
    """Exponential-degradation RUL draws per test prediction row (module docstring, (a)) on the
    indicator ``hi`` (the estimated severity), to ``level`` (None: its median at the training
    units' failures)."""
    hist, fails = [], []
    for u, j in det_train.items():
        i = train_rows[(d.unit[train_rows] == u) & (np.arange(train_rows.size) >= np.flatnonzero(train_rows == j)[0])]
        keep = hi[i] > phi
        if keep.sum() >= 3:
            hist.append((d.time_h[i][keep] - d.time_h[j], hi[i][keep]))
        last = i[d.true_severity[i] == 1.0]
        if last.size:
            fails.append(float(hi[last[0]]))
    if len(hist) < 2 or not fails:
        return None, None
    prior = ExponentialDegradation.fit_prior(hist, phi=phi)
    level = float(np.median(fails)) if level is None else float(level)
    rng = np.random.default_rng(seed)
    draws = {}
    for u, j in det_test.items():
        i = test_rows[(d.unit[test_rows] == u) & (d.time_h[test_rows] >= d.time_h[j])
                      & (d.rul_h[test_rows] > 0)]
        # from the alarm on, capped at the longest post-alarm life among the training units
        for row, dr in zip(i, track_rul_draws(prior, d.time_h[i] - d.time_h[j], hi[i], level, n_draws=st.rul_draws,
                                              rng=rng), strict=True):
            draws[int(row)] = dr
    state = {"phi": float(prior.phi), "mean": prior.posterior_mean.tolist(), "cov": prior.posterior_cov.tolist(),
             "noise_var": float(prior.noise_var), "max_life_h": prior.max_life_h, "level": level}
    return draws, state


def learned_draws(d, x, tr_rows, te_rows, det_tr, det_te, seed):
    """Learned RUL draws per test prediction row: a forest on ``x`` and the time since the first
    detection, fitted on the training units' rows from their first detection to failure."""
    def rows_after(rows, dets):
        sel, since = [], []
        for u, j in dets.items():
            i = rows[(d.unit[rows] == u) & (d.time_h[rows] >= d.time_h[j]) & (d.rul_h[rows] > 0)]
            sel.append(i)
            since.append(d.time_h[i] - d.time_h[j])
        if not sel:
            return np.empty(0, int), np.empty(0)
        return np.concatenate(sel), np.concatenate(since)

    i_tr, s_tr = rows_after(tr_rows, det_tr)
    i_te, s_te = rows_after(te_rows, det_te)
    if i_tr.size < 10:
        return None
    if i_te.size == 0:
        return {}
    draws = _learned_rul(np.column_stack([x[i_tr], s_tr]), d.rul_h[i_tr], np.column_stack([x[i_te], s_te]), seed)
    return {int(r): np.maximum(draws[k], 0.0) for k, r in enumerate(i_te)}

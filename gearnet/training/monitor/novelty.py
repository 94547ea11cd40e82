"""``task=novelty``: a one-class model of any store's healthy windows, an alarm threshold at a
false-alarm rate, tested on healthy and faulty windows never seen.

The data are prepared as for the classifiers (:func:`gearnet.training.data.prepare_data`: the
store, the features of ``features.set`` per window and channel, the split of ``data.protocol``),
with the healthy-vs-faulty label view (``task.healthy_class``) and **every** candidate feature
(``all_features``: no class ranking chooses, since the model must learn from healthy rows alone).
Then, on the training split's healthy rows only (never a faulty row):

1. the threshold's scores: the healthy training groups (runs, recordings, units: whole groups)
   are cut into ``round(1 / novelty.threshold_fraction)`` folds; each fold's windows are scored
   by a model standardised and fitted on the other folds, so every healthy training window gets
   one score from a model that never saw its group (a group-held-out score: conditions of the
   group, e.g. its speed, unseen by that model);
2. the threshold at ``novelty.false_alarm_rate`` from those scores
   (:func:`gearnet.monitoring.oneclass.threshold_at_rate`: the split-conformal quantile) where
   there are enough of them (``ceil((1 - rate) / rate)``, 99 at 0.01), else
   :func:`gearnet.monitoring.oneclass.threshold_wilson_hilferty` with a warning;
3. the final model: the features standardised on every healthy training row, the Hotelling T^2
   (:class:`gearnet.monitoring.oneclass.HotellingT2`, ``novelty.shrinkage``) fitted on them.

The test split's windows (healthy and faulty) are flagged where ``T^2 > threshold``.
:func:`run_novelty` writes the run folder (``metrics.json``, ``split.json``,
``store_config.yaml``, ``novelty_scores.png``, ``checkpoints/best.ckpt``), each atomically.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gearnet.monitoring.oneclass import (
    SHRINKAGE,
    HotellingT2,
    min_scores_for_rate,
    threshold_at_rate,
    threshold_wilson_hilferty,
)
from gearnet.training.prepare import PrepareSettings
from gearnet.utils.inputs import shown

__all__ = ["NOVELTY_MODELS", "NOVELTY_CLASSES", "NoveltySettings", "OneClassFit", "fit_oneclass",
           "group_held_out_scores", "run_novelty"]

#: one-class models of ``task.novelty.model``
NOVELTY_MODELS = ("hotelling",)
#: what a novelty checkpoint predicts per window
NOVELTY_CLASSES = ["healthy", "anomalous"]


def _fail(key: str, value: Any, expected: str) -> ValueError:
    return ValueError(f"task.novelty.{key}={shown(value)}: expected {expected}")


@dataclass(frozen=True)
class NoveltySettings:
    """The ``novelty`` group of ``configs/task/novelty.yaml``.

    Parameters
    ----------
    false_alarm_rate : float
        Target share of healthy windows flagged, in (0, 1).
    model : str
        The one-class model (``hotelling``).
    shrinkage : str
        Its covariance: ``ledoit_wolf`` or ``none``.
    threshold_fraction : float
        Share of the healthy training groups each threshold fold holds out, in (0, 0.5].
    """

    false_alarm_rate: float = 0.01
    model: str = "hotelling"
    shrinkage: str = "ledoit_wolf"
    threshold_fraction: float = 0.3

    @classmethod
    def from_mapping(cls, group: Mapping[str, Any] | None) -> NoveltySettings:
        """Validate the plain ``task.novelty`` group (missing keys take the defaults).

        Raises
        ------
        ValueError
            A value of the wrong type or out of range, naming ``task.novelty.<key>``.
        """
        g = dict(group or {})
        unknown = sorted(set(g) - {"false_alarm_rate", "model", "shrinkage", "threshold_fraction"})
        if unknown:
            raise ValueError(f"task.novelty: unknown key(s) {unknown}; expected false_alarm_rate, model, shrinkage, "
                             "threshold_fraction")
        out = cls(**g)
        rate, frac = out.false_alarm_rate, out.threshold_fraction
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0.0 < float(rate) < 1.0:
            raise _fail("false_alarm_rate", rate, "a false-alarm rate in (0, 1), e.g. 0.01")
        if out.model not in NOVELTY_MODELS:
            raise _fail("model", out.model, f"one of {list(NOVELTY_MODELS)}")
        if out.shrinkage not in SHRINKAGE:
            raise _fail("shrinkage", out.shrinkage, f"one of {list(SHRINKAGE)}")
        if isinstance(frac, bool) or not isinstance(frac, (int, float)) or not 0.0 < float(frac) <= 0.5:
            raise _fail("threshold_fraction", frac, "a share of the healthy training groups in (0, 0.5]")
        return replace(out, false_alarm_rate=float(rate), threshold_fraction=float(frac))


@dataclass(frozen=True)
class OneClassFit:
    """A standardisation (mean, standard deviation of the healthy rows) and the model on it."""

    center: np.ndarray
    scale: np.ndarray
    model: HotellingT2

    def score(self, raw: np.ndarray) -> np.ndarray:
        """T^2 of raw feature rows ``[m, p]``."""
        return self.model.score((np.asarray(raw, dtype=np.float64) - self.center) / self.scale)


def fit_oneclass(raw_healthy: np.ndarray, shrinkage: str) -> OneClassFit:
    """Standardise on the healthy rows (a zero spread is left at 1) and fit the T^2 on them."""
    raw = np.asarray(raw_healthy, dtype=np.float64)
    center, spread = raw.mean(axis=0), raw.std(axis=0)
    scale = np.where(spread > 0, spread, 1.0)
    return OneClassFit(center, scale, HotellingT2(shrinkage).fit((raw - center) / scale))


def group_held_out_scores(raw_healthy: np.ndarray, groups: np.ndarray, fraction: float, shrinkage: str,
                          seed: int) -> tuple[np.ndarray, int]:
    """Every healthy row's score from a model fitted without its group: the groups shuffled with
    ``seed`` and dealt into ``round(1 / fraction)`` folds (at most one per group).

    Returns
    -------
    (ndarray, int)
        The ``[n]`` scores and the number of folds.

    Raises
    ------
    ValueError
        Fewer than 2 healthy groups.
    """
    uniq = np.unique(groups)
    if uniq.size < 2:
        raise ValueError(f"task=novelty: the training split holds {uniq.size} healthy group(s) (run/recording/unit); "
                         "the threshold needs at least 2, one to fit and one held out")
    n_folds = int(min(uniq.size, max(2, round(1.0 / fraction))))
    order = np.random.default_rng(seed).permutation(uniq)
    fold_of = {g: i % n_folds for i, g in enumerate(order.tolist())}
    fold = np.array([fold_of[g] for g in groups.tolist()])
    scores = np.empty(len(groups))
    for f in range(n_folds):
        held = fold == f
        scores[held] = fit_oneclass(raw_healthy[~held], shrinkage).score(raw_healthy[held])
    return scores, n_folds


def _threshold(scores: np.ndarray, rate: float) -> tuple[float, str, str | None]:
    need = min_scores_for_rate(rate)
    if scores.size >= need:
        return threshold_at_rate(scores, rate), "empirical", None
    warning = (f"[gearnet] warning: task=novelty: {scores.size} group-held-out healthy scores, fewer than the {need} "
               f"the empirical quantile needs at false_alarm_rate={rate:g}: the threshold is the Wilson-Hilferty "
               "prediction limit (cube roots of the scores taken as normal), a parametric assumption")
    return threshold_wilson_hilferty(scores, rate), "wilson_hilferty", warning


def _plot(scores: np.ndarray, store_classes: np.ndarray, names: list[str], threshold: float, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 0.6 + 0.5 * len(names)))
    rng = np.random.default_rng(0)
    floor = max(float(np.min(scores[scores > 0])) if (scores > 0).any() else 1e-12, 1e-12)
    for i in range(len(names)):
        s = np.maximum(scores[store_classes == i], floor)
        ax.scatter(s, i + rng.uniform(-0.2, 0.2, s.size), s=10, alpha=0.7)
    ax.axvline(threshold, color="k", ls="--", label=f"threshold {threshold:.3g}")
    ax.set_xscale("log")
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("Hotelling T² (test windows)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def run_novelty(prepare: PrepareSettings, novelty: NoveltySettings, output_dir: str | pathlib.Path,
                num_threads: int | None = None) -> dict:
    """Run ``task=novelty`` and write its run folder; returns the metrics of ``metrics.json``.

    Parameters
    ----------
    prepare : PrepareSettings
        The data side (``task.name`` is ``novelty``; ``task.healthy_class`` names the healthy
        class of the store).
    novelty : NoveltySettings
        The one-class settings.
    output_dir : str or pathlib.Path
        The run folder.
    num_threads : int, optional
        torch threads for the features.

    Returns
    -------
    dict
        ``metrics.json``: ``novelty`` (rates, threshold, counts) and ``test`` (accuracy, balanced
        accuracy, confusion matrix; rows and columns ``healthy``, ``anomalous``).

    Raises
    ------
    ValueError
        A store without the healthy class or without faulty windows in the test split, too few
        healthy groups, naming the key.
    """
    import torch
    from sklearn.metrics import accuracy_score, balanced_accuracy_score, confusion_matrix

    from gearnet.features.standardize import FeatureScaler, training_feature_stats
    from gearnet.store import SignalStore
    from gearnet.training.console import emit
    from gearnet.training.data import prepare_data
    from gearnet.utils.atomic import atomic_path, save_figure, write_text

    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    if num_threads:
        torch.set_num_threads(int(num_threads))
    rate = novelty.false_alarm_rate
    task = prepare.task
    if task.healthy_class is None:
        raise ValueError("task.healthy_class=None: task=novelty needs the name of the store's healthy class")
    detection = replace(prepare, task=replace(task, name="detection"))
    data = prepare_data(detection, all_features=True)
    # the features before the split's z-scoring (prepare_data scales them with `standard`)
    sc = data.metadata["scaling"]
    center, spread = np.asarray(sc["center"], dtype=np.float64), np.asarray(sc["scale"], dtype=np.float64)
    raw_train, raw_test = data.X_train * spread + center, data.X_test * spread + center
    healthy = data.y_train == 0
    raw_h, groups_h = raw_train[healthy], np.asarray(data.groups_train)[healthy]
    held_scores, n_folds = group_held_out_scores(raw_h, groups_h, novelty.threshold_fraction, novelty.shrinkage,
                                                 data.seed)
    threshold, rule, warning = _threshold(held_scores, rate)
    # the final model: z-scored on every healthy training row (the checkpoint's scaling), T^2 on them
    scaler = FeatureScaler("standard").fit(raw_h, list(data.selected_names))
    model = HotellingT2(novelty.shrinkage).fit(scaler.transform(raw_h))
    scores = model.score(scaler.transform(raw_test))
    flagged = scores > threshold
    store = SignalStore(data.store_path)
    store_classes = np.asarray(store.labels, dtype=np.int64)[data.split.test]
    names = list(store.class_names)
    y = data.y_test
    if not (y == 0).any() or not (y == 1).any():
        raise ValueError(f"task=novelty: the test split holds {int((y == 0).sum())} healthy and "
                         f"{int((y == 1).sum())} faulty windows; both are needed "
                         f"(data.protocol={prepare.data.protocol})")
    far, dr = float(flagged[y == 0].mean()), float(flagged[y == 1].mean())
    by_class = {names[c]: float(flagged[store_classes == c].mean()) for c in np.unique(store_classes).tolist()}
    cm = confusion_matrix(y, flagged.astype(np.int64), labels=[0, 1])
    how = ("k-th smallest, k = ceil((1 - rate)(m + 1))" if rule == "empirical"
           else "cube roots normal, t prediction limit")
    threshold_rule = (f"{rule}: {how} of m = {held_scores.size} group-held-out healthy training scores "
                      f"({n_folds} folds of the {np.unique(groups_h).size} healthy groups), alarm: T^2 > threshold")
    metrics: dict[str, Any] = {
        "task": "novelty",
        "model": novelty.model,
        "data": prepare.data.group.get("name", prepare.data.group.get("kind")),
        "protocol": data.split.protocol,
        "store": str(data.store_path),
        "class_names": NOVELTY_CLASSES,
        "store_class_names": names,
        "channels": data.channels,
        "segment_samples": data.segment_samples,
        "fs_hz": data.fs_hz,
        "feature_set": data.metadata.get("feature_set", "paper"),
        "features": list(data.selected_names),
        "speed_source": data.metadata.get("speed_source"),
        "conditions": data.split_record.get("conditions"),
        "n_train_healthy": int(healthy.sum()),
        "n_train_faulty_unused": int((~healthy).sum()),
        "n_test": int(y.size),
        "n_dropped_invalid": int(data.n_dropped),
        "novelty": {
            "false_alarm_rate": far,
            "detection_rate": dr,
            "detection_rate_by_class": by_class,
            "balanced_accuracy": 0.5 * (1.0 - far + dr),
            "threshold": float(threshold),
            "threshold_rule": threshold_rule,
            "n_fit": int(raw_h.shape[0]),
            "n_threshold": int(held_scores.size),
            "n_threshold_folds": n_folds,
            "target_false_alarm_rate": rate,
            "shrinkage": novelty.shrinkage,
            "shrinkage_coefficient": model.shrinkage_coefficient_,
            "n_features": int(raw_h.shape[1]),
            "test_healthy_windows": int((y == 0).sum()),
            "test_faulty_windows": int((y == 1).sum()),
        },
        "test": {
            "accuracy": float(accuracy_score(y, flagged.astype(np.int64))),
            "balanced_accuracy": float(balanced_accuracy_score(y, flagged.astype(np.int64))),
            "confusion_matrix": cm.tolist(),
        },
        "seed": prepare.seed,
        "best_checkpoint": "checkpoints/best.ckpt",
    }
    if not math.isfinite(threshold):
        raise ValueError(f"task=novelty: the threshold is not finite ({threshold}); check the healthy features")

    # the checkpoint: the feature path of prepare_data, z-scored on the healthy training rows
    meta = dict(data.metadata)
    meta.update(task="novelty", class_names=NOVELTY_CLASSES, feature_mean=scaler.center_.tolist(),
                feature_scale=scaler.scale_.tolist(), scaling=scaler.state_dict(),
                feature_stats=training_feature_stats(scaler.transform(raw_h)),
                output_mode="classification", class_codes=None)
    payload = {**meta, "oneclass": model.to_dict(), "threshold": float(threshold), "threshold_rule": threshold_rule,
               "target_false_alarm_rate": rate}
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "checkpoints" / "best.ckpt", overwrite=True, what="checkpoint") as tmp:
        torch.save({"gearnet": payload, "gearnet_format": 1}, tmp)
    if data.store_config_yaml:
        write_text(out / "store_config.yaml", data.store_config_yaml)
    write_text(out / "split.json", json.dumps(data.split_record))
    title = (f"novelty · {metrics['data']} · {data.split.protocol} · false alarms {far:.3f}, "
             f"detection {dr:.3f} (target {rate:g})")
    import matplotlib.pyplot as plt

    save_figure(_plot(scores, store_classes, names, threshold, title), out / "novelty_scores.png")
    plt.close("all")
    write_text(out / "metrics.json", json.dumps(metrics, indent=2))
    if warning:
        emit(warning, err=True)
    emit([f"[gearnet] novelty/{novelty.model} ({novelty.shrinkage}), {raw_h.shape[1]} features "
          f"({metrics['feature_set']}) -> {out}: {y.size} test windows",
          f"          balanced accuracy {metrics['novelty']['balanced_accuracy']:.4f} | false-alarm rate {far:.4f} "
          f"({int(flagged[y == 0].sum())}/{int((y == 0).sum())}, target {rate:g}) | detection rate {dr:.4f} "
          f"({int(flagged[y == 1].sum())}/{int((y == 1).sum())})",
          f"          threshold {threshold:.4g} ({rule}, m = {held_scores.size}); fitted on {raw_h.shape[0]} healthy "
          "training windows",
          "          detection per class: " + ", ".join(f"{k} {v:.3f}" for k, v in by_class.items())])
    return metrics

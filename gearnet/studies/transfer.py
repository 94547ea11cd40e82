"""Sim-to-real evaluation: detectors trained on a simulated store only, tested on real recordings.

``gearnet transfer`` (:mod:`gearnet.commands.transfer`) runs :func:`run_transfer`:

1. **Test set**: every recording of a folder laid out as the SpectraQuest set (``h30hzL`` healthy,
   ``b30hzL`` broken, ``L`` the load in %), cut into non-overlapping windows of the simulated
   store's segment length, each window's mean removed; its shaft speed per recording from the
   recording itself (:func:`gearnet.physics.twin.calibration.estimate_speed`, the rate being the simulated
   store's, i.e. the calibrated twin's).  Nothing of the recording is used for training.
2. **Twin-trained**: per channel (the simulated store's channel of the same name) and model, the
   project's own chain on the simulated store only: the features of ``feature_set`` -> the Fisher
   top ``k`` -> scaling (``scaling``) -> the model (``anfis``, ``svm``, ``knn``, ``rf`` as
   configured in ``configs/model``, untuned: :class:`TransferModel`, which the command builds from
   its composition of ``model=NAME``), then tested on every load of the recording.
3. **Real-trained** (the ceiling): the same chain trained on the recording's other loads
   (leave one load out) and tested on that load.

Per load, model and channel: accuracy, balanced accuracy, the confusion matrix and the
majority rate of the test windows (the share of their largest class: what a detector that calls
every window one class scores in accuracy; its balanced accuracy is 0.5).  Outputs in ``out``:
``metrics.json`` (everything), ``transfer.md`` (balanced accuracy per load and its mean, twin-
against real-trained, every model), ``transfer.csv`` and ``directions.md`` (how every feature
moves from healthy to broken on the twin and on the recording, Cohen's d).

On this recording part of the healthy/broken difference is the session or the mounting, not the
tooth: the healthy a1 carries 2-2.4x the power of the broken at every load, a2 the other way
round (docs/twin.md); the tables say so.
"""

from __future__ import annotations

import json
import logging
import pathlib
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .baseline import BASELINES, healthy_reference, refer_to

__all__ = ["FILE_PATTERN", "LABELS", "MODELS", "SESSION_NOTE", "WindowSet", "TransferModel", "check_models",
           "load_recordings", "SPEED_TOLERANCE", "check_speeds", "features_of", "make_model", "fit_predict",
           "scores", "run_transfer", "format_directions", "format_tables"]

log = logging.getLogger("gearnet.transfer")

FILE_PATTERN = re.compile(r"^(?P<label>[hb])(?P<speed>\d+(?:\.\d+)?)hz(?P<load>\d+(?:\.\d+)?)\.csv(?:\.gz)?$")
LABELS = {"h": "healthy", "b": "broken"}
MODELS = ("anfis", "knn", "rf", "svm")
SESSION_NOTE = ("On this recording part of the healthy/broken difference is the recording session "
                "or the mounting, not the tooth: healthy a1 carries 2-2.4x the power of broken at "
                "every load, a2 the other way round.")


@dataclass
class WindowSet:
    """Windows ``x [n, C, W]``, labels (class names), loads (%), the recording of each window
    (index into ``files``) and its shaft speed (Hz) at rate ``fs_hz``."""

    x: np.ndarray
    labels: np.ndarray
    loads: np.ndarray
    file_idx: np.ndarray
    shaft_hz: np.ndarray
    files: list[str]
    channels: list[str]
    fs_hz: float
    named_hz: list[float] = field(default_factory=list)  #: each file's speed as its name gives it (Hz)


def load_recordings(root: str | pathlib.Path, window: int, fs_hz: float, teeth: int,
                    channels: Sequence[str] | None = None) -> WindowSet:
    """The windows of every SpectraQuest-named recording in ``root`` (module docstring)."""
    from gearnet.io.readers import read_recording, select_channels
    from gearnet.physics.twin.calibration import estimate_speed

    root = pathlib.Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"--real {root}: not a folder")
    files = sorted(p for p in root.iterdir() if FILE_PATTERN.match(p.name))
    if not files:
        raise FileNotFoundError(f"--real {root}: no recordings named like h30hz0.csv.gz / b30hz90.csv.gz")
    xs, labels, loads, fidx, shaft, named = [], [], [], [], [], []
    names = None
    for i, f in enumerate(files):
        m = FILE_PATTERN.match(f.name)
        sig, chans = select_channels(read_recording(f), list(channels) if channels else None, f)
        names = list(chans) if names is None else names
        x = np.asarray(sig, dtype=float).T
        try:
            period = estimate_speed(x, mesh_order=teeth).period_samples
        except ValueError as exc:  # the estimate knows no file: name it
            raise ValueError(f"--real {root}: {f.name}: {exc}") from None
        n = x.shape[1] // window
        w = x[:, : n * window].reshape(x.shape[0], n, window).transpose(1, 0, 2)
        xs.append(w - w.mean(axis=-1, keepdims=True))
        labels += [LABELS[m["label"]]] * n
        loads += [float(m["load"])] * n
        fidx += [i] * n
        shaft += [fs_hz / period] * n
        named.append(float(m["speed"]))
    return WindowSet(np.concatenate(xs), np.array(labels), np.array(loads), np.array(fidx),
                     np.array(shaft), [f.name for f in files], names, float(fs_hz), named)


#: a recording's shaft speed within this share of the twin's (and of its file name's) fits the twin
SPEED_TOLERANCE = 0.05


def check_speeds(real: WindowSet, twin_hz: float, root, tolerance: float = SPEED_TOLERANCE) -> None:
    """Refuse recordings whose shaft does not turn as the twin's does.

    The recordings store no rate: they are read at the twin's (``real.fs_hz``).  A shaft speed
    estimated at that rate that differs from the file name's speed says the file's rate is
    another; a name's speed that differs from the twin's says the twin was made for another
    speed.  Either way every accuracy would compare other orders (shaft, mesh) than the twin's.

    Parameters
    ----------
    real : WindowSet
        The recordings, with :attr:`WindowSet.named_hz`.
    twin_hz : float
        The twin's median shaft speed [Hz] (its store's ``speed_rpm`` / 60).
    root : path-like
        The folder, for the message.
    tolerance : float
        The relative difference accepted.

    Raises
    ------
    ValueError
        One line naming the first file that does not fit, both speeds and the rate they imply.
    """
    for i, f in enumerate(real.files):
        est = float(real.shaft_hz[real.file_idx == i][0])
        name_hz = real.named_hz[i]
        if abs(est / name_hz - 1.0) > tolerance:
            raise ValueError(
                f"--real {root}: {f}: its shaft turns at {est:.4g} Hz when read at the twin's rate "
                f"{real.fs_hz:g} Hz, but its name says {name_hz:g} Hz: the file's rate is "
                f"{real.fs_hz * name_hz / est:.6g} Hz, not the twin's (simulate the twin at the recordings' rate), "
                f"unless its spectrum holds no mesh harmonics and shaft lines to estimate the speed from")
        if abs(name_hz / twin_hz - 1.0) > tolerance:
            raise ValueError(
                f"--real {root}: {f} runs at {name_hz:g} Hz but the twin (--sim) at {twin_hz:.4g} Hz "
                f"(more than {100 * tolerance:g} % apart): calibrate and simulate a twin at the recordings' speed")


def features_of(x: np.ndarray, feature_set: str, fs_hz: float, shaft_hz: np.ndarray,
                gear) -> np.ndarray:
    """``[n, C, F]`` features of windows ``x [n, C, W]`` (batched, float64)."""
    import torch

    from gearnet.features.feature_sets import compute_feature_set

    out = []
    for i in range(0, x.shape[0], 256):
        f = compute_feature_set(torch.as_tensor(x[i:i + 256]), feature_set, None, gear, fs_hz=fs_hz,
                                shaft_hz=shaft_hz[i:i + 256])
        out.append(np.asarray(f, dtype=np.float64))
    return np.concatenate(out)


@dataclass(frozen=True)
class TransferModel:
    """One model of the evaluation, untuned, as its ``configs/model`` option sets it.

    Parameters
    ----------
    name : str
        The model option (one of :data:`MODELS`).
    kind : str
        ``anfis`` (its scikit-learn form, :class:`gearnet.models.ANFISClassifier`) or ``sklearn``.
    params : dict
        ``anfis``: the classifier's arguments (but the seed); ``sklearn``: the estimator's
        ``_target_`` mapping.
    """

    name: str
    kind: str
    params: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> TransferModel:
        """The model of a plain composed ``train`` config (its ``model`` and ``trainer`` groups).

        Parameters
        ----------
        cfg : mapping
            ``{"model": plain(cfg.model), "trainer": plain(cfg.trainer)}`` of a composition of
            ``model=NAME`` (what ``gearnet transfer`` passes), or any mapping with a ``model``
            group (and ``trainer.max_epochs`` for ANFIS, default 200).

        Returns
        -------
        TransferModel

        Raises
        ------
        ValueError
            A model of another kind, or a setting of the wrong type, naming the key.
        """
        m = dict(cfg.get("model") or {})
        name, kind = str(m.get("name")), m.get("kind")
        if kind == "sklearn":
            est = m.get("estimator")
            if not (isinstance(est, Mapping) and "_target_" in est):
                raise ValueError(f"model.estimator={est!r}: expected a mapping with a _target_")
            return cls(name=name, kind="sklearn", params=dict(est))
        if kind != "anfis":
            raise ValueError(f"model.kind {kind!r}: the sim-to-real evaluation runs anfis and sklearn models")
        epochs = (cfg.get("trainer") or {}).get("max_epochs", 200)
        try:
            params = dict(n_mfs=int(m["n_mfs"]), rules=str(m["rules"]), n_rules=m.get("n_rules"),
                          epochs=int(epochs), learning=str(m["learning"]), step_rule=str(m["step_rule"]),
                          step_size=float(m["initial_step"]), lr=float(m["lr"]),
                          ridge=None if m.get("ridge") is None else float(m["ridge"]),
                          batch_size=int(m["batch_size"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"model={name}: an ANFIS setting is missing or not a number ({exc})") from None
        return cls(name=name, kind="anfis", params=params)


def check_models(names: Sequence[str]) -> list[str]:
    """The model names of ``--models``, checked against :data:`MODELS`.

    Parameters
    ----------
    names : sequence of str
        Model options.

    Returns
    -------
    list of str

    Raises
    ------
    ValueError
        A name that is not one of :data:`MODELS`.
    """
    for m in names:
        if m not in MODELS:
            raise ValueError(f"--models: {m!r} is not one of {', '.join(MODELS)}")
    return list(names)


def make_model(model: TransferModel, seed: int):
    """An untuned model as its ``configs/model`` option sets it (ANFIS: its scikit-learn form).

    Parameters
    ----------
    model : TransferModel
        The model's settings.
    seed : int
        Its seed (``random_state`` where it takes one).

    Returns
    -------
    sklearn estimator
        Unfitted.

    Raises
    ------
    ValueError
        An estimator that cannot be built.
    """
    if model.kind == "anfis":
        from gearnet.models import ANFISClassifier

        return ANFISClassifier(**model.params, standardize=False, random_state=int(seed))
    from gearnet.utils.targets import build_from_target

    est = build_from_target(model.params, f"model={model.name}: estimator")
    if "random_state" in est.get_params():
        est.set_params(random_state=int(seed))
    return est


def fit_predict(F_train: np.ndarray, y_train: np.ndarray, F_test: np.ndarray, names: Sequence[str],
                channel: str, k: int, scaling: str, model: TransferModel, seed: int) -> tuple[np.ndarray, list[str]]:
    """Fisher top ``k`` of one channel's features on the training rows -> scaling -> model.

    Parameters
    ----------
    F_train : numpy.ndarray
        Training features of one channel [n_train, F].
    y_train : numpy.ndarray
        Training labels [n_train].
    F_test : numpy.ndarray
        Test features [n_test, F].
    names : sequence of str
        The feature names [F].
    channel : str
        The channel's name.
    k : int
        Features selected (at most ``F``).
    scaling : str
        ``standard``, ``robust``, ``quantile`` or ``log``.
    model : TransferModel
        The model.
    seed : int
        Its seed.

    Returns
    -------
    numpy.ndarray
        Test predictions [n_test].
    list of str
        The selected features.
    """
    from gearnet.features import rank_features, select_features
    from gearnet.features.standardize import FeatureScaler

    ranking = rank_features(F_train[:, None, :], y_train, names=list(names), channels=[channel])
    sel = select_features(ranking, k=min(int(k), len(names)))
    scaler = FeatureScaler(scaling).fit(sel.apply(F_train[:, None, :]), sel.labels)
    est = make_model(model, seed)
    est.fit(scaler.transform(sel.apply(F_train[:, None, :])), y_train)
    return np.asarray(est.predict(scaler.transform(sel.apply(F_test[:, None, :])))), list(sel.labels)


def scores(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int) -> dict:
    """Accuracy, balanced accuracy, majority rate and confusion matrix of one test set.

    Parameters
    ----------
    y_true, y_pred : numpy.ndarray
        True and predicted labels [n].
    n_classes : int
        Classes (the confusion matrix's size).

    Returns
    -------
    dict
        ``accuracy``, ``balanced_accuracy``, ``majority_rate`` (the share of the largest class)
        [-], ``confusion_matrix`` and ``n``.
    """
    from sklearn.metrics import accuracy_score, balanced_accuracy_score, confusion_matrix

    return {"accuracy": float(accuracy_score(y_true, y_pred)),
            "balanced_accuracy": float(balanced_accuracy_score(y_true, y_pred)),
            "majority_rate": float(np.bincount(y_true, minlength=n_classes).max() / y_true.size),
            "confusion_matrix": confusion_matrix(y_true, y_pred, labels=list(range(n_classes))).tolist(),
            "n": int(y_true.size)}


def run_transfer(sim_store: str | pathlib.Path, real_root: str | pathlib.Path, out: str | pathlib.Path, *,
                 models: Sequence[TransferModel], feature_set: str = "paper", k: int = 3,
                 scaling: str = "quantile", channels: Sequence[str] | None = None,
                 teeth: int | None = None, seed: int = 42, real_trained: bool = True,
                 baseline: str = "none", baseline_fraction: float = 0.25) -> dict:
    """The whole evaluation (module docstring); writes ``out`` and returns the metrics.

    Parameters
    ----------
    sim_store : str or pathlib.Path
        The simulated store to train on (classes healthy and broken).
    real_root : str or pathlib.Path
        The folder of the recordings (SpectraQuest names).
    out : str or pathlib.Path
        The output folder.
    models : sequence of TransferModel
        The models (:meth:`TransferModel.from_mapping` of each ``model=NAME`` composition).
    feature_set : str
        ``paper``, ``gear`` or ``all``.
    k : int
        Fisher top ``k`` per channel (at most the features there are: the ``k`` used is recorded).
    scaling : str
        ``standard``, ``robust``, ``quantile`` or ``log``.
    channels : sequence of str or None
        Channels used (None: all in both).
    teeth : int or None
        Teeth of the monitored gear (None: the store's pinion, else 19).
    seed : int
        The models' seed.
    real_trained : bool
        Also train on the recording's other loads (the ceiling).
    baseline : str
        ``none``, or ``healthy``: every feature referred to its side's healthy baseline
        (:mod:`gearnet.studies.baseline`; the recording's per load, its first
        ``baseline_fraction`` of each healthy recording's windows, which no test then scores).
    baseline_fraction : float
        The share of each healthy recording's windows that form its load's baseline.

    Returns
    -------
    dict
        What ``metrics.json`` holds.

    Raises
    ------
    ValueError
        A model not in :data:`MODELS`, a store that is not a simulated healthy/broken one, no
        channel in both, recordings of one class only.
    FileNotFoundError
        No recordings in ``real_root``.
    """
    from gearnet.features.feature_sets import check_feature_set, feature_names, segment_shaft_hz
    from gearnet.features.gear_metrics import GearSettings
    from gearnet.store import SignalStore
    from gearnet.utils.atomic import write_text

    check_feature_set(feature_set)
    check_models([m.name for m in models])
    out = pathlib.Path(out)
    sim = SignalStore(sim_store)
    if sim.attrs.get("kind") != "simulated":
        raise ValueError(f"--sim {sim_store}: not a simulated store (kind = {sim.attrs.get('kind')!r})")
    classes = list(sim.class_names)
    if sorted(classes) != ["broken", "healthy"]:
        raise ValueError(f"--sim {sim_store}: classes {classes}; expected healthy and broken (detection)")
    import yaml

    gen = (yaml.safe_load(sim.attrs.get("generator_yaml", "")) or {})
    z = int(teeth or (gen.get("gear") or {}).get("teeth_pinion") or 19)
    common = [c for c in sim.channel_names if channels is None or c in channels]
    real = load_recordings(real_root, sim.segment_samples, sim.fs_hz, z)
    check_speeds(real, float(np.median(segment_shaft_hz(sim))), real_root)
    common = [c for c in common if c in real.channels]
    if not common:
        raise ValueError(f"no channel in both the simulated store {sim.channel_names} and the "
                         f"recordings {real.channels}" + (f" among --channels {list(channels)}" if channels else ""))
    names = feature_names(feature_set)
    spr = 1 << int(np.ceil(np.log2(max(4 * z, sim.fs_hz / min(real.shaft_hz.min(), 1e9)))))
    gear = GearSettings(teeth=z, samples_per_rev=max(spr, 4 * z + (4 * z) % 2))
    xs = sim.read(np.arange(len(sim))).astype(np.float64)
    xs -= xs.mean(axis=-1, keepdims=True)
    sim_shaft = np.asarray(segment_shaft_hz(sim) if feature_set != "paper" else np.ones(len(sim)), dtype=float)
    ci = [sim.channel_names.index(c) for c in common]
    ri = [real.channels.index(c) for c in common]
    F_sim = features_of(xs[:, ci], feature_set, sim.fs_hz, sim_shaft, gear)
    F_real = features_of(real.x[:, ri], feature_set, real.fs_hz, real.shaft_hz, gear)
    y_sim = np.asarray(sim.labels)
    y_real = np.array([classes.index(v) for v in real.labels])
    present = sorted({classes[i] for i in y_real.tolist()})
    if len(present) < len(classes):  # a one-class test set: its "balanced accuracy" is that class's recall
        raise ValueError(f"--real {real_root}: the recordings hold only {present}; a detection test needs both "
                         f"{classes} (a balanced accuracy of one class would be its recall)")
    k = min(int(k), len(names))  # the Fisher top k of the features there are (recorded as used)
    loads = sorted(set(real.loads.tolist()))
    test = np.ones(y_real.size, dtype=bool)  # the windows scored
    if baseline not in BASELINES:
        raise ValueError(f"--baseline = {baseline!r}: expected one of {list(BASELINES)}")
    if baseline == "healthy":  # each side referred to its own healthy state; no reference window scored
        ref = healthy_reference(y_real == classes.index("healthy"), real.file_idx, baseline_fraction)
        F_real = refer_to(F_real, ref, real.loads)
        F_sim = refer_to(F_sim, y_sim == classes.index("healthy"), np.zeros(y_sim.size))
        test = ~ref
    if real_trained and len(loads) < 2:  # leave one load out needs another load to train on
        raise ValueError(f"--real {real_root}: the recordings hold one load ({loads[0]:g} %); the real-trained "
                         "ceiling trains on the other loads: give recordings of two or more loads, or pass "
                         "--no-real-trained")
    result = {"sim_store": str(sim_store), "real_root": str(real_root), "feature_set": feature_set,
              "k": int(k), "scaling": scaling, "seed": int(seed), "class_names": classes,
              "channels": common, "loads": loads, "fs_hz": real.fs_hz, "teeth": z,
              "window": int(sim.segment_samples), "n_sim": int(len(sim)), "n_real": int(y_real.size),
              "real_shaft_hz": {f: float(real.shaft_hz[real.file_idx == i][0])
                                for i, f in enumerate(real.files)},
              "baseline": baseline, "baseline_fraction": float(baseline_fraction) if baseline != "none" else None,
              "n_test": int(test.sum()), "note": SESSION_NOTE, "twin": {}, "real": {}}
    for ch_i, ch in enumerate(common):
        for model in models:
            pred, sel = fit_predict(F_sim[:, ch_i], y_sim, F_real[:, ch_i], names, ch, k, scaling, model, seed)
            at = {L: (real.loads == L) & test for L in loads}  # the load's scored windows
            per = {f"{L:g}": scores(y_real[at[L]], pred[at[L]], len(classes)) for L in loads}
            result["twin"][f"{model.name}/{ch}"] = {"selected": sel, "per_load": per,
                                               "all": scores(y_real[test], pred[test], len(classes)),
                                               "mean_balanced_accuracy": float(np.mean(
                                                   [v["balanced_accuracy"] for v in per.values()]))}
            log.info("twin-trained %s on %s: mean balanced accuracy %.3f", model.name, ch,
                     result["twin"][f"{model.name}/{ch}"]["mean_balanced_accuracy"])
            if not real_trained:
                continue
            per_r, sels = {}, {}
            for L in loads:
                tr, te = real.loads != L, (real.loads == L) & test
                p_r, s_r = fit_predict(F_real[tr, ch_i], y_real[tr], F_real[te, ch_i], names, ch, k,
                                       scaling, model, seed)
                per_r[f"{L:g}"] = scores(y_real[te], p_r, len(classes))
                sels[f"{L:g}"] = s_r
            result["real"][f"{model.name}/{ch}"] = {"selected": sels, "per_load": per_r,
                                               "mean_balanced_accuracy": float(np.mean(
                                                   [v["balanced_accuracy"] for v in per_r.values()]))}
    result["directions"] = {ch: {"twin": _cohen_d(F_sim[:, i], y_sim).tolist(),
                                 "real": _cohen_d(F_real[:, i], y_real).tolist()}
                            for i, ch in enumerate(common)}
    result["feature_names"] = list(names)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "metrics.json", json.dumps(result, indent=2))
    write_text(out / "directions.md", format_directions(result))
    md, csv = format_tables(result)
    write_text(out / "transfer.md", md)
    write_text(out / "transfer.csv", csv)
    return result


def _cohen_d(F: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Broken minus healthy mean of each feature over their pooled standard deviation."""
    a, b = F[y == 0], F[y == 1]
    pooled = np.sqrt(0.5 * (a.var(axis=0) + b.var(axis=0)))
    return (b.mean(axis=0) - a.mean(axis=0)) / np.where(pooled > 0, pooled, 1.0)


def format_directions(result: dict) -> str:
    """How each feature moves from healthy to broken, twin against recording (Cohen's d over
    all loads): a detector trained on the twin can only transfer on features that move the
    same way on both."""
    names = result["feature_names"]
    lines = ["Broken minus healthy, in pooled standard deviations (Cohen's d, all loads), twin / "
             "recording; `same` where both move the same way by more than 0.5.", "",
             "| channel | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for ch, d in result["directions"].items():
        cells = []
        for t, r in zip(d["twin"], d["real"], strict=True):
            same = " same" if abs(t) > 0.5 and abs(r) > 0.5 and t * r > 0 else ""
            cells.append(f"{t:+.1f} / {r:+.1f}{same}")
        lines.append(f"| {ch} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n" + result["note"] + "\n"


def format_tables(result: dict) -> tuple[str, str]:
    """``(markdown, csv)``: balanced accuracy per load and mean, twin- and real-trained."""
    loads = [f"{v:g}" for v in result["loads"]]
    head = "| trained on | model | channel | features (twin) | " + " | ".join(f"{L} %" for L in loads) + " | mean |"
    referred = ("" if result.get("baseline", "none") == "none" else
                f" Every feature referred to its side's healthy baseline: the recording's per load, the first "
                f"{100 * result['baseline_fraction']:g} % of each healthy recording's windows (not scored); the "
                f"twin's, its healthy windows.")
    lines = [f"Balanced accuracy per load (features.set={result['feature_set']}, Fisher top "
             f"{result['k']}, {result['scaling']} scaling, untuned): twin = trained on the simulated "
             f"store only; real = trained on the recording's other loads (leave one load out).{referred}",
             "", head, "|" + "---|" * (5 + len(loads))]
    rows = ["trained_on,model,channel," + ",".join(f"ba_{L}" for L in loads) + ",mean"]
    for key in sorted(result["twin"]):
        model, ch = key.split("/")
        for side in ("twin", "real"):
            if key not in result[side]:
                continue
            r = result[side][key]
            vals = [r["per_load"][L]["balanced_accuracy"] for L in loads]
            sel = " ".join(result["twin"][key]["selected"]) if side == "twin" else ""
            lines.append(f"| {side} | {model} | {ch} | {sel} | " + " | ".join(f"{v:.3f}" for v in vals)
                         + f" | {r['mean_balanced_accuracy']:.3f} |")
            rows.append(f"{side},{model},{ch}," + ",".join(f"{v:.4f}" for v in vals)
                        + f",{r['mean_balanced_accuracy']:.4f}")
    any_key = next(iter(result["twin"]))
    maj = [result["twin"][any_key]["per_load"][L]["majority_rate"] for L in loads]
    lines.append("| majority rate (accuracy of one class for all) | | | | "
                 + " | ".join(f"{v:.3f}" for v in maj) + " | |")
    lines += ["", result["note"]]
    return "\n".join(lines) + "\n", "\n".join(rows) + "\n"

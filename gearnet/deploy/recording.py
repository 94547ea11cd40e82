"""One recording through a trained pipeline: read, cut into windows, predict, guard, summarise.

This is what ``gearnet predict`` does for each file, as a library call that returns its result
and writes nothing: :func:`predict_recording` reads a recording (any format of
:func:`gearnet.io.readers.read_recording`), checks its rate and channels against the pipeline,
cuts it into the pipeline's windows (with their tachometer pulses when :class:`TachoOptions`
names a pulse column), runs :meth:`Pipeline.predict_windows` once, passes the model inputs to the
domain guard (:mod:`gearnet.deploy.domain_guard`) and returns one JSON-ready record per window
and a summary of the file (:class:`RecordingPrediction`).  The command parses arguments, loops
over files and prints; nothing here prints.
"""

from __future__ import annotations

import logging
import math
import pathlib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from gearnet.utils.pulses import MAX_PULSE_JUMP

from .pipeline import WindowPredictions

__all__ = ["SPEED_TOLERANCE", "Pipeline", "RecordingPrediction", "TachoOptions", "in_training_data",
           "match_channels", "predict_recording", "unseen_speeds"]

log = logging.getLogger(__name__)


class Pipeline(Protocol):
    """What :func:`predict_recording` needs of a trained pipeline.

    :class:`gearnet.deploy.pipeline.GearnetPipeline` (indicator models) and
    :class:`gearnet.deploy.signal_pipeline.SignalPipeline` (``cnn_anfis``, ``cnn``) both have it.
    """

    channels: list[str]
    """The model's channels, in its input order."""
    store_channels: list[str] | None
    """The training store's columns, where the model used some of them (else None)."""
    channel_indices: list[int] | None
    """The model's channels as indices into ``store_channels`` (else None)."""
    class_names: list[str]
    """Class names, in the order of the probability columns."""
    fs_hz: float
    """The training sampling rate [Hz]."""
    fs_hz_known: bool
    """False for a checkpoint trained on a store of unknown rate (windows counted in samples)."""
    segment_samples: int
    """Samples per window."""
    tacho_pulses_per_rev: int | None
    """Tachometer marks per revolution of the training store (None: no tachometer)."""
    recording: dict[str, Any]
    """How the training files were read: ``column_names``, ``tacho_column``, ``pulses_per_rev``,
    ``tacho_threshold``, ``max_pulse_jump``, ``fs_hz`` (each where known)."""
    training_speeds_hz: list[float] | None
    """The distinct input speeds of the training segments [Hz] (None: unknown)."""

    def predict_windows(self, x: np.ndarray, batch_size: int = ..., timer: Any = None, *,
                        pulses: list[np.ndarray] | None = None,
                        pulses_per_rev: int = 1) -> WindowPredictions:
        """Probabilities, model inputs and flat-channel flags of windows ``x [n, channels, samples]``."""
        ...


@dataclass(frozen=True)
class TachoOptions:
    """A tachometer (pulse) column of the recordings, for the gear metrics' TSA.

    Parameters
    ----------
    column : str or int
        The column's name (CSV header) or 0-based index; it is not a model channel.
    pulses_per_rev : int
        Tachometer marks per shaft revolution (>= 1).
    threshold : float or None
        Pulse threshold in the channel's units (None: midway between its 1st and 99th percentiles).
    max_jump : float
        Largest ratio of consecutive pulse intervals (> 1) before a window is refused.

    Raises
    ------
    ValueError
        ``pulses_per_rev`` not an integer >= 1, ``max_jump`` not a number > 1, or ``threshold`` not
        finite.

    Examples
    --------
    >>> TachoOptions("tacho", pulses_per_rev=10).max_jump == MAX_PULSE_JUMP
    True
    >>> TachoOptions("tacho", pulses_per_rev=0)
    Traceback (most recent call last):
    ...
    ValueError: --pulses-per-rev must be an integer >= 1, got 0
    """

    column: str | int
    pulses_per_rev: int = 1
    threshold: float | None = None
    max_jump: float = MAX_PULSE_JUMP

    def __post_init__(self) -> None:
        ppr = self.pulses_per_rev
        if isinstance(ppr, bool) or not isinstance(ppr, (int, np.integer)) or ppr < 1:
            raise ValueError(f"--pulses-per-rev must be an integer >= 1, got {ppr!r}")
        jump = self.max_jump
        if isinstance(jump, bool) or not isinstance(jump, (int, float)) or not math.isfinite(jump) or jump <= 1:
            raise ValueError(f"--max-pulse-jump must be a number > 1, got {jump!r}")
        thr = self.threshold
        if thr is not None and (isinstance(thr, bool) or not isinstance(thr, (int, float)) or not math.isfinite(thr)):
            raise ValueError(f"--tacho-threshold must be a finite number (the pulse channel's units), got {thr!r}")
        object.__setattr__(self, "pulses_per_rev", int(ppr))
        object.__setattr__(self, "max_jump", float(jump))

    @classmethod
    def for_pipeline(cls, column: str | int, pipeline: Pipeline, *, pulses_per_rev: int | None = None,
                     threshold: float | None = None, max_jump: float | None = None) -> TachoOptions:
        """The options for ``pipeline``: pulses per revolution as given, else the checkpoint's,
        else 1; ``max_jump`` as given, else :data:`gearnet.utils.pulses.MAX_PULSE_JUMP`."""
        ppr = pulses_per_rev if pulses_per_rev is not None else (pipeline.tacho_pulses_per_rev or 1)
        return cls(column, ppr, threshold, MAX_PULSE_JUMP if max_jump is None else max_jump)

    @classmethod
    def from_checkpoint(cls, pipeline: Pipeline, *, column: str | int | None = None,
                        pulses_per_rev: int | None = None, threshold: float | None = None,
                        max_jump: float | None = None) -> TachoOptions | None:
        """The tachometer of the training files (the checkpoint's ``recording``), each value
        given here overriding the stored one; None where neither names a column."""
        rec = getattr(pipeline, "recording", None) or {}
        column = column if column is not None else rec.get("tacho_column")
        if column is None:
            return None
        ppr = pulses_per_rev if pulses_per_rev is not None else (rec.get("pulses_per_rev")
                                                                  or pipeline.tacho_pulses_per_rev or 1)
        return cls(column, int(ppr), threshold if threshold is not None else rec.get("tacho_threshold"),
                   max_jump if max_jump is not None else (rec.get("max_pulse_jump") or MAX_PULSE_JUMP))


class RecordingPrediction(NamedTuple):
    """What :func:`predict_recording` returns for one file (JSON-ready)."""

    records: list[dict[str, Any]]
    """One record per window: file, window, start_sample, prediction, probabilities, guard flags."""
    summary: dict[str, Any]
    """``{"file", "summary": {"windows", "majority", "share", "counts", ...}}``."""


def match_channels(signals: np.ndarray, names: list[str], pipeline: Pipeline, path) -> np.ndarray:
    """The columns of a recording that feed the model, in the pipeline's channel order.

    Parameters
    ----------
    signals : numpy.ndarray
        The recording, ``[samples, columns]``.
    names : list of str
        Its column names (positions as strings for files without names).
    pipeline : Pipeline
        The trained pipeline.
    path : str or path-like
        The file, for the error message.

    Returns
    -------
    numpy.ndarray
        ``[samples, len(pipeline.channels)]``: matched by name, else by position where the count
        fits the model's channels or the training store's columns.

    Raises
    ------
    ValueError
        The columns fit neither by name nor by count; the message names the file, its columns and
        the channels expected.
    """
    want = pipeline.channels
    store = pipeline.store_channels or want
    known = set(want) | set(store)
    if all(c in names for c in want):
        return signals[:, [names.index(c) for c in want]]
    if not known.intersection(names):  # no usable names (headerless CSV, .npy, WAV): by position
        if len(names) == len(want):
            return signals
        if pipeline.channel_indices is not None and len(names) == len(store):
            return signals[:, pipeline.channel_indices]
    from gearnet.io.readers import transposed_hint

    expect = f"{len(want)} channels {want}"
    if store != want:
        expect += f" (or {len(store)} columns {store} as in the training store)"
    shown = names if len(names) <= 8 else [*names[:6], f"... {len(names) - 6} more"]
    raise ValueError(f"{path}: {len(names)} columns {shown}; the checkpoint expects {expect}"
                     + transposed_hint(signals))


def _rate(rec_fs_hz: float | None, fs_hz: float | None, pipeline: Pipeline, path) -> float | None:
    """The recording's rate [Hz] (None where neither the file nor the caller knows it and the
    checkpoint counts windows in samples), checked against the pipeline's."""
    if rec_fs_hz is not None and fs_hz is not None and not math.isclose(rec_fs_hz, fs_hz, rel_tol=1e-9):
        raise ValueError(f"{path}: the file's sampling rate is {rec_fs_hz:g} Hz but --fs-hz {fs_hz:g} was given")
    fs = rec_fs_hz if rec_fs_hz is not None else fs_hz
    if fs is None:  # a published data set's files store no rate: the checkpoint carries it
        fs = (getattr(pipeline, "recording", None) or {}).get("fs_hz")
    if fs is None and pipeline.fs_hz_known:
        raise ValueError(
            f"{path}: the file stores no sampling rate; give it with --fs-hz (the checkpoint was "
            f"trained at {pipeline.fs_hz:g} Hz)"
        )
    # a checkpoint trained on a store of unknown rate: windows are counted in samples, any rate fits
    if pipeline.fs_hz_known and not math.isclose(fs, pipeline.fs_hz, rel_tol=1e-9):
        raise ValueError(
            f"{path}: sampling rate {fs:g} Hz does not fit the checkpoint, trained at {pipeline.fs_hz:g} Hz "
            f"(windows of {pipeline.segment_samples} samples); resample the recording first"
        )
    return fs


#: a window's input speed within this share of a training speed counts as one seen in training
SPEED_TOLERANCE = 0.05


def _name_columns(rec, pipeline: Pipeline, path):
    """A file without column names read as the training files were (the checkpoint's
    ``recording.column_names``), its count checked."""
    names = (getattr(pipeline, "recording", None) or {}).get("column_names")
    unnamed = [f"ch{i}" for i in range(len(rec.channel_names))]
    if not names or list(rec.channel_names) != unnamed:
        return rec
    if len(names) != len(unnamed):
        raise ValueError(f"{path}: {len(unnamed)} columns, but the checkpoint was trained on files of "
                         f"{len(names)} columns {list(names)}")
    return rec._replace(channel_names=list(names))


def unseen_speeds(speeds_hz: np.ndarray, training_speeds_hz, tolerance: float = SPEED_TOLERANCE) -> np.ndarray:
    """Which window speeds [Hz] are within ``tolerance`` of no training speed (all False where
    the training speeds are unknown).

    Examples
    --------
    >>> unseen_speeds(np.array([29.9, 40.0, 50.2]), [30.0, 50.0]).tolist()
    [False, True, False]
    """
    s = np.asarray(speeds_hz, dtype=np.float64).reshape(-1)
    if not training_speeds_hz:
        return np.zeros(s.size, dtype=bool)
    t = np.asarray(training_speeds_hz, dtype=np.float64)
    return ~(np.abs(s[:, None] - t[None, :]) <= tolerance * t[None, :]).any(axis=1)


def predict_recording(pipeline: Pipeline, path, *, fs_hz: float | None = None, overlap: float = 0.0,
                      variable: str | None = None, strict: bool = False, timer=None,
                      tacho: TachoOptions | None = None,
                      warn: Callable[[str], None] | None = None) -> RecordingPrediction:
    """Per-window records and the per-file summary of one recording.

    Parameters
    ----------
    pipeline : Pipeline
        A loaded pipeline (:func:`gearnet.deploy.signal_pipeline.load_pipeline`).
    path : str or path-like
        The recording (CSV or whitespace text, gzipped, or a .zip of one text file; .mat, .npy, WAV).
    fs_hz : float or None
        Its sampling rate [Hz], for a file that stores none; must equal the file's where it does.
    overlap : float
        Window overlap fraction in [0, 1).
    variable : str or None
        The MATLAB variable holding the signals (.mat files).
    strict : bool
        Refuse windows the domain guard flags (out of the training range, flat channel) instead
        of flagging them.
    timer : gearnet.utils.timing.StageTimer or None
        Gets the seconds of each stage (read, windowing, indicators, scaling, model, flat check,
        guard, records).
    tacho : TachoOptions or None
        A tachometer column: each window's TSA uses its pulses.
    warn : callable or None
        Gets each domain-guard warning (one line per kind); None: the ``gearnet`` logger.

    Returns
    -------
    RecordingPrediction
        The window records and the file's summary.

    Raises
    ------
    ValueError
        A rate, channel, length, tachometer or (with ``strict``) domain problem, naming the file.
    """
    from gearnet.io.readers import check_finite, read_recording
    from gearnet.io.windowing import extract_windows, window_starts
    from gearnet.utils.timing import stage

    from .domain_guard import guard_recording, summary_counts

    path = pathlib.Path(path)
    with stage(timer, "read"):
        rec = read_recording(path, variable=variable)
        rec = _name_columns(rec, pipeline, path)
    fs = _rate(rec.fs_hz, fs_hz, pipeline, path)
    with stage(timer, "windowing"):
        tacho_signal = None
        if tacho is not None:
            from gearnet.io.tacho import tacho_index

            names = list(rec.channel_names)
            i = tacho_index(names, tacho.column, path)
            tacho_signal = np.asarray(rec.signals[:, i], dtype=np.float64)
            keep = [j for j in range(len(names)) if j != i]
            rec = rec._replace(signals=rec.signals[:, keep], channel_names=[names[j] for j in keep])
        x = match_channels(rec.signals, list(rec.channel_names), pipeline, path)
        check_finite(x, pipeline.channels, path)
        S = pipeline.segment_samples
        if x.shape[0] < S:
            raise ValueError(f"{path}: {x.shape[0]} samples, shorter than one window of the checkpoint ({S} samples)")
        starts = window_starts(x.shape[0], S, overlap)
        windows = extract_windows(x, starts, S).astype(np.float64)
        pulses = None
        if tacho_signal is not None:
            from gearnet.io.tacho import window_tacho_pulses

            check_finite(tacho_signal[:, None], [str(tacho.column)], path)
            pulses = window_tacho_pulses(tacho_signal, float(fs if fs is not None else pipeline.fs_hz), starts, S,
                                         path, threshold=tacho.threshold, max_jump=tacho.max_jump)
    speeds = None
    if pulses is not None:  # the input speed of every window, against the training speeds
        from gearnet.utils.pulses import pulse_speed_hz

        speeds = np.array([pulse_speed_hz(p, tacho.pulses_per_rev) for p in pulses])
        unseen = unseen_speeds(speeds, getattr(pipeline, "training_speeds_hz", None))
        if unseen.any():
            t = sorted(pipeline.training_speeds_hz)
            trained = (f"the training speeds [{', '.join(f'{v:g}' for v in t)}]" if len(t) <= 4 else
                       f"the {len(t)} training speeds in [{t[0]:.4g}, {t[-1]:.4g}]")
            message = (f"{path}: {int(unseen.sum())} of {unseen.size} windows at an input speed of "
                       f"{np.median(speeds[unseen]):.3g} Hz (tachometer), none of {trained} Hz "
                       f"(within {100 * SPEED_TOLERANCE:g} %): the model never saw this speed")
            if strict:
                raise ValueError(message)
            (warn if warn is not None else log.warning)(message)
        _check_pulses_against_spectrum(windows, fs if fs is not None else pipeline.fs_hz, speeds, pipeline, tacho,
                                       path, warn)
        from .pipeline import check_speed_fits_grid

        check_speed_fits_grid(pipeline, speeds, fs if fs is not None else pipeline.fs_hz,
                              f"{path} (tachometer, --pulses-per-rev {tacho.pulses_per_rev})")
    # features once, for the model and the guard (with each channel's flat flag)
    out = pipeline.predict_windows(windows, timer=timer, pulses=pulses,
                                   pulses_per_rev=tacho.pulses_per_rev if tacho is not None else 1)
    proba = out.proba
    with stage(timer, "guard"):  # out-of-range / flat windows
        checks = guard_recording(pipeline, None, out.inputs, path, strict=strict, flat=out.flat,
                                 warn=warn if warn is not None else log.warning)
    with stage(timer, "records"):
        classes = pipeline.class_names
        pred = proba.argmax(axis=1).tolist()
        rows = proba.tolist()
        name = str(path)
        records = [
            {
                "file": name,
                "window": k,
                "start_sample": s,
                "prediction": classes[pred[k]],
                **({"probabilities": dict(zip(classes, rows[k], strict=True))} if out.score is None else
                   {"score": float(out.score[k]), "threshold": float(pipeline.threshold)}),
                **checks[k].as_json(),
                **({} if speeds is None else {"speed_hz": float(speeds[k]), "speed_unseen": bool(unseen[k])}),
            }
            for k, s in enumerate(starts.tolist())
        ]
    counts = Counter(classes[int(i)] for i in pred)
    majority, n_major = max(counts.items(), key=lambda kv: (kv[1], -classes.index(kv[0])))
    summary = {
        "file": str(path),
        "summary": {
            "windows": len(records),
            "majority": majority,
            "share": n_major / len(records),
            "counts": {c: counts.get(c, 0) for c in classes},
            **summary_counts(checks),
            **({} if speeds is None else {"speed_unseen": int(unseen.sum())}),
        },
    }
    return RecordingPrediction(records, summary)


def _check_pulses_against_spectrum(windows: np.ndarray, fs_hz: float, speeds: np.ndarray, pipeline, tacho, path,
                                   warn) -> None:
    """Warn where the mesh line of the checkpoint's gear sits where another pulses-per-revolution
    count puts it, more than :data:`gearnet.io.tacho.MESH_LINE_RATIO` stronger than where the
    given count does (a wrong ``--pulses-per-rev``), naming the file, both speeds and the count."""
    from gearnet.io.tacho import MESH_LINE_RATIO, pulses_per_rev_from_spectrum

    # the teeth are the machine's only where the gear metrics read them (a paper-set checkpoint
    # carries the config default, 19, whatever the gearbox)
    gear = getattr(pipeline, "gear_settings", None)
    # not on a gear train: there the other stages' lines outdo the first mesh line of the
    # tachometer's shaft at other speeds (PHM 2009 spur files at the right 10 pulses per
    # revolution: lines 3.7-4.0 x stronger at 6 or 4); the pulse-jump and domain checks remain
    if gear is None or getattr(pipeline, "feature_set", "paper") == "paper" or gear.shafts:
        return
    teeth = int(gear.teeth or 0)
    if teeth < 1:
        return
    pulse_hz, ppr = float(np.median(speeds)), int(tacho.pulses_per_rev)
    best, ratio = pulses_per_rev_from_spectrum(windows[:, 0, :], float(fs_hz), teeth, pulse_hz, ppr)
    if best == ppr or ratio < MESH_LINE_RATIO:
        return
    (warn if warn is not None else log.warning)(
        f"{path}: the tachometer's pulses give {pulse_hz:.4g} Hz at --pulses-per-rev {ppr}, but the mesh line of "
        f"the checkpoint's {teeth}-tooth gear is {ratio:.3g} x stronger at {pulse_hz * ppr / best:.4g} Hz, the "
        f"speed of --pulses-per-rev {best}: is it --pulses-per-rev {best}?")


def in_training_data(path, training_sha256: list[str] | set[str]) -> bool:
    """Whether the bytes of the recording at ``path`` are those of one the checkpoint was trained
    on (its SHA-256 among ``training_sha256``); False where the file cannot be read."""
    if not training_sha256:
        return False
    from gearnet.io.importer import file_sha256

    try:
        return file_sha256(pathlib.Path(path)) in set(training_sha256)
    except OSError:
        return False

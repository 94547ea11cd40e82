"""Typed settings of an experiment's data side, validated once from a plain config mapping.

Built at the top of :func:`gearnet.training.experiment.run` (``experiment.prepare_settings``) from
the resolved config (``gearnet.config.plain(cfg)``); everything below takes these objects.  Each
``from_mapping`` raises one :class:`ValueError` naming the key, the value and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gearnet.utils.inputs import shown

__all__ = ["DATA_KINDS", "DataSettings", "FeatureSettings", "TaskSettings", "PrepareSettings"]

#: the values of ``data.kind``
DATA_KINDS = ("simulated", "histories", "spectraquest", "phm2009", "store")


def _fail(key: str, value: Any, expected: str) -> ValueError:
    return ValueError(f"{key}={shown(value)}: expected {expected}")


def _number(key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False, optional: bool = False,
            expected: str = "a number") -> float | None:
    if value is None and optional:
        return None
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(float(value))
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        raise _fail(key, value, expected)
    return float(value)


def _choice(key: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise _fail(key, value, f"one of {list(allowed)}")
    return value


def _checked(value: Any, _: Any) -> Any:
    """``value`` as given, once its check (the second argument) has passed."""
    return value


def _integer(key: str, value: Any, *, lo: int = 1, optional: bool = False, expected: str | None = None) -> int | None:
    if value is None and optional:
        return None
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= lo):
        raise _fail(key, value, expected or f"an integer >= {lo}")
    return int(value)


def _mapping(key: str, value: Any, optional: bool = True) -> dict[str, Any] | None:
    if value is None and optional:
        return None
    if not isinstance(value, Mapping):
        raise _fail(key, value, "a mapping of settings")
    return dict(value)


def _names(key: str, value: Any) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        return (value,)
    if not isinstance(value, Sequence):
        raise _fail(key, value, "a list of names or null")
    return tuple(str(v) for v in value)


def _channels(value: Any) -> tuple[str | int, ...] | None:
    if value is None or isinstance(value, (str, int)):
        return None if value is None else (value,)
    if not isinstance(value, Sequence):
        raise _fail("features.channels", value, "channel names or positions, or null (all)")
    return tuple(value)


def _held_out(d: Mapping[str, Any]) -> dict[str, tuple]:
    """``data.test_speeds_hz``, ``data.test_acquisitions``, ``data.test_load`` (null: chosen per
    repeat), checked, by the condition they hold out."""
    out: dict[str, tuple] = {}
    keys = (("test_speeds_hz", "speed_hz", "speeds in Hz, e.g. 'data.test_speeds_hz=[40]'"),
            ("test_acquisitions", "acquisition", "acquisition numbers, e.g. 'data.test_acquisitions=[2]'"),
            ("test_load", "load", "load names, e.g. data.test_load=High"))
    for key, what, kind in keys:
        v = d.get(key)
        if v is None:
            continue
        values = (v,) if isinstance(v, (str, int, float)) and not isinstance(v, bool) else v
        if not isinstance(values, Sequence) or isinstance(values, str) or not values:
            raise _fail(f"data.{key}", v, f"a list of {kind}, or null (one chosen per repeat)")
        if what == "load":
            out[what] = tuple(str(x) for x in values)
            continue
        ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0
                 for x in values)
        if not ok or (what == "acquisition" and not all(float(x).is_integer() for x in values)):
            raise _fail(f"data.{key}", list(values), f"{kind} (> 0), or null (one chosen per repeat)")
        out[what] = tuple(float(x) if what == "speed_hz" else int(x) for x in values)
    return out


@dataclass(frozen=True)
class DataSettings:
    """The ``data`` group as an experiment uses it.

    Parameters
    ----------
    kind : str
        ``simulated`` (generated when missing), ``spectraquest`` or ``phm2009`` (imported) or
        ``store`` (as is).
    path : str or None
        The store (``data.path``; for ``spectraquest`` and ``phm2009`` a settings-derived name when None).
    protocol : str
        The split protocol (:func:`gearnet.training.splits.make_split`).
    test_fraction, val_fraction : float
        Shares of the test split and of the validation carve-out of the training split [-].
    test_loads : tuple of float or None (as given)
        Loads held out under ``leave_loads_out`` [the store's load unit].
    load_threshold : float or None
        Loads above it test under ``train_low_test_high`` [the store's load unit].
    held_out : dict
        The held-out conditions of ``leave_speeds_out`` (``speed_hz``: ``data.test_speeds_hz``
        [Hz]), ``leave_acquisition_out`` (``acquisition``: ``data.test_acquisitions``) and
        ``leave_load_out`` (``load``: ``data.test_load``, load names); an absent one is chosen by
        the repeat's seed (:func:`gearnet.training.splits.condition_split`).
    shaft_hz : float or None
        The shaft speed for the angle-domain sets where the store gives none [Hz].
    name : str or None
        The dataset's name (labels the run).
    generate_if_missing : bool
        Generate a missing simulated store (else: refuse, naming the command).
    path_named : bool
        ``data.path`` was named by the user rather than derived from ``data.name``: a store of
        other settings is then used as it is, with a warning.
    group : dict
        The whole plain ``data`` group (the generator's and the SpectraQuest import's settings).
    physics : dict
        The plain ``physics`` group.
    seed : int
        The config's seed (the simulated store's).
    overrides : tuple of str
        The command line's ``data``/``physics``/``seed`` overrides (to name the command that
        makes the store).
    """

    kind: str
    path: str | None
    protocol: str = "stratified"
    test_fraction: float = 0.2
    val_fraction: float = 0.0
    test_loads: tuple[float, ...] | None = None
    load_threshold: float | None = None
    held_out: dict[str, tuple] = field(default_factory=dict)
    shaft_hz: float | None = None
    name: str | None = None
    generate_if_missing: bool = True
    path_named: bool = True
    group: dict[str, Any] = field(default_factory=dict)
    physics: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    overrides: tuple[str, ...] = ()

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], physics: Mapping[str, Any] | None = None, seed: Any = 0, *,
                     path_named: bool = True, overrides: Sequence[str] = ()) -> DataSettings:
        """Validate the plain ``data`` group (and ``physics``, ``seed``).

        Parameters
        ----------
        data, physics : mapping
            The resolved ``data`` and ``physics`` groups.
        seed : int
            The config's seed.
        path_named, overrides
            As the attributes of the same names.

        Returns
        -------
        DataSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key.
        """
        d = dict(data)
        kind = d.get("kind", "simulated")
        if kind not in DATA_KINDS:
            raise ValueError(f"data.kind {kind!r} is not supported; valid: {list(DATA_KINDS)}")
        loads = d.get("test_loads")
        if loads is not None:
            if not isinstance(loads, Sequence) or isinstance(loads, str):
                raise _fail("data.test_loads", loads, "a list of loads (the store's load unit), e.g. "
                            "'data.test_loads=[20,60]', or [] for none")
            bad = [v for v in loads if not (isinstance(v, (int, float)) and not isinstance(v, bool))]
            if bad:
                raise _fail("data.test_loads", list(loads), f"numbers only ({bad} are not), e.g. "
                            "'data.test_loads=[20,60]'")
            loads = tuple(loads) or None
        return cls(
            kind=str(kind),
            held_out=_held_out(d),
            path=None if d.get("path") is None else str(d["path"]),
            protocol=str(d.get("protocol", "stratified")),
            test_fraction=_number("data.test_fraction", d.get("test_fraction", 0.2), lo=0, hi=1, lo_open=True,
                                  hi_open=True, expected="a number in (0, 1), e.g. 0.2"),
            val_fraction=_number("data.val_fraction", d.get("val_fraction", 0.0), lo=0, hi=1, hi_open=True,
                                 expected="a number in [0, 1), e.g. 0.1"),
            test_loads=loads,
            load_threshold=_checked(d.get("load_threshold"), _number("data.load_threshold", d.get("load_threshold"),
                                    optional=True, expected="a number (loads <= it train, > it test) or null")),
            shaft_hz=d.get("shaft_hz"),  # checked where it is used (features.feature_sets.segment_shaft_hz)
            name=None if d.get("name") is None else str(d["name"]),
            generate_if_missing=bool(d.get("generate_if_missing", True)),
            path_named=bool(path_named),
            group=d,
            physics=dict(physics or {}),
            seed=seed,
            overrides=tuple(overrides),
        )


@dataclass(frozen=True)
class FeatureSettings:
    """The ``features`` group.

    Parameters
    ----------
    set : str
        ``paper`` (13 indicators), ``gear`` (8 TSA gear metrics) or ``all``.
    k : int or None
        Fisher-selected features (None: ``names`` chooses).
    names : tuple of str or None
        Features chosen by name instead of the top ``k``.
    channels : tuple of str or int, or None
        The store's channels used, by name or position (None: all).
    criterion : str
        The Fisher criterion (``pairwise``, ...).
    redundancy : str
        ``none`` (the paper's plain top ``k``), ``correlation`` (skip a candidate whose
        ``|Pearson r|`` with a selected one exceeds ``max_correlation`` on the training split) or
        ``within_class`` (the same on the pooled within-class correlation).
    max_correlation : float
        That bound, in (0, 1] [-].
    scaling : str
        ``standard``, ``robust``, ``quantile`` or ``log``.
    variants : dict
        Indicator variants (:class:`gearnet.features.IndicatorSettings`).
    gear : dict or None
        Gear-metric settings (:class:`gearnet.features.gear_metrics.GearSettings`).
    tacho : bool
        Use the store's tachometer pulses for the TSA.
    speed_estimate : dict or None
        The spectrum estimate of the shaft speed.
    batch_size : int
        Segments per batch of the feature computation.
    on_invalid : str
        ``raise`` or ``drop`` segments with NaN/inf features.
    cache : bool
        Cache the features beside the store.
    """

    set: str = "paper"
    k: int | None = 3
    names: tuple[str, ...] | None = None
    channels: tuple[str | int, ...] | None = None
    criterion: str = "pairwise"
    redundancy: str = "correlation"
    max_correlation: float = 0.95
    scaling: str = "standard"
    variants: dict[str, Any] = field(default_factory=dict)
    gear: dict[str, Any] | None = None
    tacho: bool = True
    speed_estimate: dict[str, Any] | None = None
    batch_size: int = 256
    on_invalid: str = "raise"
    cache: bool = True

    @classmethod
    def from_mapping(cls, features: Mapping[str, Any]) -> FeatureSettings:
        """Validate the plain ``features`` group.

        Parameters
        ----------
        features : mapping
            The resolved ``features`` group.

        Returns
        -------
        FeatureSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key.
        """
        f = dict(features)
        return cls(
            set=str(f.get("set", "paper") or "paper"),
            k=_integer("features.k", f.get("k"), optional=True,
                       expected="an integer >= 1 (the number of Fisher-selected features), e.g. features.k=3, "
                                "or null together with features.names"),
            names=_names("features.names", f.get("names")),
            channels=_channels(f.get("channels")),
            criterion=str(f.get("criterion", "pairwise")),
            redundancy=_choice("features.redundancy", f.get("redundancy", "correlation"),
                               ("none", "correlation", "within_class")),
            max_correlation=_number("features.max_correlation", f.get("max_correlation", 0.95), lo=0, hi=1,
                                    lo_open=True, expected="a number in (0, 1]: the largest |Pearson r| allowed "
                                    "between two selected features, e.g. 0.95"),
            scaling=str(f.get("scaling", "standard")),
            variants=_mapping("features.variants", f.get("variants")) or {},
            gear=_mapping("features.gear", f.get("gear")),
            tacho=bool(f.get("tacho", True)),
            speed_estimate=_mapping("features.speed_estimate", f.get("speed_estimate")),
            batch_size=_integer("features.batch_size", f.get("batch_size", 256)),
            on_invalid=str(f.get("on_invalid", "raise")),
            cache=bool(f.get("cache", True)),
        )


@dataclass(frozen=True)
class TaskSettings:
    """The ``task`` group.

    Parameters
    ----------
    name : str
        ``diagnosis`` (every class) or ``detection`` (healthy vs faulty).
    healthy_class : str or None
        The healthy class's name where it is not ``healthy``.
    expected_classes : tuple of str or None
        Classes the store must hold.
    output_mode : str
        ANFIS's output: ``classification`` or ``regression``.
    class_codes : list or None
        Codes per class for ``output_mode=regression``.
    """

    name: str
    healthy_class: str | None = None
    expected_classes: tuple[str, ...] | None = None
    output_mode: str = "classification"
    class_codes: list[Any] | None = None

    @classmethod
    def from_mapping(cls, task: Mapping[str, Any]) -> TaskSettings:
        """Validate the plain ``task`` group.

        Parameters
        ----------
        task : mapping
            The resolved ``task`` group.

        Returns
        -------
        TaskSettings

        Raises
        ------
        ValueError
            ``task.name`` missing or ``task.output_mode`` unknown.
        """
        t = dict(task)
        if not t.get("name"):
            raise _fail("task.name", t.get("name"), "a task name (diagnosis or detection)")
        codes = t.get("class_codes")
        return cls(name=str(t["name"]),
                   healthy_class=None if t.get("healthy_class") is None else str(t["healthy_class"]),
                   expected_classes=_names("task.expected_classes", t.get("expected_classes")),
                   output_mode=str(t.get("output_mode", "classification")),
                   class_codes=None if not codes else list(codes))


@dataclass(frozen=True)
class PrepareSettings:
    """Everything :func:`gearnet.training.data.prepare_data` reads.

    Parameters
    ----------
    data : DataSettings
    features : FeatureSettings
    task : TaskSettings
    seed : int
        The config's seed (repeat 0's split and model).
    anfis_output : bool
        The model is ANFIS, whose checkpoint records ``task.output_mode`` (the others classify).
    """

    data: DataSettings
    features: FeatureSettings
    task: TaskSettings
    seed: int = 0
    anfis_output: bool = False

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any], *, path_named: bool = True,
                     overrides: Sequence[str] = ()) -> PrepareSettings:
        """Validate the plain, resolved config (its ``data``, ``physics``, ``features``,
        ``task``, ``model.kind`` and ``seed``).

        Parameters
        ----------
        cfg : mapping
            The resolved config (``gearnet.config.plain(cfg)``).
        path_named, overrides
            As :class:`DataSettings`.

        Returns
        -------
        PrepareSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key.
        """
        seed = cfg.get("seed", 0)
        if not (isinstance(seed, int) and not isinstance(seed, bool)):
            raise _fail("seed", seed, "an integer, e.g. seed=42")
        data = DataSettings.from_mapping(cfg.get("data") or {}, cfg.get("physics") or {}, seed,
                                         path_named=path_named, overrides=overrides)
        return cls(data=data, features=FeatureSettings.from_mapping(cfg.get("features") or {}),
                   task=TaskSettings.from_mapping(cfg.get("task") or {}), seed=int(seed),
                   anfis_output=(cfg.get("model") or {}).get("kind") == "anfis")

"""Train/test splits grouped by physical gear set or by run, for the evaluation protocols.

Every protocol keeps all segments of one group (``run_id``: a simulated run, or a recording
block) on one side of the split, so neighbouring or overlapping windows never leak from training
into testing.

Protocols
---------
``unit`` (the default for simulated data)
    New gears: the split is drawn per class over *units* (``unit_id``: one physical pinion and
    gear with their own manufacturing deviations, used over several runs) as ``stratified`` draws
    over runs, so the gears of the test side are never seen in training.  Needs at least two
    units per class (``data.units_per_class``).
``run``
    The paper's rig, one gear per class: in each class one unit is drawn (seeded; every unit when
    the store knows none), and its runs are split as ``stratified`` does.  Segments of the other
    units are left out of that repeat.
``stratified``
    The paper's 80/20 split, done per class over *groups*: in each class, a seeded permutation of
    the class's groups is walked and groups go to the test side until it holds
    ``test_fraction`` of that class's segments (nearest count), at least one group per side.
``leave_loads_out``
    Segments whose load is in ``test_loads`` form the test set, the rest train.
``train_low_test_high``
    Loads ``<= load_threshold`` train, loads above it test.
``leave_speeds_out``, ``leave_acquisition_out``, ``leave_load_out`` (recordings named by their
conditions, e.g. the PHM 2009 gearbox)
    Segments whose input speed [Hz] (``data.test_speeds_hz``), acquisition
    (``data.test_acquisitions``) or named load (``data.test_load``) is among the held-out values
    form the test set, the rest train: the test side's condition is never seen in training.
    Without held-out values the repeat's seed picks one: value ``seed mod n`` of the ``n``
    sorted values present, so ``n`` repeats hold out each value once.  The condition is one per
    recording, so the windows of a file are always on one side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PROTOCOLS", "GROUP_FIELD", "Split", "stratified_group_split", "unit_split", "run_split", "load_split",
           "LEAVE_OUT", "condition_split", "make_split", "split_groups", "validation_split"]

PROTOCOLS = ("unit", "run", "stratified", "leave_loads_out", "train_low_test_high", "leave_speeds_out",
             "leave_acquisition_out", "leave_load_out")
#: the leave-a-condition-out protocols: the condition each holds out and its ``data.`` key
LEAVE_OUT = {"leave_speeds_out": ("speed_hz", "data.test_speeds_hz"),
             "leave_acquisition_out": ("acquisition", "data.test_acquisitions"),
             "leave_load_out": ("load", "data.test_load")}
#: the per-segment field each protocol groups on
GROUP_FIELD = {"unit": "unit_id"}


@dataclass(frozen=True)
class Split:
    """Segment indices of each side; ``protocol`` names how they were drawn."""

    train: np.ndarray
    test: np.ndarray
    protocol: str

    def as_dict(self) -> dict:
        """The split as ``split.json`` records it: ``{"protocol", "train", "test"}`` (index lists)."""
        return {"protocol": self.protocol, "train": self.train.tolist(), "test": self.test.tolist()}


def stratified_group_split(
    labels: np.ndarray, groups: np.ndarray, test_fraction: float = 0.2, seed: int = 0,
    *, what: str = "run(s)/block(s)", fix: str = "generate more runs or import with smaller blocks",
    protocol: str = "stratified",
) -> Split:
    """Per-class grouped split with ``test_fraction`` of each class's segments on the test side
    (``what`` names the groups in errors, ``fix`` says how to get more)."""
    labels = np.asarray(labels)
    groups = np.asarray(groups)
    if labels.shape != groups.shape:
        raise ValueError(f"labels {labels.shape} and groups {groups.shape} differ in shape")
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction!r}")
    rng = np.random.default_rng(seed)
    test_mask = np.zeros(labels.shape[0], dtype=bool)
    for cls in np.unique(labels):
        in_class = labels == cls
        cls_groups, counts = np.unique(groups[in_class], return_counts=True)
        # A group that spans several classes would be split by class here: refuse it.
        for g in cls_groups:
            if np.unique(labels[groups == g]).size > 1:
                raise ValueError(f"group {g} ({what}) holds segments of several classes")
        if cls_groups.size < 2:
            raise ValueError(
                f"class {cls} has only {cls_groups.size} {what}; a grouped split needs "
                f"at least 2 per class ({fix})"
            )
        order = rng.permutation(cls_groups.size)
        target = test_fraction * in_class.sum()
        taken, chosen = 0, []
        for i in order:
            if chosen and abs(taken + counts[i] - target) >= abs(taken - target):
                break
            chosen.append(cls_groups[i])
            taken += counts[i]
            if len(chosen) == cls_groups.size - 1:
                break
        test_mask |= in_class & np.isin(groups, chosen)
    idx = np.arange(labels.shape[0])
    return Split(idx[~test_mask], idx[test_mask], protocol)


def unit_split(labels: np.ndarray, units: np.ndarray, test_fraction: float = 0.2,
               seed: int = 0) -> Split:
    """Protocol ``unit``: per class, whole units (physical gear sets) to the test side until it
    holds ``test_fraction`` of the class's segments (at least one unit per side).  ``labels``
    are the store's classes (a detection task's "faulty" holds five of them, and each gets its
    test gear)."""
    units = np.asarray(units)
    if units.size and (units < 0).any():
        raise ValueError("data.protocol=unit needs the unit_id of every segment, and this store "
                         "has segments of unknown unit (-1: recordings, one gear per class); use "
                         "data.protocol=run or stratified")
    return stratified_group_split(labels, units, test_fraction, seed, what="unit(s)",
                                  fix="data.units_per_class >= 2 physical gear sets per class",
                                  protocol="unit")


def run_split(labels: np.ndarray, groups: np.ndarray, units: np.ndarray | None,
              test_fraction: float = 0.2, seed: int = 0) -> Split:
    """Protocol ``run``: one unit per class (drawn with ``seed``), its runs split as
    :func:`stratified_group_split` does; the other units' segments are on neither side.
    ``labels`` are the store's classes: one gear per fault class, whatever the task."""
    labels, groups = np.asarray(labels), np.asarray(groups)
    idx = np.arange(labels.shape[0])
    if units is None:
        units = np.full(labels.shape, -1)
    units = np.asarray(units)
    rng = np.random.default_rng([int(seed), 0x52554E])  # its own stream: "RUN"
    keep = np.zeros(labels.shape[0], dtype=bool)
    for cls in np.unique(labels):
        in_class = labels == cls
        choices = np.unique(units[in_class])
        keep |= in_class & (units == choices[rng.integers(choices.size)])
    inner = stratified_group_split(labels[keep], groups[keep], test_fraction, seed, protocol="run")
    return Split(idx[keep][inner.train], idx[keep][inner.test], "run")


def load_split(loads: np.ndarray, *, test_loads=None, load_threshold=None, protocol: str) -> Split:
    """Split by operating load (leave-loads-out or train-low/test-high)."""
    loads = np.asarray(loads, dtype=float)
    if np.isnan(loads).any():
        raise ValueError(f"protocol {protocol!r} needs a load for every segment; the store has NaN loads")
    available = sorted(np.unique(loads).tolist())
    if protocol == "leave_loads_out":
        if not test_loads:
            raise ValueError(f"data.test_loads must list the held-out loads; available: {available}")
        unknown = [t for t in test_loads if not np.isclose(loads, float(t)).any()]
        if unknown:
            raise ValueError(f"data.test_loads {unknown} not in the data; available loads: {available}")
        test_mask = np.isin(np.round(loads, 9), np.round(np.asarray(test_loads, float), 9))
    elif protocol == "train_low_test_high":
        if load_threshold is None:
            raise ValueError(f"data.load_threshold is required for train_low_test_high; loads: {available}")
        test_mask = loads > float(load_threshold)
    else:
        raise ValueError(f"unknown protocol {protocol!r}; valid: {PROTOCOLS}")
    idx = np.arange(loads.shape[0])
    if test_mask.all() or not test_mask.any():
        raise ValueError(f"protocol {protocol!r} leaves one side empty (loads available: {available})")
    return Split(idx[~test_mask], idx[test_mask], protocol)


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return str(a) == str(b)
    return bool(np.isclose(float(a), float(b), rtol=1e-9, atol=1e-9))


def condition_split(values: np.ndarray, held_out=None, *, seed: int = 0, protocol: str) -> Split:
    """Protocols of :data:`LEAVE_OUT`: segments whose condition (``values``: one per segment, a
    speed [Hz], an acquisition number or a load name) is in ``held_out`` test, the others train;
    ``held_out`` None: the value ``seed mod n`` of the ``n`` sorted values present.

    Raises
    ------
    ValueError
        Fewer than two values present, or a held-out value that is not among them (the message
        names the key and the values available).

    Examples
    --------
    >>> condition_split(np.array([30.0, 30.0, 40.0, 50.0]), seed=1, protocol="leave_speeds_out").test
    array([2])
    """
    what, key = LEAVE_OUT[protocol]
    values = np.asarray(values)
    if values.dtype.kind == "f" and np.isnan(values).any():
        raise ValueError(f"protocol {protocol!r} needs the {what} of every segment; some are unknown")
    available = sorted(set(values.tolist()))
    if len(available) < 2:
        raise ValueError(f"data.protocol={protocol} needs segments of at least two {what} values to hold one out; "
                         f"the data has only {available}")
    if held_out is None:
        held = [available[int(seed) % len(available)]]
    else:
        held = list(held_out)
        unknown = [v for v in held if not any(_same(v, a) for a in available)]
        if unknown or not held:
            raise ValueError(f"{key}={held!r}: expected values among those in the data, {available}")
    test_mask = np.array([any(_same(v, h) for h in held) for v in values.tolist()], dtype=bool)
    if test_mask.all():
        raise ValueError(f"{key}={held!r} holds out every {what} {available}: nothing is left to train on")
    idx = np.arange(values.shape[0])
    return Split(idx[~test_mask], idx[test_mask], protocol)


def make_split(
    protocol: str,
    labels: np.ndarray,
    groups: np.ndarray,
    loads: np.ndarray | None = None,
    *,
    test_fraction: float = 0.2,
    seed: int = 0,
    test_loads=None,
    load_threshold=None,
    units: np.ndarray | None = None,
    strata: np.ndarray | None = None,
    conditions: dict[str, np.ndarray] | None = None,
    held_out: dict[str, list] | None = None,
) -> Split:
    """Dispatch on ``protocol`` (one of :data:`PROTOCOLS`) and check no class is empty.
    ``groups``: the run of every segment; ``units``: its unit (protocols ``unit``, ``run``);
    ``strata``: its class in the store (default ``labels``), over which ``unit`` and ``run``
    draw their gears, so that a detection task (healthy / faulty) still tests a gear of every
    fault and ``run`` keeps one gear per fault class."""
    strata = np.asarray(labels) if strata is None else np.asarray(strata)
    if protocol == "stratified":
        split = stratified_group_split(labels, groups, test_fraction, seed)
    elif protocol == "unit":
        if units is None:
            raise ValueError("data.protocol=unit needs the unit_id of every segment, and this "
                             "store has none (written before units existed, or a recording); "
                             "regenerate it or use data.protocol=run or stratified")
        split = unit_split(strata, units, test_fraction, seed)
    elif protocol == "run":
        split = run_split(strata, groups, units, test_fraction, seed)
    elif protocol in ("leave_loads_out", "train_low_test_high"):
        if loads is None:
            raise ValueError(f"protocol {protocol!r} needs per-segment loads")
        split = load_split(loads, test_loads=test_loads, load_threshold=load_threshold, protocol=protocol)
    elif protocol in LEAVE_OUT:
        what = LEAVE_OUT[protocol][0]
        if conditions is None or conditions.get(what) is None:
            raise ValueError(f"data.protocol={protocol} needs the {what} of every segment, and this store has none "
                             "(recordings named by their conditions, e.g. data=phm2009)")
        split = condition_split(conditions[what], (held_out or {}).get(what), seed=seed, protocol=protocol)
    else:
        raise ValueError(f"unknown data.protocol {protocol!r}; valid: {list(PROTOCOLS)}")
    for side in ("train", "test"):
        present = np.unique(np.asarray(labels)[getattr(split, side)])
        missing = sorted(set(np.unique(labels).tolist()) - set(present.tolist()))
        if missing:
            raise ValueError(f"the {side} split of protocol {protocol!r} has no segment of class(es) {missing}")
    overlap = np.intersect1d(np.asarray(groups)[split.train], np.asarray(groups)[split.test])
    if overlap.size and (protocol in ("stratified", "unit", "run") or protocol in LEAVE_OUT):
        raise AssertionError(f"groups {overlap[:5]} on both sides")  # guarded by construction
    if protocol == "unit":
        shared = np.intersect1d(np.asarray(units)[split.train], np.asarray(units)[split.test])
        if shared.size:
            raise AssertionError(f"units {shared[:5]} on both sides")  # guarded by construction
    return split


def split_groups(protocol: str, runs: np.ndarray, units: np.ndarray | None) -> np.ndarray:
    """The groups that the validation carve-out and the inner tuning folds of ``protocol`` keep
    whole: the units under ``unit`` (model selection on gears it was not fitted on), else the
    runs."""
    if protocol == "unit" and units is not None:
        return np.asarray(units)
    return np.asarray(runs)


def validation_split(labels: np.ndarray, groups: np.ndarray, train_idx: np.ndarray, fraction: float, seed: int):
    """Carve a grouped validation set out of the training indices (for checkpoint selection).

    Returns ``(fit_idx, val_idx)``; ``val_idx`` is empty when ``fraction`` is 0 or a class has
    fewer than two groups in training.
    """
    train_idx = np.asarray(train_idx)
    if fraction <= 0:
        return train_idx, train_idx[:0]
    try:
        inner = stratified_group_split(labels[train_idx], groups[train_idx], fraction, seed + 1)
    except ValueError:
        return train_idx, train_idx[:0]
    return train_idx[inner.train], train_idx[inner.test]

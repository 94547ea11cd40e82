"""The data side's steps on arrays: split, Fisher ranking and selection, scaling.

Nothing here reads a store, a config or a file, and nothing writes one: the features of every
segment go in (``F [n, C, P]``: segments x channels x features per channel, the segments already
freed of invalid ones), the model's inputs come out with everything the experiment records
(``split.json``'s content, the Fisher ranking).  :func:`prepare_arrays` chains the steps as
:func:`gearnet.training.data.prepare_data` runs them, and is tested on made-up arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gearnet.training.console import thin_test_split
from gearnet.training.splits import Split, make_split, split_groups, validation_split

__all__ = ["SplitResult", "Selected", "PreparedArrays", "split_data", "select_and_scale", "prepare_arrays"]


@dataclass(frozen=True)
class SplitResult:
    """A repeat's split of the valid segments (indices into them, not into the store).

    Attributes
    ----------
    split : Split
        Training and test indices and the protocol actually used.
    fit, val : ndarray
        The training split without / with only the grouped validation carve-out.
    groups : ndarray
        The group of every segment (units under ``protocol=unit``, else runs): what the
        validation carve-out and the tuning folds keep whole.
    thin_warning : str or None
        A warning when a class has at most one run in the test split
        (:func:`gearnet.training.console.thin_test_split`).
    """

    split: Split
    fit: np.ndarray
    val: np.ndarray
    groups: np.ndarray
    thin_warning: str | None = None


def split_data(labels: np.ndarray, runs: np.ndarray, *, class_names: Sequence[str], protocol: str = "stratified",
               test_fraction: float = 0.2, val_fraction: float = 0.0, seed: int = 0,
               loads: np.ndarray | None = None, units: np.ndarray | None = None,
               strata: np.ndarray | None = None, test_loads: Sequence[float] | None = None,
               load_threshold: float | None = None, conditions: dict[str, np.ndarray] | None = None,
               held_out: dict[str, Any] | None = None) -> SplitResult:
    """The test split (grouped by ``protocol``) and the validation carve-out of the training split.

    Parameters
    ----------
    labels, runs : ndarray
        The task's label [-] and the run of every segment.
    class_names : sequence of str
        The task's classes (for the thin-split warning).
    protocol : str
        :func:`gearnet.training.splits.make_split`'s protocol.
    test_fraction, val_fraction : float
        Shares of the test split and of the validation carve-out [-].
    seed : int
        Seed of both draws.
    loads, units, strata : ndarray, optional
        Every segment's load [the store's load unit], unit (gear set) and store class.
    test_loads, load_threshold : optional
        The load protocols' settings [the store's load unit].
    conditions, held_out : dict, optional
        Every segment's ``speed_hz`` [Hz], ``acquisition`` and ``load`` (name), and the held-out
        values of the leave-a-condition-out protocols (:func:`gearnet.training.splits.condition_split`).

    Returns
    -------
    SplitResult

    Raises
    ------
    ValueError
        A protocol that leaves a class out of a side, or needs what the data lacks.
    """
    split = make_split(protocol, labels, runs, loads, test_fraction=float(test_fraction), seed=seed,
                       test_loads=None if test_loads is None else list(test_loads),
                       load_threshold=load_threshold, units=units, strata=strata, conditions=conditions,
                       held_out=held_out)
    groups = split_groups(protocol, runs, units)
    fit, val = validation_split(labels, groups, split.train, float(val_fraction), seed)
    return SplitResult(split, fit, val, groups, thin_test_split(labels, runs, split.test, class_names))


@dataclass(frozen=True)
class Selected:
    """The Fisher ranking and selection on the training split, and the scaler fitted there.

    Attributes
    ----------
    ranking : FisherRanking
        Every candidate (channel x feature), best first (``fisher_ranking.csv``).
    selection : FeatureSelection
        The selected candidates.
    scaler : FeatureScaler
        Fitted on the selected training features.
    """

    ranking: Any
    selection: Any
    scaler: Any


def select_and_scale(F_train: np.ndarray, y_train: np.ndarray, *, names: Sequence[str], channels: Sequence[str],
                     k: int | None = None, chosen: Sequence[str] | None = None, criterion: str = "pairwise",
                     scaling: str = "standard", redundancy: str = "none", max_correlation: float = 0.95) -> Selected:
    """Fisher ranking of the training features, the top ``k`` (or the ``chosen`` names), and a
    scaler fitted on them.

    Parameters
    ----------
    F_train : ndarray
        ``[n, C, P]`` training features.
    y_train : ndarray
        Their labels [-].
    names, channels : sequence of str
        The ``P`` feature names and the ``C`` channel names.
    k : int, optional
        Features to keep (None: ``chosen``).
    chosen : sequence of str, optional
        Features chosen by name (``channel:feature`` or ``feature``).
    criterion : str
        The Fisher criterion.
    scaling : str
        ``standard``, ``robust``, ``quantile`` or ``log``.
    redundancy : str
        ``none`` (plain top ``k``), ``correlation`` or ``within_class`` (:func:`gearnet.features.select_features`).
    max_correlation : float
        The largest ``|Pearson r|`` on the training split between two selected features [-].

    Returns
    -------
    Selected

    Raises
    ------
    ValueError
        ``k`` out of range, or an unknown name.
    """
    from gearnet.features import rank_features, select_features
    from gearnet.features.standardize import FeatureScaler

    ranking = rank_features(F_train, y_train, names=list(names), channels=list(channels), criterion=criterion)
    selection = select_features(ranking, k=None if chosen is not None else int(k),
                                names=None if chosen is None else list(chosen), redundancy=redundancy,
                                max_correlation=max_correlation, features=F_train, labels=y_train)
    scaler = FeatureScaler(str(scaling)).fit(selection.apply(F_train), selection.labels)
    return Selected(ranking, selection, scaler)


@dataclass(frozen=True)
class PreparedArrays:
    """What :func:`prepare_arrays` returns.

    Attributes
    ----------
    split : SplitResult
        Indices into the rows of the features given.
    selected : Selected
        Ranking, selection and scaler (training split only).
    X : dict of str to ndarray
        Scaled selected features of ``train``, ``fit``, ``val`` and ``test`` [scaled units].
    y : dict of str to ndarray
        Their labels [-].
    """

    split: SplitResult
    selected: Selected
    X: dict[str, np.ndarray]
    y: dict[str, np.ndarray]

    def split_record(self, kept: np.ndarray | None = None, **extra: Any) -> dict[str, Any]:
        """The content of ``split.json``: the store indices of each side.

        Parameters
        ----------
        kept : ndarray, optional
            The store index of every row of the features (default: the rows themselves).
        **extra
            Further entries (``group_field``, ``seed``, ``store``, ...).

        Returns
        -------
        dict
        """
        kept = np.arange(len(self.split.groups)) if kept is None else np.asarray(kept)
        s = self.split.split
        return {**Split(kept[s.train], kept[s.test], s.protocol).as_dict(),
                "validation": kept[self.split.val].tolist(), **extra}


def prepare_arrays(F: np.ndarray, labels: np.ndarray, runs: np.ndarray, *, names: Sequence[str],
                   channels: Sequence[str], class_names: Sequence[str], k: int | None = 3,
                   chosen: Sequence[str] | None = None, criterion: str = "pairwise", scaling: str = "standard",
                   protocol: str = "stratified", test_fraction: float = 0.2, val_fraction: float = 0.0,
                   seed: int = 0, loads: np.ndarray | None = None, units: np.ndarray | None = None,
                   strata: np.ndarray | None = None, test_loads: Sequence[float] | None = None,
                   load_threshold: float | None = None, conditions: dict[str, np.ndarray] | None = None,
                   held_out: dict[str, Any] | None = None, redundancy: str = "none",
                   max_correlation: float = 0.95) -> PreparedArrays:
    """Split -> Fisher ranking and selection on the training split -> scaling, on arrays.

    Parameters
    ----------
    F : ndarray
        ``[n, C, P]`` features of the valid segments.
    labels, runs : ndarray
        The task's label [-] and the run of every segment.
    names, channels, class_names : sequence of str
        The ``P`` feature names, the ``C`` channel names, the task's classes.
    k, chosen, criterion, scaling, redundancy, max_correlation
        As :func:`select_and_scale`.
    protocol, test_fraction, val_fraction, seed, loads, units, strata, test_loads, load_threshold
    conditions, held_out
        As :func:`split_data`.

    Returns
    -------
    PreparedArrays

    Raises
    ------
    ValueError
        As :func:`split_data` and :func:`select_and_scale`.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> y = np.repeat([0, 1], 20)
    >>> F = rng.normal(size=(40, 1, 3)) + y[:, None, None] * [0.0, 3.0, 0.0]
    >>> out = prepare_arrays(F, y, np.arange(40) // 2, names=["a", "b", "c"], channels=["x"],
    ...                      class_names=["healthy", "broken"], k=1)
    >>> out.selected.selection.labels  # one channel: the feature's name alone
    ['b']
    """
    labels = np.asarray(labels, dtype=np.int64)
    split = split_data(labels, np.asarray(runs), class_names=class_names, protocol=protocol,
                       test_fraction=test_fraction, val_fraction=val_fraction, seed=seed, loads=loads,
                       units=units, strata=strata, test_loads=test_loads, load_threshold=load_threshold,
                       conditions=conditions, held_out=held_out)
    train = split.split.train
    selected = select_and_scale(F[train], labels[train], names=names, channels=channels, k=k, chosen=chosen,
                                criterion=criterion, scaling=scaling, redundancy=redundancy,
                                max_correlation=max_correlation)
    sides = {"train": train, "fit": split.fit, "val": split.val, "test": split.split.test}
    X = {side: selected.scaler.transform(selected.selection.apply(F[idx])) for side, idx in sides.items()}
    return PreparedArrays(split, selected, X, {side: labels[idx] for side, idx in sides.items()})


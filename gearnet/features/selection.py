"""Resolve ``features.k`` / ``features.names`` / ``features.channels`` into a candidate mask.

Candidates are channel x indicator pairs, channel-major (``index = channel * 13 + indicator``).

- ``channels``: ``None`` = all channels, else a list of channel names (or integer positions);
  only candidates of those channels can be selected.
- ``names``: an explicit list that overrides ``k``; each item is an indicator name (``"rms"``:
  that indicator on every allowed channel) or ``"<channel>:<indicator>"`` (one candidate).
- ``k``: keep the ``k`` best-ranked allowed candidates (needs a :class:`FisherRanking`);
  ``1 <= k <= number of allowed candidates``.
- ``redundancy``: ``none`` (the paper's plain top ``k``) or ``correlation``: walking down the
  ranking, a candidate whose absolute Pearson correlation with an already selected one exceeds
  ``max_correlation`` (on the training features given as ``features``) is skipped and the walk
  goes on, so the ``k`` kept are pairwise at most ``max_correlation`` apart.  A skipped candidate
  is recorded in :attr:`FeatureSelection.skipped` with the selected one it duplicates and their
  ``r``.  A constant column has no correlation (``numpy.corrcoef`` gives NaN): it counts as
  uncorrelated.  ``names`` chosen by hand are taken as they are (no redundancy check).
  ``within_class``: the same walk on the pooled within-class correlation (each feature minus its
  class mean, ``labels`` needed), a conditional criterion: two features that both track the class
  (every good separator of two tight classes) are not redundant for it, two copies of one number
  (``std`` and ``rms``) still are.

The selected candidates are always returned in candidate order (``indices`` increasing), so a
mask and its index list describe the same feature vector.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from gearnet.features.fisher import FisherRanking
from gearnet.features.indicators import INDICATORS

__all__ = ["REDUNDANCY", "FeatureSelection", "max_abs_correlation", "resolve_channels", "select_features"]

#: ``features.redundancy``: ``none`` (plain top k) or ``correlation`` (skip near-duplicates).
REDUNDANCY = ("none", "correlation", "within_class")


@dataclasses.dataclass(frozen=True)
class FeatureSelection:
    """The selected channel x indicator candidates."""

    mask: np.ndarray  # bool [channels, indicators]
    channels: tuple[str, ...]
    names: tuple[str, ...]
    #: candidates skipped as redundant: ``(candidate index, index of the selected candidate it
    #: correlates with, Pearson r)``, in ranking order
    skipped: tuple[tuple[int, int, float], ...] = ()
    #: ``features.max_correlation`` of a ``redundancy=correlation`` selection (None: no check)
    max_correlation: float | None = None

    @property
    def indices(self) -> np.ndarray:
        """Flat candidate indices (channel-major), increasing."""
        return np.flatnonzero(self.mask.reshape(-1))

    @property
    def labels(self) -> list[str]:
        """Names of the selected candidates in model-input order: ``channel:feature`` with more
        than one channel, else the feature names.

        Examples
        --------
        >>> import numpy as np
        >>> FeatureSelection(np.array([[True, False], [False, True]]), ("a", "b"), ("rms", "kurtosis")).labels
        ['a:rms', 'b:kurtosis']
        """
        k = len(self.names)
        multi = len(self.channels) > 1
        return [f"{self.channels[i // k]}:{self.names[i % k]}" if multi else self.names[i % k]
                for i in self.indices]

    def __len__(self) -> int:
        return int(self.mask.sum())

    def apply(self, F):
        """Select from ``F`` [n, channels, indicators] or [n, channels*indicators] -> [n, k]."""
        n_cand = self.mask.size
        shape = tuple(F.shape)
        if len(shape) == 3 and shape[1:] == self.mask.shape:
            flat = F.reshape(shape[0], n_cand)
        elif len(shape) == 2 and shape[1] == n_cand:
            flat = F
        else:
            raise ValueError(f"features have shape {shape}; expected [n, {self.mask.shape[0]}, {self.mask.shape[1]}] "
                             f"or [n, {n_cand}]")
        return flat[:, self.indices]

    def label_of(self, index: int) -> str:
        """The name of candidate ``index`` (channel-major) as :attr:`labels` writes it."""
        k = len(self.names)
        if len(self.channels) > 1:
            return f"{self.channels[index // k]}:{self.names[index % k]}"
        return self.names[index % k]

    def notes(self) -> dict[int, str]:
        """Why each candidate that is not plainly selected or below the cut was skipped:
        candidate index -> ``"skipped: |r| = ... with <name> (selected) > features.max_correlation = ..."``."""
        return {int(i): (f"skipped: |r| = {abs(r):.6f} with {self.label_of(j)} (selected) > "
                         f"features.max_correlation = {self.max_correlation:g}")
                for i, j, r in self.skipped}

    def to_dict(self) -> dict:
        """``channels``, candidate ``names``, the ``selected`` :attr:`labels` and their flat
        ``indices`` (channel-major), and the candidates ``skipped`` as redundant, as plain lists
        for JSON."""
        return {"channels": list(self.channels), "names": list(self.names), "selected": self.labels,
                "indices": self.indices.tolist(),
                "skipped": [{"name": self.label_of(i), "correlates_with": self.label_of(j), "r": float(r)}
                            for i, j, r in self.skipped]}


def resolve_channels(channels, channel_names: Sequence[str]) -> list[int]:
    """Channel names or positions -> sorted store channel indices (None = all); errors list the valid ones."""
    if channels is None:
        return list(range(len(channel_names)))
    if isinstance(channels, (str, int)):
        channels = [channels]
    out = []
    for c in channels:
        if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
            if not 0 <= c < len(channel_names):
                raise ValueError(f"channel {c} does not exist; valid channels: {list(channel_names)} "
                                 f"(or positions 0..{len(channel_names) - 1})")
            out.append(int(c))
        elif c in channel_names:
            out.append(list(channel_names).index(c))
        else:
            raise ValueError(f"channel {c!r} does not exist; valid channels: {list(channel_names)}")
    if not out:
        raise ValueError(f"features.channels is empty; valid channels: {list(channel_names)}")
    return sorted(set(out))


def _flat(features, n_candidates: int) -> np.ndarray:
    F = np.asarray(features, dtype=np.float64)
    if F.ndim == 3:
        F = F.reshape(F.shape[0], -1)
    if F.ndim != 2 or F.shape[1] != n_candidates:
        raise ValueError(f"features have shape {list(np.shape(features))}; expected the training candidates "
                         f"[n, channels, indicators] or [n, {n_candidates}]")
    return F


def max_abs_correlation(X: np.ndarray) -> float:
    """The largest absolute Pearson correlation between two different columns of ``X [n, k]``
    (``numpy.corrcoef``; a constant column counts as uncorrelated; 0 for one column).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.arange(5.0)
    >>> round(max_abs_correlation(np.c_[x, -2 * x + 1, x ** 2]), 6)
    1.0
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] < 2:
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        R = np.corrcoef(X, rowvar=False)
    R = np.nan_to_num(np.abs(R), nan=0.0)
    np.fill_diagonal(R, 0.0)
    return float(R.max())


def _check_max_correlation(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not 0.0 < float(value) <= 1.0:
        raise ValueError(f"features.max_correlation: got {value!r}; expected a number in (0, 1] "
                         "(the largest |Pearson r| allowed between two selected features, e.g. 0.95)")
    return float(value)


def select_features(
    ranking: FisherRanking | None = None,
    *,
    k: int | None = None,
    names: Sequence[str] | None = None,
    channels: Sequence[str | int] | str | None = None,
    channel_names: Sequence[str] | None = None,
    indicator_names: Sequence[str] | None = None,
    redundancy: str = "none",
    max_correlation: float = 0.95,
    features: np.ndarray | None = None,
    labels: np.ndarray | None = None,
) -> FeatureSelection:
    """Build the selection mask (see module docstring).  ``channel_names``/``indicator_names``
    default to the ranking's (``indicator_names`` to :data:`INDICATORS` without a ranking).

    ``redundancy="correlation"`` needs ``features``: the training split's candidates
    ``[n, channels, indicators]`` (or ``[n, channels * indicators]``), the ones the ranking was
    fitted on; ``within_class`` also their ``labels`` [n].  It raises when fewer than ``k``
    candidates are left once the redundant ones are skipped."""
    if redundancy not in REDUNDANCY:
        raise ValueError(f"features.redundancy: got {redundancy!r}; expected one of {list(REDUNDANCY)}")
    max_correlation = _check_max_correlation(max_correlation)
    if ranking is not None:
        channel_names = tuple(ranking.channels) if channel_names is None else tuple(channel_names)
        indicator_names = tuple(ranking.names) if indicator_names is None else tuple(indicator_names)
        if (len(channel_names), len(indicator_names)) != (len(ranking.channels), len(ranking.names)):
            raise ValueError("channel_names/indicator_names do not match the ranking's candidates")
    else:
        if channel_names is None:
            raise ValueError("select_features needs a ranking or channel_names")
        channel_names = tuple(channel_names)
        indicator_names = tuple(INDICATORS if indicator_names is None else indicator_names)
    n_ind = len(indicator_names)
    allowed_ch = resolve_channels(channels, channel_names)
    mask = np.zeros((len(channel_names), n_ind), dtype=bool)
    if names is not None:
        if isinstance(names, str):
            names = [names]
        if len(names) == 0:
            raise ValueError(f"features.names is empty; valid names: {list(indicator_names)}")
        allowed_names = [channel_names[c] for c in allowed_ch]
        for item in names:
            ch_part, _, ind = str(item).rpartition(":")
            if ind not in indicator_names:
                raise ValueError(f"unknown indicator name {ind!r} in features.names; "
                                 f"valid names: {list(indicator_names)}")
            j = indicator_names.index(ind)
            if ch_part:
                if ch_part not in allowed_names:
                    raise ValueError(f"channel {ch_part!r} in features.names item {item!r} does not exist "
                                     f"or is not selected; valid channels: {allowed_names}")
                mask[channel_names.index(ch_part), j] = True
            else:
                mask[allowed_ch, j] = True
        return FeatureSelection(mask=mask, channels=channel_names, names=indicator_names)
    n_allowed = len(allowed_ch) * n_ind
    if k is None:
        raise ValueError("features.k is required when features.names is null")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= n_allowed:
        raise ValueError(f"features.k must be an integer in [1, {n_allowed}] (the number of candidates: "
                         f"{len(allowed_ch)} channel(s) x {n_ind} indicators), got {k!r}")
    if ranking is None:
        raise ValueError("features.k needs a FisherRanking (fit on the training split)")
    if redundancy == "none":
        taken = 0
        for i in ranking.order:
            c, j = divmod(int(i), n_ind)
            if c in allowed_ch:
                mask[c, j] = True
                taken += 1
                if taken == k:
                    break
        return FeatureSelection(mask=mask, channels=channel_names, names=indicator_names)
    if features is None:
        raise ValueError(f"features.redundancy={redundancy} needs the training features (features=...)")
    F = _flat(features, mask.size)
    if redundancy == "within_class":
        if labels is None or np.shape(labels) != (F.shape[0],):
            raise ValueError(f"features.redundancy=within_class needs the {F.shape[0]} training labels (labels=...)")
        y = np.asarray(labels)
        F = F.copy()
        for c in np.unique(y):
            F[y == c] -= F[y == c].mean(axis=0)
    chosen: list[int] = []
    skipped: list[tuple[int, int, float]] = []
    for i in (int(i) for i in ranking.order):
        if i // n_ind not in allowed_ch:
            continue
        if chosen:
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.corrcoef(F[:, [i, *chosen]], rowvar=False)[0, 1:]
            r = np.nan_to_num(r, nan=0.0)
            worst = int(np.argmax(np.abs(r)))
            if abs(r[worst]) > max_correlation:
                skipped.append((i, chosen[worst], float(r[worst])))
                continue
        chosen.append(i)
        if len(chosen) == k:
            break
    if len(chosen) < k:
        raise ValueError(f"features.k={k}: only {len(chosen)} candidate(s) are left once those with |r| > "
                         f"features.max_correlation={max_correlation:g} to a better-ranked one are skipped; "
                         "lower features.k or raise features.max_correlation")
    mask.reshape(-1)[chosen] = True
    return FeatureSelection(mask=mask, channels=channel_names, names=indicator_names, skipped=tuple(skipped),
                            max_correlation=max_correlation)

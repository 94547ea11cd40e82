"""Resolve ``features.k`` / ``features.names`` / ``features.channels`` into a candidate mask.

Candidates are channel x indicator pairs, channel-major (``index = channel * 13 + indicator``).

- ``channels``: ``None`` = all channels, else a list of channel names (or integer positions);
  only candidates of those channels can be selected.
- ``names``: an explicit list that overrides ``k``; each item is an indicator name (``"rms"``:
  that indicator on every allowed channel) or ``"<channel>:<indicator>"`` (one candidate).
- ``k``: keep the ``k`` best-ranked allowed candidates (needs a :class:`FisherRanking`);
  ``1 <= k <= number of allowed candidates``.

The selected candidates are always returned in candidate order (``indices`` increasing), so a
mask and its index list describe the same feature vector.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from gearnet.features.fisher import FisherRanking
from gearnet.features.indicators import INDICATORS

__all__ = ["FeatureSelection", "resolve_channels", "select_features"]


@dataclasses.dataclass(frozen=True)
class FeatureSelection:
    """The selected channel x indicator candidates."""

    mask: np.ndarray  # bool [channels, indicators]
    channels: tuple[str, ...]
    names: tuple[str, ...]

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

    def to_dict(self) -> dict:
        """``channels``, candidate ``names``, the ``selected`` :attr:`labels` and their flat
        ``indices`` (channel-major), as plain lists for JSON."""
        return {"channels": list(self.channels), "names": list(self.names), "selected": self.labels,
                "indices": self.indices.tolist()}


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


def select_features(
    ranking: FisherRanking | None = None,
    *,
    k: int | None = None,
    names: Sequence[str] | None = None,
    channels: Sequence[str | int] | str | None = None,
    channel_names: Sequence[str] | None = None,
    indicator_names: Sequence[str] | None = None,
) -> FeatureSelection:
    """Build the selection mask (see module docstring).  ``channel_names``/``indicator_names``
    default to the ranking's (``indicator_names`` to :data:`INDICATORS` without a ranking)."""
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
    taken = 0
    for i in ranking.order:
        c, j = divmod(int(i), n_ind)
        if c in allowed_ch:
            mask[c, j] = True
            taken += 1
            if taken == k:
                break
    return FeatureSelection(mask=mask, channels=channel_names, names=indicator_names)

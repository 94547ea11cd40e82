"""Variant choices of the 13 indicators (:class:`IndicatorSettings`) and the checked construction
of a settings dataclass from a config mapping (:func:`settings_from_mapping`, shared with the gear
metrics' settings).  The indicators themselves are in :mod:`gearnet.features.indicators`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["ENTROPY_VARIANTS", "EOP_VARIANTS", "PEAK_VARIANTS", "settings_from_mapping", "IndicatorSettings"]

ENTROPY_VARIANTS = ("energy", "histogram", "wentropy")
EOP_VARIANTS = ("kurtosis", "mean")
PEAK_VARIANTS = ("abs", "max")



def settings_from_mapping(cls, values: Mapping[str, Any] | None, what: str):
    """``cls(**values)`` for a settings dataclass, ``cls()`` for None; unknown keys are a
    ValueError naming them (as ``what``) and the valid ones."""
    if values is None:
        return cls()
    values = dict(values)
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; valid: {valid}")
    return cls(**values)


@dataclasses.dataclass(frozen=True)
class IndicatorSettings:
    """Variant choices of the indicators (frozen and hashable: usable in cache keys/checkpoints).

    Parameters
    ----------
    entropy : ``"energy"`` (default) normalised-energy Shannon entropy ``-sum p ln p``,
        ``p_n = x_n^2 / sum x^2``; ``"histogram"`` Shannon entropy (nats) of the amplitude
        histogram with ``entropy_bins`` equal bins over ``[min x, max x]``; ``"wentropy"`` legacy
        MATLAB ``wentropy(x, 'shannon') = -sum x^2 ln x^2`` (amplitude-dependent).
    entropy_bins : number of histogram bins (``entropy="histogram"`` only).
    std_ddof : divisor ``N - std_ddof`` of the standard deviation; 1 (MATLAB ``std``) or 0.
    bias_corrected : skewness and kurtosis with the sample-size correction (scipy ``bias=False``,
        MATLAB flag 0) instead of the biased moment ratios.
    kurtosis_excess : subtract 3 from the kurtosis (Gaussian = 0); the default is non-excess.
        Does not affect ``operator_energy`` (always non-excess kurtosis of the TKEO).
    eop : ``"kurtosis"`` (default) non-excess kurtosis of the TKEO sequence, or ``"mean"`` its mean.
    peak : peak ``P`` used by CF, FJ and IF: ``"abs"`` = max|x| (default) or ``"max"`` = max x.
    """

    entropy: str = "energy"
    entropy_bins: int = 64
    std_ddof: int = 1
    bias_corrected: bool = False
    kurtosis_excess: bool = False
    eop: str = "kurtosis"
    peak: str = "abs"

    def __post_init__(self) -> None:
        _check_choice("entropy", self.entropy, ENTROPY_VARIANTS)
        _check_choice("eop", self.eop, EOP_VARIANTS)
        _check_choice("peak", self.peak, PEAK_VARIANTS)
        if isinstance(self.std_ddof, bool) or self.std_ddof not in (0, 1):
            raise ValueError(f"std_ddof must be 0 or 1, got {self.std_ddof!r}")
        bins = self.entropy_bins
        if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 2:
            raise ValueError(f"entropy_bins must be an integer >= 2, got {self.entropy_bins!r}")
        for name in ("bias_corrected", "kurtosis_excess"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> IndicatorSettings:
        """Build from a config mapping (e.g. ``cfg.features.variants``); unknown keys are errors."""
        return settings_from_mapping(cls, values, "indicator variant(s)")

    def to_dict(self) -> dict[str, Any]:
        """The settings as a plain dict (for checkpoints and stores; :meth:`from_mapping` reads it)."""
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> IndicatorSettings:
        """A copy with ``changes`` applied, checked as :meth:`from_mapping` checks a mapping.

        Raises
        ------
        ValueError
            An unknown key or a value out of its choices.

        Examples
        --------
        >>> IndicatorSettings().replace(std_ddof=0).std_ddof
        0
        """
        return self.from_mapping({**self.to_dict(), **changes})


def _check_choice(name: str, value: Any, valid: tuple[str, ...]) -> None:
    if value not in valid:
        raise ValueError(f"{name} must be one of {list(valid)}, got {value!r}")

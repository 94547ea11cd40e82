"""Validation of numeric settings, shared by the contact model and the dataset generator."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gearnet.utils.inputs import shown

__all__ = ["check_number"]


def check_number(section: str, key: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
                 hi: float | None = None, hi_open: bool = False, integer: bool = False,
                 what: str = "") -> float:
    """``value`` as a float (or int with ``integer``) within ``[lo, hi]`` (open ends with
    ``lo_open``/``hi_open``), else a ``ValueError`` naming ``section.key``, the value, the range
    expected and ``what`` (e.g. the unit)."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and math.isfinite(float(value))
    if ok and integer:
        ok = float(value) == int(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        rng = []
        if lo is not None:
            rng.append(f"{'>' if lo_open else '>='} {lo:g}")
        if hi is not None:
            rng.append(f"{'<' if hi_open else '<='} {hi:g}")
        kind = "an integer" if integer else "a finite number"
        raise ValueError(f"{section}.{key} = {shown(value)}: expected {kind}" +
                         (f" {' and '.join(rng)}" if rng else "") + what)
    return int(value) if integer else float(value)

"""Paths shared by tests (importable because pytest puts tests/ on sys.path)."""

from __future__ import annotations

import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
SQ_REAL = ROOT.parent / "shared" / "data" / "spectraquest-gfd"

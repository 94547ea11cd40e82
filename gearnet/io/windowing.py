"""Cutting recordings into windows, grouped into contiguous blocks for leak-free splits.

A recording of ``n`` samples is first cut into contiguous, non-overlapping **blocks** of
``block_samples`` samples; windows of ``segment_samples`` samples are then placed inside each
block with a hop of ``round(segment_samples * (1 - overlap))``, and a window never crosses a block
boundary.  Every window of a block gets the block's id (the store's ``run_id``), so a split that
is grouped on ``run_id`` can never put two windows that share samples on both sides.

Defaults: ``overlap = 0`` (non-overlapping windows) and ``block_samples = segment_samples`` when
windows do not overlap (each window is its own block: windows share no samples, so grouping adds
nothing); with ``overlap > 0`` the default block is ``DEFAULT_BLOCK_WINDOWS * segment_samples``.
Samples at the end of a block (or recording) that do not fill a whole window are dropped.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hop_samples", "resolve_block_samples", "window_starts", "block_windows", "extract_windows"]

DEFAULT_BLOCK_WINDOWS = 8


def hop_samples(segment_samples: int, overlap: float = 0.0) -> int:
    """Samples between consecutive window starts: ``round(segment_samples * (1 - overlap))``."""
    segment_samples = _check_segment(segment_samples)
    overlap = float(overlap)
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"overlap must be in [0, 1) (a fraction of the window), got {overlap!r}")
    return max(1, int(round(segment_samples * (1.0 - overlap))))


def resolve_block_samples(segment_samples: int, overlap: float = 0.0, block_samples: int | None = None) -> int:
    """The block length used: ``block_samples`` if given, else the default described above."""
    segment_samples = _check_segment(segment_samples)
    if block_samples is None:
        return segment_samples if float(overlap) == 0.0 else DEFAULT_BLOCK_WINDOWS * segment_samples
    b = int(block_samples)
    if b != block_samples or b < segment_samples:
        raise ValueError(
            f"block_samples must be an integer >= segment_samples ({segment_samples}), got {block_samples!r}"
        )
    return b


def window_starts(n_samples: int, segment_samples: int, overlap: float = 0.0) -> np.ndarray:
    """Start indices of the windows that fit in ``n_samples`` samples (no blocks)."""
    hop = hop_samples(segment_samples, overlap)
    if n_samples < segment_samples:
        return np.empty(0, dtype=np.int64)
    return np.arange(0, n_samples - segment_samples + 1, hop, dtype=np.int64)


def block_windows(
    n_samples: int,
    segment_samples: int,
    overlap: float = 0.0,
    block_samples: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Window starts and their block index within the recording.

    Returns ``(starts, blocks)``, both int64 of the same length, in increasing start order.
    Blocks that cannot hold one whole window (the recording's tail) produce no windows.
    """
    segment_samples = _check_segment(segment_samples)
    hop = hop_samples(segment_samples, overlap)
    block = resolve_block_samples(segment_samples, overlap, block_samples)
    n_samples = int(n_samples)
    starts, blocks = [], []
    for b, b0 in enumerate(range(0, n_samples, block)):
        b1 = min(b0 + block, n_samples)
        s = np.arange(b0, b1 - segment_samples + 1, hop, dtype=np.int64)
        starts.append(s)
        blocks.append(np.full(s.size, b, dtype=np.int64))
    if not starts:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    return np.concatenate(starts), np.concatenate(blocks)


def extract_windows(signals: np.ndarray, starts: np.ndarray, segment_samples: int) -> np.ndarray:
    """Windows of a ``[samples, channels]`` recording as float32 ``[n, channels, segment_samples]``."""
    x = np.asarray(signals)
    if x.ndim != 2:
        raise ValueError(f"signals must be [samples, channels], got shape {x.shape}")
    starts = np.asarray(starts, dtype=np.int64)
    if starts.size == 0:
        return np.empty((0, x.shape[1], segment_samples), np.float32)
    if starts.min() < 0 or starts.max() + segment_samples > x.shape[0]:
        raise ValueError("window starts out of range of the recording")
    view = np.lib.stride_tricks.sliding_window_view(x, segment_samples, axis=0)  # [S-W+1, C, W]
    return np.ascontiguousarray(view[starts], dtype=np.float32)


def _check_segment(segment_samples) -> int:
    try:
        s = int(segment_samples)
    except (TypeError, ValueError):
        raise ValueError(f"segment_samples must be a positive integer, got {segment_samples!r}") from None
    if s != segment_samples or s < 2:
        raise ValueError(f"segment_samples must be an integer >= 2, got {segment_samples!r}")
    return s

"""Smallest and largest entry over a short last axis, and a clip, for the batched environments.

numpy reduces a short contiguous last axis (a team's cables, its UAV pairs, the cable-obstacle
pairs) row by row: ``a.min(axis=-1)`` costs 150-400 us for 4096 rows of 3 to 15 entries on this
machine, where folding ``np.minimum`` over the axis's few columns gives the same values in
5-40 us. A batched environment step makes several such reductions, so they were a sizeable
share of it (``benchmarks/vector_step.py``).

The values are exactly numpy's, NaN included (``np.minimum``/``np.maximum`` propagate it as
``min``/``max`` do); an empty axis falls back to numpy, which raises as usual.
"""

from __future__ import annotations

import numpy as np

# above this many entries numpy's own reduction is as fast as the fold
_SHORT = 32


def min_last(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=-1)``, fast for a short last axis."""
    return _fold(np.minimum, a)


def max_last(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=-1)``, fast for a short last axis."""
    return _fold(np.maximum, a)


def clip(x, lo, hi):
    """``np.clip(x, lo, hi)`` for small arrays: np.clip costs ~10 us of dtype checks there, the
    two ufuncs ~1 us (NaN propagates as in np.clip)."""
    return np.minimum(np.maximum(x, lo), hi)


def _fold(op: np.ufunc, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    size = a.shape[-1] if a.ndim else 0
    if a.ndim < 2 or not 1 < size <= _SHORT:  # a scalar result needs no fold
        return op.reduce(a, axis=-1)
    out = op(a[..., 0], a[..., 1])
    for k in range(2, size):
        op(out, a[..., k], out=out)
    return out

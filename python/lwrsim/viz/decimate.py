"""Lines reduced to what the pixels can show: per column of the plot, the first
sample, the minimum and the maximum (a min/max envelope), so every peak stays
and a 10 001-sample line on a 1000-pixel axis is drawn from ~3000 points."""

from __future__ import annotations

import numpy as np

# Columns of a plot about 1000 pixels wide.
ENVELOPE_COLUMNS = 1000


def envelope_indices(n: int, columns: int = ENVELOPE_COLUMNS, y: np.ndarray | None = None) -> np.ndarray:
    """Sample indices that keep, per column of `columns` equal slices, the first,
    the minimum and the maximum of y (all of them when n is small): what a line
    drawn at that width shows, peaks included. y may be (n, m): every column's
    extremes are kept, so the traces of one figure share their times."""
    if n <= 3 * columns:
        return np.arange(n)
    if y is None:
        return np.unique(np.linspace(0, n - 1, 3 * columns).astype(int))
    y = y.reshape(n, -1)
    edges = np.linspace(0, n, columns + 1).astype(int)
    keep = [edges[:-1], np.array([n - 1])]
    for a in y.T:
        keep.append(_arg_reduce(a, edges, np.argmin))
        keep.append(_arg_reduce(a, edges, np.argmax))
    return np.unique(np.concatenate(keep))


def _arg_reduce(a: np.ndarray, edges: np.ndarray, fn) -> np.ndarray:
    """Index of fn (argmin or argmax) within each slice [edges[i], edges[i+1])."""
    width = int(np.max(np.diff(edges)))
    n = len(a)
    idx = edges[:-1, None] + np.arange(width)[None, :]
    valid = idx < edges[1:, None]
    idx = np.minimum(idx, n - 1)
    vals = a[idx]
    vals = np.where(valid, vals, np.inf if fn is np.argmin else -np.inf)
    return edges[:-1] + fn(vals, axis=1)

"""Looking at figures: where a trace's colour is drawn, read from the pixels (a PNG
file or a figure drawn here), so figure tests check what is on them, not only that
a file exists."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgb

TOLERANCE = 0.06  # per channel (0..1): the line's own colour, antialiased edges left out


def image(fig_or_png) -> np.ndarray:
    """RGB (H, W, 3) in 0..1 of a PNG file or of a matplotlib Figure drawn by Agg."""
    if hasattr(fig_or_png, "savefig"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig_or_png)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    from matplotlib.image import imread

    return imread(fig_or_png)[..., :3]


def colour_mask(img: np.ndarray, colour) -> np.ndarray:
    """Pixels of `colour` (any matplotlib colour: "C0", "#d62728", ...)."""
    return np.all(np.abs(img - np.array(to_rgb(colour))) < TOLERANCE, axis=-1)


def axes_box(fig, ax) -> tuple[slice, slice]:
    """Rows and columns of the image that `ax` covers (after the figure is drawn)."""
    x0, y0, x1, y1 = ax.get_window_extent().extents
    h = int(round(fig.get_size_inches()[1] * fig.dpi))
    return slice(int(h - y1) + 2, int(h - y0) - 2), slice(int(x0) + 2, int(x1) - 2)


def trace_slope(mask: np.ndarray) -> float:
    """Correlation of a trace's height with its column: +1 a line rising left to
    right, -1 a falling one (image rows grow downward)."""
    rows, cols = np.nonzero(mask)
    return float(np.corrcoef(cols, -rows)[0, 1])


def blend_mask(img: np.ndarray, colour, coverage: float = 0.4) -> np.ndarray:
    """Pixels of `colour` drawn over white with at least `coverage` of the pixel
    (an anti-aliased line a pixel wide rarely covers a whole pixel): on the segment
    from white to the colour, within the tolerance, at least `coverage` along it."""
    c = np.array(to_rgb(colour))
    d = c - 1.0
    a = np.clip(((img - 1.0) @ d) / (d @ d), 0.0, 1.0)
    off = np.abs(img - (1.0 + a[..., None] * d)).max(axis=-1)
    return (a >= coverage) & (off < TOLERANCE)

"""The rules every input meets before anything is allocated, run or written.

- Sizes: the core's limits (``LIMITS``) and its checked sample count
  (``sample_count``): one rule in Rust, used by the loop, the reference sampler
  and the scenario checks alike. Over a limit: :class:`LimitError`, naming the
  field and the limit.
- Names: a scenario's or robot's name becomes part of a path; :func:`check_name`
  refuses path separators, ``..`` and other things that are not a name.
- Messages: :func:`quote` shortens what an error message echoes of the input.
- Cores: :func:`usable_cores`, what a study's workers and the drawing
  processes are capped at.
"""

from __future__ import annotations

import os
import re
from typing import Any

from ._core import LIMITS, LimitError, sample_count

__all__ = [
    "LIMITS",
    "LimitError",
    "sample_count",
    "check_name",
    "check_figure_size",
    "quote",
    "NAME_RULE",
    "usable_cores",
]


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, e.g. under taskset or
    a container's cpuset; the core's worker pool counts the same way), not every
    core of the machine."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# Letters, digits, '_', '-', '.', '+'; starting with a letter or digit; at most 64.
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
NAME_RULE = "1 to 64 letters, digits, '_', '-', '.' or '+', starting with a letter or digit"


def check_name(value: Any) -> str | None:
    """None if `value` is a usable name, else what is wrong with it."""
    if not isinstance(value, str) or not value:
        return f"expected a name ({NAME_RULE}), got {quote(value)}"
    if not _NAME.fullmatch(value) or ".." in value:
        return f"{quote(value)} is not a name: expected {NAME_RULE} (no path separators, no '..')"
    return None


def check_figure_size(stem: str, fig, dpi: int) -> None:
    """Refuses a figure whose image would exceed LIMITS["max_figure_pixels"], before it is drawn."""
    check_figure_pixels(stem, fig.get_size_inches(), dpi)


def check_figure_pixels(stem: str, size_in, dpi: int) -> None:
    """Refuses a figure of `size_in` (inches) whose image at `dpi` would exceed
    LIMITS["max_figure_pixels"]."""
    w, h = (float(x) * dpi for x in size_in)
    if w * h > LIMITS["max_figure_pixels"]:
        err = LimitError(
            f"output.dpi: figure {stem!r} would be {w:.0f} x {h:.0f} pixels at {dpi} dpi, more than the limit of "
            f"{LIMITS['max_figure_pixels']} pixels: lower output.dpi"
        )
        err.field = "output.dpi"
        raise err


def quote(value: Any, limit: int = 80) -> str:
    """repr(value), cut to about `limit` characters (a message never echoes megabytes)."""
    if isinstance(value, (list, tuple, dict, str, bytes)) and len(value) > limit:
        # Avoid building the repr of a huge container just to cut it.
        head = value[: limit // 2] if not isinstance(value, dict) else dict(list(value.items())[:4])
        text = repr(head)[:limit]
        return f"{text}... ({type(value).__name__} of {len(value)})"
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"

"""`lwrsim animate`: a run rendered offscreen to MP4 (H.264) or GIF, by the
output's extension, through imageio-ffmpeg (which ships its own ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LwrsimError
from ..output.writer import check_file, output_files
from .frames import sample_times
from .render import RenderError, Replay

FORMATS = {".mp4": "libx264", ".gif": "gif"}


class AnimateError(LwrsimError, ValueError):
    """Bad options or an output that cannot be written."""


def parse_size(text: str) -> tuple[int, int]:
    """'960x540' -> (960, 540); even sizes (H.264 needs them), 16..3840."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise AnimateError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 960x540") from None
    for label, v in (("width", w), ("height", h)):
        if not 16 <= v <= 3840 or v % 2:
            raise AnimateError(f"--size {text!r}: {label} must be even and within 16..3840 pixels, got {v}")
    return w, h


def animate(result, out: str | Path | None = None, fps: float = 30.0, speed: float = 1.0,
            size: tuple[int, int] | str = (960, 540), progress=None, force: bool = False) -> Path:
    """Renders the run to `out` (default RUN_DIR/animation.mp4); returns the path.

    fps: frames per second of the video; speed: how much faster than real time
    the run plays. The file is written whole or not at all (lwrsim.output.writer); an
    existing file is replaced only with force=True."""
    if isinstance(size, str):
        size = parse_size(size)
    width, height = size
    if not (np.isfinite(fps) and 1 <= fps <= 240):
        raise AnimateError(f"--fps: expected 1..240 frames per second, got {fps}")
    if not (np.isfinite(speed) and speed > 0):
        raise AnimateError(f"--speed: expected a number > 0 (1 = real time), got {speed}")
    if out is None:
        if result.out_dir is None:
            raise AnimateError("no output file: give out= (the result has no run directory)")
        out = Path(result.out_dir) / "animation.mp4"
    out = Path(out)
    ext = out.suffix.lower()
    if ext not in FORMATS:
        raise AnimateError(f"{out}: unknown video format {ext or '(none)'!r}; expected .mp4 (H.264) or .gif "
                           "(or .png for a still)")
    if not out.parent.is_dir():
        raise AnimateError(f"{out}: the folder {out.parent} does not exist")
    check_file(out, force)  # refused before the rendering, not after it

    import imageio_ffmpeg

    frames = sample_times(result.arrays["t"], fps, speed)
    with Replay(result, width, height) as replay, output_files([out], force) as (tmp_path,):
        tmp = str(tmp_path)
        if ext == ".gif":
            # One palette for the whole clip (ffmpeg's two-pass filter).
            params = ["-vf", "split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=bayer",
                      "-loop", "0"]
            writer = imageio_ffmpeg.write_frames(tmp, (width, height), fps=fps, codec="gif", pix_fmt_out="rgb8",
                                                 macro_block_size=1, output_params=params, quality=None,
                                                 ffmpeg_log_level="error")
        else:
            writer = imageio_ffmpeg.write_frames(tmp, (width, height), fps=fps, codec="libx264",
                                                 pix_fmt_out="yuv420p", macro_block_size=2, quality=7,
                                                 output_params=["-preset", "veryfast", "-movflags", "+faststart"],
                                                 ffmpeg_log_level="error")
        writer.send(None)
        for i, k in enumerate(frames):
            writer.send(np.ascontiguousarray(replay.frame(int(k))))
            if progress:
                progress(i + 1, len(frames))
        writer.close()
    return out


def still(result, out: str | Path, at: float | None = None, size: tuple[int, int] | str = (960, 540),
          force: bool = False) -> Path:
    """One antialiased frame as a PNG: the run at time `at` (s; default the
    middle of the run); an existing file is replaced only with force=True."""
    from PIL import Image

    if isinstance(size, str):
        size = parse_size(size)
    out = Path(out)
    if out.suffix.lower() != ".png":
        raise AnimateError(f"{out}: a still is written as .png")
    t = result.arrays["t"]
    at = float((t[0] + t[-1]) / 2 if at is None else at)
    if not (t[0] <= at <= t[-1]):
        raise AnimateError(f"--at {at:g}: outside the run, {t[0]:g} .. {t[-1]:g} s")
    if not out.parent.is_dir():
        raise AnimateError(f"{out}: the folder {out.parent} does not exist")
    check_file(out, force)  # the options first, then the target, before the rendering
    k = int(np.clip(np.searchsorted(t, at + 1e-12, side="right") - 1, 0, len(t) - 1))
    with Replay(result, *size, antialias=4) as replay:
        img = replay.frame(k)
    with output_files([out], force) as (tmp,):
        Image.fromarray(img).save(tmp, format="PNG", optimize=True)
    return out


__all__ = ["animate", "still", "AnimateError", "RenderError", "parse_size"]

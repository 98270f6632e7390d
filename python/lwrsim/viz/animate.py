"""`lwrsim animate`: a run rendered offscreen to MP4 (H.264) or GIF, by the
output's extension. MP4 through imageio-ffmpeg (which ships its own ffmpeg), the
`video` extra; GIF through Pillow, a dependency, so a GIF needs no extra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LwrsimError, MissingExtraError
from ..output.writer import check_file, output_files
from .frames import sample_times
from .render import RenderError, Replay

FORMATS = {".mp4": "libx264", ".gif": "gif"}
GIF_MEMORY = 2**30
"""Bytes of palette frames a GIF may hold while it is written (Pillow writes the
frames at the end): one byte a pixel a frame; longer clips are MP4's."""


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


def animate(
    result,
    out: str | Path | None = None,
    fps: float = 30.0,
    speed: float = 1.0,
    size: tuple[int, int] | str = (960, 540),
    progress=None,
    force: bool = False,
) -> Path:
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
        raise AnimateError(
            f"{out}: unknown video format {ext or '(none)'!r}; expected .mp4 (H.264) or .gif (or .png for a still)"
        )
    if not out.parent.is_dir():
        raise AnimateError(f"{out}: the folder {out.parent} does not exist")
    check_file(out, force)  # refused before the rendering, not after it

    frames = sample_times(result.arrays["t"], fps, speed)
    if ext == ".gif":
        if len(frames) * width * height > GIF_MEMORY:
            raise AnimateError(
                f"{out}: {len(frames)} frames of {width}x{height} are beyond "
                f"{GIF_MEMORY // 2**20} MiB for a GIF; write an MP4, or lower --size or --fps"
            )
        writer = None
    else:
        writer = _ffmpeg(out)
    with Replay(result, width, height) as replay, output_files([out], force) as (tmp_path,):
        if writer is None:
            _write_gif(tmp_path, replay, frames, fps, progress)
            return out
        tmp = str(tmp_path)
        encoder = writer.write_frames(
            tmp,
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=2,
            quality=7,
            output_params=["-preset", "veryfast", "-movflags", "+faststart"],
            ffmpeg_log_level="error",
        )
        encoder.send(None)
        for i, k in enumerate(frames):
            encoder.send(np.ascontiguousarray(replay.frame(int(k))))
            if progress:
                progress(i + 1, len(frames))
        encoder.close()
    return out


def _ffmpeg(out: Path):
    """imageio_ffmpeg, or the error that names the extra that installs it."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise MissingExtraError(
            f"{out}: an MP4 (H.264) needs ffmpeg, from the video extra: pip install 'lwrsim[video]' (in a "
            "checkout: pip install '.[video]'); a GIF (--out NAME.gif) or a still (--out NAME.png) needs no extra"
        ) from None
    return imageio_ffmpeg


def _write_gif(path: Path, replay, frames: np.ndarray, fps: float, progress) -> None:
    """The frames as a looping GIF, with Pillow: one 256-colour palette for the
    whole clip (from up to 8 frames spread over it, so that colours do not jump
    from frame to frame), no dithering (a still background stays still)."""
    from PIL import Image

    picks = np.unique(np.linspace(0, len(frames) - 1, min(8, len(frames))).round().astype(int))
    sample = np.concatenate([replay.frame(int(frames[i])) for i in picks], axis=0)
    palette = Image.fromarray(sample).quantize(colors=256, method=Image.Quantize.MEDIANCUT)

    def quantized():
        for i, k in enumerate(frames):
            yield Image.fromarray(np.ascontiguousarray(replay.frame(int(k)))).quantize(
                palette=palette, dither=Image.Dither.NONE
            )
            if progress:
                progress(i + 1, len(frames))

    images = quantized()
    first = next(images)
    first.save(path, format="GIF", save_all=True, append_images=images, duration=1000.0 / fps, loop=0)


def still(
    result, out: str | Path, at: float | None = None, size: tuple[int, int] | str = (960, 540), force: bool = False
) -> Path:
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

"""The one writer of output directories (runs, comparisons, references).

A directory is written into a hidden temporary sibling (``.NAME.partial-XXXX``)
and renamed into place when every file is in it: a reader, or a run killed
half-way, never sees a directory that looks complete and is not. The finished
directory holds a marker file, ``.lwrsim-run``, that tells a previous output of
lwrsim from any other directory:

- a target that does not exist, or is an empty directory, is written;
- a target holding a previous output is replaced only with ``force=True``;
- anything else (a file, a non-empty directory that is not an output) is refused.

Files get the mode the umask allows (0666 & ~umask), directories 0777 & ~umask,
as any file a program writes.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

MARKER = ".lwrsim-run"


class OutputError(ValueError):
    """An output directory that cannot be written, and why (names the path)."""


def umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def is_output(path: Path) -> bool:
    """Whether `path` is a directory lwrsim wrote (a run, comparison or reference)."""
    return (Path(path) / MARKER).is_file()


def check_target(out: str | Path, force: bool = False, create: bool = False) -> Path:
    """Refuses, before any work is done, a target that would be refused at the end.
    Creates its parent folders only with `create` (when the writing starts), so a
    run refused later leaves no empty folders behind. Returns the target as a Path."""
    out = Path(out)
    if out.name in ("", ".", ".."):
        raise OutputError(f"{out}: an output directory needs a name of its own")
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise OutputError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not is_output(out):
            raise OutputError(f"{out}: exists, is not empty and is not an lwrsim output directory: "
                              "choose another --out (nothing was written)")
        if not force:
            raise OutputError(f"{out}: holds a previous output: pass --force (force=True) to replace it")
    # The nearest folder that exists is where the new ones would be made.
    existing = out.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{existing}: exists and is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{existing}: not writable")
    if create:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(f"{out.parent}: exists and is not a directory") from None
    return out


@contextmanager
def output_directory(out: str | Path, kind: str, force: bool = False) -> Iterator[Path]:
    """Yields a fresh temporary directory to write into; on leaving the block
    without an exception, renames it to `out` (replacing a previous output when
    `force`). On any exception, or a signal turned into one, the temporary
    directory is removed and `out` is left as it was."""
    out = check_target(out, force, create=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        os.chmod(tmp, 0o777 & ~umask())  # mkdtemp makes 0700
        yield tmp
        (tmp / MARKER).write_text(json.dumps({"kind": kind}) + "\n")
        _move_into_place(tmp, check_target(out, force))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _move_into_place(tmp: Path, out: Path) -> None:
    if not out.exists():
        os.rename(tmp, out)
        return
    if not any(out.iterdir()):
        os.rmdir(out)
        os.rename(tmp, out)
        return
    # A previous output (check_target allowed it): set it aside, move the new one
    # in, then delete the old one. At every moment `out` is absent or complete.
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.rmdir(old)
    os.rename(out, old)
    try:
        os.rename(tmp, out)
    except BaseException:
        os.rename(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)

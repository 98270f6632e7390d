"""The one writer of outputs: directories (runs, comparisons, references,
studies, identifications, excitations) and files (exported URDF/MJCF, reports,
videos, stills). Every command that writes goes through it.

A directory is written into a hidden temporary sibling (``.NAME.partial-XXXX``)
and renamed into place when every file is in it: a reader, or a run killed
half-way, never sees a directory that looks complete and is not. The finished
directory holds a marker file, ``.lwrsim-run``, that tells a previous output of
lwrsim from any other directory:

- a target that does not exist, or is an empty directory, is written;
- a target holding a previous output is replaced only with ``force=True``;
- anything else (a file, a non-empty directory that is not an output) is refused.

A file (`output_files`) is written the same way: into a hidden temporary
sibling (``.NAME.partial-XXXX``), renamed onto its name when the writing has
finished; several files of one command are renamed together, after all of them
are written (all or none). An existing file is replaced only with ``force=True``,
and never a file an lwrsim output directory holds (its marker lists them: a run's
robot.toml or scenario.toml replaced by an export would leave a run that no
longer loads).

Files get the mode the umask allows (0666 & ~umask), directories 0777 & ~umask,
as any file a program writes.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from ..errors import LwrsimError

MARKER = ".lwrsim-run"


class OutputError(LwrsimError, ValueError):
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
            raise OutputError(
                f"{out}: exists, is not empty and is not an lwrsim output directory: "
                "choose another --out (nothing was written)"
            )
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
        files = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
        (tmp / MARKER).write_text(json.dumps({"kind": kind, "files": files}) + "\n")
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


# The files of an output written before the marker listed them.
_OUTPUT_FILES = {
    MARKER,
    "scenario.toml",
    "summary.json",
    "timeseries.npz",
    "timeseries.csv",
    "robot.toml",
    "robot.urdf",
    "model_error_robot.toml",
    "versions.json",
    "model.xml",
    "timeseries.mat",
    "comparison.json",
    "study.toml",
    "table.csv",
    "table.parquet",
    "reference.npz",
    "reference.csv",
    "identification.json",
    "excitation.toml",
    "trajectory.csv",
}


def _output_member(path: Path) -> Path | None:
    """The lwrsim output directory that holds `path` as one of its own files, if any."""
    for parent in path.parents:
        if is_output(parent):
            try:
                listed = set(json.loads((parent / MARKER).read_text()).get("files", []))
            except (OSError, ValueError, AttributeError):
                listed = set()
            rel = str(path.relative_to(parent))
            return parent if rel in listed or rel in _OUTPUT_FILES or path.name == MARKER else None
    return None


def check_file(out: str | Path, force: bool = False) -> Path:
    """Refuses, before any work is done, a file target that would be refused at
    the end: a directory, an existing file without `force`, a file of an lwrsim
    output directory (even with force), a folder that cannot be written."""
    out = Path(out)
    if out.name in ("", ".", ".."):
        raise OutputError(f"{out}: an output file needs a name")
    if out.is_dir() and not out.is_symlink():
        raise OutputError(f"{out}: is a directory (expected a file name)")
    owner = _output_member(Path(os.path.abspath(out)))
    if owner is not None:
        raise OutputError(
            f"{out}: is one of the files of the lwrsim output {owner} (replacing it would break that "
            "output): choose another file (nothing was written)"
        )
    if (out.exists() or out.is_symlink()) and not force:
        raise OutputError(f"{out}: exists: pass --force (force=True) to replace it (nothing was written)")
    existing = out.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{existing}: exists and is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{existing}: not writable")
    return out


@contextmanager
def output_files(targets: Sequence[str | Path], force: bool = False) -> Iterator[list[Path]]:
    """Yields one temporary path per target (a hidden sibling, suffix kept) to
    write into; when the block ends without an exception, every target is checked
    again and the temporary files are renamed onto them, together. On any
    exception, or a signal turned into one, the temporary files are removed and
    the targets are left as they were (all or none)."""
    paths = [check_file(t, force) for t in targets]
    if len({os.path.abspath(p) for p in paths}) != len(paths):
        raise OutputError(f"the same file is named twice: {', '.join(str(p) for p in paths)}")
    tmps: list[Path] = []
    try:
        for p in paths:
            try:
                p.parent.mkdir(parents=True, exist_ok=True)
            except FileExistsError:
                raise OutputError(f"{p.parent}: exists and is not a directory") from None
            fd, name = tempfile.mkstemp(prefix=f".{p.stem}.partial-", suffix=p.suffix, dir=p.parent)
            os.close(fd)
            tmps.append(Path(name))
            os.chmod(name, 0o666 & ~umask())  # mkstemp makes 0600: the usual mode
        yield list(tmps)
        for p in paths:
            check_file(p, force)
        for done, p in zip(tmps, paths):
            os.replace(done, p)
    except BaseException:
        for left in tmps:
            if left.exists():
                left.unlink()
        raise

"""The built-in robot and scenario files, and how a name or a path finds one."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path


@functools.cache
def _folder(kind: str):
    """The package's folder of built-in files of a kind (looked up once: every run
    resolves its scenario and robot names)."""
    return resources.files("lwrsim") / "data" / kind


def builtin(kind: str) -> list[str]:
    """Names of the built-in files of a kind ("robots" or "scenarios")."""
    folder = _folder(kind)
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def resolve(kind: str, name_or_path: str | Path, error: type[Exception]) -> Path:
    """A path as given (when it looks like one), or the built-in file of that name.
    `error` is raised with a message naming what was looked for."""
    singular = kind[:-1]
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or len(p.parts) > 1:
        if not p.is_file():
            raise error(f"{p}: no such {singular} file")
        return p
    candidate = _folder(kind) / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise error(
            f"unknown {singular} {str(name_or_path)!r}: not a file, and not one of the built-in {kind} "
            f"({', '.join(builtin(kind))})"
        )
    return Path(str(candidate))

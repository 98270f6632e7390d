"""The TOML reader: the standard library's tomllib from Python 3.11, its backport
tomli on Python 3.10 (a dependency there), and the one way a project file is read
(a robot, scenario, study or bounds file): its errors name the file."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["tomllib", "read_toml", "plain_copy"]


def plain_copy(doc: Any) -> Any:
    """A deep copy of plain data: a parsed TOML document or a checked scenario (dicts,
    lists and tuples of immutable scalars). What copy.deepcopy gives such data, several
    times faster: it has no shared or cyclic parts, so no memo is kept, and a scalar
    is kept as it is without a call."""
    if isinstance(doc, dict):
        return {k: plain_copy(v) if type(v) in _CONTAINERS else v for k, v in doc.items()}
    if isinstance(doc, list):
        return [plain_copy(v) if type(v) in _CONTAINERS else v for v in doc]
    if isinstance(doc, tuple):
        return tuple(plain_copy(v) if type(v) in _CONTAINERS else v for v in doc)
    return doc


_CONTAINERS = frozenset((dict, list, tuple))


# Documents already parsed, by their text (read each time: a changed file is
# parsed again): a run reads its scenario twice; a copy is handed out each time.
_parsed: dict[str, dict] = {}
_MAX_PARSED = 64


def read_toml(path: str | Path, error: type[Exception]) -> dict:
    """The TOML document at `path` (a fresh copy, the caller's to change); `error`
    ("<path>: not valid TOML: ..." or "<path>: cannot be read: ...") when it is not one."""
    path = Path(path)
    try:
        text = path.read_text()
        doc = _parsed.get(text)
        if doc is None:
            doc = tomllib.loads(text)
            if len(_parsed) >= _MAX_PARSED:
                _parsed.clear()
            _parsed[text] = doc
        return plain_copy(doc)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{path}: cannot be read: {e}") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML: the input is nested too deeply to be read") from None

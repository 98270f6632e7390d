"""The TOML reader: the standard library's tomllib from Python 3.11, its backport
tomli on Python 3.10 (a dependency there), and the one way a project file is read
(a robot, scenario, study or bounds file): its errors name the file."""

from __future__ import annotations

import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["tomllib", "read_toml"]


def read_toml(path: str | Path, error: type[Exception]) -> dict:
    """The TOML document at `path`; `error` ("<path>: not valid TOML: ..." or
    "<path>: cannot be read: ...") when it is not one."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{path}: cannot be read: {e}") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML: the input is nested too deeply to be read") from None

"""The one base of the package's errors, and the command line's error boundary.

Every error lwrsim raises for a user's mistake (a bad file, option, output place,
a run that cannot be done) is an `LwrsimError`: the package's own classes derive
from it (each also keeps the built-in class it always was, ValueError or
RuntimeError, so ``except ValueError`` still catches it). The core's classes
(`lwrsim._core.ModelError`, ... : raised by the Rust extension) cannot derive from
a Python class; `USER_ERRORS` lists them beside it. `lwrsim.cli.app.main` reports
exactly these, and OSError, as ``lwrsim: error: ...`` (exit 2); anything else is a
bug in lwrsim and is reported as one (the traceback and a request to report it).
"""

from __future__ import annotations

from . import _core


class LwrsimError(Exception):
    """The base of every error of the lwrsim package (docs/bad-input.md)."""


class UsageError(LwrsimError, ValueError):
    """A command-line option or an argument of the API that cannot be used, naming it."""


class ControllerObjectError(LwrsimError, ValueError):
    """A Python controller named by "module:attribute" that cannot be used: a bad
    name, a missing file or attribute, an import that failed, or an object that
    is not a controller."""


class MissingExtraError(LwrsimError, ImportError):
    """An optional part of lwrsim asked for without the extra that installs it;
    the message names the extra (`pip install 'lwrsim[EXTRA]'`)."""


CORE_ERRORS: tuple[type[BaseException], ...] = (
    _core.ModelError,
    _core.TrajectoryError,
    _core.ControlError,
    _core.PlantError,
    _core.ConfigError,
    _core.LimitError,
    _core.IgmError,
    _core.SingularInertiaError,
    _core.SimulationError,
)
"""The core's exception classes (crates/lwrsim-py/src/errors.rs)."""

USER_ERRORS: tuple[type[BaseException], ...] = (LwrsimError, *CORE_ERRORS, OSError)
"""What the command line reports as a user's mistake; anything else is a bug."""

__all__ = ["LwrsimError", "UsageError", "ControllerObjectError", "MissingExtraError", "CORE_ERRORS", "USER_ERRORS"]

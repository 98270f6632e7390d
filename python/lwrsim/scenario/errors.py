"""The error of a scenario that cannot be run."""

from __future__ import annotations

from ..errors import LwrsimError


class ScenarioError(LwrsimError, ValueError):
    """A scenario that cannot be run, and why (names the file and the field).
    `errors` lists every mistake found (one message each); str() joins them, one
    per line."""

    def __init__(self, message: str = ""):
        super().__init__(message)
        self.errors = [message]

    @classmethod
    def collect(cls, errors: list[str]) -> ScenarioError:
        e = cls("\n".join(errors))
        e.errors = list(errors)
        return e

"""The `lwrsim` command: its parser, made of one module per group of commands (model.py, run.py, identification.py, viz.py, study.py), and `main`, the one error boundary."""

from __future__ import annotations

import argparse
import sys

from .._core import __version__
from ..errors import USER_ERRORS
from . import identification, model, run, study, viz


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="lwrsim", description="Simulator of a controlled KUKA LWR 4 and other serial arms."
    )
    p.add_argument("--version", action="version", version=f"lwrsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for group in (model, run, identification, viz, study):
        group.add_commands(sub)
    return p


BUG_REPORT = (
    "lwrsim: internal error: the traceback above is a bug in lwrsim, not a mistake in your input; "
    "please report it with the command that gave it"
)


def _describe(e: BaseException) -> str:
    if isinstance(e, OSError) and e.strerror:
        where = f"{e.filename}: " if e.filename is not None else ""
        text = f"{where}{e.strerror}"
    else:
        text = str(e) or type(e).__name__
    # A message never echoes megabytes of input.
    return text if len(text) <= 2000 else text[:2000] + f"... ({len(text)} characters)"


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by a subprocess test
    raise SystemExit(128 + signum)  # unwinds: a half-written output is removed


def _warning_line(message, category, filename, lineno, line=None) -> str:
    """Warnings of the command (a URDF read with an assumption, ...) as one line each."""
    return f"lwrsim: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """The command line; every error a user can cause (lwrsim.errors.USER_ERRORS)
    ends here as one line on stderr and exit status 2, Ctrl-C as one line and
    130; any other exception is a bug: its traceback, a line saying so, status 1."""
    import signal
    import warnings

    warnings.formatwarning = _warning_line

    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (main() called from a test thread)
        pass
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except KeyboardInterrupt:
        print("lwrsim: interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as e:
        # The one error boundary (lwrsim.errors): the package's errors, the core's and
        # the system's, one line per mistake (a scenario file reports all at once).
        for line in _describe(e).splitlines() or [""]:
            print(f"lwrsim: error: {line}", file=sys.stderr)
        return 2
    except Exception:
        # Anything else is a bug: said so, with its traceback, never as a user's error.
        import traceback

        traceback.print_exc()
        print(BUG_REPORT, file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())

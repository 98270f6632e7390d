"""The `lwrsim` command: the parser and the one error boundary (`main.py`), and one module per group of commands."""

from .app import main

__all__ = ["main"]

"""What lwrsim writes and reads back: the one writer of outputs (writer.py:
temporary siblings renamed into place, all or none, nothing overwritten without
force), a run's `Result` and its run directory (result.py), the run directory read
back (reader.py) and the one reader of .npz files (npzread.py)."""

from .reader import RunDirError, load_run
from .result import Result
from .writer import OutputError

__all__ = ["OutputError", "Result", "RunDirError", "load_run"]

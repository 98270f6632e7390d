"""The one reader of .npz files (measurements for `identify`, a run's
timeseries.npz): every size is checked before anything is allocated.

An .npz is a zip archive of .npy arrays. Before an array is read, the zip's
directory and the array's own header are checked: the member is an .npy array,
its dtype is real numbers (or text where the caller allows it: a run's joint
names), never objects (pickles), complex numbers or records; it holds at most
``LIMITS["max_log_values"]`` values (the most a run logs per signal), and the
member's declared size holds the data its header announces (a truncated file
or a zip bomb is refused before its array is allocated).
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path

import numpy as np

from .._core import LIMITS

_KINDS = {"f": "floats", "i": "integers", "u": "integers", "b": "booleans"}
_REFUSED = {
    "c": "complex numbers (the imaginary part would be dropped)",
    "U": "text",
    "S": "bytes",
    "O": "Python objects",
    "V": "records",
    "M": "dates",
    "m": "time deltas",
}


def _header(f, path: Path, name: str, error) -> tuple[tuple[int, ...], np.dtype, int]:
    fmt = np.lib.format
    try:
        version = fmt.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = fmt.read_array_header_1_0(f)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = fmt.read_array_header_2_0(f)
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        raise error(f"{path}: array {name!r}: not a readable .npy array ({e})") from None
    return tuple(int(x) for x in shape), np.dtype(dtype), f.tell()


def read_npz(path: str | Path, error: type[Exception], text: Collection[str] = ()) -> dict[str, np.ndarray]:
    """The arrays of the .npz file `path` by name, each checked as the module says
    before it is read; `error` (a class of lwrsim.errors) names the file and the
    array. `text`: the arrays that may hold text."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            magic = f.read(6)
    except OSError as e:
        raise error(f"{path}: cannot be read: {e.strerror or e}") from None
    if magic == b"\x93NUMPY":
        raise error(f"{path}: an .npy file (one array); expected an .npz archive of named arrays (numpy.savez)")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, EOFError, ValueError, OSError) as e:
        what = "empty" if not magic else "truncated, or not a zip archive"
        raise error(
            f"{path}: corrupt or not an .npz file (a zip archive of .npy arrays written by numpy.savez): {what} ({e})"
        ) from None
    out: dict[str, np.ndarray] = {}
    limit = LIMITS["max_log_values"]
    with archive:
        members = archive.infolist()
        if len(members) > 1000:
            raise error(f"{path}: {len(members)} members, more than the 1000 arrays an .npz of lwrsim may hold")
        for info in members:
            if not info.filename.endswith(".npy"):
                raise error(f"{path}: member {info.filename!r} is not an .npy array")
            name = info.filename[:-4]
            try:
                with archive.open(info) as f:
                    shape, dtype, offset = _header(f, path, name, error)
                count = int(np.prod(shape, dtype=object))
                kind = dtype.kind
                if dtype.hasobject or kind in _REFUSED and not (kind in "US" and name in text):
                    raise error(f"{path}: array {name!r} holds {_REFUSED.get(kind, str(dtype))}; expected real numbers")
                if kind not in _KINDS and not (kind in "US" and name in text):
                    raise error(f"{path}: array {name!r} has dtype {dtype}; expected real numbers")
                if count > limit:
                    raise error(
                        f"{path}: array {name!r} of shape {shape} holds {count} values, more than the limit of "
                        f"{limit} (LIMITS['max_log_values'])"
                    )
                if offset + count * dtype.itemsize > info.file_size:
                    raise error(
                        f"{path}: array {name!r}: its header announces {count * dtype.itemsize} bytes of data, "
                        f"the file holds {max(info.file_size - offset, 0)}: truncated or corrupt"
                    )
                with archive.open(info) as f:
                    out[name] = np.lib.format.read_array(f, allow_pickle=False)
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, RuntimeError) as e:
                if isinstance(e, error):
                    raise
                raise error(f"{path}: array {name!r}: corrupt or unreadable ({e})") from None
    return out

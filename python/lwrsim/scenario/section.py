"""Reading one table of a scenario: each field checked, each default recorded."""

from __future__ import annotations

import math
from typing import Any, Literal, overload

import numpy as np

from ..limits import quote
from .errors import ScenarioError


class _Section:
    """Reads one table of a scenario, checking each field and recording defaults."""

    def __init__(self, source: str, name: str, table: Any, known: set[str]):
        self.source, self.name = source, name
        if table is None:
            table = {}
        if not isinstance(table, dict):
            raise self.error("", f"expected a table [{name}], got {type(table).__name__}")
        unknown = [key for key in table if key not in known]
        if unknown:
            also = f"; also unknown: {', '.join(quote(k, 40) for k in unknown[1:5])}" if unknown[1:] else ""
            raise self.error(str(unknown[0])[:60], f"unknown field (expected one of: {', '.join(sorted(known))}){also}")
        self.table = table
        self.out: dict[str, Any] = {}

    def error(self, key: str, message: str) -> ScenarioError:
        where = f"{self.name}.{key}" if key else self.name
        return ScenarioError(f"{self.source}: field '{where}': {message}")

    def has(self, key: str) -> bool:
        return key in self.table

    def choice(self, key: str, options: tuple[str, ...], default: str | None = None) -> str:
        if key not in self.table:
            if default is None:
                raise self.error(key, f"missing (one of: {', '.join(options)})")
            self.out[key] = default
            return default
        v = self.table[key]
        if v not in options:
            raise self.error(key, f"expected one of {', '.join(repr(o) for o in options)}, got {quote(v)}")
        self.out[key] = v
        return v

    def string(self, key: str, default: str | None = None) -> str | None:
        v = self.table.get(key, default)
        if v is not None and not isinstance(v, str):
            raise self.error(key, f"expected a string, got {quote(v)}")
        if v is not None:
            self.out[key] = v
        return v

    def boolean(self, key: str, default: bool) -> bool:
        v = self.table.get(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {quote(v)}")
        self.out[key] = v
        return v

    @overload
    def number(
        self, key: str, default: float, minimum: float | None = None, strict: bool = False, required: bool = False
    ) -> float: ...
    @overload
    def number(
        self,
        key: str,
        default: None = None,
        minimum: float | None = None,
        strict: bool = False,
        *,
        required: Literal[True],
    ) -> float: ...
    @overload
    def number(
        self, key: str, default: None = None, minimum: float | None = None, strict: bool = False, required: bool = False
    ) -> float | None: ...

    def number(
        self,
        key: str,
        default: float | None = None,
        minimum: float | None = None,
        strict: bool = False,
        required: bool = False,
    ) -> float | None:
        if key not in self.table:
            if required:
                raise self.error(key, "missing")
            if default is not None:
                self.out[key] = default
            return default
        v = self.table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.error(key, f"expected a finite number, got {quote(v)}")
        v = float(v)
        if minimum is not None and (v <= minimum if strict else v < minimum):
            raise self.error(key, f"must be {'>' if strict else '>='} {minimum:g}, got {v:g}")
        self.out[key] = v
        return v

    def integer(self, key: str, default: int, minimum: int, maximum: int) -> int:
        """Every integer setting is bounded (a count of samples, steps or pixels: the
        core's LIMITS), so none can hang or exhaust memory."""
        v = self.table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"expected an integer, got {quote(v)}")
        if v < minimum:
            raise self.error(key, f"must be >= {minimum}, got {v}")
        if v > maximum:
            raise self.error(key, f"must be <= {maximum} (limit), got {quote(v)}")
        self.out[key] = v
        return v

    def per_joint(
        self,
        key: str,
        n: int,
        positive: bool = False,
        deg_key: str | None = None,
        default: np.ndarray | None = None,
        unit: str = "",
        what: str = "joint",
    ) -> np.ndarray:
        """A per-joint (or per-coordinate: what="coordinate") value: a scalar (the
        same for all) or a list of n numbers, in SI under `key` or in degrees under
        `deg_key`. Recorded in SI. Missing without a default: an error."""
        if deg_key and key in self.table and deg_key in self.table:
            raise self.error(key, f"give either {key} or {deg_key}, not both")
        use = deg_key if deg_key and deg_key in self.table else key
        if use not in self.table:
            if default is not None:
                self.out[key] = [float(x) for x in default]
                return np.asarray(default, dtype=float)
            hint = f" ({unit})" if unit else ""
            alt = f" or {deg_key}" if deg_key else ""
            raise self.error(key, f"missing{hint}: a number or a list of {n}{alt}")
        v = self.table[use]
        vals = v if isinstance(v, list) else [v] * n
        if len(vals) != n:
            raise self.error(use, f"expected a number or a list of {n} numbers (one per {what}), got {len(vals)}")
        out = []
        for j, x in enumerate(vals):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.error(use, f"{what} {j + 1}: expected a finite number, got {quote(x)}")
            if positive and x <= 0:
                raise self.error(use, f"{what} {j + 1}: must be > 0, got {x:g}")
            out.append(float(x))
        arr = np.array(out)
        if use == deg_key:
            arr = np.radians(arr)
        self.out[key] = arr.tolist()
        return arr

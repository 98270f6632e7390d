"""The Ray backend of `lwrsim.batch` (``pip install 'lwrsim[cluster]'``): the
study is checked here, then cut into chunks of runs; each Ray task resolves
its chunk and runs it through the same Rust batch as the local backend, one
core per task, so the rows (and the table) are the local backend's bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from . import batches as B


def _chunk(scenario, variations: list[dict], every: int, lo: int, controller, factory) -> dict:
    """One Ray task: a chunk of the study on this worker's core (runs lo, lo + 1, ...)."""
    shifted = None if factory is None else (lambda i, v: factory(lo + i, v))
    runs = B.resolve(scenario, variations, controller, shifted)
    return B.execute(runs, variations, workers=1, every=every, progress=None)


def _ray():
    try:
        import ray
    except ImportError:
        raise B.BatchError("backend='ray' needs Ray: pip install 'lwrsim[cluster]' (or pip install ray)") from None
    return ray


CONNECT_TIMEOUT = 5.0
"""Seconds a Ray head's address is given to answer before the study is refused
(Ray itself retries an unreachable head for minutes)."""


def check_address(address: str | None) -> None:
    """Refuses, within CONNECT_TIMEOUT, a head address ("host:port" or
    "ray://host:port") where nothing answers. None, "auto" and "local" are Ray's own."""
    import socket

    if address in (None, "auto", "local"):
        return
    assert address is not None
    hostport = address.split("://", 1)[1] if "://" in address else address
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise B.BatchError(
            f"--ray {address!r}: expected 'auto', 'local' or the head's address HOST:PORT "
            "(e.g. 10.0.0.2:6379 or ray://10.0.0.2:10001)"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT):
            pass
    except OSError as e:
        raise B.BatchError(
            f"--ray {address!r}: no Ray head answers there within {CONNECT_TIMEOUT:g} s "
            f"({e.strerror or e}): start one (ray start --head) or give its address"
        ) from None


def run_on_ray(
    base,
    variations: list[dict],
    workers: int | None,
    keep: str,
    progress: Callable[[int], Any] | None,
    address: str | None,
    start: float,
    controller=None,
    controller_factory=None,
) -> B.Batch:
    """address: None (a Ray already initialised here, else a local one), "auto"
    (the cluster this machine belongs to) or the head's address ("host:6379",
    "ray://host:10001"). workers: at most this many tasks at once."""
    check_address(address)
    ray = _ray()
    every = B._parse_keep(keep)
    # Everything checked here first, as for the local backend: bad keys never reach the cluster.
    if controller is not None and controller_factory is not None:
        raise B.BatchError("give controller (one for every run) or controller_factory (one per run), not both")
    runs = B.resolve(base, variations, controller, controller_factory)
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False) if address else ray.init(log_to_driver=False)
    task = ray.remote(num_cpus=1)(_chunk)
    scenario_ref = ray.put(base)
    bounds = [(i, min(i + B.RAY_CHUNK, len(variations))) for i in range(0, len(variations), B.RAY_CHUNK)]
    limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    pending: dict = {}
    parts: dict[int, dict] = {}
    done = 0
    interrupted = False
    queue = list(bounds)
    try:
        while queue or pending:
            while queue and len(pending) < limit * 2:
                lo, hi = queue.pop(0)
                pending[task.remote(scenario_ref, variations[lo:hi], every, lo, controller, controller_factory)] = (
                    lo,
                    hi,
                )
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            for ref in ready:
                lo, hi = pending.pop(ref)
                parts[lo] = ray.get(ref)
                done += hi - lo
                if progress:
                    progress(done)
    except KeyboardInterrupt:
        interrupted = True
        for ref in pending:
            ray.cancel(ref, force=True)
    raw = _merge(len(variations), bounds, parts)
    raw["interrupted"] = interrupted
    # Rows of chunks that never came back are "not run".
    out = B._assemble(base, variations, runs, raw, keep, time.perf_counter() - start)
    if interrupted:
        raise B.BatchInterrupted(out)
    return out


def _merge(count: int, bounds: list[tuple[int, int]], parts: dict[int, dict]) -> dict:
    raw: dict[str, Any] = {
        "status": [None] * count,
        "message": [""] * count,
        "time": [None] * count,
        "joint": [None] * count,
        "seconds": [float("nan")] * count,
        "samples": [0] * count,
        "logs": [None] * count,
        "figures": {f: [None] * count for f in B.FIGURES},
    }
    for lo, hi in bounds:
        part = parts.get(lo)
        if part is None:
            continue
        for k in ("status", "message", "time", "joint", "seconds", "samples", "logs"):
            raw[k][lo:hi] = part[k]
        for f in B.FIGURES:
            raw["figures"][f][lo:hi] = part["figures"][f]
    return raw

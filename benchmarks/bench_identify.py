"""Speed of the identification on the real LWR4+ data (tests/data, 2264 samples
× 7 joints, link side): the physically consistent fit at a given
regularisation weight, OLS and WLS, the whole `lwrsim identify` procedure (the
weight chosen on the slow-to-fast validation, both validations, the final fit),
and the excitation design. Best and median of several runs, each from a fresh
robot object (no cache carried over), single-threaded BLAS.

    python benchmarks/bench_identify.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

from common import ROOT, print_machine  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim.identification import validation  # noqa: E402
from lwrsim.identification.excitation import design  # noqa: E402
from lwrsim.identify import Measurements, identify_measurements  # noqa: E402

DATA = ROOT / "tests" / "data" / "lwr4plus_hw_measurements_1.npz"


def timed(fn, repeat: int) -> dict:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"best": min(times), "median": statistics.median(times)}


def main() -> None:
    data = Measurements.load(DATA).select(start=500, step=2)
    warnings.simplefilter("ignore", UserWarning)

    def fresh(**kw):
        # A new robot object each time: the base parameters and the SDP set-up
        # are computed afresh, as in one `lwrsim identify` call.
        return lambda: identify_measurements(lwrsim.Robot.load(), data, **kw)

    robot = lwrsim.Robot.load()

    def same(**kw):  # the robot's base parameters (a QR over random states) computed once
        return lambda: identify_measurements(robot, data, **kw)

    rows = {
        "consistent (lambda 1), one fit, fresh robot": timed(fresh(regularization=1.0), 7),
        "OLS, all base parameters, fresh robot": timed(fresh(method="ols"), 7),
        "WLS, all base parameters, fresh robot": timed(fresh(method="wls"), 7),
        "consistent (lambda 1), one fit, same robot": timed(same(regularization=1.0), 7),
        "OLS, same robot": timed(same(method="ols"), 7),
        "WLS, same robot": timed(same(method="wls"), 7),
        "whole identify procedure (8 weights x 3 validations + final)":
            timed(lambda: validation.identify_validated(lwrsim.Robot.load(), data), 3),
        "excitation design (5 harmonics, 60 iterations)": timed(lambda: design(lwrsim.Robot.load()), 3),
    }
    print_machine()
    print(f"identification of {len(data)} samples x 7 joints")
    print(f"| {'what':<64} | best (s) | median (s) |")
    print(f"|{'-' * 66}|---------:|-----------:|")
    for name, r in rows.items():
        print(f"| {name:<64} | {r['best']:8.3f} | {r['median']:10.3f} |")


if __name__ == "__main__":
    main()

"""Speed of the identification on the real LWR4+ data (tests/data, 2264 samples
× 7 joints, link side): one consistent fit, OLS and WLS, the whole procedure of
`lwrsim identify` (the default: the prior, the three validations, the final fit)
side by side with the earlier procedure (a regularisation weight chosen among 8
on the validations, then the friction-prior check), the command itself (figures
and files included), and the excitation design. Wall time (best and median),
CPU time of this process and the number of SDP solves: the machine is shared,
and the solve count does not depend on its load. Single-threaded BLAS.

    python benchmarks/bench_identify.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

from common import ROOT, print_machine  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim.identification import consistent, validation  # noqa: E402
from lwrsim.identification.excitation import design  # noqa: E402
from lwrsim.identification.procedure import Measurements, identify_measurements  # noqa: E402

DATA = ROOT / "tests" / "data" / "lwr4plus_hw_measurements_1.npz"
SOLVES = {"count": 0}
_solve = consistent.ConsistentProblem.solve


def _counted(self, h, g, lam):
    SOLVES["count"] += 1
    return _solve(self, h, g, lam)


consistent.ConsistentProblem.solve = _counted  # type: ignore[method-assign]


def timed(fn, repeat: int) -> dict:
    wall, cpu, solves = [], [], []
    for _ in range(repeat):
        SOLVES["count"] = 0
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        solves.append(SOLVES["count"])
    return {"best": min(wall), "median": statistics.median(wall), "cpu": min(cpu), "solves": max(solves)}


def earlier_procedure(robot, data):
    """The procedure `lwrsim identify` ran before the prior: λ chosen among 8 on
    the validations, the three validations at it, the friction-prior check
    (2 × 3 fits), the final fit."""
    lam, _ = validation.choose_regularization(robot, data)
    kw = {"method": "consistent", "regularization": lam}
    validation.validate(robot, data, **kw)
    for mu in validation.FRICTION_PRIORS:
        validation.validate(robot, data, friction_prior=mu, **kw)
    return identify_measurements(robot, data, **kw)


def command(out_dir):
    from lwrsim.cli.app import main

    def run():
        out = tempfile.mkdtemp(dir=out_dir)
        os.rmdir(out)
        main(["identify", str(DATA), "--out", out])

    return run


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

    with tempfile.TemporaryDirectory() as tmp:
        import contextlib
        import io

        def quiet(fn):
            def run():
                with contextlib.redirect_stdout(io.StringIO()):
                    fn()

            return run

        rows = {
            "consistent, default prior, one fit, fresh robot": timed(fresh(**validation.DEFAULT), 5),
            "consistent (lambda 1), one fit, fresh robot": timed(fresh(regularization=1.0), 5),
            "OLS, all base parameters, fresh robot": timed(fresh(method="ols"), 5),
            "WLS, all base parameters, fresh robot": timed(fresh(method="wls"), 5),
            "consistent, default prior, one fit, same robot": timed(same(**validation.DEFAULT), 5),
            "procedure: default (3 validations + final)": timed(
                lambda: validation.identify_validated(lwrsim.Robot.load(), data), 3
            ),
            "procedure: earlier (8 weights x 3 validations, check, final)": timed(
                lambda: earlier_procedure(lwrsim.Robot.load(), data), 2
            ),
            "`lwrsim identify DATA --out DIR` (in process, figures included)": timed(quiet(command(tmp)), 3),
            "excitation design (5 harmonics, 60 iterations)": timed(lambda: design(lwrsim.Robot.load()), 3),
        }
    print_machine()
    print(f"identification of {len(data)} samples x 7 joints")
    print(f"| {'what':<66} | best (s) | median (s) | CPU (s) | SDP solves |")
    print(f"|{'-' * 68}|---------:|-----------:|--------:|-----------:|")
    for name, r in rows.items():
        print(f"| {name:<66} | {r['best']:8.3f} | {r['median']:10.3f} | {r['cpu']:7.3f} | {r['solves']:10d} |")


if __name__ == "__main__":
    main()

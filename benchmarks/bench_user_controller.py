"""What a controller written in Python costs the Rust loop beyond its own work.

    python benchmarks/bench_user_controller.py [--repeat 15] [--json out.json]

The joint experiment's loop (10 s at 1 kHz, 10 001 samples, degree-5 trajectory,
frictionless analytic plant) run by ``lwrsim._core.simulate`` three ways, in
interleaved batches:

- ``native``: the core's Pid with zero gains (the loop, the reference and the
  plant; a controller that costs nothing);
- ``python``: a ``PythonController`` around a function that returns a
  preallocated zero array (the user's function does nothing but return);
- ``python, with sensors``: the same with encoders, a Butterworth velocity
  filter and torque noise (what the sensor models add).

The function's own cost (the same call made from Python with the same
arguments, ``f(t, measurement, reference)``) is timed apart and subtracted:

    overhead per sample = (python - native) / 10 001 - own call.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import interleaved_us, per_call_us, print_machine, table  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim import _core  # noqa: E402

POINTS = np.array(
    [
        [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0],
        [0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4],
        [-0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3],
    ]
)
TS, DURATION = 1e-3, 10.0
SAMPLES = int(round(DURATION / TS)) + 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    m = print_machine()
    robot = lwrsim.Robot.load().without_friction()
    traj = _core.JointTrajectory(POINTS, 0.5 * robot.qd_max, np.full(7, 2.0))
    plant = _core.AnalyticPlant(robot)
    zero = np.zeros(7)

    def user(t, measurement, reference):
        return zero

    pid = _core.Pid(zero, zero, zero)
    ctrl = _core.PythonController(user, 7, robot)
    sensors = {
        "encoder_step": [2 * np.pi / 2**14] * 7,
        "velocity": "butterworth2",
        "velocity_fc": 50.0,
        "torque_noise": [0.1] * 7,
        "seed": 1,
    }
    runs = {
        "native": lambda: _core.simulate(traj, pid, plant, TS, DURATION),
        "python": lambda: _core.simulate(traj, ctrl, plant, TS, DURATION),
        "python, with sensors": lambda: _core.simulate(traj, ctrl, plant, TS, DURATION, sensors=sensors),
    }
    res = interleaved_us(runs, repeat=args.repeat, target_s=0.05)

    # The user's own call, made from Python with the arguments the loop passes.
    class View:
        pass

    meas, ref = View(), View()
    for o in (meas, ref):
        o.q = o.qd = o.qdd = o.tau_s = zero
    own = per_call_us(lambda: user(0.123, meas, ref), repeat=31)

    rows = []
    for k, v in res.items():
        rows.append([k, v["best"] / 1e3, v["median"] / 1e3, v["best"] / SAMPLES])
    print(table(["loop, 10 s at 1 kHz", "best (ms)", "median (ms)", "best per sample (µs)"], rows))
    extra = (res["python"]["best"] - res["native"]["best"]) / SAMPLES
    sens = (res["python, with sensors"]["best"] - res["python"]["best"]) / SAMPLES
    print(f"\nuser function's own call from Python: {own['best']:.3f} µs (median {own['median']:.3f})")
    print(
        f"python controller, per sample beyond native: {extra:.3f} µs; beyond the user's own call: "
        f"{extra - own['best']:.3f} µs (target <= 2 µs)"
    )
    print(f"sensor models (encoders, Butterworth, torque noise), per sample: {sens:.3f} µs")
    if args.json:
        args.json.write_text(
            json.dumps(
                {"machine": m, "runs": res, "own_call_us": own, "overhead_us": extra - own["best"], "sensors_us": sens},
                indent=2,
            )
        )


if __name__ == "__main__":
    main()

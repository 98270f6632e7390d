"""Validation that measures extrapolation, and the default it checks.

A robot is identified to simulate and control motions that were not recorded,
often faster ones. Three held-out tests:

- "slow_fast": per joint, the equations where that joint moves at less than
  half its largest |q̇| train the model, those above three quarters of it test
  it: every tested speed is at least 1.5 times every trained one (an
  extrapolation in speed);
- "slow_fast_acceleration": the same by |q̈| (an extrapolation in
  acceleration: a motion twice as fast has four times the accelerations, and
  in a sinusoidal excitation the fastest samples have almost none, so the
  split by |q̇| alone cannot see the inertial parameters);
- "blocks": the last quarter of the time held out (new samples of the same
  motion: an interpolation).

Nothing is chosen on them by default: the default fit (`DEFAULT`) is the
a-priori robot as a prior of stated uncertainty, the data weighted by the
independent samples they hold (docs/identification.md); the validations
measure it. The older procedure, a regularisation weight chosen among
LAMBDAS on these tests, is `choose_regularization`.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .procedure import INERTIA_PRIOR, PRIORS, IdentificationError, identify, time_blocks

# Candidate regularisation weights (per weighted equation; the residual of a
# weighted equation is about 1).
LAMBDAS = (1e-2, 3e-2, 1e-1, 3e-1, 1.0, 3.0, 10.0, 100.0)
SPEED_QUANTILE = 0.6
# Slow→fast splits: trained below TRAIN_FRACTION of a joint's largest |q̇| (or
# |q̈|), tested above TRAIN_FRACTION · SPEED_RATIO of it.
TRAIN_FRACTION = 0.5
SPEED_RATIO = 1.5
FRICTION_PRIORS = (1.0, 100.0)
# The options of the default fit (`lwrsim identify` without --regularization).
DEFAULT: dict[str, Any] = {"weights": "correlated", "priors": PRIORS, "inertia_prior": INERTIA_PRIOR}

# Friction laws compared on slow→fast (per joint, v = q̇): the project's law and
# three alternatives, each with a fixed velocity scale v_s tried on a grid.
FRICTION_LAWS = {
    "viscous+Coulomb": "Fv v + Fc sign(v)",
    "tanh Coulomb": "Fv v + Fc tanh(v / v_s)",
    "Stribeck": "Fv v + Fc sign(v) + Fs exp(-(v / v_s)^2) sign(v)",
    "saturating viscous": "Fv v + Fc sign(v) + Fsv v_s tanh(v / v_s)",
}
# A law must beat viscous + Coulomb by this fraction of Σ RMS² on the fast
# equations of each half of the recording to count as evidence.
CLEAR_GAIN = 0.05
VELOCITY_SCALES = {
    "tanh Coulomb": (0.01, 0.03, 0.1),
    "Stribeck": (0.05, 0.1, 0.2),
    "saturating viscous": (0.1, 0.2, 0.4),
}


def ratio_split(x: np.ndarray, fraction: float = TRAIN_FRACTION, ratio: float = SPEED_RATIO):
    """(train, test) N × n masks over the equations: train where |x_j| is below
    `fraction` of joint j's largest |x_j|, test where it is above `fraction ·
    ratio` of it (every tested value at least `ratio` times every trained one)."""
    if not (0 < fraction and ratio >= 1 and fraction * ratio < 1):
        raise IdentificationError(
            f"ratio_split: need 0 < fraction, ratio >= 1, fraction * ratio < 1; got {fraction}, {ratio}"
        )
    a = np.abs(np.asarray(x, dtype=float))
    top = a.max(axis=0)
    still = np.flatnonzero(top <= 0)
    if still.size:
        j = int(still[0])
        raise IdentificationError(
            f"joint {j + 1} is at rest (zero rate) in every sample: nothing to split slow from fast, and its "
            "friction cannot be identified (does the joint move?)"
        )
    return a < fraction * top, a > fraction * ratio * top


def speed_split(qd: np.ndarray, quantile: float = SPEED_QUANTILE) -> np.ndarray:
    """N × n training mask over the equations: True where |q̇_j| is below the
    `quantile` of joint j's |q̇| (the slower part trains, the faster tests)."""
    if not 0 < quantile < 1:
        raise IdentificationError(f"speed_split: quantile must be in (0, 1), got {quantile}")
    speed = np.abs(np.asarray(qd, dtype=float))
    threshold = np.quantile(speed, quantile, axis=0)
    still = np.flatnonzero(threshold <= 0)
    if still.size:
        j = int(still[0])
        raise IdentificationError(
            f"joint {j + 1} is at rest (zero rate) in at least {quantile:.0%} of the samples: nothing to split "
            "slow from fast, and its friction cannot be identified (does the joint move?)"
        )
    return speed < threshold[None, :]


def acceleration_split(qdd: np.ndarray, quantile: float = SPEED_QUANTILE) -> np.ndarray:
    """Like `speed_split`, by |q̈_j|: the smaller accelerations train."""
    return speed_split(qdd, quantile)


def splits(data) -> dict:
    """The three validations as (train, test) masks, by name."""
    train = time_blocks(len(data))
    return {
        "slow_fast": ratio_split(data.qd),
        "slow_fast_acceleration": ratio_split(data.qdd),
        "blocks": (train, ~train),
    }


def extrapolation_score(v: dict) -> float:
    """Σ RMS² of both extrapolations, identified model."""
    return v["slow_fast"]["total_identified"] + v["slow_fast_acceleration"]["total_identified"]


def _total(v) -> float:
    return float(np.sum(np.asarray(v) ** 2))


def _rms(e: np.ndarray, mask: np.ndarray) -> np.ndarray:
    m = mask if mask.ndim == 2 else np.repeat(mask[:, None], e.shape[1], axis=1)
    return np.array([np.sqrt(np.mean(e[m[:, j], j] ** 2)) for j in range(e.shape[1])])


def validate(robot, data, _regressor=None, _splits=None, **options) -> dict:
    """Per-joint held-out RMS (N·m) of the a-priori and identified models on
    the three tests, with `identify` options (method, what, regularization, ...)."""
    out = {}
    if _regressor is None:
        _regressor = robot.regressor_batch(data.q, data.qd, data.qdd, side=options.get("side", "link"))
    apriori = data.tau - _regressor @ robot.parameters()
    for name, (train, test) in (_splits or splits(data)).items():
        ident = identify(robot, data.q, data.qd, data.qdd, data.tau, train=train, _regressor=_regressor, **options)
        held, held0 = _rms(data.tau - ident.fitted, test), _rms(apriori, test)
        out[name] = {
            "solver_status": (ident.solver or {}).get("status"),
            "apriori": held0.tolist(),
            "identified": held.tolist(),
            "total_identified": _total(held),
            "total_apriori": _total(held0),
        }
    return out


def choose_regularization(robot, data, lambdas=LAMBDAS, **options) -> tuple[float, list[dict]]:
    """The weight λ with the smallest `extrapolation_score`, and the table of
    every candidate (all three tests, for the report)."""
    rows = []
    for lam in lambdas:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # an inaccurate candidate is reported in the table
            try:
                v = validate(robot, data, method="consistent", regularization=lam, **options)
                v["status"] = "ok"
            except IdentificationError as e:
                v = {"status": f"failed: {e}"}
        v["regularization"] = lam
        rows.append(v)
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        raise IdentificationError("no regularisation weight gave a solution: " + rows[-1]["status"])
    for r in ok:
        r["score"] = extrapolation_score(r)
    best = min(ok, key=lambda r: r["score"])
    return best["regularization"], rows


def friction_columns(law: str, vs: float | None, qd: np.ndarray):
    """Regressor columns of a friction law per joint: (viscous column, Coulomb
    column, extra column or None), each N × n; vs: the law's velocity scale
    (None for viscous + Coulomb, which has none)."""
    sign = np.sign(qd)
    if law == "viscous+Coulomb":
        return qd, sign, None
    if vs is None:
        raise IdentificationError(f"friction law {law!r} needs a velocity scale v_s")
    if law == "tanh Coulomb":
        return qd, np.tanh(qd / vs), None
    if law == "Stribeck":
        return qd, sign, np.exp(-((qd / vs) ** 2)) * sign
    if law == "saturating viscous":
        return qd, sign, vs * np.tanh(qd / vs)
    raise IdentificationError(f"friction law must be one of {', '.join(FRICTION_LAWS)}, got {law!r}")


def compare_friction_laws(robot, data, regularization: float | None, **options) -> list[dict]:
    """Each law (and velocity scale) on slow→fast and blocks, the rigid body
    identified with it (consistent, the same λ). The extra term's coefficient is
    constrained >= 0 like the others. Evaluation only: the robot files carry
    viscous + Coulomb, so these fits give no robot.

    Noise check: slow→fast is also scored on the held-out equations of each
    half of the recording separately ("halves"); a law is "clearly better"
    (`clearly_better`) only when it beats viscous + Coulomb by more than
    CLEAR_GAIN in both halves."""
    rows = []
    first = (np.arange(len(data)) < len(data) // 2)[:, None]
    for law in FRICTION_LAWS:
        for vs in VELOCITY_SCALES.get(law, (None,)):
            res: dict[str, Any] = {"law": law, "formula": FRICTION_LAWS[law], "v_s": vs}
            for name, train in (("slow_fast", speed_split(data.qd)), ("blocks", time_blocks(len(data)))):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    ident = identify(
                        robot,
                        data.q,
                        data.qd,
                        data.qdd,
                        data.tau,
                        train=train,
                        method="consistent",
                        regularization=regularization,
                        _friction=friction_columns(law, vs, data.qd),
                        **options,
                    )
                held = ident.rms["test"]["identified"]
                res[name] = {"identified": held.tolist(), "total_identified": _total(held)}
                if name == "slow_fast":
                    e2 = (data.tau - ident.fitted) ** 2
                    res[name]["halves"] = [
                        float(sum(np.mean(e2[m[:, j], j]) for j in range(robot.dof)))
                        for m in (~train & first, ~train & ~first)
                    ]
            rows.append(res)
    base = next(r for r in rows if r["law"] == "viscous+Coulomb")["slow_fast"]["halves"]
    for r in rows:
        r["clearly_better"] = bool(all(h < (1 - CLEAR_GAIN) * b for h, b in zip(r["slow_fast"]["halves"], base)))
    return rows


# --- the whole procedure (the `lwrsim identify` command) ------------------------------
def identify_validated(
    robot,
    data,
    method: str = "consistent",
    what: str = "all",
    side: str = "link",
    regularization: float | None = None,
    compare_friction: bool = False,
    friction_prior: float = 0.0,
    bounds: dict | None = None,
    on_final=None,
):
    """The command's procedure: the default fit (`DEFAULT`: the a-priori robot
    as a prior of stated uncertainty, correlation-aware weights) or, with
    `regularization` given, the consistent fit at that weight, on every
    sample; then the three validations reported. `on_final(identification)`
    is called between the two (the command has its figure drawn meanwhile).
    Returns (identification on all samples, report dict)."""
    options: dict[str, Any] = {"what": what, "side": side}
    if bounds:
        if method != "consistent":
            raise IdentificationError("bounds need the consistent method")
        options["bounds"] = bounds
    report: dict[str, Any] = {
        "method": method,
        "what": what,
        "side": side,
        "bounds": bounds or None,
        "validation_protocol": {
            "slow_fast": f"per joint, equations with |qd_j| below {TRAIN_FRACTION:g} of its largest train, "
            f"those above {TRAIN_FRACTION * SPEED_RATIO:g} of it are held out "
            f"(tested speeds >= {SPEED_RATIO:g} x trained)",
            "slow_fast_acceleration": f"the same by |qdd_j| (tested >= {SPEED_RATIO:g} x trained)",
            "blocks": "the last quarter of the samples (time) held out",
        },
    }
    kw: dict[str, Any] = {"method": method, **options}
    if method == "consistent" and regularization is None:
        kw.update(DEFAULT)
        report["prior"] = {
            "inertia_relative_std": INERTIA_PRIOR,
            "std": dict(PRIORS),
            "weights": "per joint, the fit's residual standard deviation times the square root of its integrated "
            "autocorrelation time (feasible GLS: each joint's equations count for the independent "
            "samples they hold)",
        }
        report["regularization"] = {"chosen": None, "by": "the prior (not chosen on data)"}
    else:
        report["regularization"] = {
            "chosen": regularization,
            "by": "given" if regularization is not None else "not used",
        }
        if method == "consistent":
            kw["regularization"] = regularization
    if method == "consistent" and friction_prior:
        kw["friction_prior"] = friction_prior
        report["friction_prior"] = friction_prior
    held_out = splits(data)  # first: a joint at rest is refused by name, before any fit
    w = robot.regressor_batch(data.q, data.qd, data.qdd, side=side)
    # The fits are independent: the final one first, so that its figure can be
    # drawn (lwrsim.figworker) while the validations run.
    final = identify(
        robot, data.q, data.qd, data.qdd, data.tau, train=np.ones(len(data), dtype=bool), _regressor=w, **kw
    )
    if on_final is not None:
        on_final(final)
    report["validation"] = validate(robot, data, _regressor=w, _splits=held_out, **kw)
    report["friction_law"] = {
        "chosen": "viscous+Coulomb",
        "why": "the law of the robot files; on the LWR data no other law beat it on "
        f"slow_fast by more than {CLEAR_GAIN:.0%} in both halves of the recording "
        "(docs/identification.md)",
    }
    if compare_friction:
        if method != "consistent" or side != "link":
            raise IdentificationError("--compare-friction needs the consistent method on link-side torques")
        rows = compare_friction_laws(
            robot,
            data,
            regularization if regularization is not None else 1.0,
            what=what,
            **({"bounds": bounds} if bounds else {}),
        )
        report["friction_law"]["comparison"] = rows
        better = [f"{r['law']} (v_s {r['v_s']:g})" for r in rows if r["clearly_better"]]
        if better:
            report["friction_law"]["note"] = (
                "on these data " + ", ".join(better) + " beat viscous+Coulomb in both "
                "halves: the robot files cannot carry it; consider adding it to the model"
            )
    report["identified_range"] = final.range
    return final, report


def validation_figure(report: dict, joint_names: list[str]):
    """Per-joint held-out RMS of the a-priori and identified models on both tests."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 3.8))
    axes = fig.subplots(1, 3, sharey=True)
    x = np.arange(len(joint_names))
    for ax, (name, title) in zip(
        axes,
        (
            ("slow_fast", f"trained at low |q̇|, tested ≥ {SPEED_RATIO:g}× faster"),
            ("slow_fast_acceleration", f"trained at low |q̈|, tested ≥ {SPEED_RATIO:g}×"),
            ("blocks", "last quarter of the time held out"),
        ),
    ):
        v = report["validation"][name]
        ax.bar(x - 0.2, v["apriori"], 0.4, color="0.6", label=f"a priori (Σ RMS² {v['total_apriori']:.2f})")
        ax.bar(x + 0.2, v["identified"], 0.4, color="C0", label=f"identified (Σ RMS² {v['total_identified']:.2f})")
        ax.set_xticks(x, joint_names)
        ax.set_title(title, fontsize=10)
        ax.grid(True, axis="y", lw=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("held-out torque RMS (N·m)")
    fig.suptitle(f"validation of the {report['method']} identification", fontsize=11)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.09, top=0.86, wspace=0.06)
    return fig


def load_bounds(path, robot) -> dict:
    """User bounds from a TOML file: one table per joint name, with any of
    mass = [lo, hi] (kg), com_min = [x, y, z], com_max = [x, y, z] (m, frame j)."""
    import math

    from ..tomlread import read_toml

    doc = read_toml(path, IdentificationError)
    out = {}
    for joint, table in doc.items():
        if joint not in robot.joint_names:
            raise IdentificationError(
                f"{path}: [{joint}]: not a joint of {robot.name} ({', '.join(robot.joint_names)})"
            )
        if not isinstance(table, dict):
            raise IdentificationError(f"{path}: [{joint}]: expected a table")
        for key, value in table.items():
            size = {"mass": 2, "com_min": 3, "com_max": 3}.get(key)
            if size is None:
                raise IdentificationError(f"{path}: {joint}.{key}: unknown bound (mass, com_min, com_max)")
            if (
                not isinstance(value, list)
                or len(value) != size
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
            ):
                raise IdentificationError(f"{path}: {joint}.{key}: expected {size} finite numbers, got {value!r}")
        if "mass" in table and not 0 < table["mass"][0] <= table["mass"][1]:
            raise IdentificationError(f"{path}: {joint}.mass: expected 0 < lo <= hi, got {table['mass']}")
        if "com_min" in table and "com_max" in table and any(a > b for a, b in zip(table["com_min"], table["com_max"])):
            raise IdentificationError(f"{path}: {joint}: com_min must not exceed com_max")
        out[joint] = {k: [float(x) for x in v] for k, v in table.items()}
    return out

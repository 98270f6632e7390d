"""Dynamic identification (Gautier, Khalil): the inverse dynamic model is linear
in the parameters, τ = W(q, q̇, q̈) χ, so stacking it over measured samples gives
an overdetermined linear system, solved by default subject to physical
consistency and regularised toward the a-priori robot (identification/
consistent.py), or by ordinary or weighted least squares in the base parameters.

    ident = identify(robot, q, qd, qdd, tau, side="link", what="all")
    print(ident.table())
    ident.robot          # the identified robot (when physically consistent)

See docs/identification.md for the equations and the results on a real LWR4+.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LwrsimError
from ..model.robot import PARAM_NAMES, PARAMS_PER_JOINT, BaseParameters, Robot, Side

# Friction and offset parameters: with what="friction" only these are identified,
# every other parameter is kept from the a-priori robot.
FRICTION = ("Fvm", "Fcm", "offm", "Fvl", "Fcl", "offl")
WHAT = ("all", "friction")
WEIGHTS = ("ols", "wls", "correlated")
INERTIAL_NAMES = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
PRIOR_KINDS = ("Ia", "Fvm", "Fcm", "offm", "Fvl", "Fcl", "offl")
METHODS = ("consistent", "ols", "wls")
# Weight λ of the divergence toward the a-priori pseudo-inertias when neither it
# nor inertia_prior is given (the weight the earlier validation chose on the LWR
# data; `lwrsim identify` uses the prior below instead).
DEFAULT_REGULARIZATION = 1.0
# The default of `lwrsim identify` (identification/validation.py): the a-priori
# robot as a prior with a stated uncertainty, the data weighted by the
# independent samples they hold (weights="correlated"); docs/identification.md.
# Relative standard deviation of each link's pseudo-inertia (whitened by the
# a-priori one), and standard deviations of the friction and drive parameters
# (offsets: none, they are robot-specific biases).
INERTIA_PRIOR = 0.05
PRIORS = {"Fvl": 0.1, "Fcl": 0.2, "Fvm": 1.0, "Fcm": 1.0, "Ia": 0.3}

# A base column whose norm over random states is below this fraction of the
# largest is zero to rounding: the parameter cannot be identified at all.
_STRUCTURAL_ZERO = 1e-9
# Columns (scaled to unit norm) whose smallest singular value is below this
# fraction of the largest are collinear on the samples: the system is refused.
_RANK_RTOL = 1e-8


class IdentificationError(LwrsimError, ValueError):
    """Data or options that cannot give an identification; the message says why."""


class ExtrapolationWarning(UserWarning):
    """A prediction asked outside the speeds or accelerations identified on."""


# --- data ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Measurements:
    """Measured samples of a moving robot: times (N,) and q, q̇, q̈, τ (N × n)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    source: str = "<arrays>"

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def load(cls, path: str | Path) -> Measurements:
        """An .npz file with arrays `times`, `positions`, `velocities`,
        `accelerations`, `torques` (the layout of tests/data/README.md)."""
        from ..output.npzread import read_npz

        path = Path(path)
        data = read_npz(path, IdentificationError)  # sizes and dtypes checked before anything is allocated
        keys = ("times", "positions", "velocities", "accelerations", "torques")
        missing = [k for k in keys if k not in data]
        if missing:
            raise IdentificationError(
                f"{path}: missing array(s) {', '.join(missing)} (has {', '.join(data) or 'none'})"
            )
        t, q, qd, qdd, tau = (np.asarray(data[k], dtype=float) for k in keys)
        m = cls(t, q, qd, qdd, tau, source=str(path))
        m.check()
        return m

    def check(self, dof: int | None = None) -> None:
        """Shapes agree, values finite, time strictly increasing."""
        t = np.asarray(self.t)
        if t.ndim != 1:
            raise IdentificationError(f"{self.source}: times must be a 1-D array, got shape {t.shape}")
        arrays = {"positions": self.q, "velocities": self.qd, "accelerations": self.qdd, "torques": self.tau}
        _check_arrays(arrays, dof, self.source)
        if len(t) != len(self.q):
            raise IdentificationError(f"{self.source}: times has {len(t)} samples, positions {len(self.q)}")
        _check_finite("times", t[:, None], self.source)
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise IdentificationError(
                f"{self.source}: times must increase strictly; sample {k + 1} ({t[k + 1]!r} s) "
                f"does not follow sample {k} ({t[k]!r} s)"
            )

    def select(self, start: int = 500, step: int = 2) -> Measurements:
        """Every `step`-th sample from sample `start` on (the first samples of a
        run are often a transient of the filters or of the motion)."""
        if start < 0 or step < 1:
            raise IdentificationError(f"select: need start >= 0 and step >= 1, got start={start}, step={step}")
        if start >= len(self):
            raise IdentificationError(f"select: start={start} leaves no sample of {len(self)}")
        s = slice(start, None, step)
        return Measurements(
            self.t[s], self.q[s], self.qd[s], self.qdd[s], self.tau[s], source=f"{self.source}[{start}::{step}]"
        )


def load_measurements(path: str | Path) -> Measurements:
    return Measurements.load(path)


def time_blocks(count: int, blocks: int = 4, held_out=(-1,)) -> np.ndarray:
    """Training mask for `count` consecutive samples cut into `blocks` equal
    blocks of time, the blocks in `held_out` (indices, negative from the end)
    held out. Whole blocks, not interleaved samples: neighbouring samples of
    filtered signals are correlated, so an interleaved test would flatter."""
    if blocks < 2:
        raise IdentificationError(f"time_blocks: need at least 2 blocks, got {blocks}")
    if count < blocks:
        raise IdentificationError(f"time_blocks: {count} samples cannot make {blocks} blocks")
    held = {int(b) % blocks for b in held_out}
    if not held or len(held) == blocks:
        raise IdentificationError(f"time_blocks: held_out={list(held_out)} must leave at least one block on each side")
    block = np.arange(count) * blocks // count
    return ~np.isin(block, sorted(held))


def correlation_time(residual: np.ndarray) -> float:
    """Integrated autocorrelation time (in samples) of a residual in time order,
    1 + 2 Σ_k ρ_k summed up to the first lag k >= 5 τ (Sokal's window): the
    number of consecutive samples that carry one sample's worth of independent
    information. 1 for white noise; tens of samples for a model error that
    varies slowly along the motion."""
    x = np.asarray(residual, dtype=float)
    x = x - x.mean()
    n = len(x)
    if n < 4 or not np.any(x):
        return 1.0
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0]
    csum = 1.0 + 2.0 * np.cumsum(ac[1:])
    window = np.flatnonzero(np.arange(1, n) >= 5.0 * csum)
    tau = float(csum[window[0]]) if window.size else float(csum[-1])
    return float(min(max(tau, 1.0), n / 4))


def _check_arrays(arrays: dict, dof: int | None, source: str) -> int:
    shapes = {k: np.shape(v) for k, v in arrays.items()}
    for k, s in shapes.items():
        if len(s) != 2:
            raise IdentificationError(f"{source}: {k} must be N × n (samples × joints), got shape {s}")
        if dof is not None and s[1] != dof:
            raise IdentificationError(f"{source}: {k} has {s[1]} columns, the robot has {dof} joints")
    if len({s for s in shapes.values()}) != 1:
        raise IdentificationError(
            f"{source}: arrays must have the same shape, got " + ", ".join(f"{k} {s}" for k, s in shapes.items())
        )
    for k, v in arrays.items():
        _check_finite(k, np.asarray(v, dtype=float), source)
    return next(iter(shapes.values()))[0]


def _check_finite(name: str, a: np.ndarray, source: str) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        where = f"sample {i}" + (f", joint {j + 1}" if a.shape[1] > 1 else "")
        raise IdentificationError(
            f"{source}: {name} is not finite at {where} ({a[i, j]!r}; {int(bad.sum())} value(s) in all)"
        )


# --- result -------------------------------------------------------------------------
@dataclass(frozen=True)
class Identification:
    """The estimates, their precision and what they predict.

    rms[set][model] is the per-joint RMS of measured minus predicted torque
    (N·m) for set "train" or "test" and model "apriori" or "identified".
    """

    what: str
    side: Side
    weights: str
    names: list[str]  # the identified base parameters
    regrouping: list[str]  # what each one is, in standard parameters
    estimate: np.ndarray
    std: np.ndarray  # standard deviations σ_X
    apriori: np.ndarray  # the same combinations of the a-priori robot's parameters
    condition: float  # 2-norm condition number of the (weighted) observation matrix
    condition_scaled: float  # the same with columns scaled to unit norm (unit-free)
    sigma_joint: np.ndarray  # per-joint residual standard deviation (N·m), each joint's own OLS: the WLS weights
    rms: dict
    samples: dict  # {"train": N_train, "test": N_test}
    train: np.ndarray  # training mask over the samples given
    robot: Robot | None  # the identified robot, or None (see notes)
    chi: np.ndarray  # standard parameters reproducing the estimates (others a-priori)
    joint_names: list[str]
    columns: np.ndarray = field(repr=False)  # base columns in the standard parameter vector
    fitted: np.ndarray = field(repr=False)  # (N, n) torques the estimates give on the samples
    notes: list[str] = field(default_factory=list)
    method: str = "wls"
    solver: dict | None = None  # consistent: solver name, status, regularisation weight
    covariance: np.ndarray | None = field(default=None, repr=False)  # of the estimates (c × c)
    residual_std: np.ndarray | None = None  # per joint: the training residual's standard deviation (N·m)
    range: dict | None = None  # per joint: the training samples' q̇ and q̈ extremes ("qd_min", ...)

    @property
    def relative_std(self) -> np.ndarray:
        """%σ = 100 σ_X / |X| (inf for an estimate of exactly 0)."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.estimate)

    def poorly_identified(self, threshold: float = 30.0) -> list[str]:
        """Names of the estimates with %σ above `threshold` (Gautier's rule of thumb:
        a well identified parameter has %σ of a few per cent)."""
        return [n for n, r in zip(self.names, self.relative_std) if not r <= threshold]

    def predict(self, robot: Robot, q, qd, qdd, band: bool = False):
        """Torques (N × n) the identified model predicts on other samples
        (`robot`: the a-priori robot, for its geometry). With `band`, also the
        standard deviation (N × n) of a measurement there: the estimates'
        covariance through the regressor plus the training residual's variance
        (a 95 % band is ±1.96 of it). Warns (`ExtrapolationWarning`, per joint
        with the identified range) where a sample is outside the speeds and
        accelerations identified on."""
        for msg in self.outside_range(qd, qdd):
            warnings.warn(msg, ExtrapolationWarning, stacklevel=2)
        w = robot.regressor_batch(q, qd, qdd, side=self.side)
        tau = w @ self.chi
        if not band:
            return tau
        return tau, self.band(w)

    def band(self, w: np.ndarray) -> np.ndarray:
        """Standard deviation (N × n) of a measured torque at the samples of
        regressor w (N × n × 17n): √(w_b C w_bᵀ + σ_res²) per joint."""
        if self.covariance is None or self.residual_std is None:
            raise IdentificationError("this identification has no covariance (an older report?)")
        wb = w[:, :, self.columns]
        var = np.einsum("kja,kja->kj", wb @ self.covariance, wb)  # w C wᵀ per row, 10x faster than in one einsum
        return np.sqrt(np.maximum(var, 0.0) + self.residual_std[None, :] ** 2)

    def outside_range(self, qd, qdd) -> list[str]:
        """One message per joint whose q̇ or q̈ leave the range identified on."""
        if self.range is None:
            return []
        out = []
        for key, arr, unit in (("qd", qd, "rad/s"), ("qdd", qdd, "rad/s²")):
            a = np.atleast_2d(np.asarray(arr, dtype=float))
            lo, hi = np.asarray(self.range[key + "_min"]), np.asarray(self.range[key + "_max"])
            for j in range(min(a.shape[1], len(lo))):
                amin, amax = float(a[:, j].min()), float(a[:, j].max())
                if amin < lo[j] - 1e-12 or amax > hi[j] + 1e-12:
                    what = "velocity" if key == "qd" else "acceleration"
                    out.append(
                        f"joint {j + 1} ({self.joint_names[j]}): {what} {amin:.3g}..{amax:.3g} {unit} "
                        f"outside the identified range {lo[j]:.3g}..{hi[j]:.3g} {unit}: the prediction "
                        "extrapolates (the model's terms there rest on the prior, not on data)"
                    )
        return out

    def _method_label(self) -> str:
        if self.method == "consistent" and self.solver and "inertia_prior" in self.solver:
            return (
                f"physically consistent, a-priori robot as prior (inertia ±{self.solver['inertia_prior']:g} "
                f"relative), {self.weights} weights"
            )
        if self.method == "consistent":
            lam = self.solver["regularization"] if self.solver else float("nan")
            return f"physically consistent, {self.weights.upper()} rows, regularisation {lam:g}"
        return self.weights.upper()

    def table(self) -> str:
        n = len(self.joint_names)
        head = f"{'RMS (N*m)':<24}" + "".join(f"{name:>8}" for name in self.joint_names)
        lines = [
            f"identification of {'all base parameters' if self.what == 'all' else 'friction and offsets'} "
            f"({self.side} side, {self._method_label()}): {len(self.names)} parameters, "
            f"{self.samples['train']} training and {self.samples['test']} held-out samples",
            f"condition number {self.condition:.3g} (columns scaled: {self.condition_scaled:.3g})",
            "",
            head,
        ]
        for part in ("train", "test"):
            for model in ("apriori", "identified"):
                v = self.rms[part][model]
                if v is None:
                    continue
                label = f"{'training' if part == 'train' else 'held-out'}, {'a priori' if model == 'apriori' else 'identified'}"
                lines.append(f"{label:<24}" + "".join(f"{v[j]:>8.3f}" for j in range(n)))
        lines.append(f"{'sigma per joint':<24}" + "".join(f"{s:>8.3f}" for s in self.sigma_joint))
        lines.append("")
        lines.append(f"{'parameter':<10} {'estimate':>11} {'std':>10} {'%std':>8} {'a priori':>11}  regrouping")
        for name, x, s, r, a, g in zip(
            self.names, self.estimate, self.std, self.relative_std, self.apriori, self.regrouping
        ):
            rs = f"{r:>8.1f}" if r < 1e4 else f"{'>1e4':>8}"
            lines.append(f"{name:<10} {x:>11.4g} {s:>10.3g} {rs} {a:>11.4g}  {g if g != name.rstrip('R') else ''}")
        for note in self.notes:
            lines.append(f"note: {note}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """A JSON-ready report (no NaN or inf: those become null)."""

        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        def vec(v):
            return None if v is None else [num(x) for x in v]

        out = {
            "what": self.what,
            "side": self.side,
            "weights": self.weights,
            "method": self.method,
            "solver": self.solver,
            "samples": dict(self.samples),
            "condition": num(self.condition),
            "condition_scaled": num(self.condition_scaled),
            "joints": list(self.joint_names),
            "sigma_joint": vec(self.sigma_joint),
            "rms": {part: {m: vec(v) for m, v in d.items()} for part, d in self.rms.items()},
            "parameters": [
                {
                    "name": nm,
                    "regrouping": g,
                    "estimate": num(x),
                    "std": num(s),
                    "relative_std_percent": num(r),
                    "apriori": num(a),
                }
                for nm, g, x, s, r, a in zip(
                    self.names, self.regrouping, self.estimate, self.std, self.relative_std, self.apriori
                )
            ],
            "poorly_identified": self.poorly_identified(),
            "residual_std": vec(self.residual_std),
            "identified_range": self.range,
            "covariance": None if self.covariance is None else [vec(r) for r in self.covariance],
            "notes": list(self.notes),
        }
        if self.robot is not None:
            p = self.robot.parameters().reshape(len(self.joint_names), PARAMS_PER_JOINT)
            keys = FRICTION[3:] if self.side == "link" else FRICTION
            out["identified_robot"] = {
                name: {k: num(p[j, PARAM_NAMES.index(k)]) for k in keys} for j, name in enumerate(self.joint_names)
            }
        return out

    def write(
        self, out: str | Path, robot: Robot | None = None, data: Measurements | None = None, force: bool = False
    ) -> list[Path]:
        """The old name of `save`, kept for one release."""
        import warnings

        warnings.warn(
            "Identification.write is deprecated and goes in the next release: use Identification.save",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.save(out, robot, data, force)

    def save(
        self, out: str | Path, robot: Robot | None = None, data: Measurements | None = None, force: bool = False
    ) -> list[Path]:
        """identification.json in the directory `out`, and with the data,
        identification.png (held-out block: measured and predicted torques, and
        the residuals). The directory is written whole or not at all
        (lwrsim.output.writer); a previous output there is replaced only with force."""
        from ..output.writer import output_directory

        out = Path(out)
        report = self.to_dict()
        if data is not None:
            report["data"] = data.source
        text = json.dumps(report, indent=2, allow_nan=False) + "\n"
        names = ["identification.json"]
        with output_directory(out, "identification", force) as tmp:
            (tmp / "identification.json").write_text(text)
            if robot is not None and data is not None:
                figure(self, robot, data).savefig(tmp / "identification.png", dpi=110)
                names.append("identification.png")
        return [out / n for n in names]


# --- the method ---------------------------------------------------------------------
_BASE_CACHE: dict = {}


def base_parameters(robot: Robot, side: Side) -> BaseParameters:
    """The robot's base parameters, cached per robot object (robots are
    immutable; the entry holds the robot so its id is not reused)."""
    key = (id(robot), side)
    if key not in _BASE_CACHE:
        if len(_BASE_CACHE) >= 8:
            _BASE_CACHE.pop(next(iter(_BASE_CACHE)))
        _BASE_CACHE[key] = (robot, robot.base_parameters(side=side))
    return _BASE_CACHE[key][1]


def _null_combination(g: np.ndarray, names: list[str]) -> str:
    """The combination of parameters the observation matrix cannot see: the
    right singular vector of its smallest singular value, columns scaled to
    unit norm (so the coefficients compare columns, not units)."""
    norms = np.linalg.norm(g, axis=0)
    zero = np.flatnonzero(norms <= _STRUCTURAL_ZERO * norms.max())
    if zero.size:
        return (
            f"{', '.join(names[i] for i in zero)} "
            f"{'has' if zero.size == 1 else 'have'} no effect on the training samples "
            "(does the joint move, in both directions?)"
        )
    _, s, vt = np.linalg.svd(g / norms, full_matrices=False)
    v = vt[-1] / np.abs(vt[-1]).max()
    terms = [(names[i], v[i]) for i in np.argsort(-np.abs(v)) if abs(v[i]) > 0.05]
    combo = " ".join(f"{'-' if c < 0 else '+'} {abs(c):.3g} {nm}" for nm, c in terms).lstrip("+ ")
    return (
        f"the columns of {', '.join(nm for nm, _ in terms)} are collinear on the training samples "
        f"(smallest scaled singular value {s[-1] / s[0]:.1e} of the largest): the data cannot "
        f"separate {combo} (each parameter scaled by its column norm)"
    )


def identify(
    robot: Robot,
    q,
    qd,
    qdd,
    tau,
    side: Side = "link",
    what: str = "all",
    train=None,
    weights="wls",
    method: str = "consistent",
    regularization: float | None = None,
    bounds: dict | None = None,
    friction_prior: float = 0.0,
    priors: dict | None = None,
    inertia_prior: float | None = None,
    _friction=None,
    _regressor=None,
) -> Identification:
    """Identification of the base parameters from measured samples.

    q, qd, qdd, tau: N × n arrays (measured positions, velocities, accelerations
    and the torques of `side`: "link" for joint torque sensors, "motor" for
    motor torques).
    what: "all" (every base parameter, friction and offsets included) or
    "friction" (the friction and offset parameters only, the rigid body and
    drive inertias kept from `robot`).
    train: None (the last quarter of the samples held out, `time_blocks`), a
    boolean mask over the samples, indices of the training samples, or an
    N × n boolean mask over the equations (sample k of joint j), as
    `speed_split` gives.
    method: "consistent" (default: weighted least squares subject to physical
    consistency, regularised toward `robot`; identification/consistent.py),
    "ols" or "wls" (unconstrained least squares).
    weights: for "consistent", the row weights: "wls" (default), "ols",
    "correlated" or n per-joint standard deviations; "ols"/"wls" methods set it
    themselves. weights "wls" is Gautier's: each joint's equations divided by
    the standard deviation of its residual in a first pass, that joint's
    equations alone solved by OLS. "correlated" (consistent only; the
    command's default): solved with "wls", then again with each joint's rows
    divided by σ_j √τ_j, σ_j and τ_j the RMS and the integrated
    autocorrelation time (`correlation_time`) of that fit's residual: each
    joint's equations count for the independent samples they hold.
    regularization: weight λ of the log-det divergence toward the a-priori
    pseudo-inertias (consistent only; None: DEFAULT_REGULARIZATION, or the
    prior's with inertia_prior).
    priors: {parameter name: standard deviation} of Gaussian priors centred on
    `robot`'s values, for friction, drive and offset parameters (consistent
    only; the command's: PRIORS).
    inertia_prior: relative standard deviation s of each link's pseudo-inertia
    around `robot`'s (consistent only; sets λ = 2 / (s² N), N the training
    equations; the command's: INERTIA_PRIOR).
    bounds: {joint name: {"mass": (lo, hi), "com_min": [x, y, z], "com_max": [...]}}
    (consistent only).
    friction_prior: weight μ of μ Σ_j ((Fv_j - Fv_j,apriori) / (1 N·m·s/rad))² on
    the viscous coefficients (consistent only; default 0, as the slow-to-fast
    validation chooses on the LWR data: docs/identification.md).
    _friction: (viscous, Coulomb, extra) regressor columns of another friction
    law (identification/validation.py compares laws with it; link side,
    consistent only; the extra term's coefficient takes the link-side-unused
    Fcm column; no robot is made).
    """
    if side not in ("link", "motor"):
        raise IdentificationError(f"side must be 'link' or 'motor', got {side!r}")
    if what not in WHAT:
        raise IdentificationError(f"what must be one of {', '.join(WHAT)}, got {what!r}")
    if method not in METHODS:
        raise IdentificationError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method != "consistent":
        weights = method if isinstance(weights, str) else weights
    lam = DEFAULT_REGULARIZATION if regularization is None else float(regularization)
    if not (math.isfinite(lam) and lam >= 0):
        raise IdentificationError(f"regularization must be a finite number >= 0, got {regularization!r}")
    n = robot.dof
    arrays = {"q": q, "qd": qd, "qdd": qdd, "tau": tau}
    count = _check_arrays(arrays, n, "identify")
    q, qd, qdd, tau = (np.ascontiguousarray(a, dtype=float) for a in arrays.values())
    mask = _train_mask(train, count, n)
    rows_tr = mask if mask.ndim == 2 else np.repeat(mask[:, None], n, axis=1)

    fixed_sigma = None
    if isinstance(weights, str):
        if weights not in WEIGHTS:
            raise IdentificationError(
                f"weights must be 'ols', 'wls', 'correlated' or {n} per-joint standard deviations, got {weights!r}"
            )
    else:
        fixed_sigma = np.asarray(weights, dtype=float)
        if fixed_sigma.shape != (n,) or not np.all(np.isfinite(fixed_sigma)) or np.any(fixed_sigma <= 0):
            raise IdentificationError(f"weights: expected {n} positive finite standard deviations, got {weights!r}")
        weights = "given"

    bp, notes = base_parameters(robot, side), []
    chi0 = robot.parameters()
    rows = np.arange(len(bp))
    if what == "friction":
        rows = np.array([i for i, c in enumerate(bp.columns) if PARAM_NAMES[c % PARAMS_PER_JOINT] in FRICTION])
    cols, k = bp.columns[rows], bp.K[rows]
    names = [bp.names[i] for i in rows]
    c = len(cols)
    per_joint = rows_tr.sum(axis=0)
    n_train = int(rows_tr.any(axis=1).sum()) if mask.ndim == 2 else int(mask.sum())
    if per_joint.min() <= c // n or n_train <= c:
        raise IdentificationError(
            f"too few training samples: {n_train} for {c} parameters (need more samples than parameters, "
            "and many more for a useful precision)"
        )

    if _regressor is not None:  # the same samples' regressor, computed once by the caller (validation)
        w_all = _regressor.copy() if _friction is not None else _regressor
    else:
        w_all = robot.regressor_batch(q, qd, qdd, side=side)  # (N, n, 17n)
    tau_apriori = w_all @ chi0  # the a-priori model as it is, whatever law is compared
    if _friction is not None:
        if side != "link" or method != "consistent":
            raise IdentificationError("other friction laws are compared on the link side with method='consistent'")
        for j in range(n):
            for name, col in zip(("Fvl", "Fcl", "Fcm"), _friction):
                if col is not None:
                    w_all[:, j, PARAMS_PER_JOINT * j + PARAM_NAMES.index(name)] = col[:, j]
    g = w_all[:, :, cols]
    known = tau_apriori - g @ (k @ chi0) if what == "friction" else np.zeros_like(tau)
    y = tau - known

    # Training equations grouped by joint: (g_j, y_j) of joint j's rows.
    g_tr = [g[rows_tr[:, j], j, :] for j in range(n)]
    y_tr = [y[rows_tr[:, j], j] for j in range(n)]
    # Each joint's Gram matrix g_jᵀ g_j (c × c), once: the rank test, the
    # covariance and the condition numbers come from their weighted sums, not
    # from the tall stacked matrix (15 848 × 64 on the LWR data).
    gram_tr = [gj.T @ gj for gj in g_tr]
    # Rank: columns scaled to unit norm so the test does not depend on units.
    norms = np.sqrt(np.diag(sum(gram_tr)))
    if np.any(norms <= _STRUCTURAL_ZERO * norms.max()):
        raise IdentificationError("rank-deficient observation matrix: " + _null_combination(np.vstack(g_tr), names))
    # Singular values of the scaled matrix from the eigenvalues of its Gram
    # matrix: accurate to ~1e-8 of the largest, so a ratio near the rank
    # threshold is decided on the SVD of the matrix itself.
    ev_scaled = np.linalg.eigvalsh(sum(gram_tr) / np.outer(norms, norms))[::-1]
    s_scaled = np.sqrt(np.maximum(ev_scaled, 0.0))
    if s_scaled[-1] < 1e4 * _RANK_RTOL * s_scaled[0]:
        a = np.vstack(g_tr)
        s_scaled = np.linalg.svd(a / norms, compute_uv=False)
        if s_scaled[-1] < _RANK_RTOL * s_scaled[0]:
            raise IdentificationError("rank-deficient observation matrix: " + _null_combination(a, names))

    import scipy.linalg  # here, not at import: `import lwrsim` stays light

    def weighted(sigma):
        aw = np.vstack([g_tr[j] / sigma[j] for j in range(n)])
        yw = np.concatenate([y_tr[j] / sigma[j] for j in range(n)])
        return aw, yw

    if fixed_sigma is not None:
        sigma = fixed_sigma
    else:
        # First pass (Gautier): joint j's equations alone, Y_j = W_j X + ρ_j, solved
        # by OLS; σ_j² = ‖ρ_j‖² / (N - c_j), c_j the rank of W_j (the parameters
        # joint j sees). The residual of the whole system's OLS would not do: there
        # the noisy joints' errors leak into the quiet joints' residuals.
        sigma = np.empty(n)
        for j in range(n):
            xj, _, c_j, _ = scipy.linalg.lstsq(g_tr[j], y_tr[j])
            sigma[j] = np.linalg.norm(y_tr[j] - g_tr[j] @ xj) / math.sqrt(len(y_tr[j]) - c_j)
    if weights == "ols":
        sigma_used = np.ones(n)
    elif weights == "correlated":
        if method != "consistent":
            raise IdentificationError("weights='correlated' needs method='consistent'")
        sigma_used = sigma  # the first pass; the weights are then the fit's own residual's (below)
    else:  # second pass, each joint's rows divided by its σ_j
        if np.any(sigma <= 0):
            j = int(np.argmin(sigma))
            raise IdentificationError(
                f"joint {j + 1} ({robot.joint_names[j]}) fits exactly (zero residual): WLS cannot weight it; use weights='ols'"
            )
        sigma_used = sigma
    solver = None
    if method == "consistent":
        if not (math.isfinite(friction_prior) and friction_prior >= 0):
            raise IdentificationError(f"friction_prior must be a finite number >= 0, got {friction_prior!r}")
        if inertia_prior is not None:
            if not (math.isfinite(inertia_prior) and inertia_prior > 0):
                raise IdentificationError(f"inertia_prior must be a finite number > 0, got {inertia_prior!r}")
            # A Gaussian prior of relative standard deviation s on the whitened
            # pseudo-inertia: λ D ≈ (λ/2)‖J̃ - 1‖², per equation (1/N of the sum).
            lam = 2.0 / (inertia_prior**2 * int(rows_tr.sum()))
        solve_args = dict(
            extra=_friction is not None and _friction[2] is not None,
            friction_prior=friction_prior,
            priors=_check_priors(priors),
        )
        chi, status = _solve_consistent(
            robot, side, what, w_all, known, tau, rows_tr, sigma_used, lam, bounds, **solve_args
        )
        if weights == "correlated":
            # Feasible GLS: each joint's equations count for the independent
            # samples they hold. The fit's residual per joint, in time order,
            # gives σ_j and τ_j (its integrated autocorrelation time); the
            # weight is σ_j √τ_j, and the problem is solved again.
            res = tau - w_all @ chi
            sigma = np.array([np.sqrt(np.mean(res[rows_tr[:, j], j] ** 2)) for j in range(n)])
            tau_int = np.array([correlation_time(res[rows_tr[:, j], j]) for j in range(n)])
            sigma_used = sigma * np.sqrt(tau_int)
            chi, status = _solve_consistent(
                robot, side, what, w_all, known, tau, rows_tr, sigma_used, lam, bounds, **solve_args
            )
        solver = {"name": "Clarabel", "status": status, "regularization": lam, "friction_prior": friction_prior}
        if weights == "correlated":
            solver["weights_sigma"] = [float(x) for x in sigma]
            solver["correlation_time_samples"] = [float(x) for x in tau_int]
        if priors:
            solver["priors"] = dict(priors)
        if inertia_prior is not None:
            solver["inertia_prior"] = inertia_prior
        from .consistent import warn_inaccurate

        msg = warn_inaccurate(status)
        if msg:
            notes.append(msg)
        x = k @ chi
    else:
        aw, yw = weighted(sigma_used)
        x, *_ = scipy.linalg.lstsq(aw, yw)
        # Standard parameters reproducing the estimates: each base column's parameter
        # takes what its estimate leaves after the a-priori values of those regrouped into it.
        chi = chi0.copy()
        chi[cols] = x - (k @ chi0 - chi0[cols])

    # Covariance σ²(GᵀG)⁻¹ of the weighted system, σ² its residual variance (for
    # the consistent fit: that of the unconstrained problem at the fit's residual,
    # exact where no constraint is active).
    rho2 = sum(float(np.sum((y_tr[j] - g_tr[j] @ x) ** 2)) / sigma_used[j] ** 2 for j in range(n))
    s2 = rho2 / (sum(len(yj) for yj in y_tr) - c)
    # From the normal matrix (an SVD of the tall G costs 20 times more): its
    # condition is the square of G's, 1e6-1e8 here, far from double precision's
    # limit; the rank was checked above.
    gtg = sum(gj / sigma_used[j] ** 2 for j, gj in enumerate(gram_tr))
    ev, v = np.linalg.eigh(gtg)
    if ev[0] <= 1e-13 * ev[-1]:  # near-singular after all: the SVD, accurately
        _, s, vt = np.linalg.svd(weighted(sigma_used)[0], full_matrices=False)
        ev, v = s[::-1] ** 2, vt[::-1].T
    if weights == "correlated":
        # The weights are the measured error levels (σ_j √τ_j): the covariance is
        # (GᵀG + P)⁻¹, P the precision of the priors on parameters that are base
        # columns themselves (link-side friction); the inertial prior is left
        # out (the band is then wider than the fit's where that prior binds).
        prec = np.zeros(c)
        for i, col in enumerate(cols):
            sd = (priors or {}).get(PARAM_NAMES[col % PARAMS_PER_JOINT])
            if sd is not None and np.count_nonzero(k[i]) == 1:
                prec[i] = 1.0 / sd**2
        cov = np.linalg.inv(gtg + np.diag(prec))
    else:
        cov = s2 * (v / ev) @ v.T
    std = np.sqrt(np.diag(cov))
    condition = float(math.sqrt(ev[-1] / ev[0]))
    condition_scaled = float(s_scaled[0] / s_scaled[-1])

    ident_robot = None
    if _friction is not None:
        notes.append("fitted with another friction law (comparison only): no robot")
    else:
        try:
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # a far-off tensor's margin
                ident_robot = robot.with_parameters(chi)
        except ValueError as e:
            if method == "consistent":  # the constraints promise a robot: never hand back a wrong one silently
                raise IdentificationError(
                    f"the consistent solution is not a valid robot ({e}); solver status "
                    f"{solver['status'] if solver else 'unknown'}"
                ) from None
            notes.append(f"no identified robot: {e} (the estimates stand as base parameters)")
    neg = [
        f"{names[i]} = {x[i]:.3g}"
        for i, col in enumerate(cols)
        if PARAM_NAMES[col % PARAMS_PER_JOINT] in ("Fvl", "Fcl", "Fvm", "Fcm") and x[i] < 0
    ]
    if neg:
        notes.append(
            "negative friction estimate(s): "
            + ", ".join(neg)
            + " (a negative coefficient feeds energy into a simulation)"
        )

    pred = w_all @ chi if method == "consistent" else known + g @ x
    test = ~rows_tr

    def rms(e, rws):
        if not rws.any():
            return None
        return np.array([np.sqrt(np.mean(e[rws[:, j], j] ** 2)) if rws[:, j].any() else np.nan for j in range(n)])

    return Identification(
        what=what,
        side=side,
        weights=weights,
        names=names,
        regrouping=[bp.regrouping[i] for i in rows],
        estimate=x,
        std=std,
        apriori=k @ chi0,
        condition=condition,
        condition_scaled=condition_scaled,
        sigma_joint=sigma,
        rms={
            "train": {"apriori": rms(tau - tau_apriori, rows_tr), "identified": rms(tau - pred, rows_tr)},
            "test": {"apriori": rms(tau - tau_apriori, test), "identified": rms(tau - pred, test)},
        },
        samples={"train": n_train, "test": int(test.any(axis=1).sum())},
        train=mask,
        robot=ident_robot,
        chi=chi,
        joint_names=robot.joint_names,
        notes=notes,
        columns=cols,
        fitted=pred,
        method=method,
        solver=solver,
        covariance=cov,
        residual_std=np.array([np.sqrt(np.mean((tau - pred)[rows_tr[:, j], j] ** 2)) for j in range(n)]),
        range={
            key: [float(f(a[rows_tr[:, j], j])) for j in range(n)]
            for key, a, f in (
                ("qd_min", qd, np.min),
                ("qd_max", qd, np.max),
                ("qdd_min", qdd, np.min),
                ("qdd_max", qdd, np.max),
            )
        },
    )


_PROBLEMS: dict = {}


def _check_priors(priors) -> dict:
    if not priors:
        return {}
    out = {}
    for name, sd in priors.items():
        if name not in PARAM_NAMES or name in INERTIAL_NAMES:
            raise IdentificationError(
                f"priors: {name!r} is not a friction, drive or offset parameter ({', '.join(PRIOR_KINDS)})"
            )
        sd = float(sd)
        if not (sd > 0 and math.isfinite(sd)):
            raise IdentificationError(f"priors: {name} needs a standard deviation > 0, got {priors[name]!r}")
        out[name] = sd
    return out


def _solve_consistent(
    robot, side, what, w_all, known, tau, rows_tr, sigma, lam, bounds, extra=False, friction_prior=0.0, priors=None
):
    """The SDP on the training equations, weighted by 1/σ_j; the compiled problem
    is kept per robot and choice (choosing λ re-solves without recompiling)."""
    import json as _json

    from .consistent import INERTIAL, ConsistentProblem

    n = robot.dof
    chi0 = robot.parameters()
    bp = base_parameters(robot, side)
    # Free: every inertial parameter (consistency is a property of the whole
    # link), and the others where they are a base column themselves; one
    # regrouped into another's column (e.g. Fvm1 into Fvl1 on the motor side,
    # Ia1 into ZZ1R) keeps its a-priori value, as in the least-squares path.
    base = np.zeros(PARAMS_PER_JOINT * n, dtype=bool)
    base[bp.columns] = True
    free = np.zeros(PARAMS_PER_JOINT * n, dtype=bool)
    for j in range(n):
        for kk, name in enumerate(PARAM_NAMES):
            col = PARAMS_PER_JOINT * j + kk
            if what == "friction":
                free[col] = name in FRICTION and base[col]
            else:
                free[col] = base[col] or name in INERTIAL
            if extra and name == "Fcm":
                free[col] = True
    key = (id(robot), side, what, extra, _json.dumps(bounds, sort_keys=True, default=str))
    if key not in _PROBLEMS:
        if len(_PROBLEMS) >= 8:
            _PROBLEMS.pop(next(iter(_PROBLEMS)))
        _PROBLEMS[key] = (robot, ConsistentProblem(robot, free, bounds))
    prob = _PROBLEMS[key][1]
    # The weighted equations are formed as they are (not through Gram matrices
    # summed per joint): the SDP's solution moves by up to 3e-3 N·m with the
    # rounding of its inputs (flat directions the prior holds), so its inputs
    # are kept bit for bit.
    y = tau  # every fixed parameter, a priori, is moved to the left side below
    a = np.vstack([w_all[rows_tr[:, j], j, :] / sigma[j] for j in range(n)])
    yv = np.concatenate([y[rows_tr[:, j], j] / sigma[j] for j in range(n)])
    # Fixed parameters move to the left side.
    yv = yv - a[:, ~free] @ chi0[~free]
    scale = 1.0 / math.sqrt(len(yv))  # objective per equation: λ does not depend on N
    h, gv = prob.reduce(a * scale, yv * scale)
    if friction_prior > 0:  # μ (Fv - Fv0)², Fv = scale · u
        for i, col in enumerate(prob.index):
            if PARAM_NAMES[col % PARAMS_PER_JOINT] in ("Fvl", "Fvm"):
                h[i, i] += friction_prior * prob.scale[i] ** 2
                gv[i] += friction_prior * prob.scale[i] * chi0[col]
    for i, col in enumerate(prob.index):  # Gaussian priors N(a priori, sd²), per equation
        sd = (priors or {}).get(PARAM_NAMES[col % PARAMS_PER_JOINT])
        if sd is not None:
            mu = 1.0 / (len(yv) * sd**2)
            h[i, i] += mu * prob.scale[i] ** 2
            gv[i] += mu * prob.scale[i] * chi0[col]
    chi, status = prob.solve(h, gv, lam)
    if chi is None:
        raise IdentificationError(f"the SDP solver (Clarabel) failed: status {status!r}; no robot identified")
    return chi, status


def _train_mask(train, count: int, n: int | None = None) -> np.ndarray:
    if train is None:
        return time_blocks(count)
    t = np.asarray(train)
    if t.dtype == bool and t.ndim == 2:
        if t.shape != (count, n):
            raise IdentificationError(f"train: an equation mask must have shape ({count}, {n}), got {t.shape}")
        return t.copy()
    if t.dtype == bool:
        if t.shape != (count,):
            raise IdentificationError(f"train: a boolean mask must have {count} entries, got shape {t.shape}")
        return t.copy()
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise IdentificationError("train: expected None, a boolean mask over the samples or integer indices")
    if t.size and (t.min() < -count or t.max() >= count):
        raise IdentificationError(f"train: index out of range for {count} samples")
    mask = np.zeros(count, dtype=bool)
    mask[t] = True
    return mask


def identify_measurements(robot: Robot, data: Measurements, **options) -> Identification:
    """`identify` on a Measurements object."""
    data.check(robot.dof)
    return identify(robot, data.q, data.qd, data.qdd, data.tau, **options)


# --- figure -------------------------------------------------------------------------
def figure(ident: Identification, robot: Robot, data: Measurements):
    """Held-out samples: measured torque with the a-priori and identified
    predictions (left) and both residuals (right), per joint."""
    return draw_figure(figure_data(ident, robot, data))


def figure_data(ident: Identification, robot: Robot, data: Measurements) -> dict:
    """What `figure` draws, as plain arrays and strings (it pickles: `lwrsim
    identify` has it drawn by lwrsim.viz.figworker's process; no matplotlib here)."""
    test = ~ident.train if ident.train.ndim == 1 else ~ident.train.all(axis=1)
    if not test.any():
        test = ident.train  # nothing held out: show the training samples
    sd = None
    if ident.covariance is not None and ident.residual_std is not None:
        sd = ident.band(robot.regressor_batch(data.q[test], data.qd[test], data.qdd[test], side=ident.side))
    return {
        "t": data.t[test] - data.t[0],
        "tau": data.tau[test],
        "apriori": robot.idm_batch(data.q[test], data.qd[test], data.qdd[test], side=ident.side),
        "pred": ident.fitted[test],
        "sd": sd,
        "names": list(robot.joint_names),
        "side": ident.side,
        "what": ident.what,
        "held_out": bool((~ident.train).any()),
    }


def draw_figure(d: dict):
    """The figure of `figure_data`'s dict."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    t, tau, apriori, pred, sd, names = d["t"], d["tau"], d["apriori"], d["pred"], d["sd"], d["names"]
    n = len(names)
    fig = Figure(figsize=(11, 1.55 * n + 1.0))
    axes = fig.subplots(n, 2, sharex=True, squeeze=False)
    label = "held-out" if d["held_out"] else "training"
    fig.suptitle(
        f"{label} samples: measured and predicted {d['side']}-side torques "
        f"({'all base parameters' if d['what'] == 'all' else 'friction and offsets'} identified)",
        fontsize=11,
    )
    for j in range(n):
        ax, ax_e = axes[j]
        ax.plot(t, tau[:, j], color="k", lw=1.0, label="measured")
        ax.plot(t, apriori[:, j], color="0.55", lw=0.9, ls="--", label="a priori")
        ax.plot(t, pred[:, j], color="C0", lw=0.9, label="identified")
        if sd is not None:
            ax.fill_between(
                t,
                pred[:, j] - 1.96 * sd[:, j],
                pred[:, j] + 1.96 * sd[:, j],
                color="C0",
                alpha=0.2,
                lw=0,
                label="95 % band",
            )
        ax.set_ylabel(f"{names[j]}\n(N·m)", fontsize=9)
        ax_e.plot(t, tau[:, j] - apriori[:, j], color="0.55", lw=0.8, label="a priori")
        ax_e.plot(t, tau[:, j] - pred[:, j], color="C3", lw=0.8, label="identified")
        ax_e.set_ylabel("residual (N·m)", fontsize=9)
    axes[0][0].legend(loc="best", fontsize=7)
    axes[0][1].legend(loc="best", fontsize=7)
    axes[0][0].set_title("torque", fontsize=10)
    axes[0][1].set_title("measured − predicted", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel("time from the first sample (s)")
    for ax in axes.ravel():
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.tick_params(labelsize=8)
        ax.yaxis.set_major_locator(MaxNLocator(4))  # fewer ticks: their drawing is most of the figure's cost
    # Fixed margins, not tight_layout: its extra draw of 14 axes doubled the
    # figure's cost (the command's budget is a few seconds).
    fig.subplots_adjust(
        left=0.08,
        right=0.985,
        bottom=0.45 / fig.get_figheight(),
        top=1 - 0.75 / fig.get_figheight(),
        hspace=0.18,
        wspace=0.2,
    )
    return fig

"""Type stubs of the extension module lwrsim._core (the Rust core's bindings,
crates/lwrsim-py). Names prefixed with an underscore are for typing only and do
not exist at run time; every other name is what the module exports
(tests/test_stubs.py checks both ways). Arrays are float64 unless said; inputs
take anything numpy converts (lists, tuples, arrays of another dtype)."""

from collections.abc import Callable, Sequence
from typing import Any, Literal, Protocol, TypeAlias, TypedDict

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

_Array: TypeAlias = npt.NDArray[np.float64]
_Side: TypeAlias = Literal["motor", "link"]
_Objective: TypeAlias = Literal["seed", "limits"]

__version__: str
PARAMS_PER_JOINT: int
"""Standard parameters per joint (17, docs/model.md §5)."""
PARAM_NAMES: list[str]
"""The standard parameters of one joint, in regressor order (docs/model.md §5)."""

# --------------------------------------------------------------------- limits

class _Limits(TypedDict):
    max_log_values: int
    max_substeps: int
    max_delay_samples: int
    min_dpi: int
    max_dpi: int
    max_figure_pixels: int

LIMITS: _Limits
"""The core's size limits (docs/scenario-file.md): one rule for the scenario checks,
the reference sampler, the loop and the figures."""

class LimitError(ValueError):
    """A size over its limit (samples, sub-steps, delay, dpi, figure size) or a
    value that cannot be a count."""

    field: str
    """The setting at fault."""

def sample_count(duration: float, ts: float, columns: int = 1) -> int:
    """Samples at 0, ts, ..., floor(duration/ts) ts; LimitError when samples ×
    columns exceeds LIMITS["max_log_values"]."""

# --------------------------------------------------------------------- scenario rules

ANALYTIC_INTEGRATORS: list[str]
"""The analytic plant's integrators; the first is the default."""
FRICTION_COMPENSATIONS: list[str]
"""Computed torque's friction compensations; the first is the default."""

class _IgmDefaults(TypedDict):
    tolerance: float
    damping: float
    sigma_threshold: float

IGM_DEFAULTS: _IgmDefaults
"""The IGM's default tolerance (m and rad), damping and σ threshold."""

def gains_from_omega(omega: npt.ArrayLike, zeta: npt.ArrayLike) -> tuple[_Array, _Array]:
    """(Kp, Kv) = (ω², 2ζω), per joint."""

# --------------------------------------------------------------------- the robot

class Robot:
    """The compiled model of one robot and its workspace. Build it through
    `lwrsim.Robot`, which checks the robot file."""

    def __new__(
        cls,
        name: str,
        joint_names: list[str],
        mdh: npt.ArrayLike,
        parameters: npt.ArrayLike,
        limits: npt.ArrayLike,
        gravity: npt.ArrayLike,
        base: npt.ArrayLike,
        tool: npt.ArrayLike,
    ) -> Self:
        """mdh (n, 5): sigma, alpha, d, theta_offset, r; parameters (17n);
        limits (n, 5): q_min, q_max, qd_max, qdd_max, tau_max; gravity (3);
        base, tool (4, 4)."""
    @property
    def dof(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def mdh(self) -> _Array:
        """(n, 5): sigma, alpha, d, theta_offset, r."""
    @property
    def limits(self) -> _Array:
        """(n, 5): q_min, q_max, qd_max, qdd_max, tau_max (inf where unknown)."""
    @property
    def gravity_vector(self) -> _Array:
        """Gravity in the world frame (3)."""
    @property
    def base(self) -> _Array:
        """World -> frame 0 (4, 4)."""
    @property
    def tool(self) -> _Array:
        """Frame n -> tool (4, 4)."""
    def with_parameters(self, chi: npt.ArrayLike) -> Self:
        """The same robot, of the same class, with other standard parameters
        (17n); ValueError on a wrong count or a non-finite one. Attributes a
        subclass adds are not copied."""
    def parameters(self) -> _Array:
        """The 17n standard parameters, joint after joint."""
    def idm(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        qdd: npt.ArrayLike,
        side: _Side = "motor",
        wrench: npt.ArrayLike | None = None,
    ) -> _Array:
        """Joint torques (n); wrench (6): force then moment exerted by the tool,
        world frame, at the tool point."""
    def idm_batch(self, q: npt.ArrayLike, qd: npt.ArrayLike, qdd: npt.ArrayLike, side: _Side = "motor") -> _Array:
        """(N, n) states -> (N, n) torques."""
    def inertia(self, q: npt.ArrayLike) -> _Array:
        """A(q), (n, n), drive inertias included."""
    def h(
        self, q: npt.ArrayLike, qd: npt.ArrayLike, side: _Side = "motor", wrench: npt.ArrayLike | None = None
    ) -> _Array: ...
    def gravity(self, q: npt.ArrayLike) -> _Array: ...
    def forward(
        self, q: npt.ArrayLike, qd: npt.ArrayLike, tau: npt.ArrayLike, wrench: npt.ArrayLike | None = None
    ) -> _Array:
        """q̈ = A⁻¹(τ - H); ArithmeticError if A is not positive definite."""
    def regressor(self, q: npt.ArrayLike, qd: npt.ArrayLike, qdd: npt.ArrayLike, side: _Side = "motor") -> _Array:
        """W (n, 17n) with idm = W @ parameters()."""
    def regressor_batch(self, q: npt.ArrayLike, qd: npt.ArrayLike, qdd: npt.ArrayLike, side: _Side = "motor") -> _Array:
        """(N, n) states -> (N, n, 17n)."""
    def dgm(self, q: npt.ArrayLike) -> _Array:
        """World -> tool transform (4, 4)."""
    def pose(self, q: npt.ArrayLike) -> _Array:
        """X = (x, y, z, θ1, θ2, θ3) (6)."""
    def jacobian(self, q: npt.ArrayLike) -> _Array:
        """(6, n), world frame, at the tool point, linear rows first."""
    def jdot_qd(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> _Array:
        """J̇q̇ (6)."""

def mdh_transform(alpha: float, d: float, theta: float, r: float) -> _Array:
    """Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r), (4, 4): frame j in frame j-1."""

def check_rigid_transform(name: str, t: npt.ArrayLike) -> None:
    """ValueError "<name> transform ..." unless t is a (4, 4) rigid transform."""

def inertia_at_com(chi: npt.ArrayLike) -> tuple[_Array, _Array]:
    """(c (3), I_c (3, 3)) of one joint's 17 standard parameters: the centre of
    mass MS / M and the inertia about it, frame j."""

def bryant_to_rotation(theta: npt.ArrayLike) -> _Array:
    """R = Rot(x, θ1) Rot(y, θ2) Rot(z, θ3), (3, 3)."""

def rotation_to_bryant(rotation: npt.ArrayLike) -> _Array:
    """(θ1, θ2, θ3) of a (3, 3) rotation; θ1 = 0 at θ2 = ±π/2."""

def bryant_rate_matrix(theta: npt.ArrayLike) -> _Array:
    """B(θ) (3, 3) with ω = B θ̇."""

# --------------------------------------------------------------------- trajectories

class JointTrajectory:
    """Degree-5 segments through every point at rest, minimum time,
    synchronised over the joints, `dwell` s at rest between segments."""

    def __new__(cls, points: npt.ArrayLike, kv: npt.ArrayLike, ka: npt.ArrayLike, dwell: float = 0.0) -> Self: ...
    @property
    def dof(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def dwell(self) -> float: ...
    @property
    def points(self) -> _Array:
        """(m, n)."""
    @property
    def segment_durations(self) -> list[float]: ...
    @property
    def segment_starts(self) -> list[float]: ...
    @property
    def limiting_joints(self) -> list[int]:
        """0-based joint that sets each segment's duration, -1 when none moves."""
    @property
    def limiting_kinds(self) -> list[Literal["velocity", "acceleration", "none"]]: ...
    def evaluate(self, t: float) -> tuple[_Array, _Array, _Array]:
        """(q, qd, qdd) at t, clamped to [0, duration]."""
    def sample(self, ts: float, t_end: float | None = None) -> tuple[_Array, _Array, _Array, _Array]:
        """(t (N,), q, qd, qdd (N, n)) at 0, ts, 2 ts, ... up to t_end (default: duration)."""
    def check_joint_limits(self, robot: Robot) -> None:
        """ValueError naming point and joint for a point outside the joint range."""

class _CartesianState(TypedDict):
    x: _Array
    p: _Array
    v: _Array
    a: _Array
    w: _Array
    wd: _Array
    rotation: _Array

class _CartesianSamples(_CartesianState):
    t: _Array

class _CartesianReferenceSamples(TypedDict):
    t: _Array
    x: _Array
    q: _Array
    qd: _Array
    qdd: _Array

class CartesianTrajectory:
    """Multi-point Cartesian degree-5 motion through rest."""

    def __new__(
        cls,
        poses: npt.ArrayLike,
        kv: npt.ArrayLike,
        ka: npt.ArrayLike,
        dwell: float = 0.0,
        orientation: Literal["bryant", "geodesic"] = "bryant",
    ) -> Self:
        """poses (m, 6): x, y, z, θ1, θ2, θ3; kv, ka: 6 values (or 4 in geodesic
        mode: x, y, z, rotation angle)."""
    @property
    def duration(self) -> float: ...
    def segment_times(self) -> _Array:
        """Start time and duration of each segment, (m - 1, 2)."""
    def evaluate(self, t: float) -> _CartesianState:
        """x (6), p, v, a, w, wd (3, world frame), rotation (3, 3) at t."""
    def sample(self, ts: npt.ArrayLike) -> _CartesianSamples:
        """The same at every time of ts, stacked (N, ...), with t."""

class CartesianReference:
    """Joint reference of a Cartesian motion (q_d = IGM(X_d) warm-started along
    the path), optionally after a joint-space move from q_from."""

    def __new__(
        cls,
        robot: Robot,
        trajectory: CartesianTrajectory,
        q_seed: npt.ArrayLike,
        q_from: npt.ArrayLike | None = None,
        kv_joint: npt.ArrayLike | None = None,
        ka_joint: npt.ArrayLike | None = None,
        approach_dwell: float = 0.0,
        tol_p: float = 1e-10,
        tol_o: float = 1e-10,
        max_iter: int = 100,
        damping: float = 0.05,
        sigma_threshold: float = 0.05,
        null_gain: float = 1.0,
        objective: _Objective = "seed",
    ) -> Self:
        """IgmError for a pose out of reach or a first pose without solution."""
    @property
    def dof(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def cartesian_start(self) -> float: ...
    @property
    def q_start(self) -> _Array: ...
    @property
    def trajectory(self) -> CartesianTrajectory: ...
    def evaluate(self, t: float) -> tuple[_Array, _Array, _Array]:
        """(q_d, qd_d, qdd_d) at t (increasing t: warm start from the last call)."""
    def sample(self, ts: npt.ArrayLike) -> _CartesianReferenceSamples:
        """t, x (N, 6), q, qd, qdd (N, n) on a fresh copy; IgmError naming the time."""

# --------------------------------------------------------------------- IGM

class _IgmReportDict(TypedDict):
    success: bool
    reason: str
    iterations: int
    restarts: int
    residual_p: float
    residual_o: float
    sigma_min: float

class IgmError(ValueError):
    """The IGM found no valid solution. The attributes are set when the error
    comes from a solve (a message-only IgmError has none of them)."""

    reason: Literal["out of reach", "joint limit", "no convergence"]
    pose: list[float]
    residual_p: float
    residual_o: float
    iterations: int
    time: float | None
    distance: float  # out of reach only
    reach: float  # out of reach only
    joints: list[int]  # joint limit only (0-based)

def igm(
    robot: Robot,
    target: npt.ArrayLike,
    q_seed: npt.ArrayLike,
    tol_p: float = 1e-10,
    tol_o: float = 1e-10,
    max_iter: int = 100,
    damping: float = 0.05,
    sigma_threshold: float = 0.05,
    null_gain: float = 1.0,
    objective: _Objective = "seed",
    restarts: int = 4,
) -> tuple[_Array, _IgmReportDict]:
    """target: (4, 4) world -> tool, or X (6). Raises IgmError."""

def reach(robot: Robot) -> tuple[_Array, float]:
    """Centre (3) and radius of a ball holding every reachable tool position."""

# --------------------------------------------------------------------- controllers

class Pid:
    def __new__(
        cls,
        kp: npt.ArrayLike,
        ki: npt.ArrayLike,
        kd: npt.ArrayLike,
        fc: float = 50.0,
        i_max: npt.ArrayLike | None = None,
        gravity_model: Robot | None = None,
    ) -> Self: ...
    @property
    def dof(self) -> int: ...
    @property
    def kp(self) -> _Array: ...
    @property
    def ki(self) -> _Array: ...
    @property
    def kd(self) -> _Array: ...
    @property
    def fc(self) -> float: ...
    @property
    def i_max(self) -> _Array | None: ...
    @property
    def gravity_model(self) -> Robot | None: ...

_Friction: TypeAlias = Literal["model", "desired", "none"]

class ComputedTorque:
    def __new__(cls, model: Robot, kp: npt.ArrayLike, kv: npt.ArrayLike, friction: _Friction = "model") -> Self: ...
    @staticmethod
    def from_omega(
        model: Robot,
        omega: float | npt.ArrayLike,
        zeta: float | npt.ArrayLike | None = None,
        friction: _Friction = "model",
    ) -> ComputedTorque:
        """Kp = ω², Kv = 2ζω (zeta default 1)."""
    @property
    def dof(self) -> int: ...
    @property
    def friction(self) -> _Friction: ...
    @property
    def kp(self) -> _Array: ...
    @property
    def kv(self) -> _Array: ...
    @property
    def model(self) -> Robot: ...

class ControllerMeasurement:
    """What a Python controller is measured with: read-only (n) views,
    rewritten each sample (copy what you keep)."""

    @property
    def q(self) -> _Array: ...
    @property
    def qd(self) -> _Array: ...
    @property
    def qdd(self) -> _Array: ...
    @property
    def tau_s(self) -> _Array: ...

class ControllerReference:
    """The desired motion at the sample: read-only (n) views."""

    @property
    def q(self) -> _Array: ...
    @property
    def qd(self) -> _Array: ...
    @property
    def qdd(self) -> _Array: ...

class PythonController:
    """A Python controller for `simulate`: `obj` has command(t, measurement,
    reference) -> tau (n) and optionally reset(ts=, model=), or is a function of
    (t, measurement, reference). `model` is passed to obj.reset."""

    def __new__(cls, obj: Any, dof: int, model: Robot | None = None) -> Self: ...
    @property
    def obj(self) -> Any: ...
    @property
    def dof(self) -> int: ...
    @property
    def model(self) -> Robot | None: ...

# --------------------------------------------------------------------- plants

_Measurement: TypeAlias = tuple[_Array, _Array, _Array, _Array]

class AnalyticPlant:
    def __new__(
        cls,
        robot: Robot,
        integrator: Literal["time_stepping", "rk4"] = "time_stepping",
        substeps: int = 1,
        friction_epsilon: float = 1e-3,
    ) -> Self: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def dof(self) -> int: ...
    @property
    def integrator(self) -> Literal["time_stepping", "rk4"]: ...
    @property
    def substeps(self) -> int: ...
    @property
    def friction_epsilon(self) -> float: ...
    def friction_stiffness(self, q: npt.ArrayLike | None = None) -> float: ...
    def rk4_substeps_needed(self, ts: float, q: npt.ArrayLike | None = None) -> int: ...
    def reset(self, q0: npt.ArrayLike, qd0: npt.ArrayLike) -> None: ...
    def step(self, tau: npt.ArrayLike, dt: float) -> None:
        """Advances by dt under the held motor torque tau; SimulationError on failure."""
    def measurement(self) -> _Measurement:
        """(q, qd, qdd, tau_s)."""

class MujocoNative:
    """The MuJoCo plant stepped from Rust; made by `MujocoPlant.native()`."""

    def __new__(cls, owner: Any, library: str) -> Self: ...
    @property
    def dof(self) -> int: ...
    @property
    def plant(self) -> Any:
        """The Python MujocoPlant this drives."""
    def reset(self, q0: npt.ArrayLike, qd0: npt.ArrayLike) -> None: ...
    def step(self, tau: npt.ArrayLike, dt: float) -> None: ...
    def measurement(self) -> tuple[list[float], list[float], list[float], list[float]]: ...

class _Wrench(TypedDict, total=False):
    body: Literal["tool"] | int  # a 0-based link index; default "tool"
    point: Sequence[float]  # in the body's frame, m; default 0
    force: Sequence[float]  # world frame, N; default 0
    moment: Sequence[float]  # world frame, N·m; default 0
    profile: Literal["constant", "step", "ramp", "table"]  # default "constant"
    t_start: float  # step, ramp
    t_end: float  # ramp
    times: Sequence[float]  # table
    scale: Sequence[float]  # table

# Built dicts (dict[str, Any]) are accepted too: the keys are checked at run time.
def set_external_wrenches(plant: AnalyticPlant, wrenches: Sequence[_Wrench | dict[str, Any]]) -> None:
    """The wrenches the plant's arm feels from its next reset on (empty: none)."""

def external_torques(
    robot: Robot, wrenches: Sequence[_Wrench | dict[str, Any]], q: Sequence[float], t: float
) -> list[float]:
    """τ_ext = Σ Jᵀ w(t) at q (n, N·m)."""

# --------------------------------------------------------------------- the loop

class _PlantLike(Protocol):
    def reset(self, q0: _Array, qd0: _Array) -> object: ...
    def step(self, tau: _Array, dt: float) -> object: ...
    def measurement(self) -> tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike]: ...

class _ReferenceLike(Protocol):
    @property
    def duration(self) -> float: ...
    def evaluate(self, t: float) -> tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike]: ...

class _SimulationLog(TypedDict):
    t: _Array
    q_d: _Array
    qd_d: _Array
    qdd_d: _Array
    q: _Array
    qd: _Array
    qdd: _Array
    tau_ctrl: _Array
    tau_cmd: _Array
    tau_applied: _Array
    tau_s: _Array
    e: _Array
    ed: _Array
    clipped: npt.NDArray[np.bool_]
    clip_count: npt.NDArray[np.int64]

class _SensedLog(_SimulationLog, total=False):
    """A log of a run with `sensors`: what the controller was given."""

    q_sensed: _Array
    qd_sensed: _Array
    tau_s_sensed: _Array

class _Sensors(TypedDict, total=False):
    """The `sensors` of `simulate` (docs/sensors.md); missing keys: exact
    encoders and velocity, no torque noise, bias or filter."""

    encoder_step: Sequence[float]  # rad (or m) per count, per joint
    velocity: Literal["exact", "difference", "lowpass", "butterworth2"]
    velocity_fc: float  # Hz, for "lowpass" and "butterworth2"
    torque_noise: Sequence[float]  # N·m, per joint
    torque_bias: Sequence[float]  # N·m, per joint
    torque_fc: float | None  # Hz
    seed: int

class SimulationError(RuntimeError):
    """A closed-loop run stopped: divergence, plant or reference failure."""

    time: float
    joint: int | None
    result: _SensedLog

def simulate(
    reference: JointTrajectory | CartesianReference | _ReferenceLike,
    controller: Pid | ComputedTorque | PythonController,
    plant: AnalyticPlant | MujocoNative | _PlantLike,
    ts: float,
    duration: float,
    delay_samples: int = 1,
    q0: npt.ArrayLike | None = None,
    qd0: npt.ArrayLike | None = None,
    tau_max: npt.ArrayLike | None = None,
    qd_max: npt.ArrayLike | None = None,
    sensors: _Sensors | dict[str, Any] | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> _SensedLog:
    """Runs the closed loop; the log as a dict of arrays (N rows). tau_max,
    qd_max default to the limits of the plant's robot (else of the controller's
    model). progress(k, samples) is called now and then; Ctrl-C stops the run
    (SimulationError with the log so far)."""

# --------------------------------------------------------------------- batches

_BatchRun: TypeAlias = tuple[
    JointTrajectory | CartesianReference,
    Pid | ComputedTorque,
    AnalyticPlant | None,  # None: a plant of mujoco_plants
    float,  # ts
    float,  # duration
    int,  # delay_samples
    npt.ArrayLike | None,  # the controller model's 17n parameters (None: as built)
    npt.ArrayLike | None,  # the analytic plant robot's 17n parameters
]

class _BatchResult(TypedDict):
    status: list[Literal["ok", "failed", "refused"] | None]  # None: not started
    message: list[str]
    time: list[float | None]
    joint: list[int | None]
    seconds: list[float]
    samples: list[int]
    max_position_error: _Array  # (runs, n), NaN where a run has none
    rms_position_error: _Array
    max_velocity_error: _Array
    rms_velocity_error: _Array
    max_torque: _Array
    clipped_samples: _Array
    logs: list[_SimulationLog | None]
    interrupted: bool

def simulate_batch(
    runs: Sequence[_BatchRun],
    workers: int | None = None,
    keep_every: int = 0,
    mujoco_plants: list[MujocoNative] | None = None,
    progress: Callable[[int], object] | None = None,
) -> _BatchResult:
    """Many closed-loop runs on every core, the GIL released; keep_every > 0
    keeps every k-th row of each log (0: no logs). progress(done) is called as
    runs finish; Ctrl-C starts no new run and sets `interrupted`."""

"""Type stubs of the extension module lwrsim._core (the Rust core's bindings,
crates/lwrsim-py). Names prefixed with an underscore are for typing only and do
not exist at run time; every other name is what the module exports
(tests/test_stubs.py checks both ways). Arrays are float64 unless said; inputs
take anything numpy converts (lists, tuples, arrays of another dtype)."""

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, TypeAlias, TypedDict

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

from lwrsim.protocols import Plant as _PlantLike
from lwrsim.protocols import Reference as _ReferenceLike

_Array: TypeAlias = npt.NDArray[np.float64]
_Side: TypeAlias = Literal["motor", "link"]
_Objective: TypeAlias = Literal["seed", "limits"]

__version__: str
PARAMS_PER_JOINT: int
"""Standard parameters per joint (17, docs/model.md §5)."""
PARAM_NAMES: list[str]
"""The standard parameters of one joint, in regressor order (docs/model.md §5)."""

class _Names(TypedDict):
    side: list[str]
    objective: list[str]
    orientation: list[str]
    integrator: list[str]
    friction: list[str]
    velocity: list[str]
    profile: list[str]

NAMES: _Names
"""The allowed names of each setting chosen by name (the core's lists)."""

FILTERING_VELOCITY_ESTIMATES: list[str]
"""The velocity estimates that filter, so need a cutoff velocity_fc."""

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

def write_csv(path: str, table: npt.NDArray[np.float64], header: bytes) -> None:
    """The line `header` then the rows of `table` at path, as np.savetxt(fmt="%.10g",
    delimiter=",", comments="") writes them."""

def draw_grids(jobs: list[tuple[str, dict[str, Any]]], font: str) -> list[list[list[int]]]:
    """Each (path, grid) of `jobs` (a grid description of lwrsim.viz.grids) drawn
    into a PNG file at its path, side by side with the GIL released, its text in
    the TrueType font at `font`: each figure's panel boxes in pixels (x0, y0, x1, y1)."""

def sample_count(duration: float, ts: float, columns: int = 1) -> int:
    """Samples at 0, ts, ..., floor(duration/ts) ts; LimitError when samples ×
    columns exceeds LIMITS["max_log_values"]."""

# --------------------------------------------------------------------- errors
# One class per kind of the core's error (docs/bad-input.md); LimitError above,
# IgmError and SimulationError below with their attributes.

class ModelError(ValueError):
    """A robot model refused: its MDH table, parameters, base or tool transform."""

class TrajectoryError(ValueError):
    """A joint or Cartesian trajectory refused: its points, speed limits, dwell or times."""

class ControlError(ValueError):
    """A controller refused: its gains, filter or model."""

class ConfigError(ValueError):
    """A setting refused before anything runs: of a run, the sensors, the loads, the IGM or a batch."""

class PlantError(RuntimeError, ValueError):
    """A plant refused its settings or state (the ValueError it was), or failed to
    step (the RuntimeError it was)."""

class SingularInertiaError(ArithmeticError):
    """Forward dynamics: the inertia matrix A(q) is not positive definite."""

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
    def physical_problem(self) -> str | None:
        """Why this robot is not a physical arm (naming joint and parameter), or None."""
    def payload_increment(self, mass: float, com: npt.ArrayLike, inertia_com: npt.ArrayLike) -> _Array:
        """What a payload fixed to the tool adds to the 17n standard parameters."""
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
        """q̈ = A⁻¹(τ - H); SingularInertiaError (an ArithmeticError) if A is not positive definite."""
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
    def frame_origins(self, q: npt.ArrayLike) -> _Array:
        """Base, frame 1..n and tool-point origins over a motion: (N, n) → (N, n + 2, 3)."""

def mdh_transform(alpha: float, d: float, theta: float, r: float) -> _Array:
    """Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r), (4, 4): frame j in frame j-1."""

class _Defaults(TypedDict):
    ts: float
    settle: float
    delay_samples: int
    substeps: int
    friction_epsilon: float
    pid_fc: float
    omega: float
    zeta: float
    dwell: float
    robot: str

DEFAULTS: _Defaults
"""The defaults of a run's settings (lwrsim_core::defaults), which the scenario check fills in."""

CONSISTENCY_RTOL: float
"""The margin (of the trace) by which a link's inertia must be inside the consistent set."""

class _RobotBounds(TypedDict):
    length: float
    mass: tuple[float, float]
    inertia: float
    friction: float
    gravity: float

ROBOT_BOUNDS: _RobotBounds
"""Magnitude bounds of a serial arm's description (SI)."""

def inertial_problem(chi: npt.ArrayLike) -> str | None:
    """Why one joint's 17 standard parameters are not those of a rigid body, or None."""

def physical_problem(chi: npt.ArrayLike) -> tuple[str, str] | None:
    """(parameter, reason) why one joint's 17 parameters are not a physical link and drive, or None."""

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
        tol_p: float | None = None,
        tol_o: float | None = None,
        max_iter: int | None = None,
        damping: float | None = None,
        sigma_threshold: float | None = None,
        null_gain: float | None = None,
        objective: _Objective | None = None,
    ) -> Self:
        """IgmError for a pose out of reach or a first pose without solution;
        ConfigError or TrajectoryError for a bad setting. An IGM setting left
        None takes its default (IGM_DEFAULTS)."""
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

class _IgmDefaults(TypedDict):
    tol_p: float
    tol_o: float
    max_iter: int
    damping: float
    sigma_threshold: float
    null_gain: float
    objective: _Objective
    restarts: int

IGM_DEFAULTS: _IgmDefaults
"""The default of every IGM setting (docs/model.md §13): what `igm` and
`CartesianReference` use for a setting left None."""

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
    tol_p: float | None = None,
    tol_o: float | None = None,
    max_iter: int | None = None,
    damping: float | None = None,
    sigma_threshold: float | None = None,
    null_gain: float | None = None,
    objective: _Objective | None = None,
    restarts: int | None = None,
) -> tuple[_Array, _IgmReportDict]:
    """target: (4, 4) world -> tool, or X (6). Raises IgmError."""

def reach(robot: Robot) -> tuple[_Array, float]:
    """Centre (3) and radius of a ball holding every reachable tool position."""

def first_out_of_reach(robot: Robot, positions: npt.ArrayLike) -> tuple[int, float, float] | None:
    """The first of positions (m x 3) out of reach: (index from 0, distance from the
    reach centre, reach), or None when all are within reach."""

# --------------------------------------------------------------------- controllers

class Pid:
    def __new__(
        cls,
        kp: npt.ArrayLike,
        ki: npt.ArrayLike,
        kd: npt.ArrayLike,
        fc: float = ...,  # DEFAULTS["pid_fc"]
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

def gains_from_omega(omega: npt.ArrayLike, zeta: npt.ArrayLike) -> tuple[_Array, _Array]:
    """(Kp, Kv) = (ω², 2ζω) per joint (docs/model.md §16)."""

def hold_gain(plant: str, integrator: str, substeps: int) -> float:
    """How far one period's held acceleration moves the position, in units of ts², for the plant's own step."""

def ctc_spectral_radius(kp: float, kv: float, ts: float, delay: int, hold: float = 0.5) -> float:
    """The spectral radius of one joint's sampled computed-torque error loop (below 1: stable)."""

def pid_spectral_radius(
    kp: float, ki: float, kd: float, inertia: float, ts: float, delay: int, hold: float = 0.5
) -> float:
    """The spectral radius of one joint's sampled loop under the discrete PID (below 1: stable)."""

def ctc_refusal(kp: npt.ArrayLike, kv: npt.ArrayLike, ts: float, delay: int, hold: float = 0.5) -> str | None:
    """The core's refusal of computed-torque gains the sampled loop cannot hold (None: every joint stable)."""

def pid_refusal(
    joint_names: list[str],
    kp: npt.ArrayLike,
    ki: npt.ArrayLike,
    kd: npt.ArrayLike,
    inertia_min: npt.ArrayLike,
    inertia_max: npt.ArrayLike,
    ts: float,
    delay: int,
    hold: float = 0.5,
) -> str | None:
    """The core's refusal of PID gains on the inertias each joint sees (None: every joint stable)."""

def check_gains(name: str, values: npt.ArrayLike, positive: bool = False) -> None:
    """Each gain finite and >= 0 (> 0 where positive); raises ControlError naming the joint."""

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
        substeps: int = ...,  # DEFAULTS["substeps"]
        friction_epsilon: float = ...,  # DEFAULTS["friction_epsilon"]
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
        """Advances by dt under the held motor torque tau; PlantError on failure."""
    def measurement(self) -> _Measurement:
        """(q, qd, qdd, tau_s)."""

def mujoco_step_mode(rk4: bool, acceleration: str) -> Literal["rk4", "split", "step"]:
    """How the MuJoCo plant steps a control period, for an RK4 (True) or an
    Euler-type integrator and an acceleration setting ("state" or "step");
    ValueError for another setting or "step" with RK4."""

def mujoco_period(timestep: float | None, substeps: int | None, dt: float) -> tuple[float, int]:
    """MuJoCo's step (s) and the steps per control period dt (s) for the plant's
    timestep and substeps (None: follows from dt; neither: one step per period);
    ValueError where dt is not timestep x substeps."""

class MujocoCoefficients:
    """The MuJoCo plant's drive coefficients per joint (friction False: no
    motor friction) and its sensor torque (docs/model.md §21)."""

    def __new__(cls, robot: Robot, friction: bool) -> Self: ...
    @property
    def offm(self) -> list[float]: ...
    @property
    def ia(self) -> list[float]: ...
    @property
    def fvm(self) -> list[float]: ...
    @property
    def motor_share(self) -> list[float]:
        """Fcm / (Fcm + Fcl); 0 where that is 0 or without friction."""
    @property
    def offl(self) -> list[float]: ...
    def sensor_torques(
        self,
        qfrc_actuator: npt.NDArray[np.float64],
        qacc: npt.NDArray[np.float64],
        qvel: npt.NDArray[np.float64],
        friction_force: npt.NDArray[np.float64],
        out: npt.NDArray[np.float64],
    ) -> None:
        """τ_s into out (n, contiguous float64 arrays); friction_force is MuJoCo's
        joint friction force."""

class MujocoNativeConfig:
    """What `MujocoNative` needs of a MujocoPlant, filled once by
    `MujocoPlant.native()`: the arrays are the `mujoco` package's views of the
    data (n floats each)."""

    def __new__(
        cls,
        *,
        library: str,
        model_address: int,
        data_address: int,
        qpos: npt.NDArray[np.float64],
        qvel: npt.NDArray[np.float64],
        qacc: npt.NDArray[np.float64],
        ctrl: npt.NDArray[np.float64],
        qfrc_actuator: npt.NDArray[np.float64],
        qfrc_constraint: npt.NDArray[np.float64],
        warning_counts: npt.NDArray[np.int32],
        step_mode: Literal["rk4", "split", "step"],
        coefficients: MujocoCoefficients,
        q_min: Sequence[float],
        q_max: Sequence[float],
        wrenches: MujocoWrenches | None = None,
    ) -> Self: ...
    @property
    def step_mode(self) -> Literal["rk4", "split", "step"]: ...

class MujocoNative:
    """The MuJoCo plant stepped from Rust; made by `MujocoPlant.native()`. It
    calls back into `plant` (reset, measurement, start_period, warning_message,
    bad_torque_message) for the rare cases."""

    def __new__(cls, plant: Any, config: MujocoNativeConfig) -> Self: ...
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

class MujocoWrenches:
    """External wrenches on the bodies of a MuJoCo data: (body id, wrench dict,
    the point in that body's frame) pairs and the data's xpos, xmat, xipos and
    xfrc_applied (nbody rows, contiguous)."""

    def __new__(
        cls,
        wrenches: Sequence[tuple[int, _Wrench | dict[str, Any]]],
        xpos: npt.NDArray[np.float64],
        xmat: npt.NDArray[np.float64],
        xipos: npt.NDArray[np.float64],
        xfrc_applied: npt.NDArray[np.float64],
    ) -> Self: ...
    def __len__(self) -> int: ...
    def apply(self, t: float) -> None:
        """Writes xfrc_applied for time t (force at the point moved to the body's
        centre of mass) from the body poses of the last position stage."""

WRENCH_PROFILE_FIELDS: dict[str, list[str]]
"""The fields each wrench profile takes, by profile name ("constant" takes none)."""

class _ProfileFields(TypedDict, total=False):
    t_start: float
    t_end: float
    times: list[float]
    scale: list[float]

def check_wrench_profile(profile: str, fields: dict[str, Any]) -> _ProfileFields:
    """The core's check of one wrench profile and its fields (a dict of t_start, t_end,
    times, scale); returns the fields it takes, as floats. Raises ConfigError "field: message"."""

def external_torques(
    robot: Robot, wrenches: Sequence[_Wrench | dict[str, Any]], q: Sequence[float], t: float
) -> list[float]:
    """τ_ext = Σ Jᵀ w(t) at q (n, N·m)."""

# --------------------------------------------------------------------- the loop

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
    reference: JointTrajectory | CartesianReference | FourierTrajectory | _ReferenceLike,
    controller: Pid | ComputedTorque | PythonController,
    plant: AnalyticPlant | MujocoNative | _PlantLike,
    ts: float,
    duration: float,
    delay_samples: int = ...,  # DEFAULTS["delay_samples"]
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

class FourierTrajectory:
    """The excitation trajectory: a Fourier series of each joint's velocity, held at its end."""

    def __init__(
        self, period: float, a: npt.ArrayLike, b: npt.ArrayLike, offset: npt.ArrayLike, periods: int = 1
    ) -> None: ...
    @property
    def dof(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def periods(self) -> int: ...
    @property
    def a(self) -> _Array: ...
    @property
    def b(self) -> _Array: ...
    @property
    def q0(self) -> _Array: ...
    def evaluate(self, t: float) -> tuple[_Array, _Array, _Array]: ...
    def sample(self, t: npt.ArrayLike) -> tuple[_Array, _Array, _Array]: ...

class RunSpec:
    """One run of a batch, every field named: the shared reference, controller and
    analytic plant (None: a plant of the batch's MuJoCo pool), the timing, the
    sensors (the `sensors=` dict of simulate) and optional per-run 17n parameters of
    the computed-torque model and of the analytic plant's robot."""

    def __init__(
        self,
        *,
        reference: JointTrajectory | CartesianReference | FourierTrajectory,
        controller: Pid | ComputedTorque | None,  # None: commanded by simulate_lockstep's policy
        plant: AnalyticPlant | None,
        ts: float,
        duration: float,
        delay_samples: int,
        sensors: dict[str, Any] | None = None,
        model_parameters: npt.ArrayLike | None = None,
        plant_parameters: npt.ArrayLike | None = None,
    ) -> None: ...
    @property
    def reference(self) -> JointTrajectory | CartesianReference | FourierTrajectory: ...
    @property
    def controller(self) -> Pid | ComputedTorque | None: ...
    @property
    def plant(self) -> AnalyticPlant | None: ...
    @property
    def ts(self) -> float: ...
    @property
    def duration(self) -> float: ...
    @property
    def delay_samples(self) -> int: ...
    @property
    def has_sensors(self) -> bool: ...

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

BATCH_FIGURES: list[str]
"""The per-joint figures of a batch row, in the order of the core's summary."""

class PolicyObservations:
    """What a policy sees each sample: read-only (runs, n) arrays rewritten in place."""

    @property
    def q(self) -> _Array: ...
    @property
    def qd(self) -> _Array: ...
    @property
    def qdd(self) -> _Array: ...
    @property
    def tau_s(self) -> _Array: ...
    @property
    def q_d(self) -> _Array: ...
    @property
    def qd_d(self) -> _Array: ...
    @property
    def qdd_d(self) -> _Array: ...
    @property
    def active(self) -> _Array:
        """(runs,) bool: false for a run that has stopped or ended."""

def simulate_lockstep(
    runs: Sequence[RunSpec],
    policy: Callable[[float, PolicyObservations], npt.ArrayLike],
    workers: int | None = None,
    keep_every: int = 0,
) -> _BatchResult:
    """Every run advanced in lockstep, policy(t, obs) called once per sample for
    all of them ((runs, n) torques); the rows as simulate_batch returns them."""

def log_figures(log: Mapping[str, Any]) -> dict[str, _Array]:
    """The per-joint figures (BATCH_FIGURES) of a log as simulate returns it,
    computed as a batch row's are."""

def simulate_batch(
    runs: Sequence[RunSpec],
    workers: int | None = None,
    keep_every: int = 0,
    mujoco_plants: list[MujocoNative] | None = None,
    progress: Callable[[int], object] | None = None,
) -> _BatchResult:
    """Many closed-loop runs on every core, the GIL released; keep_every > 0
    keeps every k-th row of each log (0: no logs). progress(done) is called as
    runs finish; Ctrl-C starts no new run and sets `interrupted`."""

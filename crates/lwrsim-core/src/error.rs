//! The one error type of the core: every fallible function returns [`Result`].
//!
//! A variant names the kind of mistake; its text is the message a user reads (each
//! names the field, joint or time and what was expected). The structured failures
//! keep their data: the IGM's residuals and reason, a limit's field, a stopped run's
//! time, joint and log so far. The binding maps each variant onto one Python exception.
//!
//! The structured failures are defined here, as plain data, so that the error sits
//! below every module that fails: the IGM's ([`IgmError`], re-exported by
//! [`crate::igm`]) and a stopped run's ([`SimulationError`], re-exported by
//! [`crate::sim`]; its log is the low [`crate::log::Log`]).

use crate::limits::LimitError;
use crate::log::Log;

/// An error of the core.
#[derive(Clone, Debug)]
pub enum Error {
    /// A robot model refused: its MDH table, parameters, base or tool transform.
    Model(String),
    /// A joint or Cartesian trajectory refused: its points, speed limits, dwell or times.
    Trajectory(String),
    /// A controller refused: its gains, filter or model.
    Control(String),
    /// A plant refused its settings or state, or failed to step.
    Plant(String),
    /// A setting refused before anything runs: of a run, the sensors, the loads, the IGM
    /// or the workers of a batch.
    Config(String),
    /// A size or count over the core's limits (crate::limits).
    Limit(LimitError),
    /// The IGM found no valid solution.
    Igm(Box<IgmError>),
    /// Forward dynamics: the inertia matrix A(q) is not positive definite.
    SingularInertia,
    /// A run that stopped: when, on which joint, why, and the log before it.
    Simulation(Box<SimulationError>),
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Model(m) | Error::Trajectory(m) | Error::Control(m) | Error::Plant(m) | Error::Config(m) => {
                f.write_str(m)
            }
            Error::Limit(e) => e.fmt(f),
            Error::Igm(e) => e.fmt(f),
            Error::SingularInertia => {
                f.write_str("the inertia matrix A(q) is not positive definite (non-physical parameters?)")
            }
            Error::Simulation(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for Error {}

impl From<LimitError> for Error {
    fn from(e: LimitError) -> Self {
        Error::Limit(e)
    }
}

impl From<IgmError> for Error {
    fn from(e: IgmError) -> Self {
        Error::Igm(Box::new(e))
    }
}

impl From<SimulationError> for Error {
    fn from(e: SimulationError) -> Self {
        Error::Simulation(Box::new(e))
    }
}

/// Why a solve failed.
#[derive(Clone, Debug, PartialEq)]
pub enum IgmFailure {
    /// The target position is farther from the reach centre than the reach.
    OutOfReach { distance: f64, reach: f64 },
    /// No convergence while these joints (0-based) were held at a limit.
    JointLimit { joints: Vec<usize> },
    /// No convergence within max_iter iterations.
    NoConvergence,
}

/// A failed solve: the pose asked for, the residual reached and why.
#[derive(Clone, Debug, PartialEq)]
pub struct IgmError {
    /// Target as (x, y, z, θ1, θ2, θ3), Bryant angles.
    pub target: [f64; 6],
    pub residual_p: f64,
    pub residual_o: f64,
    pub iterations: usize,
    pub failure: IgmFailure,
    /// Where the solve was asked, if not on its own.
    pub context: Option<Box<IgmContext>>,
}

/// Where a failed solve was asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct IgmContext {
    /// Written before the message: "pose 3 refused", "Cartesian reference at t = 0.100000 s".
    pub what: String,
    /// The time (s) of the reference sample that asked, if one did.
    pub time: Option<f64>,
}

impl IgmError {
    /// The same failure, asked for at `what` (at `time` along a reference).
    pub fn within(self, what: impl Into<String>, time: Option<f64>) -> Self {
        IgmError { context: Some(Box::new(IgmContext { what: what.into(), time })), ..self }
    }

    /// The time of the reference sample that asked for the solve, if one did.
    pub fn time(&self) -> Option<f64> {
        self.context.as_ref().and_then(|c| c.time)
    }

    pub fn reason(&self) -> &'static str {
        match self.failure {
            IgmFailure::OutOfReach { .. } => "out of reach",
            IgmFailure::JointLimit { .. } => "joint limit",
            IgmFailure::NoConvergence => "no convergence",
        }
    }
}

impl std::fmt::Display for IgmError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(c) = &self.context {
            write!(f, "{}: ", c.what)?;
        }
        let x = &self.target;
        write!(
            f,
            "IGM failed for pose p = [{:.6}, {:.6}, {:.6}] m, Bryant angles [{:.6}, {:.6}, {:.6}] rad: ",
            x[0], x[1], x[2], x[3], x[4], x[5]
        )?;
        match &self.failure {
            IgmFailure::OutOfReach { distance, reach } => {
                write!(f, "out of reach: the target is {distance:.4} m from the shoulder, the reach is {reach:.4} m")
            }
            IgmFailure::JointLimit { joints } => {
                let names: Vec<String> = joints.iter().map(|j| format!("q{}", j + 1)).collect();
                write!(
                    f,
                    "joint limit: no solution within the limits ({} held at a limit); residual reached {:.3e} m, {:.3e} rad after {} iterations",
                    names.join(", "),
                    self.residual_p,
                    self.residual_o,
                    self.iterations
                )
            }
            IgmFailure::NoConvergence => write!(
                f,
                "no convergence: residual reached {:.3e} m, {:.3e} rad after {} iterations",
                self.residual_p, self.residual_o, self.iterations
            ),
        }
    }
}

impl std::error::Error for IgmError {}

/// A run that stopped: when, on which joint (0-based, if one), why; the log of
/// the samples before the failure.
#[derive(Clone, Debug)]
pub struct SimulationError {
    pub time: f64,
    pub joint: Option<usize>,
    pub message: String,
    pub log: Box<Log>,
}

impl std::fmt::Display for SimulationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.joint {
            Some(j) => write!(f, "at t = {:.6} s, joint {}: {}", self.time, j + 1, self.message),
            None => write!(f, "at t = {:.6} s: {}", self.time, self.message),
        }
    }
}

impl std::error::Error for SimulationError {}

//! The one error type of the core: every fallible function returns [`Result`].
//!
//! A variant names the kind of mistake; its text is the message a user reads (each
//! names the field, joint or time and what was expected). The structured failures
//! keep their data: the IGM's residuals and reason, a limit's field, a stopped run's
//! time, joint and log so far. The binding maps each variant onto one Python exception.

use crate::igm::IgmError;
use crate::limits::LimitError;
use crate::sim::SimulationError;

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

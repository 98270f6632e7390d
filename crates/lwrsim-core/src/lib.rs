//! lwrsim-core: the dynamic and geometric model of a serial robot arm given by a
//! modified Denavit–Hartenberg table (the KUKA LWR 4 by default), in pure Rust.
//!
//! The crate reads bottom-up: every module imports only modules of the layers
//! before its own (the order below; `tests/layers.rs` checks it, and
//! docs/architecture.md states it). [`robot`] is the constant model, [`dynamics`]
//! the IDM, inertia, forward dynamics and regressor, [`kinematics`] the DGM,
//! Bryant angles and Jacobian; the references, controllers, sensors and plants are
//! built on them, the closed loop [`sim`] on those, and [`batch`] on the loop.

// The CPU features the hot paths are cloned for.
pub(crate) mod isa;

// Leaves: size limits, the naming trait, a run's log, orientation maps, loop
// stability, the joint angles' sines and cosines.
pub mod limits;
pub mod log;
pub mod names;
pub mod rotation;
pub mod stability;
pub mod trig;

// The error type and the structured failures it carries.
pub mod error;

// The robot model, its dynamics (Model/Data), then its kinematics and external loads.
pub mod robot;

pub mod dynamics;

pub mod kinematics;
pub mod load;

// The IGM, joint trajectories (and the reference trait), the analytic plant.
pub mod igm;
pub mod plant;
pub mod trajectory;

// Cartesian and Fourier references, controllers, sensors, the MuJoCo plant.
pub mod cartesian;
pub mod control;
pub mod fourier;
pub mod mujoco;
pub mod sensors;

// The closed loop, and a run's defaults and named settings.
pub mod defaults;
pub mod sim;

// Many runs in lockstep under a policy, then the batch.
#[cfg(feature = "parallel")]
pub mod lockstep;

pub mod batch;

pub use dynamics::{Data, Side, Wrench};
pub use error::{Error, Result};
pub use robot::{Joint, JointType, Limits, LinkParameters, Mdh, Robot};

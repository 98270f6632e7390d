//! lwrsim-core: the dynamic and geometric model of a serial robot arm given by a
//! modified Denavit–Hartenberg table (the KUKA LWR 4 by default), in pure Rust.
//!
//! Layers: [`robot`] (the constant model), [`dynamics`] (IDM, inertia, forward
//! dynamics, regressor), [`kinematics`] (DGM, Bryant angles, Jacobian).

pub mod batch;
pub mod cartesian;
pub mod control;
pub mod defaults;
pub mod dynamics;
pub mod error;
pub mod fourier;
pub mod igm;
pub mod kinematics;
pub mod limits;
pub mod load;
#[cfg(feature = "parallel")]
pub mod lockstep;
pub mod mujoco;
pub mod names;
pub mod plant;
pub mod robot;
pub mod rotation;
pub mod sensors;
pub mod sim;
pub mod stability;
pub mod trajectory;

pub use dynamics::{Data, Side, Wrench};
pub use error::{Error, Result};
pub use robot::{Joint, JointType, Limits, LinkParameters, Mdh, Robot};

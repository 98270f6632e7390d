//! The defaults of a run's settings, written once: the bindings' signatures and
//! the scenario file's check read them (`_core.DEFAULTS`). The defaults of a
//! setting chosen by name are the first of its names (`names.rs`); those of the
//! IGM are `IgmOptions::default`.

/// The sampling period (s).
pub const TS: f64 = 1e-3;
/// Time the run goes on after the reference ends (s).
pub const SETTLE: f64 = 0.5;
/// The command's delay (samples).
pub const DELAY_SAMPLES: usize = 1;
/// The analytic plant's integration steps per period.
pub const SUBSTEPS: usize = 1;
/// The tanh regularisation of Coulomb friction of the RK4 integrator (rad/s).
pub const FRICTION_EPSILON: f64 = 1e-3;
/// The cut-off of the PID's filtered reference derivative (Hz).
pub const PID_FC: f64 = 50.0;
/// Computed torque's natural frequency (rad/s): 2π · 10.
pub const OMEGA: f64 = 2.0 * std::f64::consts::PI * 10.0;
/// Computed torque's damping ratio.
pub const ZETA: f64 = 1.0;
/// Rest between the segments of a trajectory (s).
pub const DWELL: f64 = 0.0;
/// The robot a scenario runs when it names none.
pub const ROBOT: &str = "kuka_lwr4";

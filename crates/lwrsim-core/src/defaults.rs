//! The defaults of a run's settings, written once: the bindings' signatures and
//! the scenario file's check read them (`_core.DEFAULTS`). The settings chosen by
//! name are listed in [`named_settings`] (each enum's names written beside it),
//! their default the first of their names; those of the IGM are `IgmOptions::default`.

use crate::cartesian::OrientationMode;
use crate::control::FrictionCompensation;
use crate::dynamics::Side;
use crate::igm::Objective;
use crate::load::ProfileKind;
use crate::names::Named;
use crate::plant::Integrator;
use crate::sensors::VelocityKind;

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

/// (setting, allowed names) of every setting chosen by name; its default is its first name.
pub fn named_settings() -> [(&'static str, &'static [&'static str]); 7] {
    [
        (Side::FIELD, Side::NAMES),
        (Objective::FIELD, Objective::NAMES),
        (OrientationMode::FIELD, OrientationMode::NAMES),
        (Integrator::FIELD, Integrator::NAMES),
        (FrictionCompensation::FIELD, FrictionCompensation::NAMES),
        (VelocityKind::FIELD, VelocityKind::NAMES),
        (ProfileKind::FIELD, ProfileKind::NAMES),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<T: Named + std::fmt::Debug>() {
        assert_eq!(T::VALUES.len(), T::NAMES.len(), "{}", T::FIELD);
        for (v, n) in T::VALUES.iter().zip(T::NAMES) {
            assert_eq!(T::from_name(n), Ok(*v));
            assert_eq!(v.name(), *n);
        }
    }

    #[test]
    fn every_name_parses_back_to_its_value() {
        round_trip::<Side>();
        round_trip::<Objective>();
        round_trip::<OrientationMode>();
        round_trip::<Integrator>();
        round_trip::<FrictionCompensation>();
        round_trip::<VelocityKind>();
        round_trip::<ProfileKind>();
    }

    #[test]
    fn an_unknown_name_is_refused_with_every_allowed_one() {
        assert_eq!(
            FrictionCompensation::from_name("full").unwrap_err(),
            "friction must be \"model\", \"desired\" or \"none\", got \"full\""
        );
        assert_eq!(Side::from_name("").unwrap_err(), "side must be \"motor\" or \"link\", got \"\"");
    }
}

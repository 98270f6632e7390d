//! The names by which a setting is chosen in a scenario file or from Python
//! (`side`, `objective`, `orientation`, `integrator`, `friction`, `velocity`, `profile`): each enum's
//! names written once, here, and one parser with one message for all of them.
//! The binding exports [`all`] so that Python asks for the names instead of
//! keeping its own lists.

use crate::cartesian::OrientationMode;
use crate::control::FrictionCompensation;
use crate::dynamics::Side;
use crate::igm::Objective;
use crate::load::ProfileKind;
use crate::plant::Integrator;
use crate::sensors::VelocityKind;

/// An enum chosen by name.
pub trait Named: Sized + Copy + PartialEq + 'static {
    /// The setting, as messages name it.
    const FIELD: &'static str;
    /// Every value, in the order of [`Named::NAMES`].
    const VALUES: &'static [Self];
    /// The name of each value.
    const NAMES: &'static [&'static str];

    /// The value called `s`, or a message naming the setting and every allowed name.
    fn from_name(s: &str) -> Result<Self, String> {
        match Self::NAMES.iter().position(|n| *n == s) {
            Some(i) => Ok(Self::VALUES[i]),
            None => Err(format!("{} must be {}, got {s:?}", Self::FIELD, quoted_list(Self::NAMES))),
        }
    }

    /// The name of this value.
    fn name(self) -> &'static str {
        let i = Self::VALUES.iter().position(|v| *v == self).expect("every value is listed");
        Self::NAMES[i]
    }
}

/// "a", "b" or "c".
fn quoted_list(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
    match q.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => q.concat(),
    }
}

impl Named for Side {
    const FIELD: &'static str = "side";
    const VALUES: &'static [Self] = &[Side::Motor, Side::Link];
    const NAMES: &'static [&'static str] = &["motor", "link"];
}

impl Named for Objective {
    const FIELD: &'static str = "objective";
    const VALUES: &'static [Self] = &[Objective::Seed, Objective::Limits];
    const NAMES: &'static [&'static str] = &["seed", "limits"];
}

impl Named for OrientationMode {
    const FIELD: &'static str = "orientation";
    const VALUES: &'static [Self] = &[OrientationMode::Bryant, OrientationMode::Geodesic];
    const NAMES: &'static [&'static str] = &["bryant", "geodesic"];
}

impl Named for Integrator {
    const FIELD: &'static str = "integrator";
    const VALUES: &'static [Self] = &[Integrator::TimeStepping, Integrator::Rk4];
    const NAMES: &'static [&'static str] = &["time_stepping", "rk4"];
}

impl Named for FrictionCompensation {
    const FIELD: &'static str = "friction";
    const VALUES: &'static [Self] =
        &[FrictionCompensation::Model, FrictionCompensation::Desired, FrictionCompensation::None];
    const NAMES: &'static [&'static str] = &["model", "desired", "none"];
}

impl Named for VelocityKind {
    const FIELD: &'static str = "velocity";
    const VALUES: &'static [Self] =
        &[VelocityKind::Exact, VelocityKind::Difference, VelocityKind::LowPass, VelocityKind::Butterworth2];
    const NAMES: &'static [&'static str] = &["exact", "difference", "lowpass", "butterworth2"];
}

impl Named for ProfileKind {
    const FIELD: &'static str = "profile";
    const VALUES: &'static [Self] = &[ProfileKind::Constant, ProfileKind::Step, ProfileKind::Ramp, ProfileKind::Table];
    const NAMES: &'static [&'static str] = &["constant", "step", "ramp", "table"];
}

/// (setting, allowed names) of every named setting.
pub fn all() -> [(&'static str, &'static [&'static str]); 7] {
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

/// The names of the velocity estimates that filter (need a cutoff).
pub fn filtering_velocity_estimates() -> Vec<&'static str> {
    VelocityKind::VALUES.iter().filter(|k| k.filters()).map(|k| k.name()).collect()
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

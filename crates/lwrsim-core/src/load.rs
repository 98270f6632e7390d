//! External wrenches on the arm (docs/scenario-file.md, [[external_wrench]]): a
//! force f and a moment m, both in the world frame, applied at a point fixed to
//! the tool or to link j (the body moved by joint j, frame j), scaled by a
//! profile of time s(t). The joints feel the generalised force
//!
//!   τ_ext = J_p(q)ᵀ f s(t) + J_ω(q)ᵀ m s(t),
//!
//! J_p the Jacobian of the point, J_ω the angular Jacobian of the body (joints
//! up to that body only): for a revolute joint i before it, τ_i = z_i · (m + (p - o_i) × f),
//! for a prismatic one τ_i = z_i · f (z_i, o_i the joint axis and origin in the world).
//! A payload is not a wrench: it is rigid mass the robot's last link carries
//! (python/lwrsim/loads.py merges it into the link's standard parameters).

use nalgebra::{Matrix3, Vector3};

use crate::dynamics::{update_transforms, Data};
use crate::error::{Error, Result};
use crate::names::Named;
use crate::robot::{JointType, Robot};

/// A profile as chosen by name (its names beside it, the parser in [`crate::names`]), before its times are known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ProfileKind {
    Constant,
    Step,
    Ramp,
    Table,
}

impl Named for ProfileKind {
    const FIELD: &'static str = "profile";
    const VALUES: &'static [Self] = &[ProfileKind::Constant, ProfileKind::Step, ProfileKind::Ramp, ProfileKind::Table];
    const NAMES: &'static [&'static str] = &["constant", "step", "ramp", "table"];
}

impl ProfileKind {
    /// The fields a profile of this kind takes, by their scenario names (docs/scenario-file.md).
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            ProfileKind::Constant => &[],
            ProfileKind::Step => &["t_start"],
            ProfileKind::Ramp => &["t_start", "t_end"],
            ProfileKind::Table => &["times", "scale"],
        }
    }
}

/// Every field any profile takes (the union of [`ProfileKind::fields`]).
pub const PROFILE_FIELDS: &[&str] = &["t_start", "t_end", "times", "scale"];

/// The fields given for a profile, each `None` where absent; [`Profile::new`] checks them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProfileFields {
    /// s (step, ramp): when the wrench starts; a run's time starts at 0.
    pub t_start: Option<f64>,
    /// s (ramp): when it reaches full scale.
    pub t_end: Option<f64>,
    /// s (table): strictly increasing.
    pub times: Option<Vec<f64>>,
    /// (table): the scale at each time.
    pub scale: Option<Vec<f64>>,
}

impl ProfileFields {
    fn given(&self) -> [(&'static str, bool); 4] {
        [
            ("t_start", self.t_start.is_some()),
            ("t_end", self.t_end.is_some()),
            ("times", self.times.is_some()),
            ("scale", self.scale.is_some()),
        ]
    }
}

/// "field: message": the field a profile's error is about comes first, so callers can name it.
fn field_error(field: &str, message: impl std::fmt::Display) -> Error {
    Error::Config(format!("{field}: {message}"))
}

/// A time of a run (s): finite and >= 0; missing is an error.
fn run_time(field: &str, v: Option<f64>) -> Result<f64> {
    match v {
        None => Err(field_error(field, "missing")),
        Some(t) if !t.is_finite() => Err(field_error(field, format!("expected a finite number, got {t}"))),
        Some(t) if t < 0.0 => Err(field_error(field, format!("must be >= 0, got {t}"))),
        Some(t) => Ok(t),
    }
}

/// The scale s(t) of a wrench.
#[derive(Clone, Debug, PartialEq)]
pub enum Profile {
    Constant,
    /// 0 before t0, 1 from t0 on.
    Step {
        t0: f64,
    },
    /// 0 before t0, linear to 1 at t1, then 1.
    Ramp {
        t0: f64,
        t1: f64,
    },
    /// Linear interpolation in (times, scale), held at the ends.
    Table {
        times: Vec<f64>,
        scale: Vec<f64>,
    },
}

impl Profile {
    /// The profile of `kind` from its fields, checked: each field it takes present and
    /// valid, none it does not take given. An error is `Error::Config("field: message")`.
    pub fn new(kind: ProfileKind, fields: ProfileFields) -> Result<Profile> {
        let takes = kind.fields();
        if let Some((extra, _)) = fields.given().into_iter().find(|(k, given)| *given && !takes.contains(k)) {
            return Err(field_error(extra, format!("not a field of the '{}' profile", kind.name())));
        }
        Ok(match kind {
            ProfileKind::Constant => Profile::Constant,
            ProfileKind::Step => Profile::Step { t0: run_time("t_start", fields.t_start)? },
            ProfileKind::Ramp => {
                let t0 = run_time("t_start", fields.t_start)?;
                let t1 = run_time("t_end", fields.t_end)?;
                if t1 <= t0 {
                    return Err(field_error("t_end", format!("must be after t_start ({t0} s), got {t1} s")));
                }
                Profile::Ramp { t0, t1 }
            }
            ProfileKind::Table => {
                let (times, scale) = (fields.times.unwrap_or_default(), fields.scale.unwrap_or_default());
                if times.is_empty() || times.len() != scale.len() || !times.iter().chain(&scale).all(|x| x.is_finite())
                {
                    return Err(field_error(
                        "times",
                        "a table profile needs times (s) and scale, two lists of finite numbers of the same length",
                    ));
                }
                if times.windows(2).any(|w| w[1] <= w[0]) {
                    return Err(field_error("times", format!("must increase strictly, got {times:?}")));
                }
                Profile::Table { times, scale }
            }
        })
    }

    /// The kind and fields this profile was made of (`Profile::new` gives it back).
    pub fn parts(&self) -> (ProfileKind, ProfileFields) {
        match self {
            Profile::Constant => (ProfileKind::Constant, ProfileFields::default()),
            Profile::Step { t0 } => (ProfileKind::Step, ProfileFields { t_start: Some(*t0), ..Default::default() }),
            Profile::Ramp { t0, t1 } => {
                (ProfileKind::Ramp, ProfileFields { t_start: Some(*t0), t_end: Some(*t1), ..Default::default() })
            }
            Profile::Table { times, scale } => (
                ProfileKind::Table,
                ProfileFields { times: Some(times.clone()), scale: Some(scale.clone()), ..Default::default() },
            ),
        }
    }

    pub fn at(&self, t: f64) -> f64 {
        match self {
            Profile::Constant => 1.0,
            Profile::Step { t0 } => (t >= *t0) as u8 as f64,
            Profile::Ramp { t0, t1 } => ((t - t0) / (t1 - t0)).clamp(0.0, 1.0),
            Profile::Table { times, scale } => {
                let k = times.partition_point(|&x| x <= t);
                if k == 0 {
                    scale[0]
                } else if k == times.len() {
                    scale[k - 1]
                } else {
                    let w = (t - times[k - 1]) / (times[k] - times[k - 1]);
                    scale[k - 1] + w * (scale[k] - scale[k - 1])
                }
            }
        }
    }
}

/// Where a wrench acts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Body {
    /// Link j (0-based), frame j + 1 of the MDH table.
    Link(usize),
    Tool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExternalWrench {
    pub body: Body,
    /// Point of application in the body's frame (m).
    pub point: [f64; 3],
    /// Force (N) and moment (N·m) in the world frame, at s = 1.
    pub force: [f64; 3],
    pub moment: [f64; 3],
    pub profile: Profile,
}

/// A set of wrenches on one robot, with its own workspace.
#[derive(Clone, Debug)]
pub struct ExternalLoad {
    wrenches: Vec<ExternalWrench>,
    data: Data,
    rot: Vec<Matrix3<f64>>,
    org: Vec<Vector3<f64>>,
    ahead: Vec<f64>,
}

impl ExternalLoad {
    pub fn new(robot: &Robot, wrenches: Vec<ExternalWrench>) -> Result<Self> {
        let n = robot.dof();
        for (i, w) in wrenches.iter().enumerate() {
            if let Body::Link(j) = w.body {
                if j >= n {
                    return Err(Error::Config(format!(
                        "external wrench {i}: link {} does not exist (the robot has {n})",
                        j + 1
                    )));
                }
            }
            if w.point.iter().chain(&w.force).chain(&w.moment).any(|x| !x.is_finite()) {
                return Err(Error::Config(format!("external wrench {i}: point, force and moment must be finite")));
            }
            // A profile built as a literal is checked here by the one constructor's rules.
            let (kind, fields) = w.profile.parts();
            Profile::new(kind, fields).map_err(|e| Error::Config(format!("external wrench {i}: {e}")))?;
        }
        Ok(ExternalLoad {
            wrenches,
            data: Data::new(robot),
            rot: vec![Matrix3::identity(); n],
            org: vec![Vector3::zeros(); n],
            ahead: vec![0.0; n],
        })
    }

    /// out = tau + τ_ext at the configuration q + dt q̇ (a sub-step's midpoint) and time t.
    #[allow(clippy::too_many_arguments)]
    pub fn add_torques_ahead(
        &mut self,
        robot: &Robot,
        q: &[f64],
        qd: &[f64],
        dt: f64,
        t: f64,
        tau: &[f64],
        out: &mut [f64],
    ) {
        let mut ahead = std::mem::take(&mut self.ahead);
        ahead.iter_mut().zip(q.iter().zip(qd)).for_each(|(a, (q, v))| *a = q + dt * v);
        self.add_torques(robot, &ahead, t, tau, out);
        self.ahead = ahead;
    }

    pub fn wrenches(&self) -> &[ExternalWrench] {
        &self.wrenches
    }

    /// out = tau + τ_ext(q, t).
    pub fn add_torques(&mut self, robot: &Robot, q: &[f64], t: f64, tau: &[f64], out: &mut [f64]) {
        out.copy_from_slice(tau);
        update_transforms(robot, &mut self.data, q);
        let mut r = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
        let mut p: Vector3<f64> = robot.base().fixed_view::<3, 1>(0, 3).into_owned();
        for j in 0..self.org.len() {
            p += r * self.data.pos[j];
            r *= self.data.rot[j];
            (self.rot[j], self.org[j]) = (r, p);
        }
        let n = self.org.len();
        for w in &self.wrenches {
            let s = w.profile.at(t);
            if s == 0.0 {
                continue;
            }
            let point = Vector3::from(w.point);
            let (last, at) = match w.body {
                Body::Link(j) => (j, self.org[j] + self.rot[j] * point),
                Body::Tool => {
                    let tool = robot.tool();
                    let rt = tool.fixed_view::<3, 3>(0, 0);
                    let pt = tool.fixed_view::<3, 1>(0, 3);
                    (n - 1, self.org[n - 1] + self.rot[n - 1] * (pt + rt * point))
                }
            };
            let (f, m) = (Vector3::from(w.force) * s, Vector3::from(w.moment) * s);
            for (i, o) in out[..=last].iter_mut().enumerate() {
                let z = self.rot[i].column(2);
                *o += match robot.joints()[i].mdh.joint_type {
                    JointType::Revolute => z.dot(&(m + (at - self.org[i]).cross(&f))),
                    JointType::Prismatic => z.dot(&f),
                };
            }
        }
    }
}

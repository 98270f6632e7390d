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
use crate::robot::{JointType, Robot};

/// A profile as chosen by name (its names in [`crate::names`]), before its times are known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ProfileKind {
    Constant,
    Step,
    Ramp,
    Table,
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

    fn check(&self) -> Result<()> {
        let ok = match self {
            Profile::Constant => true,
            Profile::Step { t0 } => t0.is_finite(),
            Profile::Ramp { t0, t1 } => t0.is_finite() && t1.is_finite() && t1 > t0,
            Profile::Table { times, scale } => {
                !times.is_empty()
                    && times.len() == scale.len()
                    && times.iter().chain(scale).all(|x| x.is_finite())
                    && times.windows(2).all(|w| w[1] > w[0])
            }
        };
        if ok {
            Ok(())
        } else {
            Err(Error::Config(format!(
                "bad profile {self:?} (finite times, t1 > t0, table times increasing, as many scales as times)"
            )))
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
            w.profile.check().map_err(|e| Error::Config(format!("external wrench {i}: {e}")))?;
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

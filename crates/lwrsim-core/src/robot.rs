//! The robot: a serial chain in modified Denavit–Hartenberg form (Khalil–Kleinfinger),
//! its 17 standard dynamic parameters per joint and its limits.
//!
//! The structure is built once (from a checked robot file on the Python side, or
//! directly in Rust) and is read-only afterwards; per-call scratch space lives in
//! [`crate::dynamics::Data`].

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};

use crate::error::{Error, Result};

/// Number of standard parameters per joint (docs/model.md §5).
pub const PARAMS_PER_JOINT: usize = 17;

/// Names of the standard parameters of one joint, in regressor order.
pub const PARAM_NAMES: [&str; PARAMS_PER_JOINT] =
    ["Ia", "Fvm", "Fcm", "offm", "XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "Fvl", "Fcl", "offl"];

/// A link counts as physically consistent when the smallest principal moment about its
/// centre of mass and its triangle margin (the least of I_a + I_b - I_c) both exceed this
/// fraction of the trace: strictly inside the set, since MuJoCo (for one) refuses tensors
/// exactly on its boundary (docs/model.md §5).
pub const CONSISTENCY_RTOL: f64 = 1e-9;

/// Magnitude bounds of a serial arm's description (SI). Beyond them the dynamics
/// overflow or lose positive definiteness in floating point (a length of 1e300 m,
/// a 1e-300 kg link with a centre of mass 1e298 m away); no real arm is near them.
pub mod bounds {
    /// m: |d|, |r|, base and tool translations, a centre of mass's distance.
    pub const LENGTH: f64 = 100.0;
    /// kg: a link's mass.
    pub const MASS_MIN: f64 = 1e-9;
    pub const MASS_MAX: f64 = 1e5;
    /// kg·m²: |XX..ZZ|, Ia.
    pub const INERTIA: f64 = 1e5;
    /// N·m·s/rad, N·m: the friction coefficients and offsets.
    pub const FRICTION: f64 = 1e6;
    /// m/s²: |g|.
    pub const GRAVITY: f64 = 1e3;
}

/// Index of each parameter inside a joint's block of 17.
pub mod param {
    pub const IA: usize = 0;
    pub const FVM: usize = 1;
    pub const FCM: usize = 2;
    pub const OFFM: usize = 3;
    pub const XX: usize = 4;
    pub const XY: usize = 5;
    pub const XZ: usize = 6;
    pub const YY: usize = 7;
    pub const YZ: usize = 8;
    pub const ZZ: usize = 9;
    pub const MX: usize = 10;
    pub const MY: usize = 11;
    pub const MZ: usize = 12;
    pub const M: usize = 13;
    pub const FVL: usize = 14;
    pub const FCL: usize = 15;
    pub const OFFL: usize = 16;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    Revolute,
    Prismatic,
}

impl JointType {
    /// MDH sigma: 0 revolute, 1 prismatic.
    pub fn from_sigma(sigma: u8) -> Result<Self> {
        match sigma {
            0 => Ok(JointType::Revolute),
            1 => Ok(JointType::Prismatic),
            s => Err(Error::Model(format!("sigma must be 0 (revolute) or 1 (prismatic), got {s}"))),
        }
    }
}

/// One row of the MDH table: frame j relative to frame j-1 is
/// Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mdh {
    pub joint_type: JointType,
    pub alpha: f64,
    pub d: f64,
    /// Constant part of theta (the whole of theta for a prismatic joint).
    pub theta_offset: f64,
    /// Constant part of r (the whole of r for a revolute joint).
    pub r_offset: f64,
}

/// The standard dynamic parameters of one joint and its link (docs/model.md §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParameters {
    pub ia: f64,
    pub fvm: f64,
    pub fcm: f64,
    pub offm: f64,
    /// Inertia tensor about O_j, in frame j.
    pub inertia: Matrix3<f64>,
    /// First moments MS = M c.
    pub ms: Vector3<f64>,
    pub mass: f64,
    pub fvl: f64,
    pub fcl: f64,
    pub offl: f64,
}

impl LinkParameters {
    pub fn from_array(chi: &[f64]) -> Self {
        use param::*;
        assert_eq!(chi.len(), PARAMS_PER_JOINT);
        LinkParameters {
            ia: chi[IA],
            fvm: chi[FVM],
            fcm: chi[FCM],
            offm: chi[OFFM],
            inertia: Matrix3::new(chi[XX], chi[XY], chi[XZ], chi[XY], chi[YY], chi[YZ], chi[XZ], chi[YZ], chi[ZZ]),
            ms: Vector3::new(chi[MX], chi[MY], chi[MZ]),
            mass: chi[M],
            fvl: chi[FVL],
            fcl: chi[FCL],
            offl: chi[OFFL],
        }
    }

    /// The centre of mass c = MS / M and the inertia about it, frame j:
    /// I_c = J_O - M (|c|² 1 - c cᵀ) (docs/model.md §5). NaN where M = 0.
    pub fn inertia_at_com(&self) -> (Vector3<f64>, Matrix3<f64>) {
        let m = self.mass;
        let c = self.ms / m;
        // |c|² by fused multiply-adds (one rounding each), the digits the robot files'
        // MJCF and URDF exports were written with.
        let c2 = c.z.mul_add(c.z, c.y.mul_add(c.y, c.x * c.x));
        let shift = Matrix3::identity() * c2 - c * c.transpose();
        (c, self.inertia - shift * m)
    }

    /// Why these inertial parameters are not those of a rigid body: the parameter
    /// concerned and the reason; None when they are (mass > 0, the inertia about the
    /// centre of mass positive definite and within the triangle inequality, both by
    /// the margin [`CONSISTENCY_RTOL`]).
    pub fn inertial_problem(&self) -> Option<(&'static str, String)> {
        if self.mass.is_nan() || self.mass <= 0.0 {
            return Some(("M", format!("mass must be > 0, got {}", self.mass)));
        }
        let (_, ic) = self.inertia_at_com();
        let mut ev: Vec<f64> = ic.symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        let trace = (ev[0] + ev[1] + ev[2]).max(f64::MIN_POSITIVE);
        let moments = format!("[{:.6e} {:.6e} {:.6e}]", ev[0], ev[1], ev[2]);
        if ev[0].is_nan() || ev[0] <= 0.0 {
            return Some((
                "XX",
                format!(
                    "inertia about the centre of mass is not positive definite (principal moments {moments} kg*m^2)"
                ),
            ));
        }
        let margin = (0..3).map(|k| trace - 2.0 * ev[k]).fold(f64::INFINITY, f64::min) / trace;
        if margin.is_nan() || margin <= CONSISTENCY_RTOL {
            return Some((
                "XX",
                format!(
                    "inertia about the centre of mass violates the triangle inequality (principal moments {moments} \
                     kg*m^2: each must be at most the sum of the other two)"
                ),
            ));
        }
        None
    }

    /// Why these are not the parameters of a physical link and drive: the inertial
    /// problem, a negative drive inertia or friction coefficient, or a magnitude
    /// beyond [`bounds`]; None when physical.
    pub fn physical_problem(&self) -> Option<(&'static str, String)> {
        if let Some(p) = self.inertial_problem() {
            return Some(p);
        }
        if !(bounds::MASS_MIN..=bounds::MASS_MAX).contains(&self.mass) {
            return Some((
                "M",
                format!("mass {} kg is outside [{:e}, {:e}] kg", self.mass, bounds::MASS_MIN, bounds::MASS_MAX),
            ));
        }
        for (name, v) in [("Ia", self.ia), ("Fvm", self.fvm), ("Fcm", self.fcm), ("Fvl", self.fvl), ("Fcl", self.fcl)] {
            if v < 0.0 {
                return Some((name, format!("{name} must be >= 0, got {v}")));
            }
        }
        let com = self.ms.norm() / self.mass;
        if com > bounds::LENGTH {
            return Some((
                "MX",
                format!("the centre of mass is {com:e} m from the joint, beyond {} m", bounds::LENGTH),
            ));
        }
        let chi = self.to_array();
        for (k, name) in PARAM_NAMES.iter().enumerate() {
            let bound = match k {
                param::IA | param::XX..=param::ZZ => bounds::INERTIA,
                param::FVM..=param::OFFM | param::FVL..=param::OFFL => bounds::FRICTION,
                _ => continue,
            };
            if chi[k].abs() > bound {
                return Some((name, format!("|{name}| = {:e} is beyond {bound:e}", chi[k])));
            }
        }
        None
    }

    pub fn to_array(&self) -> [f64; PARAMS_PER_JOINT] {
        let j = &self.inertia;
        [
            self.ia,
            self.fvm,
            self.fcm,
            self.offm,
            j[(0, 0)],
            j[(0, 1)],
            j[(0, 2)],
            j[(1, 1)],
            j[(1, 2)],
            j[(2, 2)],
            self.ms.x,
            self.ms.y,
            self.ms.z,
            self.mass,
            self.fvl,
            self.fcl,
            self.offl,
        ]
    }
}

/// Joint limits. `qdd_max` is optional in robot files; `f64::INFINITY` means unknown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub q_min: f64,
    pub q_max: f64,
    pub qd_max: f64,
    pub qdd_max: f64,
    pub tau_max: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            q_min: f64::NEG_INFINITY,
            q_max: f64::INFINITY,
            qd_max: f64::INFINITY,
            qdd_max: f64::INFINITY,
            tau_max: f64::INFINITY,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub mdh: Mdh,
    pub params: LinkParameters,
    pub limits: Limits,
}

/// Constant per-joint geometry, precomputed so the recursions do no trigonometry
/// on constants.
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointGeometry {
    pub revolute: bool,
    pub ca: f64,
    pub sa: f64,
    pub d: f64,
    pub theta_offset: f64,
    pub r_offset: f64,
    /// cos α and sin α as the recursions use them ([`snapped_alpha`]).
    pub ca_snapped: f64,
    pub sa_snapped: f64,
    /// A revolute joint's origin j-1Pj = (d, -r sin α, r cos α) (snapped), a constant,
    /// and whether it is zero (its lever-arm terms then skipped); unused for a
    /// prismatic joint, whose r moves.
    pub origin: Vector3<f64>,
    pub origin_zero: bool,
}

/// |cos α| or |sin α| below this is an exact zero (α a multiple of π/2 up to rounding).
const SNAP: f64 = 1e-15;

/// cos α and sin α with a multiple of π/2 made exact (0 and ±1: a change below 1e-16
/// in the rotation's entries), so that the recursions' rotations by α take 4
/// products instead of 8.
fn snapped_alpha(ca: f64, sa: f64) -> (f64, f64) {
    if ca.abs() < SNAP {
        (0.0, sa.signum())
    } else if sa.abs() < SNAP {
        (ca.signum(), 0.0)
    } else {
        (ca, sa)
    }
}

impl JointGeometry {
    /// Rotation j-1Rj and origin j-1Pj for joint value q.
    #[inline(always)]
    pub fn transform(&self, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let (theta, r) =
            if self.revolute { (q + self.theta_offset, self.r_offset) } else { (self.theta_offset, q + self.r_offset) };
        let (st, ct) = theta.sin_cos();
        mdh_parts(self.ca, self.sa, ct, st, self.d, r)
    }
}

/// Rot(x, α) Trans(x, d) Rot(z, θ) Trans(z, r) as a rotation and an origin, from
/// cos α, sin α, cos θ, sin θ (docs/model.md §2): the one place the MDH transform is written.
#[inline(always)]
fn mdh_parts(ca: f64, sa: f64, ct: f64, st: f64, d: f64, r: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let rot = Matrix3::new(ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca);
    (rot, Vector3::new(d, -r * sa, r * ca))
}

/// The MDH transform of frame j relative to frame j-1,
/// Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r) (docs/model.md §2).
pub fn mdh_transform(alpha: f64, d: f64, theta: f64, r: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (rot, p) = mdh_parts(alpha.cos(), alpha.sin(), ct, st, d, r);
    transform(&rot, &p)
}

/// A serial robot: joints in order from the base, gravity in the world frame,
/// the fixed world-to-frame-0 and frame-n-to-tool transforms.
#[derive(Clone, Debug)]
pub struct Robot {
    pub name: String,
    joints: Vec<Joint>,
    geometry: Vec<JointGeometry>,
    gravity: Vector3<f64>,
    /// Gravity expressed in frame 0 (the recursions work in frame 0).
    pub(crate) gravity0: Vector3<f64>,
    base: Matrix4<f64>,
    tool: Matrix4<f64>,
}

/// Why `t` is not a rigid transform (every entry finite, the rotation block
/// orthonormal with determinant +1, the last row [0 0 0 1]), or None when it is.
pub fn rigid_transform_problem(t: &Matrix4<f64>) -> Option<&'static str> {
    if t.iter().any(|x| !x.is_finite()) {
        return Some("has a non-finite entry");
    }
    let r = t.fixed_view::<3, 3>(0, 0);
    let err = (r.transpose() * r - Matrix3::identity()).norm();
    let bottom = (t[(3, 0)].abs() + t[(3, 1)].abs() + t[(3, 2)].abs() + (t[(3, 3)] - 1.0).abs()) > 1e-12;
    if err > 1e-9 || r.determinant() < 0.0 || bottom {
        return Some("is not a rigid transform (rotation part not orthonormal with det +1, or last row not [0 0 0 1])");
    }
    None
}

/// A rigid transform, or the model error "<what> transform <why not>".
fn check_rigid(t: &Matrix4<f64>, what: &str) -> Result<()> {
    match rigid_transform_problem(t) {
        Some(problem) => Err(Error::Model(format!("{what} transform {problem}"))),
        None => Ok(()),
    }
}

impl Robot {
    pub fn new(
        name: impl Into<String>,
        joints: Vec<Joint>,
        gravity: Vector3<f64>,
        base: Matrix4<f64>,
        tool: Matrix4<f64>,
    ) -> Result<Self> {
        if joints.is_empty() {
            return Err(Error::Model("a robot needs at least one joint".into()));
        }
        check_rigid(&base, "base")?;
        check_rigid(&tool, "tool")?;
        if gravity.iter().any(|x| !x.is_finite()) {
            return Err(Error::Model("gravity has a non-finite component".into()));
        }
        for (j, joint) in joints.iter().enumerate() {
            let m = &joint.mdh;
            let mdh = [("alpha", m.alpha), ("d", m.d), ("theta_offset", m.theta_offset), ("r", m.r_offset)];
            let params = PARAM_NAMES.iter().copied().zip(joint.params.to_array());
            if let Some((field, _)) = mdh.into_iter().chain(params).find(|(_, x)| !x.is_finite()) {
                return Err(Error::Model(format!("joint {} ({}): {field} is not finite", j + 1, joint.name)));
            }
        }
        let geometry = joints
            .iter()
            .map(|j| {
                let (ca, sa) = (j.mdh.alpha.cos(), j.mdh.alpha.sin());
                let (ca_snapped, sa_snapped) = snapped_alpha(ca, sa);
                let r = j.mdh.r_offset;
                let origin = Vector3::new(j.mdh.d, -r * sa_snapped, r * ca_snapped);
                JointGeometry {
                    revolute: j.mdh.joint_type == JointType::Revolute,
                    ca,
                    sa,
                    d: j.mdh.d,
                    theta_offset: j.mdh.theta_offset,
                    r_offset: r,
                    ca_snapped,
                    sa_snapped,
                    origin,
                    origin_zero: origin.x == 0.0 && origin.y == 0.0 && origin.z == 0.0,
                }
            })
            .collect();
        let r_a0 = base.fixed_view::<3, 3>(0, 0).into_owned();
        Ok(Robot { name: name.into(), joints, geometry, gravity, gravity0: r_a0.transpose() * gravity, base, tool })
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    pub(crate) fn geometry(&self) -> &[JointGeometry] {
        &self.geometry
    }

    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    pub fn base(&self) -> &Matrix4<f64> {
        &self.base
    }

    pub fn tool(&self) -> &Matrix4<f64> {
        &self.tool
    }

    /// The 17n standard parameters, joint after joint, in the order of docs/model.md §5.
    pub fn parameters(&self) -> Vec<f64> {
        self.joints.iter().flat_map(|j| j.params.to_array()).collect()
    }

    /// A copy of this robot with other standard parameters (geometry and limits kept).
    pub fn with_parameters(&self, chi: &[f64]) -> Result<Robot> {
        let n = self.dof();
        if chi.len() != PARAMS_PER_JOINT * n {
            return Err(Error::Model(format!(
                "expected {} parameters (17 per joint), got {}",
                PARAMS_PER_JOINT * n,
                chi.len()
            )));
        }
        if let Some(i) = chi.iter().position(|x| !x.is_finite()) {
            let (name, joint) = (PARAM_NAMES[i % PARAMS_PER_JOINT], i / PARAMS_PER_JOINT + 1);
            return Err(Error::Model(format!(
                "parameter {name}{joint} (joint {joint}) is {} (must be finite)",
                chi[i]
            )));
        }
        let mut out = self.clone();
        for (j, joint) in out.joints.iter_mut().enumerate() {
            joint.params = LinkParameters::from_array(&chi[j * PARAMS_PER_JOINT..(j + 1) * PARAMS_PER_JOINT]);
        }
        Ok(out)
    }

    /// Why this robot is not a physical arm, naming the joint and the parameter
    /// (e.g. "joint 3 (A3): M3 = -1: mass must be > 0, got -1"); None when every link
    /// and drive is physical ([`LinkParameters::physical_problem`]). A robot made for
    /// the algebra (a regressor column as parameters) need not be: a plant or a
    /// controller's model must.
    pub fn physical_problem(&self) -> Option<String> {
        self.joints.iter().enumerate().find_map(|(j, joint)| {
            joint.params.physical_problem().map(|(name, why)| {
                let value = joint.params.to_array()[PARAM_NAMES.iter().position(|p| *p == name).expect("a name")];
                format!("joint {} ({}): {name}{} = {value}: {why}", j + 1, joint.name, j + 1)
            })
        })
    }

    /// What a payload fixed to the tool adds to the standard parameters (17n, zero
    /// but for the last link): mass `mass`, centre of mass `com` and inertia
    /// `inertia_com` about it, both in the tool frame, merged exactly into the last
    /// link (the inertia moved to frame n's origin by the parallel-axis rule). The
    /// merge is this addition, whatever the link's own parameters: a run with a
    /// payload has `parameters() + increment`, also when a study edits them.
    pub fn payload_increment(&self, mass: f64, com: &Vector3<f64>, inertia_com: &Matrix3<f64>) -> Vec<f64> {
        let rot = self.tool.fixed_view::<3, 3>(0, 0).into_owned();
        let c = self.tool.fixed_view::<3, 1>(0, 3).into_owned() + rot * com;
        let i_c = rot * inertia_com * rot.transpose();
        let j_o = i_c + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * mass;
        let mut inc = vec![0.0; PARAMS_PER_JOINT * self.dof()];
        let last = &mut inc[(self.dof() - 1) * PARAMS_PER_JOINT..];
        use param::*;
        for (k, (a, b)) in [(XX, (0, 0)), (XY, (0, 1)), (XZ, (0, 2)), (YY, (1, 1)), (YZ, (1, 2)), (ZZ, (2, 2))] {
            last[k] = j_o[(a, b)];
        }
        for (k, i) in [(MX, 0), (MY, 1), (MZ, 2)] {
            last[k] = mass * c[i];
        }
        last[M] = mass;
        inc
    }

    /// A copy with another gravity vector (world frame).
    pub fn with_gravity(&self, gravity: Vector3<f64>) -> Robot {
        let mut out = self.clone();
        out.gravity = gravity;
        out.gravity0 = self.base.fixed_view::<3, 3>(0, 0).transpose() * gravity;
        out
    }
}

/// Homogeneous transform from a rotation and a translation.
pub fn transform(rot: &Matrix3<f64>, p: &Vector3<f64>) -> Matrix4<f64> {
    let mut t = Matrix4::identity();
    t.fixed_view_mut::<3, 3>(0, 0).copy_from(rot);
    t.fixed_view_mut::<3, 1>(0, 3).copy_from(p);
    t
}

/// Rotation about an axis, as a plain matrix (for building transforms in tests and callers).
pub fn rot_axis(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).into_inner()
}

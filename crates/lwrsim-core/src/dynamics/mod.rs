//! The dynamic model of the arm, one algorithm to a file:
//!
//! - `rnea.rs`: Newton–Euler with inertia about O_j (docs/model.md §6), the inverse
//!   dynamic model [`idm`] on the motor or link side (§7), [`h`] and [`gravity`];
//! - `crba.rs`: the inertia matrix A(q) by composite rigid bodies (§8), [`inertia`];
//! - `forward.rs`: forward dynamics by the Cholesky of A (§8), [`forward()`], and
//!   [`bias_and_inertia`] for the plant's integrators;
//! - `regressor.rs`: the exact regressor in the standard parameters (§9), [`regressor()`].
//!
//! Like Pinocchio's Model/Data split, the [`Robot`] is the model (constant) and every
//! function writes into a [`Data`] workspace sized once for the robot: no allocation per
//! call. This file holds what the algorithms share: the workspace, the factored link
//! transforms, the Newton–Euler forward step and the small types of the API.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::names::Named;
use crate::robot::Robot;

mod crba;
mod forward;
mod regressor;
mod rnea;

pub use crba::{inertia, inertia_range};
pub use forward::{bias_and_inertia, forward};
pub use regressor::{regressor, regressor_columns, regressor_rows};
pub(crate) use rnea::idm_inline;
pub use rnea::{gravity, h, idm, idm_rows};

/// Which torque the IDM returns (docs/model.md §7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Motor torque: rigid body + link friction + drive inertia + motor friction + offm.
    Motor,
    /// Joint torque sensor: rigid body + link friction + offl.
    Link,
}

impl Named for Side {
    const FIELD: &'static str = "side";
    const VALUES: &'static [Self] = &[Side::Motor, Side::Link];
    const NAMES: &'static [&'static str] = &["motor", "link"];
}

/// A wrench exerted by the end effector on its environment, at the tool point,
/// expressed in the world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub moment: Vector3<f64>,
}

/// Sign with sign(0) = 0 (a joint at rest has no Coulomb torque in the IDM).
#[inline(always)]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// j-1Rj = Rot(x, α) Rot(z, θ) kept as its sines and cosines: applying it costs
/// 8 products instead of 9, and 4 when α is a multiple of π/2 (cos α or sin α
/// snapped to an exact 0 when the robot is built, a change below 1e-16 in the
/// rotation's entries).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MdhRot {
    ct: f64,
    st: f64,
    ca: f64,
    sa: f64,
}

impl Default for MdhRot {
    fn default() -> Self {
        MdhRot { ct: 1.0, st: 0.0, ca: 1.0, sa: 0.0 }
    }
}

impl MdhRot {
    /// From the joint's sin θ and cos θ (computed for all joints at once by
    /// [`crate::trig::sin_cos_into`]) and its cos α, sin α as the robot keeps them
    /// (a multiple of π/2 made exact when the robot is built).
    #[inline(always)]
    fn new(ca: f64, sa: f64, st: f64, ct: f64) -> Self {
        MdhRot { ct, st, ca, sa }
    }

    /// Rot(x, α) v.
    #[inline(always)]
    fn rx(&self, x: f64, y: f64, z: f64) -> Vector3<f64> {
        if self.ca == 0.0 {
            if self.sa > 0.0 {
                Vector3::new(x, -z, y)
            } else {
                Vector3::new(x, z, -y)
            }
        } else if self.sa == 0.0 {
            if self.ca > 0.0 {
                Vector3::new(x, y, z)
            } else {
                Vector3::new(x, -y, -z)
            }
        } else {
            Vector3::new(x, self.ca * y - self.sa * z, self.sa * y + self.ca * z)
        }
    }

    /// Rot(x, α)ᵀ v.
    #[inline(always)]
    fn rx_t(&self, v: &Vector3<f64>) -> (f64, f64, f64) {
        if self.ca == 0.0 {
            if self.sa > 0.0 {
                (v.x, v.z, -v.y)
            } else {
                (v.x, -v.z, v.y)
            }
        } else if self.sa == 0.0 {
            if self.ca > 0.0 {
                (v.x, v.y, v.z)
            } else {
                (v.x, -v.y, -v.z)
            }
        } else {
            (v.x, self.ca * v.y + self.sa * v.z, self.ca * v.z - self.sa * v.y)
        }
    }

    /// j-1Rj v.
    #[inline(always)]
    pub(crate) fn mul(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rx(self.ct * v.x - self.st * v.y, self.st * v.x + self.ct * v.y, v.z)
    }

    /// j-1Rjᵀ v.
    #[inline(always)]
    pub(crate) fn tr_mul(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (x, y, z) = self.rx_t(v);
        Vector3::new(self.ct * x + self.st * y, self.ct * y - self.st * x, z)
    }

    /// R S Rᵀ for a symmetric S given as (xx, xy, xz, yy, yz, zz).
    #[inline(always)]
    fn congruence(&self, s: &[f64; 6]) -> [f64; 6] {
        let [a, b, c, d, e, f] = *s;
        let (ct, st) = (self.ct, self.st);
        // Rot(z, θ): a planar rotation of the x-y block.
        let (cc, ss, cs) = (ct * ct, st * st, ct * st);
        let xx = cc * a - 2.0 * cs * b + ss * d;
        let yy = ss * a + 2.0 * cs * b + cc * d;
        let xy = cs * (a - d) + (cc - ss) * b;
        let xz = ct * c - st * e;
        let yz = st * c + ct * e;
        let zz = f;
        // Rot(x, α): the same on the y-z block.
        if self.ca == 0.0 {
            let sa = self.sa;
            [xx, -sa * xz, sa * xy, zz, -yz, yy]
        } else if self.sa == 0.0 {
            let ca = self.ca;
            [xx, ca * xy, ca * xz, yy, yz, zz]
        } else {
            let (ca, sa) = (self.ca, self.sa);
            let (cc, ss, cs) = (ca * ca, sa * sa, ca * sa);
            [
                xx,
                ca * xy - sa * xz,
                sa * xy + ca * xz,
                cc * yy - 2.0 * cs * yz + ss * zz,
                cs * (yy - zz) + (cc - ss) * yz,
                ss * yy + 2.0 * cs * yz + cc * zz,
            ]
        }
    }
}

/// The inputs of a caller's last evaluation, kept as bits: an evaluation whose
/// inputs are bit for bit the last one's gives bit for bit the same outputs (every
/// function here is deterministic), so its caller may reuse what the last one wrote.
/// An arm held at rest (every sample the same q, q̇ = 0) evaluates the same model
/// over and over.
#[derive(Clone, Debug, Default)]
pub(crate) struct LastInputs {
    bits: Vec<u64>,
    valid: bool,
}

impl LastInputs {
    /// Whether `parts` are bit for bit those of the last call (false on the first
    /// call and after [`LastInputs::forget`]); they become the last call's.
    #[inline(always)]
    pub(crate) fn repeat(&mut self, parts: &[&[f64]]) -> bool {
        let len = parts.iter().map(|p| p.len()).sum();
        if self.bits.len() != len {
            self.bits.clear();
            self.bits.resize(len, 0);
            self.valid = false;
        }
        // Compared part by part until one differs; from there on only written.
        let mut same = self.valid;
        let mut rest = &mut self.bits[..];
        for part in parts {
            let (old, tail) = rest.split_at_mut(part.len());
            same = same && old.iter().zip(*part).all(|(o, x)| *o == x.to_bits());
            if !same {
                old.iter_mut().zip(*part).for_each(|(o, x)| *o = x.to_bits());
            }
            rest = tail;
        }
        self.valid = true;
        same
    }

    /// The outputs no longer match the last inputs (the workspace was used for
    /// something else): the next call evaluates.
    #[inline]
    pub(crate) fn forget(&mut self) {
        self.valid = false;
    }
}

/// Workspace for one robot: link transforms, velocities, accelerations, forces,
/// and the outputs of the last call.
#[derive(Clone, Debug)]
pub struct Data {
    n: usize,
    /// j-1Rj and j-1Pj of the last configuration.
    pub rot: Vec<Matrix3<f64>>,
    pub pos: Vec<Vector3<f64>>,
    w: Vec<Vector3<f64>>,
    wd: Vec<Vector3<f64>>,
    vd: Vec<Vector3<f64>>,
    f: Vec<Vector3<f64>>,
    m: Vec<Vector3<f64>>,
    /// Composite inertias (mass, first moment, inertia about O_j) for the CRBA.
    cm: Vec<f64>,
    cms: Vec<Vector3<f64>>,
    cj: Vec<[f64; 6]>,
    /// j-1Rj and j-1Pj in the factored form the recursions use.
    mrot: Vec<MdhRot>,
    mpos: Vec<Vector3<f64>>,
    /// Whether j-1Pj is zero (its lever-arm terms are skipped).
    mlever0: Vec<bool>,
    /// The joints' θ and their sines and cosines (workspace of [`update_mdh`]).
    theta: Vec<f64>,
    st: Vec<f64>,
    ct: Vec<f64>,
    /// Inertia matrix A (drives included), n × n, filled by [`inertia`] and [`forward`].
    pub a: DMatrix<f64>,
    /// Joint torques of the last [`idm`] call.
    pub tau: Vec<f64>,
    /// Accelerations of the last [`forward`] call.
    pub qdd: Vec<f64>,
    h: Vec<f64>,
    /// Cholesky factor of A (forward dynamics).
    chol: DMatrix<f64>,
}

impl Data {
    pub fn new(robot: &Robot) -> Self {
        let n = robot.dof();
        let z3 = Vector3::zeros();
        Data {
            n,
            rot: vec![Matrix3::identity(); n],
            pos: vec![z3; n],
            w: vec![z3; n],
            wd: vec![z3; n],
            vd: vec![z3; n],
            f: vec![z3; n],
            m: vec![z3; n],
            cm: vec![0.0; n],
            cms: vec![z3; n],
            cj: vec![[0.0; 6]; n],
            mrot: vec![MdhRot::default(); n],
            mpos: vec![z3; n],
            mlever0: vec![true; n],
            theta: vec![0.0; n],
            st: vec![0.0; n],
            ct: vec![0.0; n],
            a: DMatrix::zeros(n, n),
            tau: vec![0.0; n],
            qdd: vec![0.0; n],
            h: vec![0.0; n],
            chol: DMatrix::zeros(n, n),
        }
    }

    pub fn dof(&self) -> usize {
        self.n
    }

    /// ω, ω̇, v̇ of the last frame from the last forward pass (frame n).
    pub(crate) fn last_link_motion(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let k = self.n - 1;
        (self.w[k], self.wd[k], self.vd[k])
    }
}

/// Fills the link transforms of configuration q.
#[inline]
pub(crate) fn update_transforms(robot: &Robot, data: &mut Data, q: &[f64]) {
    for (j, g) in robot.geometry().iter().enumerate() {
        let (r, p) = g.transform(q[j]);
        data.rot[j] = r;
        data.pos[j] = p;
    }
}

/// Whether a joint's origin offset is zero (most joints of arms with intersecting
/// axes, e.g. 5 of the LWR's 7): its lever-arm terms are then skipped.
#[inline(always)]
fn is_zero(p: &Vector3<f64>) -> bool {
    p.x == 0.0 && p.y == 0.0 && p.z == 0.0
}

/// Fills the factored transforms (the form the recursions use) of configuration q.
#[inline(always)]
pub(crate) fn update_mdh(robot: &Robot, data: &mut Data, q: &[f64]) {
    let n = data.n;
    let (geo, q) = (&robot.geometry()[..n], &q[..n]);
    // Every joint's θ first, then their sines and cosines in one pass.
    let (theta, st, ct) = (&mut data.theta[..n], &mut data.st[..n], &mut data.ct[..n]);
    for ((t, g), &qj) in theta.iter_mut().zip(geo).zip(q) {
        *t = if g.revolute { qj + g.theta_offset } else { g.theta_offset };
    }
    crate::trig::sin_cos_into(theta, st, ct);
    let lever0 = &mut data.mlever0[..n];
    for (((((g, &qj), (r, p)), z), &s), &c) in geo
        .iter()
        .zip(q)
        .zip(data.mrot.iter_mut().zip(data.mpos.iter_mut()))
        .zip(lever0.iter_mut())
        .zip(st.iter())
        .zip(ct.iter())
    {
        *r = MdhRot::new(g.ca_snapped, g.sa_snapped, s, c);
        if g.revolute {
            // A constant, with its zero test, made when the robot was built.
            (*p, *z) = (g.origin, g.origin_zero);
        } else {
            let rr = qj + g.r_offset;
            *p = Vector3::new(g.d, -rr * r.sa, rr * r.ca);
            *z = is_zero(p);
        }
    }
}

/// ω, ω̇, v̇ of frame j from those of frame j-1 (Newton–Euler forward step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn propagate_motion(
    revolute: bool,
    r: &MdhRot,
    p: &Vector3<f64>,
    lever0: bool,
    qd: f64,
    qdd: f64,
    w_prev: &Vector3<f64>,
    wd_prev: &Vector3<f64>,
    vd_prev: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let vd_in = if lever0 {
        r.tr_mul(vd_prev)
    } else {
        r.tr_mul(&(vd_prev + wd_prev.cross(p) + w_prev.cross(&w_prev.cross(p))))
    };
    let w_in = r.tr_mul(w_prev);
    let wd_in = r.tr_mul(wd_prev);
    if revolute {
        // ω̇ = Rᵀω̇_{j-1} + (Rᵀω_{j-1}) × q̇ z + q̈ z
        (
            Vector3::new(w_in.x, w_in.y, w_in.z + qd),
            Vector3::new(wd_in.x + qd * w_in.y, wd_in.y - qd * w_in.x, wd_in.z + qdd),
            vd_in,
        )
    } else {
        // v̇ += q̈ z + 2 ω × q̇ z
        let vd = vd_in + Vector3::new(2.0 * qd * w_in.y, -2.0 * qd * w_in.x, qdd);
        (w_in, wd_in, vd)
    }
}

/// Forward pass of Newton–Euler: ω, ω̇, v̇ of every frame (v̇ includes -g when
/// `with_gravity`) into data.w, data.wd, data.vd. Factored transforms must be up to date.
#[inline]
pub(crate) fn forward_kinematics_acc(robot: &Robot, data: &mut Data, qd: &[f64], qdd: &[f64], with_gravity: bool) {
    let n = data.n;
    let (geo, qd, qdd) = (&robot.geometry()[..n], &qd[..n], &qdd[..n]);
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut vd = if with_gravity { -robot.gravity0 } else { Vector3::zeros() };
    for j in 0..n {
        (w, wd, vd) = propagate_motion(
            geo[j].revolute,
            &data.mrot[j],
            &data.mpos[j],
            data.mlever0[j],
            qd[j],
            qdd[j],
            &w,
            &wd,
            &vd,
        );
        data.w[j] = w;
        data.wd[j] = wd;
        data.vd[j] = vd;
    }
}

/// n zeros: a shared constant slice up to 16 joints, allocated beyond. (A slice, not
/// a closure given one: a closure is a function of its own, compiled for the
/// baseline CPU even inside the x86-64-v3 clones of crate::isa.)
#[inline(always)]
pub(crate) fn zeros(n: usize) -> std::borrow::Cow<'static, [f64]> {
    static ZEROS: [f64; 16] = [0.0; 16];
    if n <= ZEROS.len() {
        std::borrow::Cow::Borrowed(&ZEROS[..n])
    } else {
        std::borrow::Cow::Owned(vec![0.0; n])
    }
}

#[cfg(test)]
mod tests {
    use super::LastInputs;

    #[test]
    fn last_inputs_repeat_only_on_the_same_bits() {
        let mut last = LastInputs::default();
        let (a, b) = ([1.0, 2.0], [3.0]);
        assert!(!last.repeat(&[&a, &b]), "first call");
        assert!(last.repeat(&[&a, &b]));
        assert!(!last.repeat(&[&a, &[3.5]]), "a later part differs");
        assert!(!last.repeat(&[&a, &b]), "the one before is no longer the last");
        assert!(last.repeat(&[&a, &b]));
        assert!(!last.repeat(&[&a]), "fewer inputs");
        assert!(!last.repeat(&[&[0.0]]) && !last.repeat(&[&[-0.0]]), "0 and -0 are different bits");
        assert!(!last.repeat(&[&[f64::NAN]]) && last.repeat(&[&[f64::NAN]]), "the same NaN repeats");
        last.forget();
        assert!(!last.repeat(&[&[f64::NAN]]), "forgotten");
    }
}

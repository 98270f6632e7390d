//! Inverse dynamic model (Newton–Euler with inertia about O_j, docs/model.md §6), inertia
//! matrix (composite rigid bodies), H, gravity, forward dynamics (Cholesky of A) and
//! the exact regressor in the standard parameters.
//!
//! Like Pinocchio's Model/Data split, the [`Robot`] is constant and every function
//! writes into a [`Data`] workspace sized once for the robot: no allocation per call.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::robot::{Robot, PARAMS_PER_JOINT};

/// Which torque the IDM returns (docs/model.md §7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Motor torque: rigid body + link friction + drive inertia + motor friction + offm.
    Motor,
    /// Joint torque sensor: rigid body + link friction + offl.
    Link,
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
/// snapped to an exact 0, a change below 1e-16 in the rotation's entries).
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

/// |cos α| or |sin α| below this is an exact zero (α a multiple of π/2 up to rounding).
const SNAP: f64 = 1e-15;

impl MdhRot {
    #[inline(always)]
    fn new(ca: f64, sa: f64, theta: f64) -> Self {
        let (st, ct) = theta.sin_cos();
        let (ca, sa) = if ca.abs() < SNAP {
            (0.0, sa.signum())
        } else if sa.abs() < SNAP {
            (ca.signum(), 0.0)
        } else {
            (ca, sa)
        };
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
    let lever0 = &mut data.mlever0[..n];
    for (((g, &qj), (r, p)), z) in
        geo.iter().zip(q).zip(data.mrot.iter_mut().zip(data.mpos.iter_mut())).zip(lever0.iter_mut())
    {
        let (theta, rr) =
            if g.revolute { (qj + g.theta_offset, g.r_offset) } else { (g.theta_offset, qj + g.r_offset) };
        *r = MdhRot::new(g.ca, g.sa, theta);
        *p = Vector3::new(g.d, -rr * r.sa, rr * r.ca);
        *z = is_zero(p);
    }
}

/// ω, ω̇, v̇ of frame j from those of frame j-1 (Newton–Euler forward step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn propagate_motion(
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

/// Rigid-body joint torques Γ (no friction, drives or offsets), into data.tau.
/// `wrench`, if given, must already be expressed at O_n in frame n.
pub(crate) fn rnea(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
    wrench_n: Option<(Vector3<f64>, Vector3<f64>)>,
) {
    update_mdh(robot, data, q);
    rnea_core(robot, data, qd, qdd, with_gravity, wrench_n);
}

/// Newton–Euler on the factored transforms already in data: the forward pass
/// computes each link's wrench as it goes, the backward pass sums them.
#[inline(always)]
fn rnea_core(
    robot: &Robot,
    data: &mut Data,
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
    wrench_n: Option<(Vector3<f64>, Vector3<f64>)>,
) {
    let n = data.n;
    let (geo, joints, qd, qdd) = (&robot.geometry()[..n], &robot.joints()[..n], &qd[..n], &qdd[..n]);
    let (rot, pos, lever0) = (&data.mrot[..n], &data.mpos[..n], &data.mlever0[..n]);
    let (fs, ms) = (&mut data.f[..n], &mut data.m[..n]);
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut vd = if with_gravity { -robot.gravity0 } else { Vector3::zeros() };
    for j in 0..n {
        (w, wd, vd) = propagate_motion(geo[j].revolute, &rot[j], &pos[j], lever0[j], qd[j], qdd[j], &w, &wd, &vd);
        let p = &joints[j].params;
        fs[j] = vd * p.mass + wd.cross(&p.ms) + w.cross(&w.cross(&p.ms));
        ms[j] = p.inertia * wd + w.cross(&(p.inertia * w)) + p.ms.cross(&vd);
    }
    // Wrench of links j+1..n on link j, expressed at O_j in frame j.
    let (mut f, mut m) = wrench_n.unwrap_or((Vector3::zeros(), Vector3::zeros()));
    let tau = &mut data.tau[..n];
    for j in (0..n).rev() {
        let fj = fs[j] + f;
        let mj = ms[j] + m;
        tau[j] = if geo[j].revolute { mj.z } else { fj.z };
        f = rot[j].mul(&fj);
        m = rot[j].mul(&mj);
        if !lever0[j] {
            m += pos[j].cross(&f);
        }
    }
}

/// Friction, drive inertia and offsets added to Γ for the chosen side.
#[inline]
fn add_joint_terms(robot: &Robot, tau: &mut [f64], qd: &[f64], qdd: Option<&[f64]>, side: Side) {
    for (j, joint) in robot.joints().iter().enumerate() {
        let p = &joint.params;
        let s = sign(qd[j]);
        let mut t = p.fvl * qd[j] + p.fcl * s;
        match side {
            Side::Link => t += p.offl,
            Side::Motor => {
                t += p.fvm * qd[j] + p.fcm * s + p.offm;
                if let Some(qdd) = qdd {
                    t += p.ia * qdd[j];
                }
            }
        }
        tau[j] += t;
    }
}

/// The world-frame wrench at the tool point, moved to O_n and expressed in frame n.
/// Factored transforms must be up to date.
fn wrench_in_frame_n(robot: &Robot, data: &Data, w: &Wrench) -> (Vector3<f64>, Vector3<f64>) {
    // nRA = (ARn)ᵀ = Rnᵀ … R1ᵀ A R0ᵀ, applied one joint at a time.
    let r_a0 = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    let mut f_n = r_a0.transpose() * w.force;
    let mut m_n = r_a0.transpose() * w.moment;
    for r in &data.mrot[..data.n] {
        f_n = r.tr_mul(&f_n);
        m_n = r.tr_mul(&m_n);
    }
    let p_ne: Vector3<f64> = robot.tool().fixed_view::<3, 1>(0, 3).into_owned();
    (f_n, m_n + p_ne.cross(&f_n))
}

/// Inverse dynamic model: the torque on each joint (docs/model.md §6–§7), written to data.tau
/// and returned as a slice of it.
pub fn idm<'a>(
    robot: &Robot,
    data: &'a mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    side: Side,
    wrench: Option<&Wrench>,
) -> &'a [f64] {
    update_mdh(robot, data, q);
    let wrench_n = wrench.map(|w| wrench_in_frame_n(robot, data, w));
    rnea_core(robot, data, qd, qdd, true, wrench_n);
    add_joint_terms(robot, &mut data.tau, qd, Some(qdd), side);
    &data.tau
}

/// Gravity torques G(q) (rigid body only: no friction, no offsets).
pub fn gravity<'a>(robot: &Robot, data: &'a mut Data, q: &[f64]) -> &'a [f64] {
    with_zeros(data.n, |zero| rnea(robot, data, q, zero, zero, true, None));
    &data.tau
}

/// Runs `f` with a slice of n zeros, on the stack up to 16 joints.
#[inline(always)]
pub(crate) fn with_zeros<R>(n: usize, f: impl FnOnce(&[f64]) -> R) -> R {
    if n <= 16 {
        f(&[0.0; 16][..n])
    } else {
        f(&vec![0.0; n])
    }
}

/// H(q, q̇) = IDM(q, q̇, 0): Coriolis, centrifugal, gravity, friction, offsets.
pub fn h<'a>(
    robot: &Robot,
    data: &'a mut Data,
    q: &[f64],
    qd: &[f64],
    side: Side,
    wrench: Option<&Wrench>,
) -> &'a [f64] {
    with_zeros(data.n, |zero| {
        idm(robot, data, q, qd, zero, side, wrench);
    });
    &data.tau
}

/// Inertia matrix A(q) = M(q) + diag(Ia), by composite rigid bodies, into data.a.
pub fn inertia<'a>(robot: &Robot, data: &'a mut Data, q: &[f64]) -> &'a DMatrix<f64> {
    update_mdh(robot, data, q);
    crba_core(robot, data);
    &data.a
}

/// Rigid-body bias C(q, q̇) q̇ + G(q) (no friction, drives or offsets) into
/// data.tau and A(q) into data.a, from one set of transforms: what an integrator
/// needs at each stage, for one trigonometric evaluation instead of two.
pub fn bias_and_inertia(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64]) {
    update_mdh(robot, data, q);
    with_zeros(data.n, |zero| rnea_core(robot, data, qd, zero, true, None));
    crba_core(robot, data);
}

/// Composite rigid bodies on the factored transforms already in data.
#[inline(always)]
fn crba_core(robot: &Robot, data: &mut Data) {
    let n = data.n;
    let (geo, joints) = (&robot.geometry()[..n], &robot.joints()[..n]);
    let (rot, pos, lever0) = (&data.mrot[..n], &data.mpos[..n], &data.mlever0[..n]);
    let (cm, cms, cj) = (&mut data.cm[..n], &mut data.cms[..n], &mut data.cj[..n]);
    // Composite inertia of links j..n about O_j in frame j: mass, first moment,
    // tensor (xx, xy, xz, yy, yz, zz).
    for j in (0..n).rev() {
        let p = &joints[j].params;
        let t = &p.inertia;
        let mut m = p.mass;
        let mut s = p.ms;
        let mut c = [t[(0, 0)], t[(0, 1)], t[(0, 2)], t[(1, 1)], t[(1, 2)], t[(2, 2)]];
        if j + 1 < n {
            let (r, pp, m1) = (&rot[j + 1], &pos[j + 1], cm[j + 1]);
            let s1 = r.mul(&cms[j + 1]);
            let c1 = r.congruence(&cj[j + 1]);
            // Parallel-axis shift from O_{j+1} to O_j:
            // -[p]×[s]× - [s]×[p]× - m [p]×[p]× = 2(p·u) I - (u pᵀ + p uᵀ), u = s + m p / 2.
            let u = s1 + pp * (0.5 * m1);
            let d = 2.0 * pp.dot(&u);
            c[0] += c1[0] + d - 2.0 * u.x * pp.x;
            c[1] += c1[1] - (u.x * pp.y + pp.x * u.y);
            c[2] += c1[2] - (u.x * pp.z + pp.x * u.z);
            c[3] += c1[3] + d - 2.0 * u.y * pp.y;
            c[4] += c1[4] - (u.y * pp.z + pp.y * u.z);
            c[5] += c1[5] + d - 2.0 * u.z * pp.z;
            s += s1 + pp * m1;
            m += m1;
        }
        cm[j] = m;
        cms[j] = s;
        cj[j] = c;
    }
    let a = &mut data.a;
    for j in 0..n {
        // Wrench at O_j needed to give joint j a unit acceleration from rest.
        let (mut f, mut m) = if geo[j].revolute {
            (Vector3::new(-cms[j].y, cms[j].x, 0.0), Vector3::new(cj[j][2], cj[j][4], cj[j][5]))
        } else {
            (Vector3::new(0.0, 0.0, cm[j]), Vector3::new(cms[j].y, -cms[j].x, 0.0))
        };
        let own = if geo[j].revolute { m.z } else { f.z };
        a[(j, j)] = own + joints[j].params.ia;
        for i in (0..j).rev() {
            f = rot[i + 1].mul(&f);
            m = rot[i + 1].mul(&m);
            if !lever0[i + 1] {
                m += pos[i + 1].cross(&f);
            }
            let v = if geo[i].revolute { m.z } else { f.z };
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
}

/// Error of the forward dynamics: the inertia matrix is not positive definite
/// (a non-physical parameter set).
#[derive(Clone, Debug, PartialEq)]
pub struct SingularInertia;

impl std::fmt::Display for SingularInertia {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the inertia matrix A(q) is not positive definite (non-physical parameters?)")
    }
}

impl std::error::Error for SingularInertia {}

/// Forward dynamics: q̈ = A⁻¹ (τ - H(q, q̇)) for the motor torque τ (docs/model.md §8),
/// into data.qdd.
pub fn forward<'a>(
    robot: &Robot,
    data: &'a mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    wrench: Option<&Wrench>,
) -> Result<&'a [f64], SingularInertia> {
    // One set of transforms for H and A.
    update_mdh(robot, data, q);
    let wrench_n = wrench.map(|w| wrench_in_frame_n(robot, data, w));
    with_zeros(data.n, |zero| {
        rnea_core(robot, data, qd, zero, true, wrench_n);
        add_joint_terms(robot, &mut data.tau, qd, None, Side::Motor);
    });
    let n = data.n;
    for ((h, t), b) in data.h[..n].iter_mut().zip(&tau[..n]).zip(&data.tau[..n]) {
        *h = t - b;
    }
    crba_core(robot, data);
    solve_inertia(data)?;
    Ok(&data.qdd)
}

/// Solves A x = data.h into data.qdd, A already in data.a (which is kept):
/// nalgebra's Cholesky on a preallocated copy (no allocation per call).
fn solve_inertia(data: &mut Data) -> Result<(), SingularInertia> {
    let mut l = std::mem::replace(&mut data.chol, DMatrix::zeros(0, 0));
    l.copy_from(&data.a);
    let Some(chol) = l.cholesky() else {
        data.chol = DMatrix::zeros(data.n, data.n);
        return Err(SingularInertia);
    };
    let mut b = nalgebra::DVectorViewMut::from_slice(&mut data.h, data.n);
    chol.solve_mut(&mut b);
    data.qdd.copy_from_slice(&data.h);
    data.chol = chol.unpack();
    Ok(())
}

/// Number of columns of the regressor: 17 standard parameters per joint.
pub fn regressor_columns(robot: &Robot) -> usize {
    PARAMS_PER_JOINT * robot.dof()
}

/// Exact regressor: τ = W(q, q̇, q̈) χ, with W n × 17n written row-major into `w`
/// (row i is joint i). Link side: the four motor-side columns are zero.
pub fn regressor(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64], side: Side, w: &mut [f64]) {
    use crate::robot::param::*;
    let n = data.n;
    let cols = PARAMS_PER_JOINT * n;
    assert_eq!(w.len(), n * cols, "regressor buffer must be n x 17n");
    w.iter_mut().for_each(|x| *x = 0.0);
    update_mdh(robot, data, q);
    forward_kinematics_acc(robot, data, qd, qdd, true);
    let geo = &robot.geometry()[..n];
    for j in 0..n {
        let (om, wd, vd) = (data.w[j], data.wd[j], data.vd[j]);
        let (x, y, z) = (om.x, om.y, om.z);
        // Link j's wrench at O_j (frame j) is linear in its 10 inertial parameters:
        // column k of (F; N) for XX XY XZ YY YZ ZZ MX MY MZ M, written out from
        // F = M v̇ + ω̇ × MS + ω × (ω × MS), N = J ω̇ + ω × (J ω) + MS × v̇.
        // The six tensor columns have F = 0 (and keep it through the transforms).
        let mut ncol = [
            Vector3::new(wd.x, x * z, -x * y),
            Vector3::new(wd.y - x * z, wd.x + y * z, x * x - y * y),
            Vector3::new(wd.z + x * y, z * z - x * x, wd.x - y * z),
            Vector3::new(-y * z, wd.y, x * y),
            Vector3::new(y * y - z * z, wd.z - x * y, wd.y + x * z),
            Vector3::new(y * z, -x * z, wd.z),
            Vector3::new(0.0, -vd.z, vd.y),
            Vector3::new(vd.z, 0.0, -vd.x),
            Vector3::new(-vd.y, vd.x, 0.0),
            Vector3::zeros(),
        ];
        let mut fcol = [
            Vector3::new(-(y * y + z * z), wd.z + x * y, x * z - wd.y),
            Vector3::new(x * y - wd.z, -(x * x + z * z), wd.x + y * z),
            Vector3::new(wd.y + x * z, y * z - wd.x, -(x * x + y * y)),
            vd,
        ];
        // Move the columns joint by joint towards the base and project each on
        // its joint axis (the backward pass of Newton–Euler, column by column).
        for i in (0..=j).rev() {
            let out = &mut w[i * cols + j * PARAMS_PER_JOINT + XX..][..10];
            if geo[i].revolute {
                for (o, nk) in out.iter_mut().zip(&ncol) {
                    *o = nk.z;
                }
            } else {
                for (o, fk) in out[6..].iter_mut().zip(&fcol) {
                    *o = fk.z;
                }
            }
            if i > 0 {
                let (r, p) = (&data.mrot[i], &data.mpos[i]);
                for nk in &mut ncol[..6] {
                    *nk = r.mul(nk);
                }
                for (fk, nk) in fcol.iter_mut().zip(&mut ncol[6..]) {
                    *fk = r.mul(fk);
                    *nk = r.mul(nk);
                    if !data.mlever0[i] {
                        *nk += p.cross(fk);
                    }
                }
            }
        }
        let row = j * cols + j * PARAMS_PER_JOINT;
        let s = sign(qd[j]);
        w[row + FVL] = qd[j];
        w[row + FCL] = s;
        match side {
            Side::Link => w[row + OFFL] = 1.0,
            Side::Motor => {
                w[row + IA] = qdd[j];
                w[row + FVM] = qd[j];
                w[row + FCM] = s;
                w[row + OFFM] = 1.0;
            }
        }
    }
}

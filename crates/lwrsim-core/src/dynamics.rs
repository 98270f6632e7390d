//! Inverse dynamic model (Newton–Euler with inertia about O_j, SPEC.md 3), inertia
//! matrix (composite rigid bodies), H, gravity, forward dynamics (Cholesky of A) and
//! the exact regressor in the standard parameters.
//!
//! Like Pinocchio's Model/Data split, the [`Robot`] is constant and every function
//! writes into a [`Data`] workspace sized once for the robot: no allocation per call.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::robot::{Robot, PARAMS_PER_JOINT};

/// Which torque the IDM returns (SPEC.md 3).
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

#[inline(always)]
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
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
    cj: Vec<Matrix3<f64>>,
    /// Inertia matrix A (drives included), n × n, filled by [`inertia`].
    pub a: DMatrix<f64>,
    /// Joint torques of the last [`idm`] call.
    pub tau: Vec<f64>,
    /// Accelerations of the last [`forward`] call.
    pub qdd: Vec<f64>,
    h: Vec<f64>,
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
            cj: vec![Matrix3::zeros(); n],
            a: DMatrix::zeros(n, n),
            tau: vec![0.0; n],
            qdd: vec![0.0; n],
            h: vec![0.0; n],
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

/// Forward pass of Newton–Euler: ω, ω̇, v̇ of every frame (v̇ includes -g when
/// `with_gravity`). Transforms must be up to date.
#[inline]
pub(crate) fn forward_kinematics_acc(
    robot: &Robot,
    data: &mut Data,
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
) {
    let mut w_prev = Vector3::zeros();
    let mut wd_prev = Vector3::zeros();
    let mut vd_prev = if with_gravity { -robot.gravity0 } else { Vector3::zeros() };
    for (j, g) in robot.geometry().iter().enumerate() {
        let rt = data.rot[j].transpose();
        let p = &data.pos[j];
        let vd_lin = rt * (vd_prev + wd_prev.cross(p) + w_prev.cross(&w_prev.cross(p)));
        let w_in = rt * w_prev;
        let wd_in = rt * wd_prev;
        let (w, wd, vd);
        if g.revolute {
            w = Vector3::new(w_in.x, w_in.y, w_in.z + qd[j]);
            // (R ω_{j-1}) × q̇ z = q̇ (w_in.y, -w_in.x, 0)
            wd = Vector3::new(
                wd_in.x + qd[j] * w_in.y,
                wd_in.y - qd[j] * w_in.x,
                wd_in.z + qdd[j],
            );
            vd = vd_lin;
        } else {
            w = w_in;
            wd = wd_in;
            // q̈ z + 2 ω × q̇ z
            vd = vd_lin
                + Vector3::new(2.0 * qd[j] * w.y, -2.0 * qd[j] * w.x, qdd[j]);
        }
        data.w[j] = w;
        data.wd[j] = wd;
        data.vd[j] = vd;
        w_prev = w;
        wd_prev = wd;
        vd_prev = vd;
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
    update_transforms(robot, data, q);
    forward_kinematics_acc(robot, data, qd, qdd, with_gravity);
    let joints = robot.joints();
    for j in 0..data.n {
        let p = &joints[j].params;
        let (w, wd, vd) = (&data.w[j], &data.wd[j], &data.vd[j]);
        data.f[j] = vd * p.mass + wd.cross(&p.ms) + w.cross(&w.cross(&p.ms));
        data.m[j] = p.inertia * wd + w.cross(&(p.inertia * w)) + p.ms.cross(vd);
    }
    let (mut f_next, mut m_next) = wrench_n.unwrap_or((Vector3::zeros(), Vector3::zeros()));
    let mut rot_next = Matrix3::identity();
    let mut pos_next = Vector3::zeros();
    for j in (0..data.n).rev() {
        let rf = rot_next * f_next;
        let f = data.f[j] + rf;
        let m = data.m[j] + rot_next * m_next + pos_next.cross(&rf);
        data.tau[j] = if robot.geometry()[j].revolute { m.z } else { f.z };
        f_next = f;
        m_next = m;
        rot_next = data.rot[j];
        pos_next = data.pos[j];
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
fn wrench_in_frame_n(robot: &Robot, data: &Data, w: &Wrench) -> (Vector3<f64>, Vector3<f64>) {
    // R_{A,n} and the tool offset n P_E from the transforms already in data.
    let mut r = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    for j in 0..data.n {
        r *= data.rot[j];
    }
    let p_ne: Vector3<f64> = robot.tool().fixed_view::<3, 1>(0, 3).into_owned();
    let f_n = r.transpose() * w.force;
    let m_n = r.transpose() * w.moment + p_ne.cross(&f_n);
    (f_n, m_n)
}

/// Inverse dynamic model: the torque on each joint (SPEC.md 3), written to data.tau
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
    let wrench_n = wrench.map(|w| {
        update_transforms(robot, data, q);
        wrench_in_frame_n(robot, data, w)
    });
    rnea(robot, data, q, qd, qdd, true, wrench_n);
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
    update_transforms(robot, data, q);
    let n = data.n;
    let joints = robot.joints();
    let geo = robot.geometry();
    // Composite inertia of links j..n about O_j in frame j.
    for j in (0..n).rev() {
        let p = &joints[j].params;
        data.cm[j] = p.mass;
        data.cms[j] = p.ms;
        data.cj[j] = p.inertia;
        if j + 1 < n {
            let r = data.rot[j + 1];
            let pp = data.pos[j + 1];
            let m = data.cm[j + 1];
            let ms_r = r * data.cms[j + 1];
            let j_r = r * data.cj[j + 1] * r.transpose();
            // Parallel-axis shift from O_{j+1} to O_j (skew-matrix form).
            let sp = skew(&pp);
            let sms = skew(&ms_r);
            data.cj[j] += j_r - sp * sms - sms * sp - sp * sp * m;
            data.cms[j] += ms_r + pp * m;
            data.cm[j] += m;
        }
    }
    for j in 0..n {
        // Wrench at O_j needed to give joint j a unit acceleration from rest.
        let z = Vector3::z();
        let (mut f, mut m) = if geo[j].revolute {
            (z.cross(&data.cms[j]), data.cj[j] * z)
        } else {
            (z * data.cm[j], data.cms[j].cross(&z))
        };
        let own = if geo[j].revolute { m.z } else { f.z };
        data.a[(j, j)] = own + joints[j].params.ia;
        for i in (0..j).rev() {
            let r = data.rot[i + 1];
            let rf = r * f;
            m = r * m + data.pos[i + 1].cross(&rf);
            f = rf;
            let v = if geo[i].revolute { m.z } else { f.z };
            data.a[(i, j)] = v;
            data.a[(j, i)] = v;
        }
    }
    &data.a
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

/// Forward dynamics: q̈ = A⁻¹ (τ - H(q, q̇)) for the motor torque τ (SPEC.md 7),
/// into data.qdd.
pub fn forward<'a>(
    robot: &Robot,
    data: &'a mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    wrench: Option<&Wrench>,
) -> Result<&'a [f64], SingularInertia> {
    h(robot, data, q, qd, Side::Motor, wrench);
    for j in 0..data.n {
        data.h[j] = tau[j] - data.tau[j];
    }
    solve_inertia(robot, data, q)?;
    Ok(&data.qdd)
}

/// Solves A(q) x = data.h into data.qdd (Cholesky, in place, no allocation).
fn solve_inertia(robot: &Robot, data: &mut Data, q: &[f64]) -> Result<(), SingularInertia> {
    inertia(robot, data, q);
    let a = std::mem::replace(&mut data.a, DMatrix::zeros(0, 0));
    let chol = match a.cholesky() {
        Some(c) => c,
        None => {
            data.a = DMatrix::zeros(data.n, data.n);
            return Err(SingularInertia);
        }
    };
    let mut b = nalgebra::DVectorViewMut::from_slice(&mut data.h, data.n);
    chol.solve_mut(&mut b);
    data.qdd.copy_from_slice(&data.h);
    data.a = chol.unpack();
    Ok(())
}

/// Number of columns of the regressor: 17 standard parameters per joint.
pub fn regressor_columns(robot: &Robot) -> usize {
    PARAMS_PER_JOINT * robot.dof()
}

/// Exact regressor: τ = W(q, q̇, q̈) χ, with W n × 17n written row-major into `w`
/// (row i is joint i). Link side: the four motor-side columns are zero.
pub fn regressor(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    side: Side,
    w: &mut [f64],
) {
    use crate::robot::param::*;
    let n = data.n;
    let cols = PARAMS_PER_JOINT * n;
    assert_eq!(w.len(), n * cols, "regressor buffer must be n x 17n");
    w.iter_mut().for_each(|x| *x = 0.0);
    update_transforms(robot, data, q);
    forward_kinematics_acc(robot, data, qd, qdd, true);
    let geo = robot.geometry();
    for j in 0..n {
        let (om, wd, vd) = (data.w[j], data.wd[j], data.vd[j]);
        // Link j's wrench at O_j (frame j) is linear in its 10 inertial parameters:
        // column k of (F; N) for XX XY XZ YY YZ ZZ MX MY MZ M.
        let mut fcol = [Vector3::zeros(); 10];
        let mut ncol = [Vector3::zeros(); 10];
        // N = J ω̇ + ω × (J ω): the derivative w.r.t. each tensor element.
        let unit_j = |k: usize| -> Matrix3<f64> {
            let mut e = Matrix3::zeros();
            let (a, b) = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)][k];
            e[(a, b)] = 1.0;
            e[(b, a)] = 1.0;
            e
        };
        for k in 0..6 {
            let e = unit_j(k);
            ncol[k] = e * wd + om.cross(&(e * om));
        }
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            fcol[6 + k] = wd.cross(&e) + om.cross(&om.cross(&e));
            ncol[6 + k] = e.cross(&vd);
        }
        fcol[9] = vd;
        // Propagate to every joint i ≤ j and project on its axis.
        let mut rot_acc = Matrix3::identity(); // iRj
        let mut pos_acc = Vector3::zeros(); // iPj
        for i in (0..=j).rev() {
            for k in 0..10 {
                let fi = rot_acc * fcol[k];
                let ni = rot_acc * ncol[k] + pos_acc.cross(&fi);
                w[i * cols + j * PARAMS_PER_JOINT + XX + k] = if geo[i].revolute { ni.z } else { fi.z };
            }
            if i > 0 {
                // i-1Rj = i-1Ri iRj, i-1Pj = i-1Pi + i-1Ri iPj
                pos_acc = data.pos[i] + data.rot[i] * pos_acc;
                rot_acc = data.rot[i] * rot_acc;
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

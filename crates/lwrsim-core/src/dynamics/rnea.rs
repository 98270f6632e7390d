//! Newton–Euler with inertia about O_j (docs/model.md §6): the rigid-body torques, the
//! joint terms of each side (§7) and the inverse dynamic model built from them.

use nalgebra::Vector3;

use super::{propagate_motion, sign, update_mdh, zeros, Data, Side, Wrench};
use crate::robot::Robot;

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
pub(super) fn rnea_core(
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
#[inline(always)]
pub(super) fn add_joint_terms(robot: &Robot, tau: &mut [f64], qd: &[f64], qdd: Option<&[f64]>, side: Side) {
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
pub(super) fn wrench_in_frame_n(robot: &Robot, data: &Data, w: &Wrench) -> (Vector3<f64>, Vector3<f64>) {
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
    idm_inline(robot, data, q, qd, qdd, side, wrench)
}

/// [`idm`] inlined into its caller (the controllers' clones for each CPU, crate::isa).
#[inline(always)]
pub(crate) fn idm_inline<'a>(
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

/// [`idm`] over a motion: q, q̇, q̈ of N rows of n (row-major) → the N rows of
/// torques in `out` (no wrench).
pub fn idm_rows(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64], side: Side, out: &mut [f64]) {
    let n = data.n;
    assert!(qd.len() == q.len() && qdd.len() == q.len() && out.len() == q.len(), "idm_rows needs N x n rows");
    for (k, tau) in out.chunks_exact_mut(n).enumerate() {
        let s = k * n..(k + 1) * n;
        tau.copy_from_slice(idm(robot, data, &q[s.clone()], &qd[s.clone()], &qdd[s], side, None));
    }
}

/// Gravity torques G(q) (rigid body only: no friction, no offsets).
pub fn gravity<'a>(robot: &Robot, data: &'a mut Data, q: &[f64]) -> &'a [f64] {
    let zero = zeros(data.n);
    rnea(robot, data, q, &zero, &zero, true, None);
    &data.tau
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
    idm(robot, data, q, qd, &zeros(data.n), side, wrench);
    &data.tau
}

//! Geometry: direct geometric model (world → tool), the geometric Jacobian at the tool
//! point and J̇q̇ (docs/model.md §3–§4). The Bryant-angle maps live in [`crate::rotation`]
//! (re-exported here).

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::dynamics::{forward_kinematics_acc, update_mdh, update_transforms, zeros, Data};
use crate::robot::{transform, Robot};
pub use crate::rotation::{bryant_rate_matrix, bryant_to_rotation, rotation_to_bryant, BRYANT_SINGULAR_COS};

/// World → tool transform ATE(q) = AT0 · 0Tn(q) · nTE.
pub fn dgm(robot: &Robot, data: &mut Data, q: &[f64]) -> Matrix4<f64> {
    update_transforms(robot, data, q);
    let mut r = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    let mut p: Vector3<f64> = robot.base().fixed_view::<3, 1>(0, 3).into_owned();
    for j in 0..data.dof() {
        p += r * data.pos[j];
        r *= data.rot[j];
    }
    transform(&r, &p) * robot.tool()
}

/// World positions of frame 0 (the base), frames 1..n and the tool point: the
/// points an arm is drawn through. `out` holds n + 2 points.
pub fn frame_origins(robot: &Robot, data: &mut Data, q: &[f64], out: &mut [[f64; 3]]) {
    let n = data.dof();
    assert_eq!(out.len(), n + 2, "frame_origins needs n + 2 points");
    update_transforms(robot, data, q);
    let mut r = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    let mut p: Vector3<f64> = robot.base().fixed_view::<3, 1>(0, 3).into_owned();
    out[0] = [p.x, p.y, p.z];
    for j in 0..n {
        p += r * data.pos[j];
        r *= data.rot[j];
        out[j + 1] = [p.x, p.y, p.z];
    }
    let p_e = p + r * robot.tool().fixed_view::<3, 1>(0, 3);
    out[n + 1] = [p_e.x, p_e.y, p_e.z];
}

/// [`frame_origins`] over a motion: q of N rows of n (row-major) → N blocks of
/// n + 2 points in `out`.
pub fn frame_origins_rows(robot: &Robot, data: &mut Data, q: &[f64], out: &mut [[f64; 3]]) {
    let n = data.dof();
    assert_eq!(out.len(), q.len() / n.max(1) * (n + 2), "frame_origins_rows needs N x (n + 2) points");
    for (k, block) in out.chunks_exact_mut(n + 2).enumerate() {
        frame_origins(robot, data, &q[k * n..(k + 1) * n], block);
    }
}

/// Tool position and Bryant angles, X = (p, θ1, θ2, θ3).
pub fn pose(robot: &Robot, data: &mut Data, q: &[f64]) -> [f64; 6] {
    let t = dgm(robot, data, q);
    let r = t.fixed_view::<3, 3>(0, 0).into_owned();
    let th = rotation_to_bryant(&r);
    [t[(0, 3)], t[(1, 3)], t[(2, 3)], th[0], th[1], th[2]]
}

/// Geometric Jacobian (6 × n, world frame, at the tool point), column-major into
/// `jac` (jac[6k..6k+6] is column k: linear velocity rows first).
pub fn jacobian(robot: &Robot, data: &mut Data, q: &[f64], jac: &mut [f64]) {
    pose_jacobian(robot, data, q, jac);
}

/// The Jacobian as [`jacobian`] and, from the same pass over the chain, the tool
/// rotation and position in the world frame (what the IGM needs each iteration).
pub fn pose_jacobian(robot: &Robot, data: &mut Data, q: &[f64], jac: &mut [f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let n = data.dof();
    assert_eq!(jac.len(), 6 * n, "Jacobian buffer must be 6 x n");
    update_transforms(robot, data, q);
    let mut r = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    let mut p: Vector3<f64> = robot.base().fixed_view::<3, 1>(0, 3).into_owned();
    // First pass: axes z_k and origins P_k in the world frame, parked in the
    // Jacobian buffer; second pass: the columns once P_E is known.
    for j in 0..n {
        p += r * data.pos[j];
        r *= data.rot[j];
        let z = r.column(2);
        jac[6 * j..6 * j + 3].copy_from_slice(p.as_slice());
        jac[6 * j + 3..6 * j + 6].copy_from_slice(&[z[0], z[1], z[2]]);
    }
    let p_e = p + r * robot.tool().fixed_view::<3, 1>(0, 3);
    let r_e = r * robot.tool().fixed_view::<3, 3>(0, 0);
    for (j, g) in robot.geometry().iter().enumerate() {
        let pk = Vector3::from_column_slice(&jac[6 * j..6 * j + 3]);
        let zk = Vector3::from_column_slice(&jac[6 * j + 3..6 * j + 6]);
        if g.revolute {
            let v = zk.cross(&(p_e - pk));
            jac[6 * j..6 * j + 3].copy_from_slice(v.as_slice());
        } else {
            jac[6 * j..6 * j + 3].copy_from_slice(zk.as_slice());
            jac[6 * j + 3..6 * j + 6].fill(0.0);
        }
    }
    (r_e, p_e)
}

/// J̇(q, q̇) q̇: the tool point's linear acceleration and the angular acceleration
/// when q̈ = 0, world frame (exact, by the velocity recursion).
pub fn jdot_qd(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64]) -> [f64; 6] {
    let n = data.dof();
    update_transforms(robot, data, q);
    update_mdh(robot, data, q);
    forward_kinematics_acc(robot, data, qd, &zeros(n), false);
    let mut r = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    for j in 0..n {
        r *= data.rot[j];
    }
    let (w, wd, vd) = data.last_link_motion();
    let p_ne: Vector3<f64> = robot.tool().fixed_view::<3, 1>(0, 3).into_owned();
    let a_e = vd + wd.cross(&p_ne) + w.cross(&w.cross(&p_ne));
    let a = r * a_e;
    let al = r * wd;
    [a.x, a.y, a.z, al.x, al.y, al.z]
}

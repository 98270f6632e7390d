//! Geometry: direct geometric model (world → tool), Bryant angles, the geometric
//! Jacobian at the tool point and J̇q̇ (docs/model.md §3–§4).

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::dynamics::{forward_kinematics_acc, update_mdh, update_transforms, with_zeros, Data};
use crate::robot::{transform, Robot};

/// Bryant angles below this |cos θ2| are treated as the representation
/// singularity θ2 = ±π/2, where θ1 is set to 0 (docs/model.md §3).
pub const BRYANT_SINGULAR_COS: f64 = 1e-12;

/// R = Rot(x, θ1) Rot(y, θ2) Rot(z, θ3).
pub fn bryant_to_rotation(theta: &[f64; 3]) -> Matrix3<f64> {
    let (s1, c1) = theta[0].sin_cos();
    let (s2, c2) = theta[1].sin_cos();
    let (s3, c3) = theta[2].sin_cos();
    Matrix3::new(
        c2 * c3,
        -c2 * s3,
        s2,
        s1 * s2 * c3 + c1 * s3,
        -s1 * s2 * s3 + c1 * c3,
        -s1 * c2,
        -c1 * s2 * c3 + s1 * s3,
        c1 * s2 * s3 + s1 * c3,
        c1 * c2,
    )
}

/// Bryant angles of a rotation matrix, θ2 in [-π/2, π/2]; θ1 = 0 at θ2 = ±π/2.
pub fn rotation_to_bryant(r: &Matrix3<f64>) -> [f64; 3] {
    let (sy, sz) = (r[(1, 0)], r[(2, 0)]);
    let (ny, nz) = (r[(1, 1)], r[(2, 1)]);
    let (ax, ay, az) = (r[(0, 2)], r[(1, 2)], r[(2, 2)]);
    let t1 = if ay.hypot(az) < BRYANT_SINGULAR_COS { 0.0 } else { (-ay).atan2(az) };
    let (s1, c1) = t1.sin_cos();
    let t2 = ax.atan2(-ay * s1 + az * c1);
    let t3 = (c1 * sy + s1 * sz).atan2(c1 * ny + s1 * nz);
    [t1, t2, t3]
}

/// ω = B(θ) θ̇ for Bryant rates.
pub fn bryant_rate_matrix(theta: &[f64; 3]) -> Matrix3<f64> {
    let (s1, c1) = theta[0].sin_cos();
    let (s2, c2) = theta[1].sin_cos();
    Matrix3::new(1.0, 0.0, s2, 0.0, c1, -s1 * c2, 0.0, s1, c1 * c2)
}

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
    with_zeros(n, |zero| forward_kinematics_acc(robot, data, qd, zero, false));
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

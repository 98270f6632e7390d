//! The exact regressor τ = W(q, q̇, q̈) χ in the 17 standard parameters per joint (docs/model.md §9).

use nalgebra::Vector3;

use super::{forward_kinematics_acc, sign, update_mdh, Data, Side};
use crate::robot::{Robot, PARAMS_PER_JOINT};

/// Number of columns of the regressor: 17 standard parameters per joint.
pub fn regressor_columns(robot: &Robot) -> usize {
    PARAMS_PER_JOINT * robot.dof()
}

/// [`regressor`] over a motion: q, q̇, q̈ of N rows of n (row-major) → N
/// regressors n × 17n one after the other in `w`.
pub fn regressor_rows(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64], side: Side, w: &mut [f64]) {
    let n = data.n;
    let rows = q.len() / n.max(1);
    assert!(qd.len() == q.len() && qdd.len() == q.len(), "regressor_rows needs N x n rows");
    assert_eq!(w.len(), rows * n * PARAMS_PER_JOINT * n, "regressor_rows buffer must be N x n x 17n");
    for (k, block) in w.chunks_exact_mut(n * PARAMS_PER_JOINT * n).enumerate() {
        let s = k * n..(k + 1) * n;
        regressor(robot, data, &q[s.clone()], &qd[s.clone()], &qdd[s], side, block);
    }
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

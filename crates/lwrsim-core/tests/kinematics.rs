//! Geometry against the plain product of the MDH matrices of docs/model.md §2 and finite
//! differences of the DGM.

mod common;

use common::{frames, lwr4, max_abs, random_robot, random_state, Rng};
use lwrsim_core::kinematics::{self, bryant_rate_matrix, bryant_to_rotation, rotation_to_bryant};
use lwrsim_core::{Data, Robot};
use nalgebra::{Matrix3, Matrix4, Vector3};

fn robots() -> Vec<Robot> {
    let mut rng = Rng::new(3);
    vec![
        lwr4(),
        random_robot(&mut rng, 7, None),
        random_robot(&mut rng, 5, Some(1)),
        random_robot(&mut rng, 2, Some(1)),
    ]
}

/// Rotation vector of a small rotation R (log map) from its skew part,
/// θ/sin θ · vee((R - Rᵀ)/2): accurate for the tiny angles of finite differences,
/// where acos of the trace (nalgebra's axis-angle) loses half the digits.
fn log(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
    let s = v.norm();
    assert!(s < 0.1, "log used on small rotations only");
    if s == 0.0 {
        v
    } else {
        v * (s.asin() / s)
    }
}

#[test]
fn lwr4_at_zero_is_upright() {
    // docs/model.md §2: at q = 0 the arm points straight up, wrist centre at z = 0.40 + 0.39.
    let robot = lwr4();
    let mut data = Data::new(&robot);
    let t = kinematics::dgm(&robot, &mut data, &[0.0; 7]);
    let mut expect = Matrix4::identity();
    expect[(2, 3)] = 0.79;
    assert!((t - expect).abs().max() <= 1e-15, "{t}");
}

#[test]
fn dgm_is_the_product_of_the_mdh_matrices() {
    // The crate composes rotations and origins; the reference multiplies 4x4 MDH
    // matrices (docs/model.md §2). Same arithmetic up to ordering: 1e-13 m.
    let mut rng = Rng::new(21);
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        for _ in 0..100 {
            let (q, _, _) = random_state(&mut rng, n);
            let expect = frames(&robot, &q)[n - 1] * robot.tool();
            let got = kinematics::dgm(&robot, &mut data, &q);
            assert!((got - expect).abs().max() <= 1e-13, "{}", robot.name);
            let x = kinematics::pose(&robot, &mut data, &q);
            let r = bryant_to_rotation(&[x[3], x[4], x[5]]);
            assert!((r - got.fixed_view::<3, 3>(0, 0)).abs().max() <= 1e-13);
            assert!((0..3).all(|i| x[i] == got[(i, 3)]));
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_of_the_dgm() {
    // Central differences, step 1e-6: truncation ~1e-12 · |d³p|, rounding ~1e-16/1e-6,
    // so 1e-8 absolute (m/rad and rad/rad; the arms are about 1 m long).
    let mut rng = Rng::new(22);
    let h = 1e-6;
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        let mut jac = vec![0.0; 6 * n];
        for _ in 0..50 {
            let (q, _, _) = random_state(&mut rng, n);
            kinematics::jacobian(&robot, &mut data, &q, &mut jac);
            for k in 0..n {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[k] += h;
                qm[k] -= h;
                let tp = kinematics::dgm(&robot, &mut data, &qp);
                let tm = kinematics::dgm(&robot, &mut data, &qm);
                let v = (tp.fixed_view::<3, 1>(0, 3) - tm.fixed_view::<3, 1>(0, 3)) / (2.0 * h);
                let rp = tp.fixed_view::<3, 3>(0, 0).into_owned();
                let rm = tm.fixed_view::<3, 3>(0, 0).into_owned();
                let w = log(&(rp * rm.transpose())) / (2.0 * h);
                let col = &jac[6 * k..6 * k + 6];
                let err = max_abs((0..3).map(|i| col[i] - v[i]).chain((0..3).map(|i| col[3 + i] - w[i])));
                assert!(err <= 1e-8, "{}: column {k} off by {err}", robot.name);
            }
        }
    }
}

#[test]
fn jdot_qd_matches_finite_differences_of_j_qd() {
    // d/dt (J(q) q̇) along q(t) = q + q̇ t, central step 1e-6: 1e-7 absolute
    // (the accelerations are of order 10).
    let mut rng = Rng::new(23);
    let dt = 1e-6;
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        let mut jac = vec![0.0; 6 * n];
        for _ in 0..50 {
            let (q, qd, _) = random_state(&mut rng, n);
            let mut jqd = |s: f64| -> [f64; 6] {
                let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
                kinematics::jacobian(&robot, &mut data, &qs, &mut jac);
                let mut out = [0.0; 6];
                for k in 0..n {
                    for r in 0..6 {
                        out[r] += jac[6 * k + r] * qd[k];
                    }
                }
                out
            };
            let (p, m) = (jqd(dt), jqd(-dt));
            let got = kinematics::jdot_qd(&robot, &mut data, &q, &qd);
            let err = max_abs((0..6).map(|r| got[r] - (p[r] - m[r]) / (2.0 * dt)));
            assert!(err <= 1e-7, "{}: J̇q̇ off by {err}", robot.name);
        }
    }
}

#[test]
fn bryant_angles_round_trip() {
    let mut rng = Rng::new(24);
    for _ in 0..1000 {
        let r = rng.rotation();
        let th = rotation_to_bryant(&r);
        assert!(th[1].abs() <= std::f64::consts::FRAC_PI_2);
        assert!((bryant_to_rotation(&th) - r).abs().max() <= 1e-14);
        // Inside the chart (θ2 away from ±π/2) the angles themselves come back.
        let t = [rng.uniform(-3.1, 3.1), rng.uniform(-1.5, 1.5), rng.uniform(-3.1, 3.1)];
        let back = rotation_to_bryant(&bryant_to_rotation(&t));
        assert!((0..3).all(|i| (back[i] - t[i]).abs() <= 1e-12), "{t:?} -> {back:?}");
    }
}

#[test]
fn bryant_singularity_sets_theta1_to_zero() {
    // θ2 = ±π/2: only θ1 ± θ3 is defined; docs/model.md §3 sets θ1 = 0 and the rotation
    // must still be reproduced.
    let mut rng = Rng::new(25);
    for s in [1.0, -1.0] {
        for _ in 0..100 {
            let t = [rng.uniform(-3.1, 3.1), s * std::f64::consts::FRAC_PI_2, rng.uniform(-3.1, 3.1)];
            let r = bryant_to_rotation(&t);
            let back = rotation_to_bryant(&r);
            assert_eq!(back[0], 0.0);
            assert!((back[1] - t[1]).abs() <= 1e-7);
            assert!((bryant_to_rotation(&back) - r).abs().max() <= 1e-14, "{t:?} -> {back:?}");
        }
    }
}

#[test]
fn bryant_rate_matrix_gives_the_angular_velocity() {
    // ω = vee(Ṙ Rᵀ) with Ṙ by central differences along θ + θ̇ t (step 1e-6): 1e-8.
    let mut rng = Rng::new(26);
    let dt = 1e-6;
    for _ in 0..200 {
        let t = [rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0)];
        let td = Vector3::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
        let at = |s: f64| bryant_to_rotation(&[t[0] + s * td.x, t[1] + s * td.y, t[2] + s * td.z]);
        let w = log(&(at(dt) * at(-dt).transpose())) / (2.0 * dt);
        let got = bryant_rate_matrix(&t) * td;
        assert!((got - w).abs().max() <= 1e-8, "{got} vs {w}");
    }
}

/// The row form over a motion is frame_origins row after row, to the bit.
#[test]
fn frame_origins_rows_are_frame_origins_row_by_row() {
    let mut rng = Rng::new(13);
    for robot in robots() {
        let n = robot.dof();
        let rows = 4;
        let q: Vec<f64> = (0..rows).flat_map(|_| random_state(&mut rng, n).0).collect();
        let mut data = Data::new(&robot);
        let mut points = vec![[0.0; 3]; rows * (n + 2)];
        kinematics::frame_origins_rows(&robot, &mut data, &q, &mut points);
        for k in 0..rows {
            let mut one = vec![[0.0; 3]; n + 2];
            kinematics::frame_origins(&robot, &mut data, &q[k * n..(k + 1) * n], &mut one);
            assert_eq!(&points[k * (n + 2)..(k + 1) * (n + 2)], &one[..]);
        }
    }
}

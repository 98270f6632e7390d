//! The dynamic model against references that share none of its recursions:
//! kinetic and potential energy written from the link frames (the MDH matrices of docs/model.md §2),
//! Lagrange's equation by finite differences of A(q), closed forms of friction and
//! offsets, and J^T w for the end-effector wrench.

mod common;

use common::{frames, lwr4, max_abs, random_robot, random_state, Rng};
use lwrsim_core::dynamics::{self, regressor_columns, sign};
use lwrsim_core::robot::{param::*, PARAMS_PER_JOINT};
use lwrsim_core::{kinematics, Data, JointType, Robot, Side, Wrench};
use nalgebra::{DMatrix, Vector3};

/// The robots every test runs on: the LWR and random chains (with a prismatic
/// joint, non-trivial MDH constants and base/tool, and a non-LWR joint count).
fn robots() -> Vec<Robot> {
    let mut rng = Rng::new(7);
    vec![
        lwr4(),
        random_robot(&mut rng, 7, None),
        random_robot(&mut rng, 5, Some(2)),
        random_robot(&mut rng, 3, Some(0)),
        random_robot(&mut rng, 9, Some(8)),
    ]
}

/// The same robot without friction and offsets (rigid body + drive inertia).
fn rigid(robot: &Robot) -> Robot {
    let mut chi = robot.parameters();
    for j in 0..robot.dof() {
        for k in [FVM, FCM, OFFM, FVL, FCL, OFFL] {
            chi[j * PARAMS_PER_JOINT + k] = 0.0;
        }
    }
    robot.with_parameters(&chi).unwrap()
}

/// Per-link world position of O_j, rotation, and joint axes/origins, from the
/// plain MDH product.
struct Chain {
    p: Vec<Vector3<f64>>,
    r: Vec<nalgebra::Matrix3<f64>>,
    z: Vec<Vector3<f64>>,
}

fn chain(robot: &Robot, q: &[f64]) -> Chain {
    let t = frames(robot, q);
    Chain {
        p: t.iter().map(|t| t.fixed_view::<3, 1>(0, 3).into_owned()).collect(),
        r: t.iter().map(|t| t.fixed_view::<3, 3>(0, 0).into_owned()).collect(),
        z: t.iter().map(|t| t.fixed_view::<3, 1>(0, 2).into_owned()).collect(),
    }
}

/// Velocity that joint k gives to a world point x carried by a link after it.
fn point_velocity(robot: &Robot, c: &Chain, k: usize, x: &Vector3<f64>) -> Vector3<f64> {
    match robot.joints()[k].mdh.joint_type {
        JointType::Revolute => c.z[k].cross(&(x - c.p[k])),
        JointType::Prismatic => c.z[k],
    }
}

/// Kinetic energy of links and drives, from link velocities in the world frame.
fn kinetic_energy(robot: &Robot, q: &[f64], qd: &[f64]) -> f64 {
    let c = chain(robot, q);
    let mut e = 0.0;
    let (mut w, mut v_prev_terms) = (Vector3::zeros(), Vec::new());
    for (j, joint) in robot.joints().iter().enumerate() {
        let revolute = joint.mdh.joint_type == JointType::Revolute;
        if revolute {
            w += c.z[j] * qd[j];
        }
        v_prev_terms.push(j);
        let v: Vector3<f64> = v_prev_terms.iter().map(|&k| point_velocity(robot, &c, k, &c.p[j]) * qd[k]).sum();
        let p = &joint.params;
        let ms_w = c.r[j] * p.ms;
        let j_w = c.r[j] * p.inertia * c.r[j].transpose();
        e += 0.5 * p.mass * v.norm_squared() + v.dot(&w.cross(&ms_w)) + 0.5 * w.dot(&(j_w * w));
        e += 0.5 * p.ia * qd[j] * qd[j];
    }
    e
}

fn inertia(robot: &Robot, data: &mut Data, q: &[f64]) -> DMatrix<f64> {
    dynamics::inertia(robot, data, q).clone()
}

#[test]
fn inertia_matrix_is_twice_the_kinetic_energy_form() {
    // A_ii = 2 K(e_i), A_ij = K(e_i + e_j) - K(e_i) - K(e_j): each entry from
    // energies summed over links. Both sides are exact sums of O(1) terms; 1e-12
    // relative to the largest entry leaves room for rounding only.
    let mut rng = Rng::new(11);
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        for _ in 0..20 {
            let (q, _, _) = random_state(&mut rng, n);
            let a = inertia(&robot, &mut data, &q);
            let k = |i: usize, j: usize| {
                let mut qd = vec![0.0; n];
                qd[i] += 1.0;
                qd[j] += 1.0;
                kinetic_energy(&robot, &q, &qd)
            };
            let scale = max_abs(a.iter().copied());
            for i in 0..n {
                for j in 0..n {
                    let expect = if i == j { 0.5 * k(i, i) } else { k(i, j) - 0.25 * k(i, i) - 0.25 * k(j, j) };
                    assert!(
                        (a[(i, j)] - expect).abs() <= 1e-12 * scale,
                        "{}: A[{i},{j}] {} vs {}",
                        robot.name,
                        a[(i, j)],
                        expect
                    );
                }
            }
        }
    }
}

#[test]
fn inertia_matrix_is_symmetric_positive_definite_and_matches_idm_columns() {
    // Column j of A from the IDM at zero velocity with q̈ = e_j (Newton–Euler, a
    // different algorithm from the composite rigid bodies).
    let mut rng = Rng::new(12);
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        for _ in 0..20 {
            let (q, _, _) = random_state(&mut rng, n);
            let a = inertia(&robot, &mut data, &q);
            assert_eq!(a, a.transpose(), "A is symmetric by construction");
            let eig = a.clone().symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{}: A not positive definite: {eig}", robot.name);
            let zero = vec![0.0; n];
            let g = dynamics::idm(&robot, &mut data, &q, &zero, &zero, Side::Motor, None).to_vec();
            let scale = max_abs(a.iter().copied());
            for j in 0..n {
                let mut e = zero.clone();
                e[j] = 1.0;
                let t = dynamics::idm(&robot, &mut data, &q, &zero, &e, Side::Motor, None);
                for i in 0..n {
                    assert!((t[i] - g[i] - a[(i, j)]).abs() <= 1e-12 * scale.max(max_abs(g.iter().copied())));
                }
            }
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    // G_k = -Σ_{j ≥ k} m_j gᵀ ∂c_j/∂q_k with c_j the centre of mass in the world
    // frame: exact, so 1e-12 relative.
    let mut rng = Rng::new(13);
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        for _ in 0..50 {
            let (q, _, _) = random_state(&mut rng, n);
            let c = chain(&robot, &q);
            let g = robot.gravity();
            let com: Vec<Vector3<f64>> = robot
                .joints()
                .iter()
                .enumerate()
                .map(|(j, jt)| c.p[j] + c.r[j] * jt.params.ms / jt.params.mass)
                .collect();
            let expect: Vec<f64> = (0..n)
                .map(|k| {
                    -(k..n)
                        .map(|j| robot.joints()[j].params.mass * g.dot(&point_velocity(&robot, &c, k, &com[j])))
                        .sum::<f64>()
                })
                .collect();
            let got = dynamics::gravity(&robot, &mut data, &q);
            let scale = max_abs(expect.iter().copied());
            for k in 0..n {
                assert!(
                    (got[k] - expect[k]).abs() <= 1e-12 * scale,
                    "{}: G[{k}] {} vs {}",
                    robot.name,
                    got[k],
                    expect[k]
                );
            }
        }
    }
}

#[test]
fn coriolis_terms_follow_lagrange_and_are_passive() {
    // Lagrange: H - G = Ȧ q̇ - ½ ∂(q̇ᵀ A q̇)/∂q (no friction), with Ȧ and the
    // gradient from central differences of A (step 1e-5: truncation ~1e-10 · |A'''|,
    // rounding ~1e-16 |A| / 1e-5), so 1e-7 relative. And q̇ᵀ(Ȧ - 2C)q̇ = 0, i.e.
    // q̇ᵀ Ȧ q̇ = 2 q̇ᵀ (H - G).
    let mut rng = Rng::new(14);
    let eps = 1e-5;
    for robot in robots().iter().map(rigid) {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        for _ in 0..20 {
            let (q, qd, _) = random_state(&mut rng, n);
            let shifted = |s: f64, dir: &[f64]| -> Vec<f64> { q.iter().zip(dir).map(|(a, b)| a + s * b).collect() };
            let a_dot = (inertia(&robot, &mut data, &shifted(eps, &qd))
                - inertia(&robot, &mut data, &shifted(-eps, &qd)))
                / (2.0 * eps);
            let qdv = nalgebra::DVector::from_column_slice(&qd);
            let mut grad = vec![0.0; n];
            for (k, gk) in grad.iter_mut().enumerate() {
                let mut e = vec![0.0; n];
                e[k] = 1.0;
                let ap = inertia(&robot, &mut data, &shifted(eps, &e));
                let am = inertia(&robot, &mut data, &shifted(-eps, &e));
                *gk = 0.5 * (qdv.dot(&(&ap * &qdv)) - qdv.dot(&(&am * &qdv))) / (2.0 * eps);
            }
            let g = dynamics::gravity(&robot, &mut data, &q).to_vec();
            let h = dynamics::h(&robot, &mut data, &q, &qd, Side::Motor, None).to_vec();
            let c_qd: Vec<f64> = (0..n).map(|i| h[i] - g[i]).collect();
            let expect: Vec<f64> = (&a_dot * &qdv).iter().zip(&grad).map(|(a, b)| a - b).collect();
            let scale = max_abs(expect.iter().copied()).max(1e-3);
            for i in 0..n {
                assert!(
                    (c_qd[i] - expect[i]).abs() <= 1e-7 * scale,
                    "{}: (C qd)[{i}] {} vs {}",
                    robot.name,
                    c_qd[i],
                    expect[i]
                );
            }
            let lhs = qdv.dot(&(&a_dot * &qdv));
            let rhs = 2.0 * qd.iter().zip(&c_qd).map(|(a, b)| a * b).sum::<f64>();
            assert!((lhs - rhs).abs() <= 1e-7 * lhs.abs().max(1e-3), "{}: passivity {lhs} vs {rhs}", robot.name);
        }
    }
}

#[test]
fn friction_and_offsets_follow_their_closed_forms() {
    // Motor minus link = Ia q̈ + Fvm q̇ + Fcm sign q̇ + offm - offl; link minus rigid
    // = Fvl q̇ + Fcl sign q̇ + offl. Each is a handful of products: 1e-12 relative.
    let mut rng = Rng::new(15);
    for robot in robots() {
        let n = robot.dof();
        let stiff = rigid(&robot);
        let mut data = Data::new(&robot);
        for s in 0..50 {
            let (q, mut qd, qdd) = random_state(&mut rng, n);
            if s % 5 == 0 {
                qd[s % n] = 0.0; // a joint at rest: no Coulomb term (sign 0 = 0)
            }
            let m = dynamics::idm(&robot, &mut data, &q, &qd, &qdd, Side::Motor, None).to_vec();
            let l = dynamics::idm(&robot, &mut data, &q, &qd, &qdd, Side::Link, None).to_vec();
            let r = dynamics::idm(&stiff, &mut data, &q, &qd, &qdd, Side::Link, None).to_vec();
            let scale = max_abs(m.iter().chain(&l).copied());
            for (j, jt) in robot.joints().iter().enumerate() {
                let p = &jt.params;
                let sg = sign(qd[j]);
                let dm = p.ia * qdd[j] + p.fvm * qd[j] + p.fcm * sg + p.offm - p.offl;
                let dl = p.fvl * qd[j] + p.fcl * sg + p.offl;
                assert!((m[j] - l[j] - dm).abs() <= 1e-12 * scale, "{}: motor - link, joint {j}", robot.name);
                assert!((l[j] - r[j] - dl).abs() <= 1e-12 * scale, "{}: link - rigid, joint {j}", robot.name);
            }
        }
    }
}

#[test]
fn end_effector_wrench_adds_jacobian_transpose_times_wrench() {
    // The tool exerting w on the environment needs τ(w) - τ(0) = Jᵀ w (J at the
    // tool point, world frame; checked on its own against the DGM). 1e-12 relative.
    let mut rng = Rng::new(16);
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        let mut jac = vec![0.0; 6 * n];
        for _ in 0..50 {
            let (q, qd, qdd) = random_state(&mut rng, n);
            let w = Wrench {
                force: Vector3::new(rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0)),
                moment: Vector3::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)),
            };
            let t0 = dynamics::idm(&robot, &mut data, &q, &qd, &qdd, Side::Motor, None).to_vec();
            let tw = dynamics::idm(&robot, &mut data, &q, &qd, &qdd, Side::Motor, Some(&w)).to_vec();
            kinematics::jacobian(&robot, &mut data, &q, &mut jac);
            let wv = [w.force.x, w.force.y, w.force.z, w.moment.x, w.moment.y, w.moment.z];
            let scale = max_abs(tw.iter().chain(&t0).copied());
            for k in 0..n {
                let jtw: f64 = (0..6).map(|r| jac[6 * k + r] * wv[r]).sum();
                assert!((tw[k] - t0[k] - jtw).abs() <= 1e-12 * scale, "{}: joint {k}", robot.name);
            }
            // H takes the same wrench.
            let h0 = dynamics::h(&robot, &mut data, &q, &qd, Side::Motor, None).to_vec();
            let hw = dynamics::h(&robot, &mut data, &q, &qd, Side::Motor, Some(&w)).to_vec();
            for k in 0..n {
                let jtw: f64 = (0..6).map(|r| jac[6 * k + r] * wv[r]).sum();
                assert!((hw[k] - h0[k] - jtw).abs() <= 1e-12 * scale);
            }
        }
    }
}

#[test]
fn forward_dynamics_inverts_the_idm() {
    // forward(q, q̇, idm(q, q̇, q̈)) = q̈, with and without a wrench. A's condition
    // number is below ~1e4 here, so 1e-9 relative to |q̈|.
    let mut rng = Rng::new(17);
    for robot in robots() {
        let n = robot.dof();
        let mut data = Data::new(&robot);
        for i in 0..50 {
            let (q, qd, qdd) = random_state(&mut rng, n);
            let w = Wrench { force: Vector3::new(10.0, -20.0, 5.0), moment: Vector3::new(1.0, 0.5, -2.0) };
            let w = if i % 2 == 0 { Some(&w) } else { None };
            let tau = dynamics::idm(&robot, &mut data, &q, &qd, &qdd, Side::Motor, w).to_vec();
            let back = dynamics::forward(&robot, &mut data, &q, &qd, &tau, w).expect("A positive definite");
            let scale = max_abs(qdd.iter().copied());
            for j in 0..n {
                assert!((back[j] - qdd[j]).abs() <= 1e-9 * scale, "{}: q̈[{j}] {} vs {}", robot.name, back[j], qdd[j]);
            }
        }
    }
}

#[test]
fn forward_dynamics_refuses_a_non_physical_inertia() {
    let bad = common::non_physical(&lwr4());
    let mut data = Data::new(&bad);
    let z = vec![0.0; bad.dof()];
    assert!(dynamics::forward(&bad, &mut data, &z, &z, &z, None).is_err());
}

#[test]
fn regressor_times_parameters_is_the_idm() {
    // W χ = IDM for arbitrary χ (consistency not needed: both are linear in χ), and
    // column k = IDM of the robot whose parameters are e_k. 1e-12 relative.
    let mut rng = Rng::new(18);
    for robot in robots() {
        let n = robot.dof();
        let cols = regressor_columns(&robot);
        let mut data = Data::new(&robot);
        let mut w = vec![0.0; n * cols];
        for s in 0..20 {
            let chi = rng.vec(cols, -2.0, 2.0);
            let other = robot.with_parameters(&chi).unwrap();
            let (q, mut qd, qdd) = random_state(&mut rng, n);
            if s % 4 == 0 {
                qd[0] = 0.0;
            }
            for side in [Side::Motor, Side::Link] {
                dynamics::regressor(&robot, &mut data, &q, &qd, &qdd, side, &mut w);
                let tau = dynamics::idm(&other, &mut data, &q, &qd, &qdd, side, None).to_vec();
                let scale = max_abs(tau.iter().copied());
                for i in 0..n {
                    let wchi: f64 = (0..cols).map(|k| w[i * cols + k] * chi[k]).sum();
                    assert!((wchi - tau[i]).abs() <= 1e-12 * scale * cols as f64, "{}: {side:?} row {i}", robot.name);
                }
                if s < 2 {
                    for k in 0..cols {
                        let mut e = vec![0.0; cols];
                        e[k] = 1.0;
                        let unit = robot.with_parameters(&e).unwrap();
                        let t = dynamics::idm(&unit, &mut data, &q, &qd, &qdd, side, None);
                        for i in 0..n {
                            assert!(
                                (w[i * cols + k] - t[i]).abs() <= 1e-12 * (1.0 + t[i].abs()),
                                "{}: column {k}",
                                robot.name
                            );
                        }
                        if side == Side::Link && [IA, FVM, FCM, OFFM].contains(&(k % PARAMS_PER_JOINT)) {
                            assert!((0..n).all(|i| w[i * cols + k] == 0.0), "link side column {k} not zero");
                        }
                    }
                }
            }
        }
    }
}

/// The row forms over a motion are the single-state functions row after row, to the bit.
#[test]
fn idm_and_regressor_rows_are_the_single_state_functions_row_by_row() {
    let mut rng = Rng::new(11);
    for robot in robots() {
        let n = robot.dof();
        let cols = regressor_columns(&robot);
        let rows = 5;
        let (mut q, mut qd, mut qdd) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..rows {
            let (a, b, c) = random_state(&mut rng, n);
            q.extend(a);
            qd.extend(b);
            qdd.extend(c);
        }
        for side in [Side::Motor, Side::Link] {
            let mut data = Data::new(&robot);
            let mut tau = vec![0.0; rows * n];
            dynamics::idm_rows(&robot, &mut data, &q, &qd, &qdd, side, &mut tau);
            let mut w = vec![0.0; rows * n * cols];
            dynamics::regressor_rows(&robot, &mut data, &q, &qd, &qdd, side, &mut w);
            for k in 0..rows {
                let s = k * n..(k + 1) * n;
                let one = dynamics::idm(&robot, &mut data, &q[s.clone()], &qd[s.clone()], &qdd[s.clone()], side, None);
                assert_eq!(&tau[s.clone()], one);
                let mut wk = vec![0.0; n * cols];
                dynamics::regressor(&robot, &mut data, &q[s.clone()], &qd[s.clone()], &qdd[s], side, &mut wk);
                assert_eq!(&w[k * n * cols..(k + 1) * n * cols], &wk[..]);
            }
        }
    }
}

//! Building robots: what `Robot::new` and `with_parameters` refuse, and that
//! gravity and joint counts beyond the stack buffers are handled.

mod common;

use common::{lwr4, max_abs, random_robot, random_state, Rng};
use lwrsim_core::robot::PARAMS_PER_JOINT;
use lwrsim_core::{dynamics, kinematics, Data, Robot, Side};
use nalgebra::{Matrix4, Vector3};

fn rebuild(robot: &Robot, base: Matrix4<f64>, tool: Matrix4<f64>) -> lwrsim_core::Result<Robot> {
    Robot::new("x", robot.joints().to_vec(), robot.gravity(), base, tool)
}

#[test]
fn non_rigid_base_or_tool_is_refused() {
    let robot = lwr4();
    let mut scaled = Matrix4::identity();
    scaled[(0, 0)] = 1.1;
    let err = rebuild(&robot, scaled, Matrix4::identity()).unwrap_err();
    assert!(err.to_string().contains("base") && err.to_string().contains("rigid"), "{err}");
    let mut mirror = Matrix4::identity();
    mirror[(2, 2)] = -1.0;
    assert!(rebuild(&robot, Matrix4::identity(), mirror).unwrap_err().to_string().contains("tool"));
    let mut nan = Matrix4::identity();
    nan[(1, 3)] = f64::NAN;
    assert!(rebuild(&robot, nan, Matrix4::identity()).unwrap_err().to_string().contains("non-finite"));
    assert!(Robot::new("x", vec![], Vector3::zeros(), Matrix4::identity(), Matrix4::identity()).is_err());
}

#[test]
fn non_finite_joint_data_is_refused() {
    let robot = lwr4();
    let mut joints = robot.joints().to_vec();
    joints[2].params.mass = f64::NAN;
    let err = Robot::new("x", joints, robot.gravity(), Matrix4::identity(), Matrix4::identity()).unwrap_err();
    assert!(
        err.to_string().contains("joint 3") && err.to_string().contains("A3") && err.to_string().contains('M'),
        "{err}"
    );
    let mut joints = robot.joints().to_vec();
    joints[4].mdh.alpha = f64::INFINITY;
    let err = Robot::new("x", joints, robot.gravity(), Matrix4::identity(), Matrix4::identity()).unwrap_err();
    assert!(err.to_string().contains("joint 5") && err.to_string().contains("alpha"), "{err}");
}

#[test]
fn with_parameters_checks_length_and_finiteness() {
    let robot = lwr4();
    let chi = robot.parameters();
    assert_eq!(chi.len(), 7 * PARAMS_PER_JOINT);
    assert!(robot.with_parameters(&chi[1..]).unwrap_err().to_string().contains("119"));
    let mut bad = chi.clone();
    bad[2 * PARAMS_PER_JOINT + 9] = f64::INFINITY;
    let err = robot.with_parameters(&bad).unwrap_err();
    assert!(err.to_string().contains("ZZ") && err.to_string().contains("joint 3"), "{err}");
    assert_eq!(robot.with_parameters(&chi).unwrap().parameters(), chi);
}

#[test]
fn with_gravity_turns_gravity_torques() {
    // G is linear in g: G(q; a g1 + b g2) = a G(q; g1) + b G(q; g2), and G(q; 0) = 0.
    // With a tilted base: the world-frame g must be mapped to frame 0. 1e-12 relative.
    let mut rng = Rng::new(31);
    let robot = random_robot(&mut rng, 6, Some(1));
    let (g1, g2) = (Vector3::new(0.0, 0.0, -9.81), Vector3::new(3.0, -1.0, 0.5));
    let (r1, r2, r3) = (robot.with_gravity(g1), robot.with_gravity(g2), robot.with_gravity(g1 * 2.0 - g2));
    let zero = robot.with_gravity(Vector3::zeros());
    assert_eq!(r1.gravity(), g1);
    let mut data = Data::new(&robot);
    for _ in 0..20 {
        let (q, _, _) = random_state(&mut rng, 6);
        let a = dynamics::gravity(&r1, &mut data, &q).to_vec();
        let b = dynamics::gravity(&r2, &mut data, &q).to_vec();
        let c = dynamics::gravity(&r3, &mut data, &q).to_vec();
        assert!(max_abs(dynamics::gravity(&zero, &mut data, &q).iter().copied()) == 0.0);
        let scale = max_abs(a.iter().chain(&b).copied());
        assert!((0..6).all(|j| (c[j] - (2.0 * a[j] - b[j])).abs() <= 1e-12 * scale));
    }
}

#[test]
fn long_chains_use_heap_buffers_correctly() {
    // Past 16 joints the zero vectors come from the heap (dynamics::with_zeros):
    // h, gravity and J̇q̇ must still equal the IDM with q̈ = 0 and the plain forms.
    let mut rng = Rng::new(32);
    let robot = random_robot(&mut rng, 20, Some(10));
    let mut data = Data::new(&robot);
    let zero = vec![0.0; 20];
    for _ in 0..10 {
        let (q, qd, qdd) = random_state(&mut rng, 20);
        let h = dynamics::h(&robot, &mut data, &q, &qd, Side::Motor, None).to_vec();
        let t0 = dynamics::idm(&robot, &mut data, &q, &qd, &zero, Side::Motor, None).to_vec();
        assert_eq!(h, t0);
        let g = dynamics::gravity(&robot, &mut data, &q).to_vec();
        let link0 = dynamics::idm(&robot, &mut data, &q, &zero, &zero, Side::Link, None).to_vec();
        for (j, joint) in robot.joints().iter().enumerate() {
            assert!((link0[j] - joint.params.offl - g[j]).abs() <= 1e-12 * max_abs(g.iter().copied()));
        }
        let tau = dynamics::idm(&robot, &mut data, &q, &qd, &qdd, Side::Motor, None).to_vec();
        let back = dynamics::forward(&robot, &mut data, &q, &qd, &tau, None).unwrap();
        assert!((0..20).all(|j| (back[j] - qdd[j]).abs() <= 1e-8 * max_abs(qdd.iter().copied())));
        // J̇q̇ against central differences of J q̇ along q + q̇ t (step 1e-6; the
        // chain is several metres long, so 1e-6).
        let mut jac = vec![0.0; 6 * 20];
        let mut jqd = |s: f64| -> Vec<f64> {
            let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
            kinematics::jacobian(&robot, &mut data, &qs, &mut jac);
            (0..6).map(|r| (0..20).map(|k| jac[6 * k + r] * qd[k]).sum()).collect()
        };
        let (p, m) = (jqd(1e-6), jqd(-1e-6));
        let a = kinematics::jdot_qd(&robot, &mut data, &q, &qd);
        assert!((0..6).all(|r| (a[r] - (p[r] - m[r]) / 2e-6).abs() <= 1e-6), "{a:?}");
    }
}

#[test]
fn mdh_transform_is_the_chain_of_the_dgm() {
    // The DGM at q is base · Π T(alpha, d, theta_offset + q, r) · tool (revolute joints).
    let robot = lwr4();
    let mut data = Data::new(&robot);
    let q = [0.3, -0.7, 1.1, 0.4, -0.2, 0.9, -1.3];
    let mut t = *robot.base();
    for (joint, qj) in robot.joints().iter().zip(q) {
        let m = &joint.mdh;
        t *= lwrsim_core::robot::mdh_transform(m.alpha, m.d, m.theta_offset + qj, m.r_offset);
    }
    t *= robot.tool();
    assert!(max_abs((t - kinematics::dgm(&robot, &mut data, &q)).iter().copied()) < 1e-14);
}

#[test]
fn rigid_transform_problem_names_each_fault() {
    use lwrsim_core::robot::rigid_transform_problem;
    let rot = lwrsim_core::robot::rot_axis(Vector3::new(1.0, 2.0, 3.0), 0.7);
    let good = lwrsim_core::robot::transform(&rot, &Vector3::new(0.1, 0.2, 0.3));
    assert_eq!(rigid_transform_problem(&good), None);
    let mut nan = good;
    nan[(1, 3)] = f64::NAN;
    assert!(rigid_transform_problem(&nan).unwrap().contains("non-finite"));
    let mut mirror = good;
    mirror.column_mut(0).neg_mut();
    assert!(rigid_transform_problem(&mirror).unwrap().contains("det +1"));
    let mut bottom = good;
    bottom[(3, 0)] = 1e-6;
    assert!(rigid_transform_problem(&bottom).unwrap().contains("last row"));
}

#[test]
fn inertia_at_com_of_a_point_mass_is_zero() {
    // A point mass m at c: J_O = m (|c|² 1 - c cᵀ), MS = m c; about c it has no inertia.
    let (m, c) = (2.5, Vector3::new(0.1, -0.2, 0.3));
    let mut chi = [0.0; PARAMS_PER_JOINT];
    let j_o = (nalgebra::Matrix3::identity() * c.dot(&c) - c * c.transpose()) * m;
    use lwrsim_core::robot::param::*;
    for (k, (a, b)) in [(XX, (0, 0)), (XY, (0, 1)), (XZ, (0, 2)), (YY, (1, 1)), (YZ, (1, 2)), (ZZ, (2, 2))] {
        chi[k] = j_o[(a, b)];
    }
    chi[MX..=MZ].copy_from_slice((c * m).as_slice());
    chi[M] = m;
    let (com, i_c) = lwrsim_core::LinkParameters::from_array(&chi).inertia_at_com();
    assert!(max_abs((com - c).iter().copied()) < 1e-15);
    assert!(max_abs(i_c.iter().copied()) < 1e-15, "{i_c}");
}

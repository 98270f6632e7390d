//! IGM proofs: convergence from near and far seeds on random reachable poses
//! (every returned q checked through the DGM, an independent computation),
//! refusal of unreachable poses, the log map against closed forms.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use lwrsim_core::igm::{exp_rotation, log_rotation, reach, Igm, IgmFailure, IgmOptions, Objective};
use lwrsim_core::kinematics::{bryant_to_rotation, dgm};
use lwrsim_core::robot::{transform, Joint, JointType, Limits, LinkParameters, Mdh, Robot};
use lwrsim_core::Data;
use nalgebra::{Matrix3, Matrix4, Vector3};

/// Small deterministic generator (xorshift64*), uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn config(&mut self, robot: &Robot) -> Vec<f64> {
        robot.joints().iter().map(|j| j.limits.q_min + (j.limits.q_max - j.limits.q_min) * self.next()).collect()
    }
}

/// Position and rotation-vector distance between two transforms.
fn pose_error(a: &Matrix4<f64>, b: &Matrix4<f64>) -> (f64, f64) {
    let dp = (a.fixed_view::<3, 1>(0, 3) - b.fixed_view::<3, 1>(0, 3)).norm();
    let ra = a.fixed_view::<3, 3>(0, 0).into_owned();
    let rb = b.fixed_view::<3, 3>(0, 0).into_owned();
    (dp, log_rotation(&(ra * rb.transpose())).norm())
}

fn within_limits(robot: &Robot, q: &[f64]) -> bool {
    robot.joints().iter().zip(q).all(|(j, &v)| v >= j.limits.q_min && v <= j.limits.q_max)
}

#[test]
fn converges_in_a_few_iterations_from_a_near_seed() {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    let mut igm = Igm::new(&robot);
    let opts = IgmOptions::default();
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let mut q = vec![0.0; 7];
    let (mut worst_iter, mut total_iter, mut fails) = (0, 0, 0);
    let mut hist = [0usize; 20];
    for _ in 0..1000 {
        let q_true = rng.config(&robot);
        let target = dgm(&robot, &mut data, &q_true);
        // 0.01 rad of noise per joint, as a warm start along a fast path would see.
        let seed: Vec<f64> = q_true.iter().map(|v| v + 0.02 * (rng.next() - 0.5)).collect();
        match igm.solve(&robot, &target, &seed, &opts, &mut q) {
            Ok(rep) => {
                // Checked through the DGM, not through the solver's own pose.
                let (ep, eo) = pose_error(&dgm(&robot, &mut data, &q), &target);
                assert!(ep < 1e-10 && eo < 1e-10, "residual {ep:e} m, {eo:e} rad");
                assert!(within_limits(&robot, &q));
                worst_iter = worst_iter.max(rep.iterations);
                hist[rep.iterations.min(19)] += 1;
                total_iter += rep.iterations;
            }
            Err(e) => {
                println!("near-seed failure: {e}");
                fails += 1
            }
        }
    }
    println!("near seed histogram of iterations: {hist:?}");
    println!("near seed: mean {:.2} iterations, worst {worst_iter}, failures {fails}", total_iter as f64 / 1000.0);
    // A random pose can sit next to a limit the seed noise pushes across; the
    // solver must still find it (limit-aware step), so no failure is allowed.
    assert_eq!(fails, 0);
    // Quadratic convergence: 3 iterations for almost every pose; a few poses
    // next to a limit or a singularity need more.
    let within_4: usize = hist[..=4].iter().sum();
    assert!(within_4 >= 980, "only {within_4}/1000 within 4 iterations: {hist:?}");
    assert!(worst_iter <= 15, "worst case {worst_iter} iterations");
}

#[test]
fn far_seed_succeeds_on_99_percent_and_fails_loudly_otherwise() {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    let mut igm = Igm::new(&robot);
    let mut rng = Rng(0x0bad_cafe_f00d_1234);
    let far = [0.0, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0];
    let mut q = vec![0.0; 7];
    // The limits objective is checked on fewer poses (its null-space pull keeps
    // the test slower); the success bound is the same 99 %.
    for (objective, restarts, count) in
        [(Objective::Seed, 0, 1000), (Objective::Seed, 4, 1000), (Objective::Limits, 4, 300)]
    {
        let opts = IgmOptions { objective, restarts, ..IgmOptions::default() };
        let (mut ok, mut total_iter, mut worst) = (0, 0, 0);
        for _ in 0..count {
            let q_true = rng.config(&robot);
            let target = dgm(&robot, &mut data, &q_true);
            match igm.solve(&robot, &target, &far, &opts, &mut q) {
                Ok(rep) => {
                    let (ep, eo) = pose_error(&dgm(&robot, &mut data, &q), &target);
                    assert!(ep < 1e-10 && eo < 1e-10, "wrong q returned: residual {ep:e} m, {eo:e} rad");
                    assert!(within_limits(&robot, &q));
                    ok += 1;
                    total_iter += rep.iterations;
                    worst = worst.max(rep.iterations);
                }
                Err(e) => {
                    // A failure says why; out of reach is impossible for a DGM pose.
                    assert!(!matches!(e.failure, IgmFailure::OutOfReach { .. }), "{e}");
                    assert!(e.residual_p >= opts.tol_p || e.residual_o >= opts.tol_o, "{e}");
                    if restarts > 0 {
                        println!("far-seed failure ({objective:?}): {e}");
                    }
                }
            }
        }
        println!(
            "far seed ({objective:?}, {restarts} restarts): {ok}/{count} solved, mean {:.1} iterations, worst {worst}",
            total_iter as f64 / ok.max(1) as f64
        );
        // Without restarts a Newton run from one far seed can stall (a local
        // minimum against a limit); the measured rate is recorded in docs/igm.md.
        if restarts > 0 {
            assert!(ok * 100 >= 99 * count, "{objective:?}: only {ok}/{count} solved");
        } else {
            assert!(ok >= 850, "{objective:?}: only {ok}/{count} solved");
        }
    }
}

#[test]
fn lab_example_pose_is_refused_as_out_of_reach() {
    let robot = common::lwr4_with_tool(0.0);
    let (centre, r) = reach(&robot);
    assert!(centre.norm() < 1e-15);
    assert!((r - 0.79).abs() < 1e-15, "LWR reach from the shoulder is 0.40 + 0.39 m, got {r}");
    assert!((reach(&common::lwr4_with_tool(0.078)).1 - 0.868).abs() < 1e-15);
    let mut igm = Igm::new(&robot);
    let target = transform(&bryant_to_rotation(&[2.0, 2.0, 2.0]), &Vector3::new(2.0, 2.0, 2.0));
    let mut q = vec![0.0; 7];
    let err = igm.solve(&robot, &target, &[0.0; 7], &IgmOptions::default(), &mut q).unwrap_err();
    match err.failure {
        IgmFailure::OutOfReach { distance, reach } => {
            assert!((distance - 12f64.sqrt()).abs() < 1e-12);
            assert_eq!(reach, 0.79);
        }
        ref f => panic!("expected out of reach, got {f:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("out of reach") && msg.contains("3.4641") && msg.contains("0.7900"), "{msg}");
}

#[test]
fn pose_behind_a_joint_limit_is_a_joint_limit_failure() {
    // A pose of the arm with q4 beyond its limit: with q1 locked by a narrow range
    // the rest cannot reach it. Built from a robot with wide limits, solved on one
    // with q2 and q4 limited to a narrow band.
    let wide = common::lwr4_with_tool(0.0);
    let mut data = Data::new(&wide);
    let target = dgm(&wide, &mut data, &[0.0, 0.9, 0.0, -1.5, 0.0, 0.5, 0.0]);
    let mut joints = wide.joints().to_vec();
    for j in [1, 3] {
        joints[j].limits.q_min = -0.3;
        joints[j].limits.q_max = 0.3;
    }
    let narrow = Robot::new("narrow", joints, wide.gravity(), *wide.base(), *wide.tool()).unwrap();
    let mut igm = Igm::new(&narrow);
    let mut q = vec![0.0; 7];
    let err =
        igm.solve(&narrow, &target, &[0.0, 0.2, 0.0, -0.2, 0.0, 0.2, 0.0], &IgmOptions::default(), &mut q).unwrap_err();
    assert!(matches!(err.failure, IgmFailure::JointLimit { .. }), "{err}");
    assert!(err.to_string().contains("joint limit"), "{err}");
}

#[test]
fn log_map_inverts_the_exp_map_near_zero_and_pi() {
    let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
    for angle in [0.0, 1e-12, 1e-6, 0.3, 2.0, 2.5, PI - 1e-3, PI - 1e-9] {
        let w = axis * angle;
        let back = log_rotation(&exp_rotation(&w));
        assert!((back - w).norm() < 1e-9 * (1.0 + angle), "angle {angle}: {back:?}");
        // Small angles are exact to rounding (relative), which the 1e-10 tolerance needs.
        if angle > 0.0 && angle < 1e-5 {
            assert!((back - w).norm() < 1e-15 * angle.max(1e-300) + 1e-22, "{angle}");
        }
    }
}

#[test]
fn reach_of_a_general_chain_bounds_every_dgm_position() {
    // Prismatic joint (stroke 0.1..0.5 m) then two revolute links, a tool offset:
    // the ball is centred on O0 (the prismatic joint moves O1) with radius
    // 0.5 + 0.3 + hypot(0.2, 0.1) + 0.05.
    let mk = |joint_type, alpha: f64, d: f64, r: f64, lim: (f64, f64)| Joint {
        name: "j".into(),
        mdh: Mdh { joint_type, alpha, d, theta_offset: 0.0, r_offset: r },
        params: LinkParameters::from_array(&[0.0; 17]),
        limits: Limits { q_min: lim.0, q_max: lim.1, qd_max: 1.0, qdd_max: f64::INFINITY, tau_max: 1.0 },
    };
    let joints = vec![
        mk(JointType::Prismatic, 0.0, 0.0, 0.0, (0.1, 0.5)),
        mk(JointType::Revolute, FRAC_PI_2, 0.3, 0.0, (-3.0, 3.0)),
        mk(JointType::Revolute, 0.0, 0.2, 0.1, (-3.0, 3.0)),
    ];
    let base = transform(&Matrix3::identity(), &Vector3::new(1.0, 2.0, 3.0));
    let tool = transform(&Matrix3::identity(), &Vector3::new(0.05, 0.0, 0.0));
    let robot = Robot::new("prr", joints, Vector3::zeros(), base, tool).unwrap();
    let (centre, radius) = reach(&robot);
    assert!((centre - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
    assert!((radius - (0.5 + 0.3 + 0.2f64.hypot(0.1) + 0.05)).abs() < 1e-15);
    let mut data = Data::new(&robot);
    let mut rng = Rng(42);
    let worst = (0..2000)
        .map(|_| {
            let q = rng.config(&robot);
            (dgm(&robot, &mut data, &q).fixed_view::<3, 1>(0, 3) - centre).norm()
        })
        .fold(0.0, f64::max);
    // An upper bound (sum of lengths); here the perpendicular links reach 77 % of it.
    assert!(worst <= radius, "{worst} vs {radius}");
    assert!(worst > 0.7 * radius, "sampled positions should approach the bound: {worst} vs {radius}");
}

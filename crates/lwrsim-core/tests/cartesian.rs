//! Cartesian law and Cartesian reference proofs: boundary conditions, limits
//! touched exactly, derivatives against finite differences, the geodesic axis,
//! and q_d continuity along 1 kHz paths near singularities (checked with an
//! SVD and the DGM, both independent of the solver).

mod common;

use lwrsim_core::cartesian::{first_out_of_reach, CartesianReference, CartesianTrajectory, OrientationMode};
use lwrsim_core::igm::{log_rotation, Igm, IgmFailure, IgmOptions};
use lwrsim_core::kinematics::{dgm, jacobian, pose};
use lwrsim_core::robot::Robot;
use lwrsim_core::Data;
use nalgebra::{DMatrix, Matrix4, Vector3};

/// Position and rotation-vector distance between two transforms.
fn pose_error(a: &Matrix4<f64>, b: &Matrix4<f64>) -> (f64, f64) {
    let dp = (a.fixed_view::<3, 1>(0, 3) - b.fixed_view::<3, 1>(0, 3)).norm();
    let ra = a.fixed_view::<3, 3>(0, 0).into_owned();
    let rb = b.fixed_view::<3, 3>(0, 0).into_owned();
    (dp, log_rotation(&(ra * rb.transpose())).norm())
}

const KV: [f64; 6] = [0.3, 0.2, 0.25, 0.8, 0.6, 0.7];
const KA: [f64; 6] = [1.0, 0.8, 0.9, 2.0, 1.5, 1.8];

fn two_poses() -> Vec<[f64; 6]> {
    vec![[0.4, -0.2, 0.5, 0.3, -0.4, 1.0], [0.1, 0.3, 0.6, -0.5, 0.2, 2.0], [0.3, 0.1, 0.4, 0.1, 0.3, 1.5]]
}

#[test]
fn boundary_conditions_and_dwell() {
    for mode in [OrientationMode::Bryant, OrientationMode::Geodesic] {
        let x = two_poses();
        let traj = CartesianTrajectory::new(&x, &KV, &KA, 0.25, mode).unwrap();
        let times: Vec<(f64, f64)> = traj.segment_times().collect();
        assert!((times[1].0 - (times[0].1 + 0.25)).abs() < 1e-15);
        assert!((traj.duration() - (times[1].0 + times[1].1)).abs() < 1e-15);
        for (k, &(t0, tf)) in times.iter().enumerate() {
            for (t, w) in [(t0, &x[k]), (t0 + tf, &x[k + 1]), (t0 + tf + 0.1, &x[k + 1])] {
                let s = traj.evaluate(t);
                let r_w = lwrsim_core::kinematics::bryant_to_rotation(&[w[3], w[4], w[5]]);
                assert!((s.p - Vector3::new(w[0], w[1], w[2])).norm() < 1e-15);
                assert!(log_rotation(&(s.r * r_w.transpose())).norm() < 1e-14, "{mode:?} t={t}");
                assert!(s.twist().norm() < 1e-12 && s.twist_dot().norm() < 1e-12, "{mode:?} t={t}");
            }
        }
        // At rest before the start and after the end.
        assert!(traj.evaluate(-1.0).twist().norm() == 0.0);
        assert!((traj.evaluate(1e3).p - Vector3::new(x[2][0], x[2][1], x[2][2])).norm() < 1e-15);
    }
}

#[test]
fn limiting_coordinate_touches_its_limit_exactly() {
    let x = two_poses();
    let traj = CartesianTrajectory::new(&x[..2], &KV, &KA, 0.0, OrientationMode::Bryant).unwrap();
    let tf = traj.duration();
    let d: Vec<f64> = (0..6).map(|k| (x[1][k] - x[0][k]).abs()).collect();
    // Closed-form peaks of the degree-5 law: ṙ at s = 1/2, |r̈| at s = 1/2 ± √3/6.
    let vpeak: Vec<f64> = d.iter().map(|d| 15.0 * d / (8.0 * tf)).collect();
    let apeak: Vec<f64> = d.iter().map(|d| 10.0 * d / (3f64.sqrt() * tf * tf)).collect();
    let ratio = (0..6).map(|k| (vpeak[k] / KV[k]).max(apeak[k] / KA[k])).fold(0.0, f64::max);
    assert!((ratio - 1.0).abs() < 1e-12, "the limiting coordinate must reach its limit: {ratio}");
    for k in 0..6 {
        assert!(vpeak[k] <= KV[k] * (1.0 + 1e-12) && apeak[k] <= KA[k] * (1.0 + 1e-12));
    }
    // The sampled law reaches those peaks (θ̇ recovered as B⁻¹ω is checked below).
    let mid = traj.evaluate(0.5 * tf);
    assert!(((mid.v.x).abs() - vpeak[0]).abs() < 1e-12);
    let ta = (0.5 - 3f64.sqrt() / 6.0) * tf;
    assert!(((traj.evaluate(ta).a.y).abs() - apeak[1]).abs() < 1e-12);
    // Bryant rates: θ̇ = B⁻¹ ω follows ṙ D exactly.
    let b = lwrsim_core::kinematics::bryant_rate_matrix(&mid.theta);
    let thd = b.try_inverse().unwrap() * mid.w;
    for k in 0..3 {
        assert!((thd[k].abs() - vpeak[3 + k]).abs() < 1e-12);
    }
    // Mid-segment: half way, at rest in acceleration.
    let x_mid = mid.pose();
    for k in 0..6 {
        assert!((x_mid[k] - 0.5 * (x[0][k] + x[1][k])).abs() < 1e-14);
    }
    assert!(mid.a.norm() < 1e-12);
}

/// ṗ, p̈, ω, ω̇ against central differences of p and R (independent of the B, Ḃ algebra).
#[test]
fn derivatives_match_finite_differences() {
    for mode in [OrientationMode::Bryant, OrientationMode::Geodesic] {
        let traj = CartesianTrajectory::new(&two_poses(), &KV, &KA, 0.0, mode).unwrap();
        let h = 1e-5;
        for i in 1..20 {
            let t = traj.duration() * i as f64 / 20.0;
            let (s0, sm, sp) = (traj.evaluate(t), traj.evaluate(t - h), traj.evaluate(t + h));
            let v_fd = (sp.p - sm.p) / (2.0 * h);
            let a_fd = (sp.v - sm.v) / (2.0 * h);
            let w_fd = log_rotation(&(sp.r * sm.r.transpose())) / (2.0 * h);
            let wd_fd = (sp.w - sm.w) / (2.0 * h);
            // Central differences: O(h²) truncation, O(ε/h) rounding: ~1e-8 here.
            assert!((v_fd - s0.v).norm() < 1e-8, "{mode:?} t={t}");
            assert!((a_fd - s0.a).norm() < 1e-7, "{mode:?} t={t}");
            assert!((w_fd - s0.w).norm() < 1e-8, "{mode:?} t={t}: {w_fd:?} vs {:?}", s0.w);
            assert!((wd_fd - s0.wd).norm() < 1e-7, "{mode:?} t={t}");
        }
    }
}

#[test]
fn geodesic_mode_rotates_about_a_fixed_axis() {
    let x = two_poses();
    let traj = CartesianTrajectory::new(&x[..2], &KV, &KA, 0.0, OrientationMode::Geodesic).unwrap();
    let r_i = traj.evaluate(0.0).r;
    let r_f = traj.evaluate(traj.duration()).r;
    let total = log_rotation(&(r_f * r_i.transpose()));
    let axis = total.normalize();
    for i in 1..50 {
        let s = traj.evaluate(traj.duration() * i as f64 / 50.0);
        let rv = log_rotation(&(s.r * r_i.transpose()));
        assert!(rv.cross(&axis).norm() < 1e-13, "rotation leaves the axis");
        assert!(s.w.cross(&axis).norm() < 1e-13 && s.wd.cross(&axis).norm() < 1e-13);
    }
    // Bryant mode on the same poses does not keep a fixed axis (the lab's artefact).
    let bry = CartesianTrajectory::new(&x[..2], &KV, &KA, 0.0, OrientationMode::Bryant).unwrap();
    let s = bry.evaluate(0.3 * bry.duration());
    assert!(log_rotation(&(s.r * r_i.transpose())).normalize().cross(&axis).norm() > 1e-3);
}

#[test]
fn bad_inputs_are_refused_with_the_field_named() {
    let x = two_poses();
    let mut kv = KV;
    kv[4] = 0.0;
    let e = CartesianTrajectory::new(&x, &kv, &KA, 0.0, OrientationMode::Bryant).unwrap_err().to_string();
    assert!(e.contains("kv for theta2"), "{e}");
    let mut y = x.clone();
    y[1][2] = f64::NAN;
    let e = CartesianTrajectory::new(&y, &KV, &KA, 0.0, OrientationMode::Bryant).unwrap_err().to_string();
    assert!(e.contains("pose 1") && e.contains("z"), "{e}");
    assert!(CartesianTrajectory::new(&x, &KV, &KA, -1.0, OrientationMode::Bryant)
        .unwrap_err()
        .to_string()
        .contains("dwell"));
}

#[test]
fn lab_example_is_refused_before_anything_runs() {
    let robot = common::lwr4_with_tool(0.0);
    let start = [0.4, 0.0, 0.5, 0.0, 0.0, 0.0];
    let traj = CartesianTrajectory::new(&[[2.0; 6], start], &KV, &KA, 0.0, OrientationMode::Bryant).unwrap();
    let e = CartesianReference::new(&robot, traj, &[0.0; 7], IgmOptions::default()).unwrap_err().to_string();
    assert!(e.contains("pose 0") && e.contains("out of reach") && e.contains("3.4641") && e.contains("0.7900"), "{e}");
}

#[test]
fn first_out_of_reach_names_the_first_position_refused() {
    let robot = common::lwr4_with_tool(0.0);
    let igm = Igm::new(&robot);
    assert!(first_out_of_reach(&igm, &[[0.4, 0.0, 0.5], [0.0, 0.0, 0.7]]).is_none());
    let (index, e) = first_out_of_reach(&igm, &[[0.4, 0.0, 0.5], [2.0; 3], [3.0; 3]]).expect("refused");
    assert_eq!(index, 1);
    match e.failure {
        IgmFailure::OutOfReach { distance, reach } => {
            assert!((reach - 0.79).abs() < 1e-12 && (distance - 3.4641).abs() < 1e-4, "{distance} {reach}")
        }
        other => panic!("not out of reach: {other:?}"),
    }
}

/// Smallest singular value of J(q) (nalgebra SVD, independent of the solver's estimate).
fn sigma_min(robot: &Robot, data: &mut Data, q: &[f64]) -> (f64, DMatrix<f64>) {
    let mut buf = vec![0.0; 42];
    jacobian(robot, data, q, &mut buf);
    let j = DMatrix::from_column_slice(6, 7, &buf);
    let s = j.clone().svd(false, false).singular_values;
    (s.min(), j)
}

struct PathStats {
    worst_jump_ratio: f64,
    min_sigma: f64,
    min_sigma_approach: f64,
    self_motion: f64,
    worst_rate_error: f64,
    worst_rate_time: f64,
    min_abs_q: [f64; 7],
    last_q: Vec<f64>,
}

/// Samples a reference at 1 kHz and checks every sample: finite, within the
/// tolerance through the DGM, per-sample jump within what the path step explains.
fn run_path(robot: &Robot, reference: &mut CartesianReference) -> PathStats {
    let mut data = Data::new(robot);
    let ts = 1e-3;
    let steps = (reference.duration() / ts).ceil() as usize + 1;
    let (mut q, mut qd, mut qdd) = (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
    let mut prev: Option<(Vec<f64>, Matrix4<f64>)> = None;
    let mut hist_q: Vec<Vec<f64>> = Vec::with_capacity(steps);
    let mut hist_qd: Vec<Vec<f64>> = Vec::with_capacity(steps);
    let mut st = PathStats {
        worst_jump_ratio: 0.0,
        min_sigma: f64::INFINITY,
        min_sigma_approach: f64::INFINITY,
        self_motion: 0.0,
        worst_rate_error: 0.0,
        worst_rate_time: 0.0,
        min_abs_q: [f64::INFINITY; 7],
        last_q: vec![],
    };
    for k in 0..steps {
        let t = k as f64 * ts;
        reference.sample(t, &mut q, &mut qd, &mut qdd).unwrap_or_else(|e| panic!("{e}"));
        assert!(q.iter().chain(&qd).chain(&qdd).all(|v| v.is_finite()), "NaN at t={t}");
        let x = reference.cartesian(t).transform();
        let t_q = dgm(robot, &mut data, &q);
        if t >= reference.cartesian_start() {
            let (ep, eo) = pose_error(&t_q, &x);
            assert!(ep < 1e-10 && eo < 1e-10, "t={t}: residual {ep:e}, {eo:e}");
        }
        let (sig, _) = sigma_min(robot, &mut data, &q);
        if t >= reference.cartesian_start() {
            st.min_sigma = st.min_sigma.min(sig);
        } else {
            st.min_sigma_approach = st.min_sigma_approach.min(sig);
        }
        for (lo, qi) in st.min_abs_q.iter_mut().zip(q.iter()) {
            *lo = lo.min(qi.abs());
        }
        if let Some((qp, tp)) = &prev {
            let dq = nalgebra::DVector::from_iterator(7, q.iter().zip(qp).map(|(a, b)| a - b));
            let (dp, dr) = pose_error(&t_q, tp);
            let dx = dp.hypot(dr);
            // First order: Δq = J⁺ΔX + self-motion, |J⁺ΔX| <= |ΔX|/σ_min.
            if dx > 0.0 {
                st.worst_jump_ratio = st.worst_jump_ratio.max(dq.norm() * sig / dx);
            } else {
                assert!(dq.norm() < 1e-9, "t={t}: q_d moved with the pose at rest");
            }
            // Self-motion: the part of Δq in the null space of J at the midpoint
            // (a minimum-norm motion has none, to O(Δt³) per step).
            let mid: Vec<f64> = q.iter().zip(qp).map(|(a, b)| 0.5 * (a + b)).collect();
            let (_, jm) = sigma_min(robot, &mut data, &mid);
            let jp = jm.clone().pseudo_inverse(1e-12).unwrap();
            let null = &dq - &jp * (&jm * &dq);
            st.self_motion += null.norm();
        }
        prev = Some((q.clone(), t_q));
        hist_q.push(q.clone());
        hist_qd.push(qd.clone());
    }
    st.last_q = hist_q[steps - 1].clone();
    // q̇_d against the central difference of q_d (same law away from the junctions).
    for k in 1..steps - 1 {
        for i in 0..7 {
            let fd = (hist_q[k + 1][i] - hist_q[k - 1][i]) / (2.0 * ts);
            let err = (fd - hist_qd[k][i]).abs();
            if err > st.worst_rate_error {
                st.worst_rate_time = k as f64 * ts;
            }
            st.worst_rate_error = st.worst_rate_error.max(err);
        }
    }
    st
}

#[test]
fn path_near_the_wrist_singularity_has_no_jump() {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    // q6 (wrist pitch) goes through about 0 between these: axes 5 and 7 align.
    let qa = [0.3, 0.6, 0.2, -1.2, 0.4, 0.25, 0.1];
    let qb = [0.5, 0.7, 0.1, -1.0, 0.3, -0.25, 0.2];
    let xa = pose(&robot, &mut data, &qa);
    let xb = pose(&robot, &mut data, &qb);
    let traj = CartesianTrajectory::new(&[xa, xb, xa], &KV, &KA, 0.1, OrientationMode::Geodesic).unwrap();
    let mut reference = CartesianReference::new(&robot, traj, &qa, IgmOptions::default()).unwrap();
    assert!(reference.q_start().iter().zip(&qa).all(|(a, b)| (a - b).abs() < 1e-6));
    let st = run_path(&robot, &mut reference);
    println!(
        "wrist path: worst |dq| sigma/|dX| {:.3}, min sigma {:.4}, self-motion {:.2e} rad, rate error {:.2e} rad/s, min |q6| {:.4}",
        st.worst_jump_ratio, st.min_sigma, st.self_motion, st.worst_rate_error, st.min_abs_q[5]
    );
    assert!(st.min_abs_q[5] < 0.02, "the path must pass close to q6 = 0");
    assert!(st.worst_jump_ratio < 2.0);
    // Measured ~6e-7 rad over the whole path and ~3e-6 rad/s (O(Δt²) at 1 kHz).
    assert!(st.self_motion < 1e-5);
    assert!(st.worst_rate_error < 5e-5);
}

#[test]
fn path_after_a_joint_move_out_of_the_upright_singularity() {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    let q_out = [0.0, 0.4, 0.0, -0.8, 0.0, 0.6, 0.0];
    let x0 = pose(&robot, &mut data, &q_out);
    let mut x1 = x0;
    x1[0] += 0.15;
    x1[1] -= 0.1;
    x1[2] -= 0.05;
    x1[5] += 0.4;
    let traj = CartesianTrajectory::new(&[x0, x1], &KV, &KA, 0.0, OrientationMode::Bryant).unwrap();
    let kv_j = [1.9, 1.9, 2.2, 2.2, 3.5, 3.2, 3.2];
    let ka_j = [5.0; 7];
    let mut reference = CartesianReference::new(&robot, traj, &q_out, IgmOptions::default())
        .unwrap()
        .with_joint_approach(&[0.0; 7], &kv_j, &ka_j, 0.2)
        .unwrap();
    let st = run_path(&robot, &mut reference);
    println!(
        "upright start: worst |dq| sigma/|dX| {:.3}, min sigma {:.2e}, self-motion {:.2e} rad, rate error {:.2e} rad/s at {:.3} s, cartesian from {:.3} s to {:.3}",
        st.worst_jump_ratio, st.min_sigma, st.self_motion, st.worst_rate_error, st.worst_rate_time, reference.cartesian_start(), reference.duration()
    );
    assert!(st.min_sigma_approach < 1e-6, "the approach starts at the singular q = 0");
    assert!(st.worst_jump_ratio < 2.0);
    assert!(st.self_motion < 1e-5);
    assert!(st.worst_rate_error < 5e-5);
}

#[test]
fn path_into_the_stretched_arm_aligned_wrist_singularity_has_no_jump() {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    // There and back to a pose with q4 ≈ 0 (arm stretched) and q6 ≈ 0 (axes 3,
    // 5, 7 nearly aligned): σ_min drops to ~1e-4, so the damping is active.
    let qa = [0.3, 0.6, 0.2, -0.6, 0.4, 0.25, 0.1];
    let qb = [0.3, 0.6, 0.2, -0.01, 0.4, 0.01, 0.1];
    let (xa, xb) = (pose(&robot, &mut data, &qa), pose(&robot, &mut data, &qb));
    let traj = CartesianTrajectory::new(&[xa, xb, xa], &KV, &KA, 0.0, OrientationMode::Geodesic).unwrap();
    let mut reference = CartesianReference::new(&robot, traj, &qa, IgmOptions::default()).unwrap();
    let st = run_path(&robot, &mut reference);
    let back = st.last_q.iter().zip(&qa).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    println!(
        "stretched path: worst |dq| sigma/|dX| {:.3}, min sigma {:.2e}, self-motion {:.2e} rad, rate error {:.2e} rad/s, back at start within {back:.1e} rad",
        st.worst_jump_ratio, st.min_sigma, st.self_motion, st.worst_rate_error
    );
    assert!(st.min_sigma < 2e-4, "the path must come close to the singularity");
    assert!(st.worst_jump_ratio < 2.0);
    // Measured 1.4e-5 rad: the self-motion over the round trip stays small.
    assert!(back < 1e-4);
    // Near σ = 0 the damped J# makes q̇_d differ from dq_d/dt (measured 3e-4 rad/s).
    assert!(st.worst_rate_error < 2e-3);
}

#[test]
fn a_sample_that_cannot_be_solved_is_an_error_naming_the_time() {
    // The end pose is reachable only with q2, q4 outside a narrowed range: the
    // reach check passes, the path starts fine, then a sample fails.
    let wide = common::lwr4_with_tool(0.0);
    let mut data = Data::new(&wide);
    let q0 = [0.0, 0.2, 0.0, -0.2, 0.0, 0.2, 0.0];
    let x0 = pose(&wide, &mut data, &q0);
    let x1 = pose(&wide, &mut data, &[0.0, 0.9, 0.0, -1.5, 0.0, 0.5, 0.0]);
    let mut joints = wide.joints().to_vec();
    for j in [1, 3] {
        joints[j].limits.q_min = -0.3;
        joints[j].limits.q_max = 0.3;
    }
    let narrow = Robot::new("narrow", joints, wide.gravity(), *wide.base(), *wide.tool()).unwrap();
    let traj = CartesianTrajectory::new(&[x0, x1], &KV, &KA, 0.0, OrientationMode::Bryant).unwrap();
    let mut reference = CartesianReference::new(&narrow, traj, &q0, IgmOptions::default()).unwrap();
    let (mut q, mut qd, mut qdd) = (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
    let mut failed = None;
    for k in 0..=(reference.duration() / 1e-3) as usize {
        let t = k as f64 * 1e-3;
        match reference.sample(t, &mut q, &mut qd, &mut qdd) {
            Ok(()) => {
                // Every sample given is a true solution within the limits.
                let (ep, eo) = pose_error(&dgm(&narrow, &mut data, &q), &reference.cartesian(t).transform());
                assert!(ep < 1e-10 && eo < 1e-10 && q[1].abs() <= 0.3 && q[3].abs() <= 0.3);
            }
            Err(e) => {
                failed = Some((t, e.to_string()));
                break;
            }
        }
    }
    let (t, e) = failed.expect("the path leaves the reachable set");
    assert!(t > 0.0 && e.contains(&format!("t = {t:.6} s")) && e.contains("IGM failed for pose"), "{e}");
    assert!(e.contains("joint limit") || e.contains("no convergence"), "{e}");
}

/// docs/model.md §22, scenario 3: from q = 0, a joint move out of the singularity, then a
/// Cartesian motion tracked through the IGM and the computed torque law on the
/// analytic plant. Expected: Cartesian error far below a millimetre.
#[test]
fn cartesian_scenario_in_the_closed_loop() {
    use lwrsim_core::control::{ComputedTorque, FrictionCompensation};
    use lwrsim_core::plant::{AnalyticPlant, Integrator};
    use lwrsim_core::sim::{self, SimConfig};
    let robot = common::lwr4();
    let mut data = Data::new(&robot);
    let q_out = [0.0, 0.4, 0.0, -0.8, 0.0, 0.6, 0.0];
    let x0 = pose(&robot, &mut data, &q_out);
    let mut x1 = x0;
    x1[0] += 0.15;
    x1[1] -= 0.1;
    x1[2] -= 0.05;
    x1[5] += 0.4;
    let traj = CartesianTrajectory::new(&[x0, x1], &KV, &KA, 0.0, OrientationMode::Geodesic).unwrap();
    let kv_j: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let mut reference = CartesianReference::new(&robot, traj, &q_out, IgmOptions::default())
        .unwrap()
        .with_joint_approach(&[0.0; 7], &kv_j, &[2.0; 7], 0.1)
        .unwrap();
    let omega = 2.0 * std::f64::consts::PI * 10.0;
    let mut ctc =
        ComputedTorque::with_omega(robot.clone(), &[omega; 7], &[1.0; 7], FrictionCompensation::Desired).unwrap();
    // RK4 with 4 substeps keeps this test short in a debug build (the tracking
    // error is set by the controller, not by the integrator at this step).
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::Rk4, 4, 1e-3).unwrap();
    let tau_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let cfg = SimConfig::new(1e-3, reference.duration() + 0.1, tau_max, qd_max);
    let log = sim::simulate(&mut reference, &mut ctc, &mut plant, &cfg).unwrap();
    // Cartesian error of the simulated arm against X_d, and q_d continuity.
    let (mut ep_max, mut eo_max, mut jump) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..log.len {
        let t = log.t[k];
        let q = &log.q[7 * k..7 * k + 7];
        let (ep, eo) = pose_error(&dgm(&robot, &mut data, q), &reference.cartesian(t).transform());
        if t >= reference.cartesian_start() {
            ep_max = ep_max.max(ep);
            eo_max = eo_max.max(eo);
        }
        if k > 0 {
            for j in 0..7 {
                jump = jump.max((log.q_d[7 * k + j] - log.q_d[7 * (k - 1) + j]).abs());
            }
        }
    }
    println!("scenario 3: max Cartesian error {ep_max:.2e} m, {eo_max:.2e} rad; max per-sample |dq_d| {jump:.2e} rad");
    assert!(ep_max < 1e-4, "Cartesian error {ep_max:e} m");
    assert!(eo_max < 1e-3, "orientation error {eo_max:e} rad");
    // At most qd_max * Ts per sample: no discontinuity in q_d.
    assert!(jump < 2.3e-3);
}

/// Counts the allocations of the current thread (tests run on several threads).
struct CountingAlloc;
thread_local! {
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}
#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn warm_samples_allocate_nothing() {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    let qa = [0.3, 0.6, 0.2, -1.2, 0.4, 0.25, 0.1];
    let qb = [0.5, 0.7, 0.1, -1.0, 0.3, -0.25, 0.2];
    let (xa, xb) = (pose(&robot, &mut data, &qa), pose(&robot, &mut data, &qb));
    let traj = CartesianTrajectory::new(&[xa, xb], &KV, &KA, 0.0, OrientationMode::Bryant).unwrap();
    let mut reference = CartesianReference::new(&robot, traj, &qa, IgmOptions::default()).unwrap();
    let mut igm = lwrsim_core::igm::Igm::new(&robot);
    let (mut q, mut qd, mut qdd) = (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
    let target = reference.cartesian(0.3).transform();
    let before = ALLOCATIONS.with(|c| c.get());
    for k in 0..500 {
        reference.sample(k as f64 * 1e-3, &mut q, &mut qd, &mut qdd).unwrap();
    }
    igm.solve(&robot, &target, &qa, &IgmOptions::default(), &mut q).unwrap();
    assert_eq!(ALLOCATIONS.with(|c| c.get()) - before, 0, "allocation in the per-sample path");
    // The counter itself works.
    let v: Vec<f64> = std::hint::black_box(Vec::with_capacity(3));
    assert!(ALLOCATIONS.with(|c| c.get()) > before && v.capacity() >= 3);
}

#[test]
fn approach_limits_default_to_the_robot_files_when_all_are_usable() {
    use lwrsim_core::cartesian::approach_limits;
    let base = common::lwr4_with_tool(0.0);
    let with = |qd_max: f64| {
        let mut joints = base.joints().to_vec();
        for j in &mut joints {
            (j.limits.qd_max, j.limits.qdd_max) = (1.5, 3.0);
        }
        joints[2].limits.qd_max = qd_max;
        Robot::new("r", joints, base.gravity(), *base.base(), *base.tool()).unwrap()
    };
    let robot = with(1.5);
    assert_eq!(approach_limits(&robot, None, None).unwrap(), (vec![1.5; 7], vec![3.0; 7]));
    assert_eq!(approach_limits(&robot, None, Some(vec![1.0; 7])).unwrap(), (vec![1.5; 7], vec![1.0; 7]));
    let open = with(f64::INFINITY);
    let e = approach_limits(&open, None, None).unwrap_err();
    assert!(e.to_string().contains("kv_joint is needed for the joint approach"), "{e}");
    assert_eq!(approach_limits(&open, Some(vec![2.0; 7]), None).unwrap(), (vec![2.0; 7], vec![3.0; 7]));
}

//! The batch runner: rows in order, cancellation between runs, figures equal to
//! a direct computation, decimated logs, failures as rows.

mod common;

use std::sync::atomic::Ordering;

use lwrsim_core::batch::{decimate, pairwise_sum, run_parallel, Control, Outcome, Status, Summary};
use lwrsim_core::control::{ComputedTorque, FrictionCompensation};
use lwrsim_core::plant::{AnalyticPlant, Integrator};
use lwrsim_core::sim::{self, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;

#[test]
fn pairwise_sum_is_exact_on_integers_and_close_to_a_plain_sum() {
    for n in [0usize, 1, 7, 8, 9, 127, 128, 129, 1000, 10001] {
        let v: Vec<f64> = (0..n).map(|i| i as f64).collect();
        assert_eq!(pairwise_sum(&v), (n * n.saturating_sub(1) / 2) as f64, "n = {n}");
        let w: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 * 1e-3 + 0.1).collect();
        let plain: f64 = w.iter().sum();
        assert!((pairwise_sum(&w) - plain).abs() <= 1e-12 * plain.max(1.0), "n = {n}");
    }
}

#[test]
fn rows_come_back_in_order_and_cancel_stops_new_runs() {
    let c = Control::default();
    let out = run_parallel(50, Some(2), &c, |i| i * i).unwrap();
    assert_eq!(out, (0..50).map(|i| Some(i * i)).collect::<Vec<_>>());
    assert_eq!(c.done.load(Ordering::Relaxed), 50);
    let c = Control::default();
    let out = run_parallel(200, Some(2), &c, |i| {
        if i == 3 {
            c.cancel.store(true, Ordering::Relaxed);
        }
        i
    })
    .unwrap();
    assert!(out.iter().any(|x| x.is_none()));
    assert!(out.iter().filter(|x| x.is_some()).count() < 200);
    assert!(run_parallel(1, Some(0), &Control::default(), |i| i).is_err());
}

fn joint_run(omega: f64, fvm1: Option<f64>) -> (lwrsim_core::Result<sim::Log>, usize) {
    let robot = common::lwr4();
    let n = robot.dof();
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let points = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4];
    let mut traj = JointTrajectory::new(&points, n, &kv, &vec![2.0; n], 0.0).unwrap();
    let mut chi = robot.parameters();
    if let Some(f) = fvm1 {
        chi[1] = f; // Fvm of joint 1: negative feeds energy in
    }
    let plant_robot = robot.with_parameters(&chi).unwrap();
    let mut ctc =
        ComputedTorque::with_omega(robot.clone(), &vec![omega; n], &vec![1.0; n], FrictionCompensation::Desired)
            .unwrap();
    let mut plant = AnalyticPlant::new(plant_robot, Integrator::TimeStepping, 1, 1e-3).unwrap();
    let tau_max = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let cfg = SimConfig::new(1e-3, 1.0, tau_max, qd_max);
    (sim::simulate(&mut traj, &mut ctc, &mut plant, &cfg), n)
}

#[test]
fn summary_figures_are_the_logs() {
    let (out, n) = joint_run(60.0, None);
    let log = out.unwrap();
    let s = Summary::of(&log);
    assert_eq!(s.samples, log.len);
    for j in 0..n {
        let e: Vec<f64> = (0..log.len).map(|k| log.e[k * n + j]).collect();
        let max = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
        assert_eq!(s.max_position_error[j], max);
        assert!((s.rms_position_error[j] - rms).abs() <= 1e-14 * rms);
    }
    let d = decimate(&log, 10);
    assert_eq!(d.len, log.len.div_ceil(10));
    assert_eq!(&d.q[n..2 * n], &log.q[10 * n..11 * n]);
    assert_eq!(d.t[3], log.t[30]);
}

#[test]
fn a_diverging_run_is_a_failed_row_with_its_partial_summary() {
    let (out, _) = joint_run(60.0, Some(-2000.0));
    let row = Outcome::of(out, 0, 0.0);
    assert_eq!(row.status, Status::Failed);
    assert!(row.message.contains("diverged"), "{}", row.message);
    assert_eq!(row.joint, Some(0));
    assert!(row.summary.samples > 0 && row.summary.samples < 1001);
    assert!(row.log.is_none());
    let (ok, _) = joint_run(60.0, None);
    let row = Outcome::of(ok, 1, 0.0);
    assert_eq!((row.status, row.message.as_str()), (Status::Ok, ""));
    assert_eq!(row.log.unwrap().len, 1001);
}

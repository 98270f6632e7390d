//! The batch runner: rows in order, cancellation between runs, figures equal to
//! a direct computation, decimated logs, failures as rows.

mod common;

use std::sync::atomic::Ordering;

use lwrsim_core::batch::{
    decimate, pairwise_sum, run_parallel, Batch, Control, ControllerSpec, LentPlant, Outcome, PlantSpec, ReferenceSpec,
    RunSpec, Status, Summary,
};
use lwrsim_core::control::{ComputedTorque, FrictionCompensation, Pid};
use lwrsim_core::plant::{AnalyticPlant, Integrator, Plant};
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

/// A two-point joint trajectory at half the robot's speed limits.
fn two_point_trajectory(robot: &lwrsim_core::Robot) -> JointTrajectory {
    let n = robot.dof();
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let points = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4];
    JointTrajectory::new(&points, n, &kv, &vec![2.0; n], 0.0).unwrap()
}

fn joint_run(omega: f64, fvm1: Option<f64>) -> (lwrsim_core::Result<sim::Log>, usize) {
    let robot = common::lwr4();
    let n = robot.dof();
    let mut traj = two_point_trajectory(&robot);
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

/// A plant of the caller's pool, lent to the batch (as the binding lends its MuJoCo plants).
struct Pooled(AnalyticPlant);

impl LentPlant for Pooled {
    fn plant(&mut self) -> &mut dyn Plant {
        &mut self.0
    }
}

/// The batch builds each run as one would by hand: the model and plant parameters
/// applied, the limits of the plant's robot, the delay; a pooled plant gives the
/// same run; settings a run cannot have are refused rows.
#[test]
fn a_batch_run_is_the_run_built_by_hand() {
    let robot = common::lwr4();
    let n = robot.dof();
    let traj = two_point_trajectory(&robot);
    let (omega, zeta) = (vec![40.0; n], vec![1.0; n]);
    let ctc = ComputedTorque::with_omega(robot.clone(), &omega, &zeta, FrictionCompensation::Desired).unwrap();
    let pid = Pid::new(&vec![100.0; n], &vec![0.0; n], &vec![10.0; n], 50.0, None, None).unwrap();
    let plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    let scaled = |s: f64| -> Vec<f64> { robot.parameters().iter().map(|x| x * s).collect() };
    let (chi_model, chi_plant) = (scaled(1.1), scaled(0.95));

    let run = |controller, plant, model_parameters: Option<Vec<f64>>, plant_parameters: Option<Vec<f64>>| RunSpec {
        reference: 0,
        controller,
        plant,
        ts: 1e-3,
        duration: 0.5,
        delay_samples: 2,
        model_parameters,
        plant_parameters,
        sensors: None,
    };
    let runs = vec![
        run(0, 0, Some(chi_model.clone()), Some(chi_plant.clone())),
        run(1, 0, Some(chi_model.clone()), None),
        run(0, 1, None, Some(chi_plant.clone())),
        run(0, 1, None, None),
        run(0, 0, Some(vec![1.0; 3]), None),
    ];
    let batch: Batch<Pooled> = Batch::new(
        vec![ReferenceSpec::Joint(traj.clone())],
        vec![ControllerSpec::ComputedTorque(Box::new(ctc)), ControllerSpec::Pid(Box::new(pid))],
        vec![PlantSpec::Analytic(Box::new(plant.clone())), PlantSpec::Mujoco],
        runs.clone(),
        1,
    );
    assert_eq!(batch.workers(Some(2)).unwrap_err().to_string(), "runs on the MuJoCo plant need mujoco_plants");
    assert_eq!(batch.run(3).message, "no MuJoCo plant was given to the batch");
    let pool = vec![Pooled(plant.clone()), Pooled(plant.clone())];
    let batch = batch.with_mujoco(robot.clone(), pool);
    assert_eq!(batch.workers(None).unwrap(), Some(2));
    assert_eq!(batch.workers(Some(8)).unwrap(), Some(2));
    let rows = batch.run_all(Some(2), &Control::default()).unwrap();
    let rows: Vec<Outcome> = rows.into_iter().map(|r| r.unwrap()).collect();

    // By hand: the re-parameterised model and robot, the plant robot's limits, the delay.
    let by_hand = |model_parameters: Option<&[f64]>, plant_parameters: Option<&[f64]>| {
        let model = model_parameters.map_or(robot.clone(), |chi| robot.with_parameters(chi).unwrap());
        let mut ctc = ComputedTorque::with_omega(model, &omega, &zeta, FrictionCompensation::Desired).unwrap();
        let plant_robot = plant_parameters.map_or(robot.clone(), |chi| robot.with_parameters(chi).unwrap());
        let tau_max = plant_robot.joints().iter().map(|j| j.limits.tau_max).collect();
        let qd_max = plant_robot.joints().iter().map(|j| j.limits.qd_max).collect();
        let mut plant = AnalyticPlant::new(plant_robot, Integrator::TimeStepping, 1, 1e-3).unwrap();
        let mut cfg = SimConfig::new(1e-3, 0.5, tau_max, qd_max);
        cfg.delay_samples = 2;
        sim::simulate(&mut traj.clone(), &mut ctc, &mut plant, &cfg).unwrap()
    };
    let expected = by_hand(Some(&chi_model), Some(&chi_plant));
    assert_eq!(rows[0].status, Status::Ok, "{}", rows[0].message);
    assert_eq!(rows[0].summary, Summary::of(&expected));
    assert_eq!(rows[0].log.as_ref().unwrap().q, expected.q);
    assert_eq!(rows[0].log.as_ref().unwrap().tau_cmd, expected.tau_cmd);

    assert_eq!(rows[1].status, Status::Refused);
    assert_eq!(rows[1].message, "model parameters are for a computed-torque controller's model");
    assert_eq!(rows[2].status, Status::Refused);
    assert_eq!(rows[2].message, "plant parameters per run are for the analytic plant");

    // The pooled plant steps as the analytic plant it is.
    let expected = by_hand(None, None);
    assert_eq!(rows[3].status, Status::Ok, "{}", rows[3].message);
    assert_eq!(rows[3].log.as_ref().unwrap().q, expected.q);

    assert_eq!(rows[4].status, Status::Refused);
    assert!(rows[4].message.starts_with("the controller's model: "), "{}", rows[4].message);
}

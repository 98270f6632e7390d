//! The closed loop: delay line and hold, clipping and its count, divergence and
//! reference failures stopping the run with time and joint, tracking of the joint
//! scenario with a matched model.

mod common;

use lwrsim_core::control::{ComputedTorque, Controller, FrictionCompensation, Pid};
use lwrsim_core::plant::{AnalyticPlant, Integrator, Measurement, Plant};
use lwrsim_core::sim::{self, Reference, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;
use lwrsim_core::Error;

/// Commands 1, 2, 3, ... (k + 1 at sample k) on every joint.
struct Counter(f64);

impl Controller for Counter {
    fn reset(&mut self) {
        self.0 = 0.0;
    }
    fn command(&mut self, _: &[f64], _: &[f64], _: &[f64], _: &Measurement, tau: &mut [f64]) {
        self.0 += 1.0;
        tau.iter_mut().for_each(|t| *t = self.0);
    }
}

/// Records the torques it is stepped with.
struct Recorder {
    meas: Measurement,
    seen: Vec<f64>,
}

impl Plant for Recorder {
    fn dof(&self) -> usize {
        1
    }
    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> lwrsim_core::Result<()> {
        self.meas.q.copy_from_slice(q0);
        self.meas.qd.copy_from_slice(qd0);
        Ok(())
    }
    fn step(&mut self, tau: &[f64], _dt: f64) -> lwrsim_core::Result<()> {
        self.seen.push(tau[0]);
        Ok(())
    }
    fn measurement(&self) -> &Measurement {
        &self.meas
    }
}

fn hold() -> JointTrajectory {
    JointTrajectory::new(&[0.0, 0.0], 1, &[1.0], &[1.0], 0.0).unwrap()
}

#[test]
fn delay_line_and_clipping() {
    for d in [0usize, 1, 3] {
        let mut plant = Recorder { meas: Measurement::zeros(1), seen: vec![] };
        let mut cfg = SimConfig::new(1e-3, 9e-3, vec![6.5], vec![1.0]);
        cfg.delay_samples = d;
        let log = sim::simulate(&mut hold(), &mut Counter(0.0), &mut plant, &cfg).unwrap();
        assert_eq!(log.len, 10);
        // Clipped at 6.5 from the 7th command on: 4 samples.
        let cmd: Vec<f64> = (1..=10).map(|k| (k as f64).min(6.5)).collect();
        assert_eq!(log.tau_ctrl, (1..=10).map(|k| k as f64).collect::<Vec<_>>());
        assert_eq!(log.tau_cmd, cmd);
        assert_eq!(log.clip_count, vec![4]);
        assert_eq!(log.clipped.iter().filter(|c| **c).count(), 4);
        // Applied at k: the command of k - d, the first command before that.
        let applied: Vec<f64> = (0..10).map(|k| cmd[k.max(d) - d]).collect();
        assert_eq!(log.tau_applied, applied, "delay {d}");
        // The plant is stepped with the applied command, not after the last sample.
        assert_eq!(plant.seen, applied[..9].to_vec());
    }
}

#[test]
fn divergence_stops_with_time_and_joint_and_no_nan() {
    // Absurd PID gains at 1 ms with one period of delay: unstable.
    let robot = common::lwr4();
    let mut gains = [0.0; 7];
    gains[2] = 1e7;
    let mut pid = Pid::new(&gains, &[0.0; 7], &[0.0; 7], 50.0, None, Some(robot.clone())).unwrap();
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    let points = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.1, 0.6, 0.2, -0.9, 0.1, 0.6, 0.1];
    let mut traj = JointTrajectory::new(&points, 7, &[1.0; 7], &[2.0; 7], 0.0).unwrap();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let cfg = SimConfig::new(1e-3, 2.0, vec![f64::INFINITY; 7], qd_max);
    let err = match sim::simulate(&mut traj, &mut pid, &mut plant, &cfg) {
        Err(Error::Simulation(e)) => e,
        other => panic!("expected a run error, got {other:?}"),
    };
    let msg = err.to_string();
    assert_eq!(err.joint, Some(2), "{msg}");
    assert!(msg.starts_with("at t = ") && msg.contains("joint 3") && msg.contains("diverged"), "{msg}");
    assert!(err.time > 0.0 && err.time < 2.0);
    let log = &err.log;
    assert_eq!(log.t.len(), log.len);
    assert_eq!(log.q.len(), 7 * log.len);
    for col in [&log.q, &log.qd, &log.tau_cmd, &log.tau_s, &log.e] {
        assert!(col.iter().all(|x| x.is_finite()));
    }
}

struct Failing;

impl Reference for Failing {
    fn dof(&self) -> usize {
        1
    }
    fn duration(&self) -> f64 {
        1.0
    }
    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> lwrsim_core::Result<()> {
        if t > 0.0105 {
            return Err(Error::Trajectory("IGM did not converge".into()));
        }
        (q[0], qd[0], qdd[0]) = (0.0, 0.0, 0.0);
        Ok(())
    }
}

#[test]
fn reference_failure_stops_the_run() {
    let mut plant = Recorder { meas: Measurement::zeros(1), seen: vec![] };
    let cfg = SimConfig::new(1e-3, 1.0, vec![1.0], vec![1.0]);
    match sim::simulate(&mut Failing, &mut Counter(0.0), &mut plant, &cfg) {
        Err(Error::Simulation(e)) => {
            assert_eq!(e.log.len, 11);
            assert!(e.to_string().contains("t = 0.011000 s: reference: IGM did not converge"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let cfg = SimConfig::new(0.0, 1.0, vec![1.0], vec![1.0]);
    assert!(matches!(sim::simulate(&mut Failing, &mut Counter(0.0), &mut plant, &cfg), Err(Error::Config(_))));
    // A controller built for another robot is refused before the loop.
    let mut pid = Pid::new(&[1.0; 2], &[0.0; 2], &[0.0; 2], 50.0, None, None).unwrap();
    let cfg = SimConfig::new(1e-3, 1.0, vec![1.0], vec![1.0]);
    match sim::simulate(&mut Failing, &mut pid, &mut plant, &cfg) {
        Err(Error::Config(e)) => assert!(e.contains("the controller has 2 joints, the plant 1"), "{e}"),
        other => panic!("{other:?}"),
    }
    let mut cfg = SimConfig::new(1e-3, 1e-2, vec![1.0], vec![1.0]);
    cfg.delay_samples = 11;
    assert!(sim::simulate(&mut Failing, &mut Counter(0.0), &mut plant, &cfg)
        .unwrap_err()
        .to_string()
        .contains("delay_samples"));
}

#[test]
fn joint_scenario_tracks_within_the_expected_errors() {
    // LWR, degree-5 through 3 points, computed torque with the plant's own model
    // (friction included, Coulomb compensated on q̇_d), ω = 2π·10 rad/s, ζ = 1,
    // Ts = 1 ms, delay 1, on the default plant (exact Coulomb friction).
    // docs/model.md §22 expects 1e-4 rad and 1e-3 rad/s; measured 5e-6 rad, 2e-4 rad/s.
    let robot = common::lwr4();
    let points = [
        0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4, -0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3,
    ];
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let mut traj = JointTrajectory::new(&points, 7, &kv, &[2.0; 7], 0.0).unwrap();
    let omega = 2.0 * std::f64::consts::PI * 10.0;
    let mut ctc =
        ComputedTorque::with_omega(robot.clone(), &[omega; 7], &[1.0; 7], FrictionCompensation::Desired).unwrap();
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    let tau_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let cfg = SimConfig::new(1e-3, traj.duration() + 0.5, tau_max, qd_max);
    let log = sim::simulate(&mut traj, &mut ctc, &mut plant, &cfg).unwrap();
    let e = log.e.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let ed = log.ed.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    eprintln!("joint scenario (time stepping, friction=desired): max |e| = {e:e} rad, max |ed| = {ed:e} rad/s");
    assert!(e <= 1e-4 && ed <= 1e-3, "{e:e} {ed:e}");
    assert_eq!(log.clip_count, vec![0; 7]);
}

#[test]
fn huge_durations_and_delays_are_refused_before_allocation() {
    // 1e300 / Ts used to saturate and wrap to 0 samples; 1e-12 s asked for terabytes.
    for (ts, duration, delay, field) in [
        (1e-3, 1e300, 1, "timing.duration"),
        (1e-12, 10.0, 1, "timing.duration"),
        (1e-3, 10.0, 100_000, "timing.delay_samples"),
    ] {
        let mut plant = Recorder { meas: Measurement::zeros(1), seen: vec![] };
        let mut cfg = SimConfig::new(ts, duration, vec![6.5], vec![1.0]);
        cfg.delay_samples = delay;
        match sim::simulate(&mut hold(), &mut Counter(0.0), &mut plant, &cfg) {
            Err(Error::Config(e)) => assert!(e.starts_with(field), "{e}"),
            other => panic!("expected a configuration error naming {field}, got {other:?}"),
        }
        assert!(plant.seen.is_empty());
    }
}

#[test]
fn the_check_hook_runs_every_few_thousand_samples_and_can_stop_the_run() {
    let mut plant = Recorder { meas: Measurement::zeros(1), seen: vec![] };
    let cfg = SimConfig::new(1e-3, 9.0, vec![1e9], vec![1.0]);
    let mut calls = vec![];
    let out = sim::simulate_checked(&mut hold(), &mut Counter(0.0), &mut plant, &cfg, &mut |k, rows| {
        calls.push((k, rows));
        if k >= 2 * sim::CHECK_EVERY {
            Err("interrupted".into())
        } else {
            Ok(())
        }
    });
    assert_eq!(calls, vec![(0, 9001), (sim::CHECK_EVERY, 9001), (2 * sim::CHECK_EVERY, 9001)]);
    match out {
        Err(Error::Simulation(e)) => {
            assert_eq!(e.message, "interrupted");
            assert_eq!(e.log.len, 2 * sim::CHECK_EVERY);
        }
        other => panic!("expected the run to stop, got {other:?}"),
    }
}

#[test]
fn limits_are_the_given_ones_else_the_plants_else_the_controller_models() {
    use lwrsim_core::sim::{resolve_limits, PlantLimits};
    let robot = common::lwr4_with_tool(0.0);
    let file_tau: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let file_qd: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let (t, q) = resolve_limits(7, None, None, PlantLimits::Robot(&robot), None).unwrap();
    assert_eq!((t, q), (file_tau.clone(), file_qd.clone()));
    // A given value wins, a stated tau_max without qd_max leaves the speed unbounded.
    let stated = PlantLimits::Stated { tau_max: vec![5.0; 7], qd_max: None };
    let (t, q) = resolve_limits(7, None, Some(vec![2.0; 7]), stated, Some(&robot)).unwrap();
    assert_eq!((t, q), (vec![5.0; 7], vec![2.0; 7]));
    let (t, _) = resolve_limits(7, None, None, PlantLimits::Unknown, Some(&robot)).unwrap();
    assert_eq!(t, file_tau);
    let e = resolve_limits(7, None, None, PlantLimits::Unknown, None).unwrap_err();
    assert!(e.to_string().contains("tau_max is unknown"), "{e}");
    let e = resolve_limits(7, Some(vec![1.0; 6]), None, PlantLimits::Robot(&robot), None).unwrap_err();
    assert_eq!(e.to_string(), "tau_max must have 7 entries (one per joint), got 6");
}

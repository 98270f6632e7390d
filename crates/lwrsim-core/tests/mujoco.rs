//! The MuJoCo plant's rules without MuJoCo: the step mode, the limit test, the
//! sensor torque's coefficients and the sequence of MuJoCo calls of a period
//! (against an engine that records them). The numbers against MuJoCo itself
//! are tests/test_mujoco_plant.py.

mod common;

use common::lwr4;
use lwrsim_core::mujoco::{beyond_limits, period_steps, Coefficients, Engine, MujocoPlant, Owner, Settings, StepMode};
use lwrsim_core::plant::{Measurement, Plant};
use lwrsim_core::Error;

#[test]
fn step_mode_follows_integrator_and_acceleration() {
    assert_eq!(StepMode::choose(true, "state").unwrap(), StepMode::Rk4);
    assert_eq!(StepMode::choose(false, "state").unwrap(), StepMode::Split);
    assert_eq!(StepMode::choose(false, "step").unwrap(), StepMode::Step);
    assert!(StepMode::choose(true, "step").unwrap_err().to_string().contains("needs an Euler-type integrator"));
    assert!(StepMode::choose(false, "end").unwrap_err().to_string().contains("expected 'state' or 'step', got 'end'"));
    for m in [StepMode::Rk4, StepMode::Split, StepMode::Step] {
        assert_eq!(StepMode::parse(m.as_str()).unwrap(), m);
    }
    assert!(StepMode::parse("euler").is_err());
}

#[test]
fn the_period_sets_the_mujoco_step() {
    assert_eq!(period_steps(None, None, 1e-3).unwrap(), (1e-3, 1));
    assert_eq!(period_steps(None, Some(4), 1e-3).unwrap(), (1e-3 / 4.0, 4));
    assert_eq!(period_steps(Some(2.5e-4), None, 1e-3).unwrap(), (2.5e-4, 4));
    assert_eq!(period_steps(Some(5e-4), Some(2), 1e-3).unwrap(), (5e-4, 2));
    assert!(period_steps(Some(3e-4), None, 1e-3)
        .unwrap_err()
        .to_string()
        .contains("not a whole number of MuJoCo steps"));
    assert!(period_steps(Some(2e-4), Some(2), 1e-3).unwrap_err().to_string().contains("differs from timestep"));
    assert!(period_steps(None, None, 0.0).unwrap_err().to_string().contains("dt: expected a finite number > 0"));
    assert!(period_steps(None, None, f64::NAN).is_err());
}

#[test]
fn beyond_limits_includes_not_a_number() {
    assert!(!beyond_limits(&[0.0, 1.0], &[-1.0, -1.0], &[1.0, 1.0]));
    assert!(beyond_limits(&[0.0, 1.5], &[-1.0, -1.0], &[1.0, 1.0]));
    assert!(beyond_limits(&[f64::NAN], &[-1.0], &[1.0]));
}

#[test]
fn sliding_friction_gives_the_motor_friction() {
    let robot = lwr4();
    let c = Coefficients::of(&robot, true);
    let n = robot.dof();
    // Sliding forward: MuJoCo's friction force sits on its bound -(Fcm + Fcl).
    let f: Vec<f64> = robot.joints().iter().map(|j| -(j.params.fcm + j.params.fcl)).collect();
    let (tau_a, qdd, qd) = (vec![10.0; n], vec![2.0; n], vec![1.0; n]);
    let mut ts = vec![0.0; n];
    c.sensor_torques(&tau_a, &qdd, &qd, &f, &mut ts);
    for (j, joint) in robot.joints().iter().enumerate() {
        let p = &joint.params;
        let expected = 10.0 - p.ia * 2.0 - (p.fvm + p.fcm) + p.offl;
        assert!((ts[j] - expected).abs() <= 1e-12 * expected.abs().max(1.0), "joint {j}");
    }
    let off = Coefficients::of(&robot, false);
    assert!(off.fvm.iter().chain(&off.motor_share).all(|&x| x == 0.0));
    assert_eq!(off.ia, c.ia);
}

/// Records the MuJoCo calls; the state stays at zero (inside the limits).
struct Recorder {
    calls: Vec<String>,
    zeros: Vec<f64>,
    ctrl: Vec<f64>,
}

impl Engine for Recorder {
    fn step(&mut self) {
        self.calls.push("step".into());
    }
    fn step1(&mut self) {
        self.calls.push("step1".into());
    }
    fn step2(&mut self) {
        self.calls.push("step2".into());
    }
    fn forward(&mut self) {
        self.calls.push("forward".into());
    }
    fn acceleration_stage(&mut self) {
        self.calls.push("acc".into());
    }
    fn apply_wrenches(&mut self, t: f64) {
        self.calls.push(format!("w{t}"));
    }
    fn any_warning(&self) -> bool {
        false
    }
    fn ctrl(&mut self) -> &mut [f64] {
        &mut self.ctrl
    }
    fn qpos(&self) -> &[f64] {
        &self.zeros
    }
    fn qvel(&self) -> &[f64] {
        &self.zeros
    }
    fn qacc(&self) -> &[f64] {
        &self.zeros
    }
    fn qfrc_actuator(&self) -> &[f64] {
        &self.zeros
    }
    fn qfrc_constraint(&self) -> &[f64] {
        &self.zeros
    }
}

struct TwoSteps;

impl Owner for TwoSteps {
    fn reset(&mut self, _q0: &[f64], _qd0: &[f64], _meas: &mut Measurement) -> Result<(), Error> {
        Ok(())
    }
    fn start_period(&mut self, _dt: f64) -> Result<usize, Error> {
        Ok(2)
    }
    fn measurement_beyond_limit(&mut self, _meas: &mut Measurement) -> Result<(), Error> {
        Err(Error::Plant("not expected".into()))
    }
    fn warning_error(&self, t: f64) -> Error {
        Error::Plant(format!("warning at {t}"))
    }
    fn bad_torque_error(&self, t: f64, _tau: &[f64]) -> Error {
        Error::Plant(format!("bad torque at {t}"))
    }
}

fn calls_of_one_period(mode: StepMode) -> Vec<String> {
    let robot = lwr4();
    let n = robot.dof();
    let engine = Recorder { calls: Vec::new(), zeros: vec![0.0; n], ctrl: vec![0.0; n] };
    let settings =
        Settings { mode, coefficients: Coefficients::of(&robot, true), q_min: vec![-1.0; n], q_max: vec![1.0; n] };
    let mut plant = MujocoPlant::new(engine, TwoSteps, settings).unwrap();
    plant.reset(&vec![0.0; n], &vec![0.0; n]).unwrap();
    plant.step(&vec![1.0; n], 0.5).unwrap();
    assert!(plant.step(&[f64::INFINITY; 7], 0.5).unwrap_err().to_string().contains("bad torque at 0.5"));
    plant.engine().calls.clone()
}

#[test]
fn each_mode_makes_its_sequence_of_mujoco_calls() {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    assert_eq!(calls_of_one_period(StepMode::Rk4), s(&["w0", "step", "w0.25", "step", "forward"]));
    assert_eq!(
        calls_of_one_period(StepMode::Split),
        s(&["w0", "step2", "step1", "w0.25", "step2", "step1", "w0.5", "acc"])
    );
    assert_eq!(calls_of_one_period(StepMode::Step), s(&["w0", "step", "w0.25", "step"]));
}

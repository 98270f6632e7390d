//! Sensor models and external wrenches in the core: the Butterworth design's
//! gains at DC, the cutoff and Nyquist; the encoder step; the loop feeding the
//! controller sensed values and logging both; a controller's failure message;
//! the wrench torques against Jᵀ w from the kinematics.

mod common;

use lwrsim_core::control::Controller;
use lwrsim_core::dynamics::Data;
use lwrsim_core::kinematics;
use lwrsim_core::load::{Body, ExternalLoad, ExternalWrench, Profile};
use lwrsim_core::plant::{AnalyticPlant, Integrator, Measurement};
use lwrsim_core::sensors::{butterworth2, SensorConfig, Sensors, VelocityEstimate};
use lwrsim_core::sim::{self, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;
use lwrsim_core::Error;

fn gain(c: [f64; 5], w: f64) -> f64 {
    // |H(e^{jw})| of (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²).
    let (cos, sin) = (w.cos(), w.sin());
    let (cos2, sin2) = ((2.0 * w).cos(), (2.0 * w).sin());
    let num = ((c[0] + c[1] * cos + c[2] * cos2).powi(2) + (c[1] * sin + c[2] * sin2).powi(2)).sqrt();
    let den = ((1.0 + c[3] * cos + c[4] * cos2).powi(2) + (c[3] * sin + c[4] * sin2).powi(2)).sqrt();
    num / den
}

#[test]
fn butterworth_gains() {
    let (fc, ts) = (40.0, 1e-3);
    let c = butterworth2(fc, ts);
    assert!((gain(c, 0.0) - 1.0).abs() < 1e-14);
    assert!(gain(c, std::f64::consts::PI) < 1e-14);
    let at_fc = gain(c, 2.0 * std::f64::consts::PI * fc * ts);
    assert!((at_fc - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "{at_fc}");
}

#[test]
fn encoder_step_and_first_sample() {
    let n = 2;
    let step = 2.0 * std::f64::consts::PI / 1000.0;
    let mut cfg = SensorConfig::exact(n);
    cfg.encoder_step = Some(vec![step; n]);
    cfg.velocity = VelocityEstimate::LowPass { fc: 10.0 };
    let mut s = Sensors::new(&cfg, n, 1e-3).unwrap();
    let mut m = Measurement::zeros(n);
    m.q = vec![0.0123, -0.5];
    m.qd = vec![0.7, -0.2];
    let out = s.sense(&m).clone();
    for j in 0..n {
        assert_eq!(out.q[j], step * (m.q[j] / step).round());
        assert!((out.q[j] - m.q[j]).abs() <= step / 2.0);
        assert_eq!(out.qd[j], m.qd[j]); // the filter starts on the true velocity
    }
    assert!(Sensors::new(&SensorConfig { torque_fc: Some(600.0), ..cfg.clone() }, n, 1e-3).is_err());
}

struct Nan;

impl Controller for Nan {
    fn reset(&mut self) {}
    fn command(&mut self, _: &[f64], _: &[f64], _: &[f64], _: &Measurement, tau: &mut [f64]) {
        tau.fill(f64::NAN);
    }
    fn failure(&mut self) -> Option<String> {
        Some("controller: out of gains".into())
    }
}

#[test]
fn loop_logs_true_and_sensed_and_reports_failures() {
    let robot = common::lwr4();
    let n = robot.dof();
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let points = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4];
    let tau_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let mut cfg = SimConfig::new(1e-3, 0.2, tau_max, qd_max);
    let mut sc = SensorConfig::exact(n);
    sc.torque_noise = vec![0.1; n];
    sc.seed = 7;
    cfg.sensors = Some(sc);
    let mut ctc = lwrsim_core::control::ComputedTorque::with_omega(
        robot.clone(),
        &[30.0; 7],
        &[1.0; 7],
        lwrsim_core::control::FrictionCompensation::Model,
    )
    .unwrap();
    let mut traj = JointTrajectory::new(&points, n, &kv, &[2.0; 7], 0.0).unwrap();
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    let log = sim::simulate(&mut traj, &mut ctc, &mut plant, &cfg).unwrap();
    assert_eq!(log.q_sensed, log.q); // exact encoders
    let noise: Vec<f64> = log.tau_s_sensed.iter().zip(&log.tau_s).map(|(a, b)| a - b).collect();
    assert!(noise.iter().all(|x| x.abs() < 1.0) && noise.iter().any(|x| x.abs() > 0.05));

    cfg.sensors = None;
    let mut traj = JointTrajectory::new(&points, n, &kv, &[2.0; 7], 0.0).unwrap();
    match sim::simulate(&mut traj, &mut Nan, &mut plant, &cfg) {
        Err(Error::Simulation(e)) => {
            assert_eq!(e.message, "controller: out of gains");
            assert_eq!((e.time, e.joint, e.log.len), (0.0, None, 0));
        }
        other => panic!("expected a run error, got {other:?}"),
    }
}

#[test]
fn wrench_torques_are_jacobian_transpose() {
    let robot = common::lwr4_with_tool(0.078);
    let n = robot.dof();
    let (f, m) = ([3.0, -7.0, 11.0], [0.4, -0.2, 0.9]);
    let w = ExternalWrench { body: Body::Tool, point: [0.0; 3], force: f, moment: m, profile: Profile::Constant };
    let mut load = ExternalLoad::new(&robot, vec![w]).unwrap();
    let mut data = Data::new(&robot);
    let mut rng = common::Rng::new(9);
    for _ in 0..5 {
        let q: Vec<f64> = (0..n).map(|_| rng.uniform(-1.5, 1.5)).collect();
        let mut jac = vec![0.0; 6 * n];
        kinematics::jacobian(&robot, &mut data, &q, &mut jac);
        let mut tau = vec![0.0; n];
        load.add_torques(&robot, &q, 0.0, &vec![0.0; n], &mut tau);
        for j in 0..n {
            // Column-major 6 × n: column j is (v, ω) of joint j.
            let expect: f64 = (0..3).map(|r| jac[6 * j + r] * f[r] + jac[6 * j + 3 + r] * m[r]).sum();
            assert!((tau[j] - expect).abs() < 1e-12, "joint {j}: {} vs {expect}", tau[j]);
        }
    }
    let bad = ExternalWrench { body: Body::Link(7), point: [0.0; 3], force: f, moment: m, profile: Profile::Constant };
    assert!(ExternalLoad::new(&robot, vec![bad]).is_err());
}

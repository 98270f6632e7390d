//! Controllers (docs/model.md §15–§16). PID: the closed-loop response of a unit-inertia joint
//! (exact zero-order-hold plant, one period of delay) equals the closed form
//! z_k = Φ^(k-1) z_1 of the difference equations, derived here; anti-windup clamp;
//! gravity compensation. Computed torque with a perfect model: the error obeys
//! ë + Kv ė + Kp e = 0.

mod common;

use lwrsim_core::control::{ComputedTorque, Controller, FrictionCompensation, Pid};
use lwrsim_core::dynamics::{self, Data};
use lwrsim_core::plant::{AnalyticPlant, Integrator, Measurement};
use lwrsim_core::sim::{self, Reference, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;
use nalgebra::{SMatrix, SVector};

/// q_d = r0 + c t, but reporting q̇_d = 0: the PID's derivative filter then starts
/// from 0 and its transient is part of the response.
struct Ramp {
    r0: f64,
    c: f64,
}

impl Reference for Ramp {
    fn dof(&self) -> usize {
        1
    }
    fn duration(&self) -> f64 {
        10.0
    }
    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> lwrsim_core::Result<()> {
        q[0] = self.r0 + self.c * t;
        qd[0] = 0.0;
        qdd[0] = 0.0;
        Ok(())
    }
}

#[test]
fn pid_matches_the_closed_form_discrete_response() {
    // Unit inertia, no gravity torque (no mass), no friction: q̈ = u. RK4 is exact
    // for a held u (q is quadratic in t), so the plant is the exact ZOH map
    //   q+ = q + Ts v + Ts²/2 u_a,  v+ = v + Ts u_a,  u_a,k = u_{k-1} (delay 1; u_a,0 = u_0).
    let robot = common::single_joint(0.0, 0.0, 1.0 - 1e-6, 0.0, 0.0);
    let (kp, ki, kd, fc, ts) = (400.0, 2000.0, 30.0, 20.0, 1e-3);
    let (r0, c) = (1.0, 0.5);
    let mut pid = Pid::new(&[kp], &[ki], &[kd], fc, None, None).unwrap();
    let mut plant = AnalyticPlant::new(robot, Integrator::Rk4, 1, 1e-3).unwrap();
    let mut cfg = SimConfig::new(ts, 2.0, vec![f64::INFINITY], vec![f64::INFINITY]);
    cfg.q0 = Some(vec![0.0]);
    cfg.qd0 = Some(vec![0.0]);
    let log = sim::simulate(&mut Ramp { r0, c }, &mut pid, &mut plant, &cfg).unwrap();

    // z_k = [q_k, v_k, I_{k-1}, u_{k-1}, vf_{k-1}, r_k, c], k >= 1:
    //   e = r - q; I_k = I_{k-1} + Ts e; vf_k = a vf_{k-1} + (1-a) c;
    //   u_k = Kp e + Ki I_k + Kd (vf_k - v).
    let a = (-2.0 * std::f64::consts::PI * fc * ts).exp();
    let mut phi = SMatrix::<f64, 7, 7>::zeros();
    // e row: [-1, 0, 0, 0, 0, 1, 0]; I_k row: e Ts + I_{k-1}; vf_k row: a vf + (1-a) c.
    let e = [-1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let mut i_row = [0.0; 7];
    let mut vf_row = [0.0; 7];
    let mut u_row = [0.0; 7];
    for j in 0..7 {
        i_row[j] = ts * e[j];
    }
    i_row[2] += 1.0;
    vf_row[4] = a;
    vf_row[6] = 1.0 - a;
    for j in 0..7 {
        u_row[j] = kp * e[j] + ki * i_row[j] + kd * vf_row[j];
    }
    u_row[1] -= kd;
    phi[(0, 0)] = 1.0;
    phi[(0, 1)] = ts;
    phi[(0, 3)] = ts * ts / 2.0;
    phi[(1, 1)] = 1.0;
    phi[(1, 3)] = ts;
    for j in 0..7 {
        phi[(2, j)] = i_row[j];
        phi[(3, j)] = u_row[j];
        phi[(4, j)] = vf_row[j];
    }
    phi[(5, 5)] = 1.0;
    phi[(5, 6)] = ts;
    phi[(6, 6)] = 1.0;
    // First sample: e0 = r0, I0 = Ts r0, vf0 = 0 (q̇_d reported 0), u0 applied at once.
    let u0 = kp * r0 + ki * ts * r0;
    let z1 = SVector::<f64, 7>::from_column_slice(&[ts * ts / 2.0 * u0, ts * u0, ts * r0, u0, 0.0, r0 + ts * c, c]);
    let mut worst = 0.0f64;
    let mut pk = SMatrix::<f64, 7, 7>::identity();
    for k in 1..log.len {
        let z = pk * z1; // Φ^(k-1) z_1
        worst = worst.max((log.q[k] - z[0]).abs()).max((log.qd[k] - z[1]).abs());
        pk = phi * pk;
    }
    // Both are the same recurrence in floating point, evaluated differently
    // (matrix powers vs the loop): agreement to rounding, 1e-9 on values of order 1.
    assert!(worst < 1e-9, "PID response differs from the closed form by {worst:e}");
    // And the loop settles on the ramp (type 2 thanks to the integral).
    let last = log.len - 1;
    assert!((log.q[last] - (r0 + c * log.t[last])).abs() < 1e-4);
}

#[test]
fn pid_integral_is_clamped() {
    let mut pid = Pid::new(&[0.0, 0.0], &[1.0, 1.0], &[0.0, 0.0], 50.0, Some(&[0.05, 10.0]), None).unwrap();
    pid.set_period(1e-2);
    pid.reset();
    let m = Measurement::zeros(2);
    let mut tau = [0.0; 2];
    for k in 1..=20 {
        pid.command(&[1.0, -1.0], &[0.0; 2], &[0.0; 2], &m, &mut tau);
        // I_k = Ts k e, clamped at ±i_max.
        assert!((pid.integral()[0] - (0.01 * k as f64).min(0.05)).abs() < 1e-15);
        assert!((pid.integral()[1] + 0.01 * k as f64).abs() < 1e-15);
        assert!((tau[0] - pid.integral()[0]).abs() < 1e-15);
    }
}

#[test]
fn pid_gravity_compensation_adds_g_of_the_measured_q() {
    let robot = common::lwr4();
    let mut data = Data::new(&robot);
    let mut pid = Pid::new(&[0.0; 7], &[0.0; 7], &[0.0; 7], 50.0, None, Some(robot.clone())).unwrap();
    let mut m = Measurement::zeros(7);
    m.q = vec![0.1, 0.7, -0.2, -1.1, 0.3, 0.5, 0.0];
    let mut tau = [0.0; 7];
    pid.command(&[0.0; 7], &[0.0; 7], &[0.0; 7], &m, &mut tau);
    let g = dynamics::gravity(&robot, &mut data, &m.q);
    for j in 0..7 {
        assert!((tau[j] - g[j]).abs() < 1e-12);
    }
}

#[test]
fn computed_torque_error_follows_the_linear_law() {
    // Perfect model, no delay, RK4 plant, friction off in model and plant: the
    // error obeys ë + Kv ė + Kp e = 0 up to the hold (O(ω Ts) of the error).
    // ζ = 1: e(t) = (e0 + (ė0 + ω e0) t) exp(-ω t).
    let robot = common::frictionless(&common::lwr4());
    let omega = 20.0;
    let ts = 1e-4;
    let points = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4];
    let mut traj = JointTrajectory::new(&points, 7, &[1.0; 7], &[2.0; 7], 0.0).unwrap();
    let mut ctc =
        ComputedTorque::with_omega(robot.clone(), &[omega; 7], &[1.0; 7], FrictionCompensation::Model).unwrap();
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::Rk4, 1, 1e-3).unwrap();
    let e0 = [0.02, -0.01, 0.015, 0.01, -0.02, 0.01, 0.03];
    let ed0 = [0.0, 0.1, -0.05, 0.0, 0.05, 0.0, -0.1];
    let q0: Vec<f64> = (0..7).map(|j| points[j] - e0[j]).collect();
    let qd0: Vec<f64> = (0..7).map(|j| -ed0[j]).collect();
    let mut cfg = SimConfig::new(ts, 0.5, vec![f64::INFINITY; 7], vec![f64::INFINITY; 7]);
    cfg.delay_samples = 0;
    cfg.q0 = Some(q0);
    cfg.qd0 = Some(qd0);
    let log = sim::simulate(&mut traj, &mut ctc, &mut plant, &cfg).unwrap();
    let mut worst = 0.0f64;
    for k in 0..log.len {
        let t = log.t[k];
        for j in 0..7 {
            let want = (e0[j] + (ed0[j] + omega * e0[j]) * t) * (-omega * t).exp();
            worst = worst.max((log.e[k * 7 + j] - want).abs());
        }
    }
    // Initial error 0.03 rad; the hold lags the command by Ts/2 on average, which
    // perturbs the response by about ω Ts / 2 = 1e-3 of it: 5e-5 rad bound.
    eprintln!("computed torque: worst deviation from the linear law {worst:e} rad");
    assert!(worst < 5e-5, "{worst:e}");
}

#[test]
fn computed_torque_friction_options() {
    // The three options differ exactly by the friction terms.
    let robot = common::lwr4();
    let mut m = Measurement::zeros(7);
    m.q = vec![0.1, 0.7, -0.2, -1.1, 0.3, 0.5, 0.0];
    m.qd = vec![0.3, -0.2, 0.0, 0.5, -0.1, 0.2, 0.4];
    let qd_d = [0.2, 0.1, -0.3, 0.5, 0.0, 0.1, 0.3];
    let mut out = [[0.0; 7]; 3];
    for (i, f) in
        [FrictionCompensation::Model, FrictionCompensation::Desired, FrictionCompensation::None].iter().enumerate()
    {
        let mut c = ComputedTorque::new(robot.clone(), &[100.0; 7], &[20.0; 7], *f).unwrap();
        c.command(&m.q.clone(), &qd_d, &[0.1; 7], &m, &mut out[i]);
    }
    for (j, joint) in robot.joints().iter().enumerate() {
        let p = &joint.params;
        let fr = |v: f64| (p.fvm + p.fvl) * v + (p.fcm + p.fcl) * dynamics::sign(v);
        assert!((out[0][j] - out[2][j] - fr(m.qd[j])).abs() < 1e-10, "joint {j}");
        assert!((out[1][j] - out[2][j] - fr(qd_d[j])).abs() < 1e-10, "joint {j}");
    }
}

#[test]
fn bad_gains_are_refused() {
    let robot = common::lwr4();
    let e = ComputedTorque::new(robot.clone(), &[1.0; 6], &[1.0; 7], FrictionCompensation::Model).unwrap_err();
    assert!(e.to_string().contains("kp must have 7"));
    let mut kv = [1.0; 7];
    kv[4] = -1.0;
    let e = ComputedTorque::new(robot, &[1.0; 7], &kv, FrictionCompensation::Model).unwrap_err();
    assert!(e.to_string().contains("kv[4] (joint 5)"));
    assert!(Pid::new(&[1.0], &[1.0], &[1.0], 0.0, None, None).unwrap_err().to_string().contains("fc"));
    assert!(FrictionCompensation::parse("sign").unwrap_err().to_string().contains("\"model\""));
}

/// Computed torque skips its IDM when (q, q̇, w) are bit for bit the last call's
/// (an arm held at rest on a constant reference): every command equals that of a
/// fresh controller given the same inputs, repeated or not.
#[test]
fn computed_torque_repeats_give_the_fresh_command() {
    let robot = common::lwr4();
    let make = || ComputedTorque::new(robot.clone(), &[100.0; 7], &[20.0; 7], FrictionCompensation::Desired).unwrap();
    let meas = |q: [f64; 7], qd: [f64; 7]| Measurement {
        q: q.to_vec(),
        qd: qd.to_vec(),
        qdd: vec![0.0; 7],
        tau_s: vec![0.0; 7],
    };
    let at_rest = meas([0.2, 0.7, -0.3, -1.0, 0.4, 0.6, 0.1], [0.0; 7]);
    let moving = meas([0.1, 0.6, -0.2, -0.9, 0.3, 0.5, 0.0], [0.3, -0.2, 0.1, 0.4, -0.5, 0.2, 0.1]);
    let q_d = [0.25, 0.65, -0.3, -1.0, 0.4, 0.6, 0.1];
    let fresh = |m: &Measurement| {
        let mut tau = vec![0.0; 7];
        make().command(&q_d, &[0.0; 7], &[0.0; 7], m, &mut tau);
        tau
    };
    let mut c = make();
    let mut tau = vec![0.0; 7];
    for m in [&at_rest, &at_rest, &at_rest, &moving, &moving, &at_rest, &moving] {
        c.command(&q_d, &[0.0; 7], &[0.0; 7], m, &mut tau);
        assert_eq!(tau, fresh(m));
    }
}

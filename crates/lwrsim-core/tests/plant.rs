//! The analytic plant (docs/model.md §19–§20): RK4 conserves energy without friction;
//! time stepping holds a joint still under less than its Coulomb friction and
//! stops a released joint where Coulomb + viscous friction say (closed form);
//! the sensor torque is the link-side IDM.

mod common;

use lwrsim_core::dynamics::{self, Data, Side};
use lwrsim_core::plant::{AnalyticPlant, Integrator, Plant};
use lwrsim_core::robot::Robot;
use nalgebra::{Matrix3, Matrix4, Vector3};

/// Potential energy U = -g · Σ (M_j p_j + R_j MS_j), from an MDH chain written out
/// here (Rx(α) Tx(d) Rz(θ) Tz(r), base at the world origin).
fn potential(robot: &Robot, q: &[f64]) -> f64 {
    let g = robot.gravity();
    let mut t = Matrix4::<f64>::identity();
    let mut u = 0.0;
    for (j, joint) in robot.joints().iter().enumerate() {
        let m = &joint.mdh;
        let th = q[j] + m.theta_offset;
        let (ca, sa, ct, st) = (m.alpha.cos(), m.alpha.sin(), th.cos(), th.sin());
        let rx = Matrix4::new(1.0, 0.0, 0.0, m.d, 0.0, ca, -sa, 0.0, 0.0, sa, ca, 0.0, 0.0, 0.0, 0.0, 1.0);
        let rz = Matrix4::new(ct, -st, 0.0, 0.0, st, ct, 0.0, 0.0, 0.0, 0.0, 1.0, m.r_offset, 0.0, 0.0, 0.0, 1.0);
        t = t * rx * rz;
        let r: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into_owned();
        let p: Vector3<f64> = t.fixed_view::<3, 1>(0, 3).into_owned();
        let par = &joint.params;
        u -= g.dot(&(p * par.mass + r * par.ms));
    }
    u
}

fn kinetic(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64]) -> f64 {
    let a = dynamics::inertia(robot, data, q);
    let v = nalgebra::DVector::from_column_slice(qd);
    0.5 * v.dot(&(a * &v))
}

#[test]
fn rk4_conserves_energy_without_friction() {
    let robot = common::frictionless(&common::lwr4());
    let mut data = Data::new(&robot);
    let q0 = [0.3, 0.9, -0.4, -1.2, 0.5, 0.8, -0.3];
    let qd0 = [0.5, -0.4, 0.8, 0.3, -1.0, 0.6, 1.2];
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::Rk4, 1, 1e-3).unwrap();
    plant.reset(&q0, &qd0).unwrap();
    let e0 = kinetic(&robot, &mut data, &q0, &qd0) + potential(&robot, &q0);
    let tau = [0.0; 7];
    let (mut worst, mut t_scale) = (0.0f64, 0.0f64);
    for k in 1..=10_000 {
        plant.step(&tau, 1e-3).unwrap();
        if k % 10 != 0 {
            continue; // every 10 ms is enough to see a drift (and keeps the test quick)
        }
        let m = plant.measurement();
        let t = kinetic(&robot, &mut data, &m.q, &m.qd);
        t_scale = t_scale.max(t);
        worst = worst.max((t + potential(&robot, &m.q) - e0).abs());
    }
    // Relative to the largest kinetic energy of the swing (the energy that moves
    // between T and U): RK4 at h = 1 ms leaves ~1e-12 here; 1e-6 is the requirement.
    eprintln!("energy drift {worst:e} scale {t_scale:e}");
    assert!(worst <= 1e-6 * t_scale, "energy drift {worst:e} J vs kinetic scale {t_scale:e} J");
}

#[test]
fn time_stepping_holds_a_joint_below_coulomb_friction() {
    let robot = common::lwr4();
    let mut data = Data::new(&robot);
    let q0 = [0.2, 0.7, -0.3, -1.0, 0.4, 0.6, 0.1];
    // Gravity (and offsets) balanced, plus a push of 90 % of Fc on every joint.
    let g = dynamics::h(&robot, &mut data, &q0, &[0.0; 7], Side::Motor, None).to_vec();
    let fc: Vec<f64> = robot.joints().iter().map(|j| j.params.fcm + j.params.fcl).collect();
    let sgn = [1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0];
    let tau: Vec<f64> = (0..7).map(|j| g[j] + 0.9 * sgn[j] * fc[j]).collect();
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    plant.reset(&q0, &[0.0; 7]).unwrap();
    for _ in 0..2000 {
        plant.step(&tau, 1e-3).unwrap();
    }
    let m = plant.measurement();
    // Exactly at rest: not a small drift, no motion at all.
    assert_eq!(m.q, q0.to_vec());
    assert_eq!(m.qd, vec![0.0; 7]);
    // Just above Fc on joint 4 alone, that joint starts moving (in the push's direction).
    let mut tau2 = g.clone();
    tau2[3] += 1.05 * fc[3];
    for _ in 0..100 {
        plant.step(&tau2, 1e-3).unwrap();
    }
    let m = plant.measurement();
    assert!(m.qd[3] > 0.0 && m.q[3] > q0[3], "joint 4 should slide: qd = {}", m.qd[3]);
}

#[test]
fn released_joint_stops_where_coulomb_and_viscous_friction_say() {
    // I v̇ = -Fv v - Fc sign v from v0 > 0 stops at t* = (I/Fv) ln(1 + Fv v0/Fc),
    // after x* = (I/Fv) (v0 - (Fc/Fv) ln(1 + Fv v0/Fc)); then stays.
    let (m, r, ia, fv, fc) = (2.0, 0.3, 0.5, 1.5, 2.0);
    let robot = common::single_joint(m, r, ia, fv, fc);
    let inertia = m * r * r + 1e-6 + ia;
    let v0 = 3.0;
    let lnf = (1.0 + fv * v0 / fc).ln();
    let (t_stop, x_stop) = (inertia / fv * lnf, inertia / fv * (v0 - fc / fv * lnf));
    for substeps in [1usize, 10] {
        let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, substeps, 1e-3).unwrap();
        plant.reset(&[0.0], &[v0]).unwrap();
        let ts = 1e-3;
        let h = ts / substeps as f64;
        let mut t_seen = None;
        for k in 1..=3000 {
            plant.step(&[0.0], ts).unwrap();
            if t_seen.is_none() && plant.measurement().qd[0] == 0.0 {
                t_seen = Some(k as f64 * ts);
            }
        }
        let meas = plant.measurement();
        assert_eq!(meas.qd[0], 0.0);
        // Second-order scheme while sliding; the stop itself lands within one step,
        // at the speed Coulomb friction removes in a step (h Fc / I): error bounded
        // by h² Fc / I. Stop detected within one control period plus one sub-step.
        let bound = h * h * fc / inertia;
        assert!((meas.q[0] - x_stop).abs() <= bound, "substeps {substeps}: {} vs {x_stop}", meas.q[0]);
        let t_seen = t_seen.unwrap();
        eprintln!("substeps {substeps}: x {} vs {x_stop}, t {t_seen} vs {t_stop}", meas.q[0]);
        assert!(t_seen >= t_stop - h && t_seen <= t_stop + ts + h, "{t_seen} vs {t_stop}");
    }
}

#[test]
fn sensor_torque_is_the_link_side_idm() {
    // τ_s = τ_cmd - offm - Ia q̈ - τ_fm + offl must equal IDM_link(q, q̇, q̈) of the
    // reported state; RK4 with |q̇| >> ε so tanh(q̇/ε) = sign(q̇) to 1e-16.
    let mut chi = common::lwr4().parameters();
    for j in 0..7 {
        chi[17 * j + 3] = 0.5 + j as f64; // offm
        chi[17 * j + 16] = -0.2 * j as f64; // offl
    }
    let robot = common::lwr4().with_parameters(&chi).unwrap();
    let mut data = Data::new(&robot);
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::Rk4, 2, 1e-4).unwrap();
    plant.reset(&[0.1, 0.5, 0.2, -0.8, 0.3, 0.4, 0.2], &[0.5, -0.6, 0.7, 0.8, -0.9, 0.5, 0.6]).unwrap();
    let tau = [10.0, 40.0, 5.0, -20.0, 2.0, 1.0, 0.5];
    plant.step(&tau, 1e-3).unwrap();
    let m = plant.measurement().clone();
    let link = dynamics::idm(&robot, &mut data, &m.q, &m.qd, &m.qdd, Side::Link, None);
    for (j, (ts, l)) in m.tau_s.iter().zip(link).enumerate() {
        assert!((ts - l).abs() < 1e-9, "joint {j}: {ts} vs {l}");
    }
    // And the plant's q̈ solves the motor-side model under τ.
    let motor = dynamics::idm(&robot, &mut data, &m.q, &m.qd, &m.qdd, Side::Motor, None);
    for (j, (mo, t)) in motor.iter().zip(&tau).enumerate() {
        assert!((mo - t).abs() < 1e-9, "joint {j}");
    }
}

#[test]
fn time_stepping_converges_to_rk4_without_coulomb_friction() {
    // With viscous friction only both integrators solve the same ODE: the midpoint
    // time stepping is second order, so 10x more sub-steps divide the gap by ~100.
    let mut chi = common::lwr4().parameters();
    for j in 0..7 {
        chi[17 * j + 2] = 0.0;
        chi[17 * j + 15] = 0.0;
    }
    let robot = common::lwr4().with_parameters(&chi).unwrap();
    let q0 = [0.3, 0.9, -0.4, -1.2, 0.5, 0.8, -0.3];
    let qd0 = [0.5, -0.4, 0.8, 0.3, -1.0, 0.6, 1.2];
    let run = |integrator, substeps| {
        let mut p = AnalyticPlant::new(robot.clone(), integrator, substeps, 1e-3).unwrap();
        p.reset(&q0, &qd0).unwrap();
        for _ in 0..500 {
            p.step(&[1.0; 7], 1e-3).unwrap();
        }
        p.measurement().q.clone()
    };
    let reference = run(Integrator::Rk4, 4);
    let gap = |q: &[f64]| q.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let (g1, g10) = (gap(&run(Integrator::TimeStepping, 1)), gap(&run(Integrator::TimeStepping, 10)));
    eprintln!("gaps {g1:e} {g10:e}");
    assert!(g1 < 1e-5 && g10 < 0.02 * g1, "gaps {g1:e} {g10:e}");
}

#[test]
fn bad_input_is_refused() {
    let robot = common::lwr4();
    assert!(AnalyticPlant::new(robot.clone(), Integrator::Rk4, 0, 1e-3).unwrap_err().to_string().contains("substeps"));
    assert!(AnalyticPlant::new(robot.clone(), Integrator::Rk4, 1, 0.0)
        .unwrap_err()
        .to_string()
        .contains("friction_epsilon"));
    let mut p = AnalyticPlant::new(robot, Integrator::TimeStepping, 1, 1e-3).unwrap();
    assert!(p.reset(&[0.0; 6], &[0.0; 7]).unwrap_err().to_string().contains("q0 must have 7"));
    let mut tau = [0.0; 7];
    tau[2] = f64::NAN;
    assert!(p.step(&tau, 1e-3).unwrap_err().to_string().contains("joint 3"));
}

#[test]
fn time_stepping_friction_satisfies_the_coulomb_law_with_coupled_inertia() {
    // One step from a state where joints stick, break away, stop and slide at once
    // (coordinate descent + polish). Check the friction law on the result, from
    // the step's own equation rebuilt here with the IDM and the inertia matrix:
    //   Fc s = τ - offm - (C q̇ + G)(q_m, q̇) - Fv (q̇ + q̇⁺)/2 - A(q_m) (q̇⁺ - q̇)/h
    // (q_m = q + h/2 q̇; first step after reset, so the midpoint velocity is q̇),
    // with s = sign(q̇⁺) for moving joints and |s| <= 1 for joints at rest.
    let robot = common::lwr4();
    let rigid = common::frictionless(&robot);
    let mut data = Data::new(&robot);
    let q0 = [0.2, 0.7, -0.3, -1.0, 0.4, 0.6, 0.1];
    let v0 = [0.0, 1e-3, 0.0, -2e-3, 0.0, 0.5, 0.0];
    let par: Vec<_> = robot.joints().iter().map(|j| j.params).collect();
    let fc: Vec<f64> = par.iter().map(|p| p.fcm + p.fcl).collect();
    let g = dynamics::h(&robot, &mut data, &q0, &[0.0; 7], Side::Motor, None).to_vec();
    let push = [0.5, 0.0, 2.0, 0.0, -0.99, 0.0, 1.5];
    let tau: Vec<f64> = (0..7).map(|j| g[j] + push[j] * fc[j]).collect();
    let h = 1e-3;
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    plant.reset(&q0, &v0).unwrap();
    plant.step(&tau, h).unwrap();
    let v1 = plant.measurement().qd.clone();
    let qm: Vec<f64> = (0..7).map(|j| q0[j] + 0.5 * h * v0[j]).collect();
    let bias = dynamics::h(&rigid, &mut data, &qm, &v0, Side::Motor, None).to_vec();
    let a = dynamics::inertia(&robot, &mut data, &qm).clone();
    let (mut stuck, mut moving) = (0, 0);
    for i in 0..7 {
        let p = &par[i];
        let fv = p.fvm + p.fvl;
        let adv: f64 = (0..7).map(|j| a[(i, j)] * (v1[j] - v0[j]) / h).sum();
        let f = tau[i] - p.offm - bias[i] - fv * 0.5 * (v0[i] + v1[i]) - adv;
        // Rounding: the A Δq̇/h term carries ~1e-16 |A q̇|/h ≈ 1e-12 N·m; 1e-9 of Fc.
        if v1[i] == 0.0 {
            stuck += 1;
            assert!(f.abs() <= fc[i] * (1.0 + 1e-9), "joint {}: stuck with {f} > Fc {}", i + 1, fc[i]);
        } else {
            moving += 1;
            assert!((f - fc[i] * v1[i].signum()).abs() <= 1e-9 * fc[i], "joint {}: friction {f} vs ±{}", i + 1, fc[i]);
        }
    }
    // The scenario really mixes the cases: joints 2, 4 stop, 3 and 7 break away,
    // 1 and 5 stay stuck, 6 slides.
    eprintln!("coupled friction step: {v1:?}");
    assert!(stuck >= 3 && moving >= 3, "stuck {stuck}, moving {moving}: {v1:?}");
}

/// An arm at rest repeats the same bias and inertia pass, which the plant skips
/// (its inputs are bit for bit the last ones): the skip must change nothing, also
/// when the plant's workspace was used in between for something else
/// (`friction_stiffness` at another configuration, `reset`).
#[test]
fn a_plant_at_rest_gives_the_same_bits_after_its_workspace_was_used_elsewhere() {
    // Sensor offsets offl ≠ 0: reset's link-side IDM then differs from C q̇ + G.
    let mut chi = common::lwr4().parameters();
    for j in 0..7 {
        chi[17 * j + 16] = 0.1 * (j as f64 + 1.0);
    }
    let robot = common::lwr4().with_parameters(&chi).unwrap();
    let mut data = Data::new(&robot);
    let q0 = [0.2, 0.7, -0.3, -1.0, 0.4, 0.6, 0.1];
    let g = dynamics::h(&robot, &mut data, &q0, &[0.0; 7], Side::Motor, None).to_vec();
    let fc: Vec<f64> = robot.joints().iter().map(|j| j.params.fcm + j.params.fcl).collect();
    // Held by friction for the first phase; then joint 4 pushed past Fc, released.
    let hold: Vec<f64> = (0..7).map(|j| g[j] + 0.5 * fc[j]).collect();
    let mut push = hold.clone();
    push[3] += 1.2 * fc[3];
    let mut a = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    let mut b = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    for p in [&mut a, &mut b] {
        p.reset(&q0, &[0.0; 7]).unwrap();
    }
    let run = |p: &mut AnalyticPlant, tau: &[f64], steps: usize| {
        for _ in 0..steps {
            p.step(tau, 1e-3).unwrap();
        }
        p.measurement().clone()
    };
    assert_eq!(run(&mut a, &hold, 20), run(&mut b, &hold, 20));
    // a's workspace now holds A at another configuration.
    a.friction_stiffness(&[0.0; 7]).unwrap();
    let (ma, mb) = (run(&mut a, &hold, 20), run(&mut b, &hold, 20));
    assert_eq!(ma, mb);
    assert_eq!(ma.q, q0.to_vec(), "held by friction");
    let (ma, mb) = (run(&mut a, &push, 50), run(&mut b, &push, 50));
    assert_eq!(ma, mb);
    assert!(ma.qd[3] > 0.0, "joint 4 slides");
    // reset evaluates the link-side IDM in the same workspace.
    for p in [&mut a, &mut b] {
        p.reset(&q0, &[0.0; 7]).unwrap();
    }
    assert_eq!(run(&mut a, &hold, 20), run(&mut b, &hold, 20));
    // The same against a plant that never held still before (fresh, one step).
    let mut c = AnalyticPlant::new(robot, Integrator::TimeStepping, 1, 1e-3).unwrap();
    c.reset(&q0, &[0.0; 7]).unwrap();
    b.reset(&q0, &[0.0; 7]).unwrap();
    assert_eq!(run(&mut b, &hold, 1), run(&mut c, &hold, 1));
}

//! The joint experiment's closed loop (docs/model.md §22, scenario 2, on the analytic
//! plant): KUKA LWR 4, 10 s at 1 kHz, degree-5 trajectory through three points,
//! computed torque (ω = 2π·10 rad/s, ζ = 1, friction compensated on q̇_d),
//! delay of one sample, time-stepping plant, one substep. Beside it, the dynamics each sample
//! needs (controller idm + plant forward dynamics at a new state), so the loop's
//! own overhead is `loop / 10001 - per_step_dynamics`.
//!
//! `cargo bench -p lwrsim-core --bench loop`

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lwrsim_core::control::{ComputedTorque, FrictionCompensation};
use lwrsim_core::dynamics::{self, Data, Side};
use lwrsim_core::plant::{AnalyticPlant, Integrator};
use lwrsim_core::sim::{self, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;

/// Joint-space waypoints (rad), 3 points × 7 joints.
pub const POINTS: [f64; 21] =
    [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4, -0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3];

fn bench(c: &mut Criterion) {
    let robot = common::lwr4();
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let tau_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let omega = 2.0 * std::f64::consts::PI * 10.0;
    let cfg = SimConfig::new(1e-3, 10.0, tau_max, qd_max);

    let mut g = c.benchmark_group("joint_experiment");
    g.sample_size(20);
    g.bench_function("loop_10s_1kHz", |b| {
        b.iter(|| {
            let mut traj = JointTrajectory::new(&POINTS, 7, &kv, &[2.0; 7], 0.0).unwrap();
            let mut ctc =
                ComputedTorque::with_omega(robot.clone(), &[omega; 7], &[1.0; 7], FrictionCompensation::Desired)
                    .unwrap();
            let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
            let log = sim::simulate(&mut traj, &mut ctc, &mut plant, &cfg).unwrap();
            log.len
        })
    });
    g.finish();

    // What one sample costs in dynamics: the controller's idm and the plant's
    // bias + inertia + Cholesky solve (forward), each at a new state.
    let mut g = c.benchmark_group("joint_experiment_step");
    let mut data = Data::new(&robot);
    let mut q = [0.31, -0.72, 1.05, 1.21, -0.44, 0.93, -1.6];
    let qd = [0.5, -1.1, 0.8, 0.3, -0.9, 1.7, -0.2];
    let w = [2.1, -0.4, 1.3, -3.0, 0.7, 2.5, -1.2];
    g.bench_function("idm_plus_forward", |b| {
        b.iter(|| {
            q[0] += 1e-9;
            let tau: [f64; 7] =
                dynamics::idm(&robot, &mut data, black_box(&q), &qd, &w, Side::Motor, None).try_into().unwrap();
            dynamics::forward(&robot, &mut data, black_box(&q), &qd, &tau, None).unwrap()[0]
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

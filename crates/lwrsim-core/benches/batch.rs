//! Many joint-experiment runs through the batch runner (the loop of
//! benches/loop.rs, 10 s at 1 kHz, summaries kept): 32 runs on one worker and on
//! two, so the speed-up of the workers and the runner's cost per run beyond the
//! loop can be read off against `joint_experiment/loop_10s_1kHz`.
//!
//! `cargo bench -p lwrsim-core --bench batch`

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use lwrsim_core::batch::{run_parallel, Control, Outcome};
use lwrsim_core::control::{ComputedTorque, FrictionCompensation};
use lwrsim_core::plant::{AnalyticPlant, Integrator};
use lwrsim_core::sim::{self, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;

const POINTS: [f64; 21] =
    [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4, -0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3];
const RUNS: usize = 32;

fn bench(c: &mut Criterion) {
    let robot = common::lwr4();
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let tau_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let cfg = SimConfig::new(1e-3, 10.0, tau_max, qd_max);
    let traj = JointTrajectory::new(&POINTS, 7, &kv, &[2.0; 7], 0.0).unwrap();
    let plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    // Each run its own ω, as a study's would be.
    let run = |i: usize| {
        let omega = 2.0 * std::f64::consts::PI * (8.0 + 0.1 * i as f64);
        let mut ctc =
            ComputedTorque::with_omega(robot.clone(), &[omega; 7], &[1.0; 7], FrictionCompensation::Desired).unwrap();
        let (mut t, mut p) = (traj.clone(), plant.clone());
        Outcome::of(sim::simulate(&mut t, &mut ctc, &mut p, &cfg), 0, 0.0)
    };
    let mut g = c.benchmark_group("batch_32_joint_runs");
    g.sample_size(10);
    for workers in [1usize, 2] {
        g.bench_function(format!("workers_{workers}"), |b| {
            b.iter(|| run_parallel(RUNS, Some(workers), &Control::default(), run).unwrap().len())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

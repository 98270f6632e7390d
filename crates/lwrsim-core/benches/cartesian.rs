//! Cost of one sample of a Cartesian joint reference (docs/model.md §14): the IGM
//! warm-started from the predicted q, then q̇ and q̈, on the default robot with a
//! 0.078 m tool. The path goes from one pose to another and back (geodesic
//! orientation) and is sampled at 1 kHz; one criterion iteration = one sample,
//! cycling around the path (a time before the last one restarts the warm start
//! at the first pose, as a new run would).
//!
//! `cargo bench -p lwrsim-core --bench cartesian`

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lwrsim_core::cartesian::{CartesianReference, CartesianTrajectory, OrientationMode};
use lwrsim_core::dynamics::Data;
use lwrsim_core::igm::IgmOptions;
use lwrsim_core::kinematics::pose;

const TS: f64 = 1e-3;

fn bench(c: &mut Criterion) {
    let robot = common::lwr4_with_tool(0.078);
    let mut data = Data::new(&robot);
    let qa = [0.3, 0.6, 0.2, -1.2, 0.4, 0.25, 0.1];
    let qb = [0.5, 0.7, 0.1, -1.0, 0.3, -0.25, 0.2];
    let (xa, xb) = (pose(&robot, &mut data, &qa), pose(&robot, &mut data, &qb));
    let kv = [0.3, 0.2, 0.25, 0.8, 0.6, 0.7];
    let ka = [1.0, 0.8, 0.9, 2.0, 1.5, 1.8];
    let traj = CartesianTrajectory::new(&[xa, xb, xa], &kv, &ka, 0.0, OrientationMode::Geodesic).unwrap();
    let mut reference = CartesianReference::new(&robot, traj, &qa, IgmOptions::default()).unwrap();
    let steps = (reference.duration() / TS) as usize;
    // Every sample of the path must solve, or the timing would include failures.
    let (mut q, mut qd, mut qdd) = ([0.0; 7], [0.0; 7], [0.0; 7]);
    for k in 0..steps {
        reference.sample(k as f64 * TS, &mut q, &mut qd, &mut qdd).unwrap();
    }

    let mut g = c.benchmark_group("cartesian_reference");
    let mut k = 0;
    g.bench_function("sample_1kHz", |b| {
        b.iter(|| {
            k = (k + 1) % steps;
            reference.sample(black_box(k as f64 * TS), &mut q, &mut qd, &mut qdd).unwrap();
            black_box(q[0])
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Per-call cost of the model on the default 7-joint robot (kuka_lwr4).
//!
//! `cargo bench -p lwrsim-core --bench dynamics`. The robot is read from the
//! built-in robot file so the figures are for the shipped model; the states are
//! fixed random values inside the joint limits (the cost does not depend on them,
//! except Coulomb friction's sign, which is nonzero here).

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lwrsim_core::dynamics::{self, Data, Side};
use lwrsim_core::kinematics;

fn bench(c: &mut Criterion) {
    let robot = common::lwr4();
    let n = robot.dof();
    let mut data = Data::new(&robot);
    let q = [0.31, -0.72, 1.05, 1.21, -0.44, 0.93, -1.6];
    let qd = [0.5, -1.1, 0.8, 0.3, -0.9, 1.7, -0.2];
    let qdd = [2.1, -0.4, 1.3, -3.0, 0.7, 2.5, -1.2];
    let tau = [10.0, -20.0, 5.0, 8.0, -1.0, 0.5, 0.3];
    let mut w = vec![0.0; n * dynamics::regressor_columns(&robot)];
    let mut jac = vec![0.0; 6 * n];

    let mut g = c.benchmark_group("kuka_lwr4");
    g.bench_function("idm", |b| {
        b.iter(|| {
            dynamics::idm(&robot, &mut data, black_box(&q), black_box(&qd), black_box(&qdd), Side::Motor, None)[0]
        })
    });
    g.bench_function("inertia", |b| b.iter(|| dynamics::inertia(&robot, &mut data, black_box(&q))[(0, 0)]));
    g.bench_function("forward", |b| {
        b.iter(|| {
            dynamics::forward(&robot, &mut data, black_box(&q), black_box(&qd), black_box(&tau), None).unwrap()[0]
        })
    });
    g.bench_function("regressor", |b| {
        b.iter(|| {
            dynamics::regressor(&robot, &mut data, black_box(&q), black_box(&qd), black_box(&qdd), Side::Motor, &mut w);
            w[0]
        })
    });
    g.bench_function("dgm", |b| b.iter(|| kinematics::dgm(&robot, &mut data, black_box(&q))));
    g.bench_function("jacobian", |b| {
        b.iter(|| {
            kinematics::jacobian(&robot, &mut data, black_box(&q), &mut jac);
            jac[0]
        })
    });
    // The floor under every call: one sin_cos per joint (std, i.e. the C library).
    g.bench_function("sin_cos_x7", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for x in black_box(&q) {
                let (s, c) = x.sin_cos();
                acc += s * c;
            }
            acc
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

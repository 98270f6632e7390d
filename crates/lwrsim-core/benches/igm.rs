//! Cost of one IGM solve on the default 7-joint robot (kuka_lwr4).
//!
//! `cargo bench -p lwrsim-core --bench igm`. Two cases, the same poses as
//! benchmarks/bench_igm.py (the formulas are repeated there):
//!
//! - `warm_path`: a Cartesian path sampled at 1 kHz (the DGM of a smooth periodic
//!   joint path away from singularities), each solve seeded with the previous
//!   solution, cycling around the path; one criterion iteration = one solve.
//! - `cold`: targets from well-spread configurations, each solved from another
//!   well-spread (far) configuration, restarts 0.
//!
//! Before timing, one pass over each case counts successes, iterations and the
//! largest residual; they are printed and written to
//! target/criterion/igm_stats.json for the Python benchmark's table.

#[path = "../tests/common/mod.rs"]
mod common;

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lwrsim_core::dynamics::Data;
use lwrsim_core::igm::{Igm, IgmOptions};
use lwrsim_core::kinematics;
use lwrsim_core::robot::Robot;
use nalgebra::Matrix4;

const STATS_FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../target/criterion/igm_stats.json");

/// Path: q_j(t) = C_j + A sin(2π t / T + j Φ), sampled at 1 kHz over one period
/// (periodic, so cycling around it has no jump). q2, q4, q6 stay at least 0.45 rad
/// from 0 (the LWR's shoulder, elbow and wrist singularities).
const PATH_CENTRE: [f64; 7] = [0.3, 0.7, -0.3, -1.4, 0.4, 0.9, 0.2];
const PATH_AMPLITUDE: f64 = 0.25;
const PATH_PERIOD: f64 = 2.0;
const PATH_PHASE: f64 = 0.9;
const PATH_RATE: f64 = 1000.0;
const COLD_COUNT: usize = 200;

fn path_q(k: usize) -> [f64; 7] {
    let t = k as f64 / PATH_RATE;
    std::array::from_fn(|j| {
        PATH_CENTRE[j] + PATH_AMPLITUDE * (2.0 * PI * t / PATH_PERIOD + j as f64 * PATH_PHASE).sin()
    })
}

/// Point i of a well-spread sequence in the joint box (Weyl sequence with
/// irrational steps frac(√p_j)), 5 % in from each limit.
fn spread_q(robot: &Robot, i: usize, primes: &[f64; 7]) -> [f64; 7] {
    std::array::from_fn(|j| {
        let step = primes[j].sqrt().fract();
        let u = (0.5 + i as f64 * step).fract();
        let l = &robot.joints()[j].limits;
        l.q_min + (l.q_max - l.q_min) * (0.05 + 0.9 * u)
    })
}

const TARGET_PRIMES: [f64; 7] = [2.0, 3.0, 5.0, 7.0, 11.0, 13.0, 17.0];
const SEED_PRIMES: [f64; 7] = [19.0, 23.0, 29.0, 31.0, 37.0, 41.0, 43.0];

#[derive(Default)]
struct Stats {
    solves: usize,
    successes: usize,
    iterations: usize,
    max_residual_p: f64,
    max_residual_o: f64,
}

impl Stats {
    fn add(&mut self, r: &Result<lwrsim_core::igm::IgmReport, lwrsim_core::igm::IgmError>) {
        self.solves += 1;
        match r {
            Ok(rep) => {
                self.successes += 1;
                self.iterations += rep.iterations;
                self.max_residual_p = self.max_residual_p.max(rep.residual_p);
                self.max_residual_o = self.max_residual_o.max(rep.residual_o);
            }
            Err(e) => self.iterations += e.iterations,
        }
    }

    fn json(&self) -> String {
        format!(
            "{{\"solves\": {}, \"successes\": {}, \"mean_iterations\": {}, \"max_residual_p\": {:e}, \"max_residual_o\": {:e}}}",
            self.solves,
            self.successes,
            self.iterations as f64 / self.solves as f64,
            self.max_residual_p,
            self.max_residual_o
        )
    }
}

fn bench(c: &mut Criterion) {
    let robot = common::lwr4();
    let mut data = Data::new(&robot);
    let opts = IgmOptions { restarts: 0, ..IgmOptions::default() };
    let mut igm = Igm::new(&robot);

    let steps = (PATH_PERIOD * PATH_RATE).round() as usize;
    let path: Vec<Matrix4<f64>> = (0..steps).map(|k| kinematics::dgm(&robot, &mut data, &path_q(k))).collect();
    let cold: Vec<(Matrix4<f64>, [f64; 7])> = (0..COLD_COUNT)
        .map(|i| {
            let target = kinematics::dgm(&robot, &mut data, &spread_q(&robot, i, &TARGET_PRIMES));
            (target, spread_q(&robot, i, &SEED_PRIMES))
        })
        .collect();

    // One pass of each case for the counts (the warm pass starts from the path's
    // own first configuration, as the Python benchmark does).
    let mut warm = Stats::default();
    let mut q = path_q(0);
    let mut q_next = q;
    for target in &path {
        let r = igm.solve(&robot, target, &q, &opts, &mut q_next);
        warm.add(&r);
        if r.is_ok() {
            q = q_next;
        }
    }
    let mut far = Stats::default();
    for (target, seed) in &cold {
        far.add(&igm.solve(&robot, target, seed, &opts, &mut q_next));
    }
    let json = format!("{{\"warm_path\": {}, \"cold\": {}}}\n", warm.json(), far.json());
    println!("igm stats: {}", json.trim());
    if let Some(dir) = std::path::Path::new(STATS_FILE).parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    let _ = std::fs::write(STATS_FILE, json);

    let mut g = c.benchmark_group("igm");
    let mut k = 0;
    let mut q = path_q(0);
    g.bench_function("warm_path", |b| {
        b.iter(|| {
            k = (k + 1) % steps;
            if igm.solve(&robot, black_box(&path[k]), &q, &opts, &mut q_next).is_ok() {
                q = q_next;
            }
        })
    });
    let mut i = 0;
    g.bench_function("cold", |b| {
        b.iter(|| {
            i = (i + 1) % cold.len();
            let (target, seed) = &cold[i];
            black_box(igm.solve(&robot, black_box(target), seed, &opts, &mut q_next).is_ok())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

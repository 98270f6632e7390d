//! The joint experiment's closed loop (the `loop` bench's run: default LWR, 10 s at
//! 1 kHz, degree-5 trajectory through three points, computed torque with friction
//! compensated on q̇_d, one-sample delay, time-stepping plant), run once.
//!
//! `cargo run --release -p lwrsim-core --example joint_loop [-- LOG_FILE]`
//!
//! With LOG_FILE, every column of the log is written to it as little-endian f64
//! (t, then the twelve (N, n) signals in the order of `Log::columns_mut`, then the
//! clipping flags as 0/1), so that two builds can be compared bit for bit
//! (`cmp old.log new.log`). One run and nothing else: the target for
//! `valgrind --tool=callgrind` (the count of `simulate_checked`).

#[path = "../tests/common/mod.rs"]
mod common;

use std::io::Write;

use lwrsim_core::control::{ComputedTorque, FrictionCompensation};
use lwrsim_core::plant::{AnalyticPlant, Integrator};
use lwrsim_core::sim::{self, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;

/// Joint-space waypoints (rad), 3 points × 7 joints (the `loop` bench's).
const POINTS: [f64; 21] =
    [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0, 0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4, -0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3];

fn main() {
    let robot = common::lwr4();
    let kv: Vec<f64> = robot.joints().iter().map(|j| 0.5 * j.limits.qd_max).collect();
    let tau_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.tau_max).collect();
    let qd_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.qd_max).collect();
    let omega = 2.0 * std::f64::consts::PI * 10.0;
    let cfg = SimConfig::new(1e-3, 10.0, tau_max, qd_max);
    let mut traj = JointTrajectory::new(&POINTS, 7, &kv, &[2.0; 7], 0.0).expect("trajectory");
    let mut ctc = ComputedTorque::with_omega(robot.clone(), &[omega; 7], &[1.0; 7], FrictionCompensation::Desired)
        .expect("controller");
    let mut plant = AnalyticPlant::new(robot, Integrator::TimeStepping, 1, 1e-3).expect("plant");
    let log = sim::simulate(&mut traj, &mut ctc, &mut plant, &cfg).expect("simulate");
    println!("{} samples of {} joints", log.len, log.n);
    if let Some(path) = std::env::args().nth(1) {
        let cols = [
            &log.t,
            &log.q_d,
            &log.qd_d,
            &log.qdd_d,
            &log.q,
            &log.qd,
            &log.qdd,
            &log.tau_ctrl,
            &log.tau_cmd,
            &log.tau_applied,
            &log.tau_s,
            &log.e,
            &log.ed,
        ];
        let mut out = std::io::BufWriter::new(std::fs::File::create(&path).expect("log file"));
        for c in cols {
            for v in c.iter() {
                out.write_all(&v.to_le_bytes()).expect("write");
            }
        }
        for &b in &log.clipped {
            out.write_all(&(b as u8 as f64).to_le_bytes()).expect("write");
        }
        println!("log written to {path}");
    }
}

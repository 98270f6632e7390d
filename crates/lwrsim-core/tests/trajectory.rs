//! Degree-5 trajectories (docs/model.md §11): boundary conditions, minimum time (the
//! limiting joint touches its limit exactly, no joint exceeds its own),
//! synchronisation, multi-point with dwell, refusals.

mod common;

use lwrsim_core::sim::Reference;
use lwrsim_core::trajectory::{JointTrajectory, LimitKind};

const KV: [f64; 3] = [1.0, 2.0, 0.5];
const KA: [f64; 3] = [4.0, 1.0, 10.0];

fn eval(tr: &mut JointTrajectory, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (mut q, mut qd, mut qdd) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    tr.evaluate(t, &mut q, &mut qd, &mut qdd);
    (q, qd, qdd)
}

#[test]
fn boundary_conditions_rest_to_rest() {
    let p = [0.1, -0.2, 0.3, 1.1, 0.4, 0.2];
    let mut tr = JointTrajectory::new(&p, 3, &KV, &KA, 0.0).unwrap();
    let tf = tr.duration();
    let (q0, qd0, qdd0) = eval(&mut tr, 0.0);
    let (q1, qd1, qdd1) = eval(&mut tr, tf);
    for j in 0..3 {
        // Exact at the ends: r(0) = 0, r(1) = 1 in floating point.
        assert_eq!(q0[j], p[j]);
        assert!((q1[j] - p[3 + j]).abs() <= 1e-15, "joint {j}");
        assert_eq!((qd0[j], qdd0[j]), (0.0, 0.0));
        assert!(qd1[j].abs() < 1e-12 && qdd1[j].abs() < 1e-12);
    }
    // Halfway, every joint is at the midpoint (same law, same tf: synchronised).
    let (qm, _, qddm) = eval(&mut tr, tf / 2.0);
    for j in 0..3 {
        assert!((qm[j] - 0.5 * (p[j] + p[3 + j])).abs() < 1e-14);
        assert!(qddm[j].abs() < 1e-12);
    }
}

/// tf_j by the formula of docs/model.md §11, written out here.
fn tf_joint(d: f64, kv: f64, ka: f64) -> f64 {
    (15.0 * d.abs() / (8.0 * kv)).max((10.0 * d.abs() / (3f64.sqrt() * ka)).sqrt())
}

#[test]
fn minimum_time_limits_and_synchronisation() {
    // Segment 1 limited by joint 0 on velocity, segment 2 by joint 1 on acceleration.
    let p = [0.0, 0.0, 0.0, 3.0, 0.5, 0.1, 3.0, 2.5, 0.3];
    let mut tr = JointTrajectory::new(&p, 3, &KV, &KA, 0.25).unwrap();
    let tfs = tr.segment_durations();
    for (s, tf) in tfs.iter().enumerate() {
        let want = (0..3).map(|j| tf_joint(p[3 * (s + 1) + j] - p[3 * s + j], KV[j], KA[j])).fold(0.0, f64::max);
        assert!((tf - want).abs() < 1e-14, "segment {s}: {tf} vs {want}");
    }
    assert_eq!(tr.limiting_joints(), vec![Some(0), Some(1)]);
    assert_eq!(tr.limiting_kinds(), vec![LimitKind::Velocity, LimitKind::Acceleration]);
    assert!((tr.duration() - (tfs[0] + 0.25 + tfs[1])).abs() < 1e-14);

    // Sample finely (20001 points per segment): no joint above its limits.
    let starts = tr.segment_starts();
    for s in 0..2 {
        let (mut vmax, mut amax) = ([0.0f64; 3], [0.0f64; 3]);
        for i in 0..=20000 {
            let t = starts[s] + tfs[s] * i as f64 / 20000.0;
            let (_, qd, qdd) = eval(&mut tr, t);
            for j in 0..3 {
                vmax[j] = vmax[j].max(qd[j].abs());
                amax[j] = amax[j].max(qdd[j].abs());
            }
        }
        for j in 0..3 {
            assert!(vmax[j] <= KV[j] * (1.0 + 1e-12), "segment {s} joint {j} velocity {}", vmax[j]);
            assert!(amax[j] <= KA[j] * (1.0 + 1e-12), "segment {s} joint {j} acceleration {}", amax[j]);
        }
        // At the analytic peak instant the limiting joint is exactly at its limit
        // (to rounding: 1e-12 relative).
        let lj = tr.limiting_joints()[s].unwrap();
        let (s_peak, lim) = if s == 0 { (0.5, KV[lj]) } else { (0.5 - 3f64.sqrt() / 6.0, KA[lj]) };
        let (_, qd, qdd) = eval(&mut tr, starts[s] + tfs[s] * s_peak);
        let peak = if s == 0 { qd[lj].abs() } else { qdd[lj].abs() };
        assert!((peak / lim - 1.0).abs() < 1e-12, "segment {s}: limiting joint peak {peak} vs {lim}");
    }
    // Dwell: at rest at the middle point.
    let (q, qd, qdd) = eval(&mut tr, starts[0] + tfs[0] + 0.1);
    assert_eq!(q, [3.0, 0.5, 0.1]);
    assert_eq!((qd, qdd), ([0.0; 3], [0.0; 3]));
}

#[test]
fn velocity_is_the_derivative_of_position() {
    // Central differences (h = 1e-5 s): truncation ~ h² q⃛ ≈ 1e-9, rounding ~ 1e-16/h.
    let p = [0.2, -1.0, 0.4, 1.0, 0.0, -0.3, -0.5, 0.5, 0.5];
    let mut tr = JointTrajectory::new(&p, 3, &KV, &KA, 0.1).unwrap();
    let h = 1e-5;
    let dur = tr.duration();
    for i in 1..200 {
        let t = dur * i as f64 / 200.0;
        let (qa, qda, _) = eval(&mut tr, t - h);
        let (_, qd, qdd) = eval(&mut tr, t);
        let (qb, qdb, _) = eval(&mut tr, t + h);
        for j in 0..3 {
            assert!(((qb[j] - qa[j]) / (2.0 * h) - qd[j]).abs() < 1e-8, "t {t} joint {j}");
            assert!(((qdb[j] - qda[j]) / (2.0 * h) - qdd[j]).abs() < 1e-7, "t {t} joint {j}");
        }
    }
}

#[test]
fn zero_segment_and_clamping() {
    let p = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5];
    let mut tr = JointTrajectory::new(&p, 3, &KV, &KA, 0.0).unwrap();
    assert_eq!(tr.duration(), 0.0);
    assert_eq!(tr.limiting_joints(), vec![None]);
    assert_eq!(tr.limiting_kinds(), vec![LimitKind::None]);
    let (q, qd, _) = eval(&mut tr, 3.0);
    assert_eq!((q, qd), ([0.5; 3], [0.0; 3]));
    // Reference trait samples the same law; t beyond the end holds the last point.
    let p = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
    let mut tr = JointTrajectory::new(&p, 3, &KV, &KA, 0.0).unwrap();
    let (mut q, mut qd, mut qdd) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    tr.sample(tr.duration() + 1.0, &mut q, &mut qd, &mut qdd).unwrap();
    assert_eq!(q, [1.0; 3]);
    tr.sample(-1.0, &mut q, &mut qd, &mut qdd).unwrap();
    assert_eq!(q, [0.0; 3]);
}

#[test]
fn refusals_name_the_field() {
    let p = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
    let err = |r: lwrsim_core::Result<JointTrajectory>| r.unwrap_err().to_string();
    assert!(err(JointTrajectory::new(&p[..3], 3, &KV, &KA, 0.0)).contains("at least 2 rows"));
    assert!(err(JointTrajectory::new(&p[..5], 3, &KV, &KA, 0.0)).contains("(m, 3)"));
    assert!(err(JointTrajectory::new(&p, 3, &KV[..2], &KA, 0.0)).contains("kv must have 3"));
    assert!(err(JointTrajectory::new(&p, 3, &[1.0, 0.0, 1.0], &KA, 0.0)).contains("kv[1] (joint 2) must be positive"));
    assert!(err(JointTrajectory::new(&p, 3, &KV, &[1.0, 1.0, f64::NAN], 0.0)).contains("ka[2]"));
    assert!(err(JointTrajectory::new(&p, 3, &KV, &KA, -1.0)).contains("dwell"));
    let mut bad = p;
    bad[4] = f64::NAN;
    assert!(err(JointTrajectory::new(&bad, 3, &KV, &KA, 0.0)).contains("point 2, joint 2"));
    let inf = [f64::INFINITY; 3];
    assert!(err(JointTrajectory::new(&p, 3, &inf, &inf, 0.0)).contains("cannot both be infinite"));
    // One infinite limit is fine: the other one sets the time.
    let tr = JointTrajectory::new(&p, 3, &KV, &inf, 0.0).unwrap();
    assert!((tr.duration() - 15.0 / (8.0 * 0.5)).abs() < 1e-14);
}

#[test]
fn joint_limit_check_names_point_and_joint() {
    let robot = common::lwr4();
    let mut p = vec![0.0; 14];
    p[7 + 3] = 2.2; // A4 range is ±120°
    let tr = JointTrajectory::new(&p, 7, &[1.0; 7], &[1.0; 7], 0.0).unwrap();
    let msg = tr.check_joint_limits(&robot).unwrap_err().to_string();
    assert!(msg.contains("point 2, joint 4 (A4)"), "{msg}");
    p[7 + 3] = 1.0;
    let tr = JointTrajectory::new(&p, 7, &[1.0; 7], &[1.0; 7], 0.0).unwrap();
    tr.check_joint_limits(&robot).unwrap();
}

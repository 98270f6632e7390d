//! Joint-space trajectories (docs/model.md §11): the degree-5 rest-to-rest law, minimum
//! time under per-joint velocity and acceleration limits, synchronised over the
//! joints, and multi-point motions through rest with an optional dwell; and the
//! [`Reference`] trait every reference implements (this one, the Fourier
//! excitation, the Cartesian reference) and the closed loop samples.

use crate::error::{Error, Result};
use crate::robot::Robot;

/// What the closed loop follows: q_d, q̇_d, q̈_d sampled once per period.
pub trait Reference {
    fn dof(&self) -> usize;
    fn duration(&self) -> f64;
    /// q_d, q̇_d, q̈_d at time t (called once per sample with increasing t). An Err stops the run.
    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()>;
}

/// Peak of ṙ·tf for r(s) = 10s³ - 15s⁴ + 6s⁵ (at s = 1/2).
pub const QUINTIC_PEAK_VELOCITY: f64 = 15.0 / 8.0;
/// Peak of |r̈|·tf² (at s = 1/2 ± √3/6).
pub const QUINTIC_PEAK_ACCELERATION: f64 = 5.773_502_691_896_258; // 10/√3

/// The degree-5 law and its first two derivatives with respect to s, for s in [0, 1].
#[inline(always)]
pub fn quintic(s: f64) -> (f64, f64, f64) {
    let s2 = s * s;
    let s3 = s2 * s;
    (s3 * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2), 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2))
}

/// Minimum duration of a degree-5 move of amplitude |d| under kv and ka, and which
/// of the two limits sets it.
pub fn quintic_min_time(d: f64, kv: f64, ka: f64) -> (f64, LimitKind) {
    let d = d.abs();
    if d == 0.0 {
        return (0.0, LimitKind::None);
    }
    let tv = QUINTIC_PEAK_VELOCITY * d / kv;
    let ta = (QUINTIC_PEAK_ACCELERATION * d / ka).sqrt();
    if tv >= ta {
        (tv, LimitKind::Velocity)
    } else {
        (ta, LimitKind::Acceleration)
    }
}

/// Which limit set a segment's duration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitKind {
    Velocity,
    Acceleration,
    /// No joint moves in this segment.
    None,
}

impl LimitKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            LimitKind::Velocity => "velocity",
            LimitKind::Acceleration => "acceleration",
            LimitKind::None => "none",
        }
    }
}

/// One degree-5 segment between two consecutive points.
#[derive(Clone, Debug)]
struct Segment {
    start: f64,
    tf: f64,
    limiting_joint: Option<usize>,
    kind: LimitKind,
}

/// A multi-point joint motion: each pair of consecutive points is joined by a
/// synchronised minimum-time degree-5 segment, rest to rest, with `dwell` seconds
/// at rest between segments.
#[derive(Clone, Debug)]
pub struct JointTrajectory {
    n: usize,
    /// m × n, row-major.
    points: Vec<f64>,
    segments: Vec<Segment>,
    dwell: f64,
    duration: f64,
    /// Segment of the last evaluation (samples come in increasing t).
    cursor: usize,
}

fn check_values(name: &str, x: &[f64], n: usize) -> Result<()> {
    if x.len() != n {
        return Err(Error::Trajectory(format!("{name} must have {n} entries (one per joint), got {}", x.len())));
    }
    for (j, &v) in x.iter().enumerate() {
        if v.is_nan() || v <= 0.0 {
            return Err(Error::Trajectory(format!("{name}[{j}] (joint {}) must be positive, got {v}", j + 1)));
        }
    }
    Ok(())
}

impl JointTrajectory {
    /// `points`: m × n row-major (m ≥ 2), passed through at rest; `kv`, `ka`: the
    /// velocity and acceleration limits per joint (> 0; +inf allowed for one of them);
    /// `dwell`: time at rest between segments (s, ≥ 0).
    pub fn new(points: &[f64], n: usize, kv: &[f64], ka: &[f64], dwell: f64) -> Result<Self> {
        if n == 0 {
            return Err(Error::Trajectory("points must have at least one column (joint)".into()));
        }
        if !points.len().is_multiple_of(n) {
            return Err(Error::Trajectory(format!("points must be an (m, {n}) array, got {} values", points.len())));
        }
        let m = points.len() / n;
        if m < 2 {
            return Err(Error::Trajectory(format!("points must have at least 2 rows (start and end), got {m}")));
        }
        if let Some(i) = points.iter().position(|v| !v.is_finite()) {
            return Err(Error::Trajectory(format!(
                "points[{}, {}] (point {}, joint {}) is {} (every entry must be finite)",
                i / n,
                i % n,
                i / n + 1,
                i % n + 1,
                points[i]
            )));
        }
        check_values("kv", kv, n)?;
        check_values("ka", ka, n)?;
        if !dwell.is_finite() || dwell < 0.0 {
            return Err(Error::Trajectory(format!("dwell must be finite and >= 0 s, got {dwell}")));
        }
        let mut segments = Vec::with_capacity(m - 1);
        let mut t = 0.0;
        for i in 0..m - 1 {
            let (mut tf, mut joint, mut kind) = (0.0, None, LimitKind::None);
            for j in 0..n {
                let d = points[(i + 1) * n + j] - points[i * n + j];
                let (tj, kj) = quintic_min_time(d, kv[j], ka[j]);
                if d != 0.0 && !(tj > 0.0 && tj.is_finite()) {
                    return Err(Error::Trajectory(format!(
                        "segment {} (points {} to {}), joint {}: kv and ka cannot both be infinite for a moving joint",
                        i + 1,
                        i + 1,
                        i + 2,
                        j + 1
                    )));
                }
                if tj > tf {
                    (tf, joint, kind) = (tj, Some(j), kj);
                }
            }
            if i > 0 {
                t += dwell;
            }
            segments.push(Segment { start: t, tf, limiting_joint: joint, kind });
            t += tf;
        }
        Ok(JointTrajectory { n, points: points.to_vec(), segments, dwell, duration: t, cursor: 0 })
    }

    pub fn dof(&self) -> usize {
        self.n
    }

    pub fn duration(&self) -> f64 {
        self.duration
    }

    pub fn dwell(&self) -> f64 {
        self.dwell
    }

    /// The points, m × n row-major.
    pub fn points(&self) -> &[f64] {
        &self.points
    }

    pub fn segment_durations(&self) -> Vec<f64> {
        self.segments.iter().map(|s| s.tf).collect()
    }

    /// Start time of each segment (s).
    pub fn segment_starts(&self) -> Vec<f64> {
        self.segments.iter().map(|s| s.start).collect()
    }

    /// The joint (0-based) that sets each segment's duration, None when no joint moves.
    pub fn limiting_joints(&self) -> Vec<Option<usize>> {
        self.segments.iter().map(|s| s.limiting_joint).collect()
    }

    pub fn limiting_kinds(&self) -> Vec<LimitKind> {
        self.segments.iter().map(|s| s.kind).collect()
    }

    /// Refuses points outside the robot's joint limits (message names point and joint).
    pub fn check_joint_limits(&self, robot: &Robot) -> Result<()> {
        if robot.dof() != self.n {
            return Err(Error::Trajectory(format!("the trajectory has {} joints, the robot {}", self.n, robot.dof())));
        }
        for (i, p) in self.points.chunks(self.n).enumerate() {
            for (j, (v, joint)) in p.iter().zip(robot.joints()).enumerate() {
                let l = &joint.limits;
                if *v < l.q_min || *v > l.q_max {
                    return Err(Error::Trajectory(format!(
                        "point {}, joint {} ({}): {v} rad is outside the joint range [{}, {}] rad",
                        i + 1,
                        j + 1,
                        joint.name,
                        l.q_min,
                        l.q_max
                    )));
                }
            }
        }
        Ok(())
    }

    /// q, q̇, q̈ at time t (clamped to [0, duration]).
    pub fn evaluate(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let n = self.n;
        let t = t.clamp(0.0, self.duration);
        // Move the cursor to the segment containing t (forward for increasing t).
        if self.segments[self.cursor].start > t {
            self.cursor = 0;
        }
        while self.cursor + 1 < self.segments.len() && self.segments[self.cursor + 1].start <= t {
            self.cursor += 1;
        }
        let i = self.cursor;
        let seg = &self.segments[i];
        let p0 = &self.points[i * n..(i + 1) * n];
        let p1 = &self.points[(i + 1) * n..(i + 2) * n];
        let tau = t - seg.start;
        if seg.tf == 0.0 || tau >= seg.tf {
            // At rest at the segment's end (dwell, or a segment that does not move).
            q.copy_from_slice(p1);
            qd.iter_mut().for_each(|x| *x = 0.0);
            qdd.iter_mut().for_each(|x| *x = 0.0);
            return;
        }
        let (r, dr, ddr) = quintic(tau / seg.tf);
        let (k1, k2) = (dr / seg.tf, ddr / (seg.tf * seg.tf));
        for j in 0..n {
            let d = p1[j] - p0[j];
            q[j] = p0[j] + r * d;
            qd[j] = k1 * d;
            qdd[j] = k2 * d;
        }
    }

    /// The motion at t = 0, ts, 2 ts, ... up to `t_end` (default: the duration),
    /// as flat row-major columns; the count is [`crate::limits::sample_count`]'s.
    pub fn sample_every(&mut self, ts: f64, t_end: Option<f64>) -> Result<JointSamples> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(Error::Trajectory(format!("ts must be finite and > 0 s, got {ts}")));
        }
        let t_end = t_end.unwrap_or(self.duration);
        if !(t_end.is_finite() && t_end >= 0.0) {
            return Err(Error::Trajectory(format!("t_end must be finite and >= 0 s, got {t_end}")));
        }
        let n = self.n;
        let rows = crate::limits::sample_count(t_end, ts, n)?;
        let mut out = JointSamples::zeros(rows, n);
        out.t.iter_mut().enumerate().for_each(|(k, t)| *t = k as f64 * ts);
        for k in 0..rows {
            let s = k * n..(k + 1) * n;
            self.evaluate(out.t[k], &mut out.q[s.clone()], &mut out.qd[s.clone()], &mut out.qdd[s]);
        }
        Ok(out)
    }
}

/// A joint motion sampled at `rows` times: t (rows), q, q̇, q̈ (rows × n, row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct JointSamples {
    pub rows: usize,
    pub n: usize,
    pub t: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
}

impl JointSamples {
    pub fn zeros(rows: usize, n: usize) -> Self {
        JointSamples {
            rows,
            n,
            t: vec![0.0; rows],
            q: vec![0.0; rows * n],
            qd: vec![0.0; rows * n],
            qdd: vec![0.0; rows * n],
        }
    }
}

impl Reference for JointTrajectory {
    fn dof(&self) -> usize {
        self.n
    }

    fn duration(&self) -> f64 {
        self.duration
    }

    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()> {
        self.evaluate(t, q, qd, qdd);
        Ok(())
    }
}

//! Cartesian degree-5 trajectories (docs/model.md §12, §14) and the Cartesian joint
//! reference of the closed loop: q_d = IGM(X_d) warm-started from the previous
//! q_d, q̇_d = J# [ṗ; ω], q̈_d = J# ([p̈; ω̇] - J̇ q̇_d).

use nalgebra::{Matrix3, Matrix4, Vector3, Vector6};

use crate::error::{Error, Result};
use crate::igm::{Igm, IgmError, IgmOptions};
use crate::names::Named;
use crate::robot::{transform, Robot};
use crate::rotation::{bryant_rate_matrix, bryant_to_rotation, exp_rotation, log_rotation, rotation_to_bryant};
use crate::trajectory::{quintic, quintic_min_time, JointSamples, JointTrajectory};

/// r and its first two time derivatives at time t of a move of duration tf
/// (the degree-5 law of [`crate::trajectory::quintic`]; at rest outside [0, tf]).
#[inline]
fn law(t: f64, tf: f64) -> (f64, f64, f64) {
    if tf <= 0.0 || t >= tf {
        return (1.0, 0.0, 0.0);
    }
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let (r, dr, ddr) = quintic(t / tf);
    (r, dr / tf, ddr / (tf * tf))
}

#[inline]
fn min_time(d: f64, kv: f64, ka: f64) -> f64 {
    quintic_min_time(d, kv, ka).0
}

/// How orientation is interpolated between two poses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OrientationMode {
    /// Each Bryant angle follows its own degree-5 law (the lab's scheme).
    Bryant,
    /// Rotation about the fixed axis of R_f R_iᵀ by r(t)·angle.
    Geodesic,
}

impl Named for OrientationMode {
    const FIELD: &'static str = "orientation";
    const VALUES: &'static [Self] = &[OrientationMode::Bryant, OrientationMode::Geodesic];
    const NAMES: &'static [&'static str] = &["bryant", "geodesic"];
}

/// Cartesian speed or acceleration limits `name` (kv, ka) as the trajectory
/// takes them: 6 values (x, y, z, θ1, θ2, θ3), or in geodesic mode also 4
/// (x, y, z, rotation angle), the angle's limit then holding for all three.
pub fn cartesian_limits(name: &str, v: &[f64], mode: OrientationMode) -> Result<[f64; 6]> {
    match (v.len(), mode) {
        (6, _) => Ok([v[0], v[1], v[2], v[3], v[4], v[5]]),
        (4, OrientationMode::Geodesic) => Ok([v[0], v[1], v[2], v[3], v[3], v[3]]),
        (k, OrientationMode::Geodesic) => Err(Error::Trajectory(format!(
            "{name} must have 6 values (x, y, z, theta1, theta2, theta3) or 4 (x, y, z, rotation angle), got {k}"
        ))),
        (k, OrientationMode::Bryant) => {
            Err(Error::Trajectory(format!("{name} must have 6 values (x, y, z, theta1, theta2, theta3), got {k}")))
        }
    }
}

/// The desired tool motion at one instant (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartesianState {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
    pub r: Matrix3<f64>,
    /// Bryant angles of r (the interpolated ones in Bryant mode).
    pub theta: [f64; 3],
    pub w: Vector3<f64>,
    pub wd: Vector3<f64>,
}

impl CartesianState {
    /// X = (x, y, z, θ1, θ2, θ3).
    pub fn pose(&self) -> [f64; 6] {
        [self.p.x, self.p.y, self.p.z, self.theta[0], self.theta[1], self.theta[2]]
    }
    pub fn transform(&self) -> Matrix4<f64> {
        transform(&self.r, &self.p)
    }
    /// [ṗ; ω].
    pub fn twist(&self) -> Vector6<f64> {
        Vector6::new(self.v.x, self.v.y, self.v.z, self.w.x, self.w.y, self.w.z)
    }
    /// [p̈; ω̇].
    pub fn twist_dot(&self) -> Vector6<f64> {
        Vector6::new(self.a.x, self.a.y, self.a.z, self.wd.x, self.wd.y, self.wd.z)
    }
}

#[derive(Clone, Debug)]
struct Segment {
    t0: f64,
    tf: f64,
    p_i: Vector3<f64>,
    dp: Vector3<f64>,
    theta_i: Vector3<f64>,
    dtheta: Vector3<f64>,
    r_i: Matrix3<f64>,
    /// Geodesic: unit axis and angle of R_f R_iᵀ.
    axis: Vector3<f64>,
    angle: f64,
}

/// A multi-point Cartesian motion through rest: one synchronised degree-5
/// segment between consecutive poses, an optional dwell between segments.
#[derive(Clone, Debug)]
pub struct CartesianTrajectory {
    mode: OrientationMode,
    segments: Vec<Segment>,
    waypoints: Vec<[f64; 6]>,
    duration: f64,
}

impl CartesianTrajectory {
    /// Poses X = (x, y, z, θ1, θ2, θ3) (m, rad); kv, ka for x, y, z, θ1, θ2, θ3
    /// (m/s, m/s², rad/s, rad/s²). In geodesic mode the rotation angle is limited
    /// by the smallest of the three orientation entries.
    pub fn new(
        waypoints: &[[f64; 6]],
        kv: &[f64; 6],
        ka: &[f64; 6],
        dwell: f64,
        mode: OrientationMode,
    ) -> Result<Self> {
        const COORD: [&str; 6] = ["x", "y", "z", "theta1", "theta2", "theta3"];
        if waypoints.is_empty() {
            return Err(Error::Trajectory("a Cartesian trajectory needs at least one pose".into()));
        }
        for (i, w) in waypoints.iter().enumerate() {
            if let Some(k) = w.iter().position(|v| !v.is_finite()) {
                return Err(Error::Trajectory(format!("pose {i}: {} is {} (must be finite)", COORD[k], w[k])));
            }
        }
        for (name, lim) in [("kv", kv), ("ka", ka)] {
            if let Some(k) = lim.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(Error::Trajectory(format!(
                    "{name} for {} must be a finite number > 0, got {}",
                    COORD[k], lim[k]
                )));
            }
        }
        if !(dwell.is_finite() && dwell >= 0.0) {
            return Err(Error::Trajectory(format!("dwell must be a finite number >= 0 (s), got {dwell}")));
        }
        let kv_rot = kv[3].min(kv[4]).min(kv[5]);
        let ka_rot = ka[3].min(ka[4]).min(ka[5]);
        let mut segments = Vec::with_capacity(waypoints.len().saturating_sub(1));
        let mut t0 = 0.0;
        for pair in waypoints.windows(2) {
            let (xi, xf) = (&pair[0], &pair[1]);
            let p_i = Vector3::new(xi[0], xi[1], xi[2]);
            let dp = Vector3::new(xf[0], xf[1], xf[2]) - p_i;
            let theta_i = Vector3::new(xi[3], xi[4], xi[5]);
            let dtheta = Vector3::new(xf[3], xf[4], xf[5]) - theta_i;
            let r_i = bryant_to_rotation(&[xi[3], xi[4], xi[5]]);
            let r_f = bryant_to_rotation(&[xf[3], xf[4], xf[5]]);
            let rv = log_rotation(&(r_f * r_i.transpose()));
            let angle = rv.norm();
            let axis = if angle > 0.0 { rv / angle } else { Vector3::z() };
            let mut tf = (0..3).map(|k| min_time(dp[k], kv[k], ka[k])).fold(0.0, f64::max);
            tf = match mode {
                OrientationMode::Bryant => (0..3).map(|k| min_time(dtheta[k], kv[3 + k], ka[3 + k])).fold(tf, f64::max),
                OrientationMode::Geodesic => tf.max(min_time(angle, kv_rot, ka_rot)),
            };
            segments.push(Segment { t0, tf, p_i, dp, theta_i, dtheta, r_i, axis, angle });
            t0 += tf + dwell;
        }
        let duration = segments.last().map_or(0.0, |s| s.t0 + s.tf);
        Ok(CartesianTrajectory { mode, segments, waypoints: waypoints.to_vec(), duration })
    }

    pub fn duration(&self) -> f64 {
        self.duration
    }

    pub fn mode(&self) -> OrientationMode {
        self.mode
    }

    pub fn waypoints(&self) -> &[[f64; 6]] {
        &self.waypoints
    }

    /// Start time and duration of each segment.
    pub fn segment_times(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.segments.iter().map(|s| (s.t0, s.tf))
    }

    fn rest(&self, x: &[f64; 6]) -> CartesianState {
        let theta = [x[3], x[4], x[5]];
        CartesianState {
            p: Vector3::new(x[0], x[1], x[2]),
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            r: bryant_to_rotation(&theta),
            theta,
            w: Vector3::zeros(),
            wd: Vector3::zeros(),
        }
    }

    /// The motion at every time of `t`.
    pub fn sample_at(&self, t: &[f64]) -> Vec<CartesianState> {
        t.iter().map(|&t| self.evaluate(t)).collect()
    }

    /// X_d, Ẋ_d, Ẍ_d at time t (clamped to [0, duration]: at rest outside).
    pub fn evaluate(&self, t: f64) -> CartesianState {
        // The segment running at t, or the last one started (dwell: at rest at its end).
        let k = self.segments.partition_point(|s| s.t0 <= t);
        if k == 0 {
            return self.rest(&self.waypoints[0]);
        }
        let s = &self.segments[k - 1];
        if t >= s.t0 + s.tf {
            return self.rest(&self.waypoints[k]);
        }
        let (r, rd, rdd) = law(t - s.t0, s.tf);
        let p = s.p_i + s.dp * r;
        let (v, a) = (s.dp * rd, s.dp * rdd);
        match self.mode {
            OrientationMode::Bryant => {
                let th = s.theta_i + s.dtheta * r;
                let (thd, thdd) = (s.dtheta * rd, s.dtheta * rdd);
                let theta = [th.x, th.y, th.z];
                let b = bryant_rate_matrix(&theta);
                let (s1, c1) = th.x.sin_cos();
                let (s2, c2) = th.y.sin_cos();
                // Ḃ of B = [1 0 s2; 0 c1 -s1c2; 0 s1 c1c2].
                let bd = Matrix3::new(
                    0.0,
                    0.0,
                    c2 * thd.y,
                    0.0,
                    -s1 * thd.x,
                    -c1 * c2 * thd.x + s1 * s2 * thd.y,
                    0.0,
                    c1 * thd.x,
                    -s1 * c2 * thd.x - c1 * s2 * thd.y,
                );
                CartesianState { p, v, a, r: bryant_to_rotation(&theta), theta, w: b * thd, wd: b * thdd + bd * thd }
            }
            OrientationMode::Geodesic => {
                let rot = exp_rotation(&(s.axis * (r * s.angle))) * s.r_i;
                CartesianState {
                    p,
                    v,
                    a,
                    r: rot,
                    theta: rotation_to_bryant(&rot),
                    w: s.axis * (rd * s.angle),
                    wd: s.axis * (rdd * s.angle),
                }
            }
        }
    }
}

/// Joint reference of a Cartesian motion, sampled in increasing time.
#[derive(Clone, Debug)]
pub struct CartesianReference {
    robot: Robot,
    trajectory: CartesianTrajectory,
    igm: Igm,
    opts: IgmOptions,
    /// IGM of the first pose: where the Cartesian part starts.
    q_start: Vec<f64>,
    /// Last solution, its rates and time. Newton starts from the prediction
    /// q + Δt q̇ + Δt²/2 q̈ (close: few iterations); the null-space pull goes to
    /// the half-step q + Δt/2 q̇, which makes the solutions follow the
    /// minimum-norm flow q̇ = J# Ẋ to O(Δt²) (pulling to the previous q leaves
    /// an O(Δt) null-space drift between q_d and q̇_d).
    q_prev: Vec<f64>,
    qd_prev: Vec<f64>,
    qdd_prev: Vec<f64>,
    t_prev: f64,
    start: Vec<f64>,
    seed: Vec<f64>,
    /// Optional joint-space move to q_start before the Cartesian motion (e.g.
    /// out of the singular upright q = 0); the Cartesian part starts at t_cart.
    approach: Option<JointTrajectory>,
    /// Time at which the Cartesian part starts (after the approach).
    t_cart: f64,
}

/// The first waypoint of `trajectory` out of the reach of `igm`'s robot
/// (docs/model.md §13), refused before anything is solved or run: the IGM's
/// out-of-reach failure, the pose quoted as given, its index in the message.
pub fn check_waypoints_reach(igm: &Igm, trajectory: &CartesianTrajectory) -> std::result::Result<(), IgmError> {
    let waypoints = trajectory.waypoints();
    let positions: Vec<[f64; 3]> = waypoints.iter().map(|x| [x[0], x[1], x[2]]).collect();
    match first_out_of_reach(igm, &positions) {
        None => Ok(()),
        Some((index, mut e)) => {
            e.target = waypoints[index]; // quoted as given
            Err(e.within(format!("pose {index} of the Cartesian trajectory refused"), None))
        }
    }
}

/// The first of `positions` (m, world frame) out of the reach of `igm`'s robot
/// (docs/model.md §13), with its index (from 0): the reach needs the position
/// only, so a scenario checks its waypoints before their orientations are known.
pub fn first_out_of_reach(igm: &Igm, positions: &[[f64; 3]]) -> Option<(usize, IgmError)> {
    positions.iter().enumerate().find_map(|(index, p)| {
        let t = transform(&Matrix3::identity(), &Vector3::from(*p));
        igm.check_reach(&t).err().map(|e| (index, e))
    })
}

/// Joint speed and acceleration limits of the approach move (kv_joint,
/// ka_joint): the given ones, else the robot file's qd_max and qdd_max, which
/// must then all be finite and > 0.
pub fn approach_limits(
    robot: &Robot,
    kv_joint: Option<Vec<f64>>,
    ka_joint: Option<Vec<f64>>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let pick = |name: &str, given: Option<Vec<f64>>, from_file: Vec<f64>| match given {
        Some(v) => Ok(v),
        None if from_file.iter().all(|v| v.is_finite() && *v > 0.0) => Ok(from_file),
        None => Err(Error::Config(format!(
            "{name} is needed for the joint approach (the robot file does not give every limit)"
        ))),
    };
    let kv = pick("kv_joint", kv_joint, robot.joints().iter().map(|j| j.limits.qd_max).collect())?;
    let ka = pick("ka_joint", ka_joint, robot.joints().iter().map(|j| j.limits.qdd_max).collect())?;
    Ok((kv, ka))
}

impl CartesianReference {
    /// Checks every waypoint against the reach (before anything runs, see
    /// [`check_waypoints_reach`]) and solves the first pose from `seed`, with
    /// `opts.restarts` restarts; along the path a failure is an error, never a
    /// jump to another branch (no restarts).
    pub fn new(robot: &Robot, trajectory: CartesianTrajectory, seed: &[f64], opts: IgmOptions) -> Result<Self> {
        let n = robot.dof();
        if seed.len() != n {
            return Err(Error::Config(format!("seed must have {n} entries (one per joint), got {}", seed.len())));
        }
        opts.check()?;
        let mut igm = Igm::new(robot);
        check_waypoints_reach(&igm, &trajectory)?;
        let first = trajectory.evaluate(0.0);
        let mut q_start = vec![0.0; n];
        // The first pose may be far from the seed: restarts allowed there only.
        igm.solve(robot, &first.transform(), seed, &opts, &mut q_start)
            .map_err(|e| e.within("first pose of the Cartesian trajectory", None))?;
        let opts = IgmOptions { restarts: 0, ..opts };
        Ok(CartesianReference {
            robot: robot.clone(),
            trajectory,
            igm,
            opts,
            q_prev: q_start.clone(),
            qd_prev: vec![0.0; n],
            qdd_prev: vec![0.0; n],
            t_prev: 0.0,
            start: vec![0.0; n],
            seed: vec![0.0; n],
            q_start,
            approach: None,
            t_cart: 0.0,
        })
    }

    /// Prepends a synchronised degree-5 joint move from `q_from` to the start of
    /// the Cartesian path (joint limits kv, ka per joint), then `dwell` seconds at rest.
    pub fn with_joint_approach(mut self, q_from: &[f64], kv: &[f64], ka: &[f64], dwell: f64) -> Result<Self> {
        let n = self.robot.dof();
        for (name, v) in [("q_from", q_from), ("kv", kv), ("ka", ka)] {
            if v.len() != n {
                return Err(Error::Trajectory(format!(
                    "{name} must have {n} entries (one per joint), got {}",
                    v.len()
                )));
            }
        }
        if let Some(j) = q_from.iter().position(|v| !v.is_finite()) {
            return Err(Error::Trajectory(format!("q_from[{j}] is {} (must be finite)", q_from[j])));
        }
        for (name, v) in [("kv", kv), ("ka", ka)] {
            if let Some(j) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(Error::Trajectory(format!("{name}[{j}] must be a finite number > 0, got {}", v[j])));
            }
        }
        if !(dwell.is_finite() && dwell >= 0.0) {
            return Err(Error::Trajectory(format!("dwell must be a finite number >= 0 (s), got {dwell}")));
        }
        for (j, joint) in self.robot.joints().iter().enumerate() {
            if q_from[j] < joint.limits.q_min || q_from[j] > joint.limits.q_max {
                return Err(Error::Trajectory(format!(
                    "q_from[{j}] = {} is outside the limits of joint {}",
                    q_from[j], joint.name
                )));
            }
        }
        let points: Vec<f64> = q_from.iter().chain(&self.q_start).copied().collect();
        let approach = JointTrajectory::new(&points, n, kv, ka, 0.0)?;
        self.t_cart = approach.duration() + dwell;
        self.approach = Some(approach);
        Ok(self)
    }

    pub fn trajectory(&self) -> &CartesianTrajectory {
        &self.trajectory
    }

    /// Joint configuration at the start of the Cartesian part.
    pub fn q_start(&self) -> &[f64] {
        &self.q_start
    }

    /// Time at which the Cartesian part starts (0 without a joint approach).
    pub fn cartesian_start(&self) -> f64 {
        self.t_cart
    }

    pub fn dof(&self) -> usize {
        self.robot.dof()
    }

    pub fn duration(&self) -> f64 {
        self.t_cart + self.trajectory.duration()
    }

    /// Desired tool motion at t (at rest at the first pose during the approach).
    pub fn cartesian(&self, t: f64) -> CartesianState {
        self.trajectory.evaluate(t - self.t_cart)
    }

    /// The reference at every time of `t` (meant non-decreasing: each solve is
    /// warm-started from the previous sample), with X_d: q, q̇, q̈ (rows × n) and
    /// x (rows × 6), row-major. Err names the time of a failed solve.
    pub fn sample_at(&mut self, t: &[f64]) -> Result<(JointSamples, Vec<f64>)> {
        let (rows, n) = (t.len(), self.dof());
        let mut out = JointSamples::zeros(rows, n);
        out.t.copy_from_slice(t);
        let mut x = vec![0.0; rows * 6];
        for (k, &tk) in t.iter().enumerate() {
            let s = k * n..(k + 1) * n;
            self.sample(tk, &mut out.q[s.clone()], &mut out.qd[s.clone()], &mut out.qdd[s])?;
            x[6 * k..6 * k + 6].copy_from_slice(&self.cartesian(tk).pose());
        }
        Ok((out, x))
    }

    /// Warm start from the first pose at rest (the Cartesian start).
    fn rest_at_start(&mut self) {
        self.q_prev.copy_from_slice(&self.q_start);
        self.qd_prev.fill(0.0);
        self.qdd_prev.fill(0.0);
        self.t_prev = self.t_cart;
    }

    /// q_d, q̇_d, q̈_d at t. Meant for increasing t (each solve starts from the
    /// previous solution); a time before the Cartesian start resets the warm start.
    pub fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()> {
        if !t.is_finite() {
            return Err(Error::Trajectory(format!("Cartesian reference: time {t} is not finite")));
        }
        if t < self.t_cart {
            if let Some(ap) = &mut self.approach {
                ap.evaluate(t, q, qd, qdd);
                self.rest_at_start();
                return Ok(());
            }
        }
        let tc = t - self.t_cart;
        if tc <= 0.0 || t < self.t_prev {
            self.rest_at_start();
        }
        let dt = t - self.t_prev;
        for j in 0..self.seed.len() {
            self.start[j] = self.q_prev[j] + dt * (self.qd_prev[j] + 0.5 * dt * self.qdd_prev[j]);
            self.seed[j] = self.q_prev[j] + 0.5 * dt * self.qd_prev[j];
        }
        let x = self.trajectory.evaluate(tc);
        self.igm
            .solve_from(&self.robot, &x.transform(), &self.start, &self.seed, &self.opts, q)
            .map_err(|e: IgmError| e.within(format!("Cartesian reference at t = {t:.6} s"), Some(t)))?;
        self.igm.rates_and_accelerations(&self.robot, q, &x.twist(), &x.twist_dot(), &self.opts, qd, qdd);
        self.q_prev.copy_from_slice(q);
        self.qd_prev.copy_from_slice(qd);
        self.qdd_prev.copy_from_slice(qdd);
        self.t_prev = t;
        Ok(())
    }
}

impl crate::trajectory::Reference for CartesianReference {
    fn dof(&self) -> usize {
        CartesianReference::dof(self)
    }
    fn duration(&self) -> f64 {
        CartesianReference::duration(self)
    }
    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()> {
        CartesianReference::sample(self, t, q, qd, qdd)
    }
}

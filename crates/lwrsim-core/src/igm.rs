//! Inverse geometric model (docs/model.md §13): Newton iteration with a damped
//! pseudo-inverse, a null-space objective and joint limits, warm-started from the
//! previous solution so that solutions along a path are continuous.
//!
//! One iteration, with e = [p_d - p; log(R_d Rᵀ)] and z the null-space objective:
//!
//! ```text
//! q ← q + z + Jᵀ (J Jᵀ + λ² I)⁻¹ (e - J z)      (= J# e + (I - J# J) z)
//! ```
//!
//! Joints whose step would cross a limit are moved onto the limit and removed
//! from J for the rest of that iteration (their move is taken out of e), so every
//! iterate is within limits. A failure is an [`IgmError`], never a substitute.

use std::f64::consts::PI;

use nalgebra::{Cholesky, Matrix3, Matrix4, Matrix6, Vector3, Vector6, U6};

use crate::dynamics::Data;
use crate::error::Error;
pub use crate::error::{IgmContext, IgmError, IgmFailure};
use crate::kinematics::{jdot_qd, pose_jacobian};
use crate::names::Named;
use crate::robot::{JointType, Robot};
use crate::rotation::rotation_to_bryant;
pub use crate::rotation::{exp_rotation, log_rotation};

/// What the null-space term pulls towards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// Stay near the seed (the previous solution along a path).
    Seed,
    /// Stay near the middle of each joint's range (away from the limits).
    Limits,
}

impl Named for Objective {
    const FIELD: &'static str = "objective";
    const VALUES: &'static [Self] = &[Objective::Seed, Objective::Limits];
    const NAMES: &'static [&'static str] = &["seed", "limits"];
}

/// Settings of the IGM. `Default` gives the values of docs/model.md §13.
#[derive(Clone, Copy, Debug)]
pub struct IgmOptions {
    /// Position tolerance on |p_d - p| (m).
    pub tol_p: f64,
    /// Orientation tolerance on |log(R_d Rᵀ)| (rad).
    pub tol_o: f64,
    pub max_iter: usize,
    /// Largest damping λ, reached when σ_min(J) = 0.
    pub damping: f64,
    /// σ_min(J) below which the damping is raised (smoothly, from 0).
    pub sigma_threshold: f64,
    /// Gain k0 of the null-space term (0: none; 1: full pull each iteration).
    pub null_gain: f64,
    pub objective: Objective,
    /// Largest position / orientation error taken in one step (m, rad): a far
    /// target is approached along a straight line in task space.
    pub max_step_p: f64,
    pub max_step_o: f64,
    /// Extra attempts from fixed spread-out starts after a failure (see [`Igm::solve`]);
    /// a path keeps 0 after its first pose (see `CartesianReference::new`).
    pub restarts: usize,
}

impl Default for IgmOptions {
    fn default() -> Self {
        IgmOptions {
            tol_p: 1e-10,
            tol_o: 1e-10,
            max_iter: 100,
            damping: 0.05,
            sigma_threshold: 0.05,
            null_gain: 1.0,
            objective: Objective::Seed,
            max_step_p: 0.1,
            max_step_o: 0.5,
            restarts: 4,
        }
    }
}

impl IgmOptions {
    pub fn check(&self) -> crate::error::Result<()> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Config(format!("{name} must be a finite number > 0, got {v}")))
            }
        };
        pos("tol_p", self.tol_p)?;
        pos("tol_o", self.tol_o)?;
        pos("sigma_threshold", self.sigma_threshold)?;
        pos("max_step_p", self.max_step_p)?;
        pos("max_step_o", self.max_step_o)?;
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(Error::Config(format!("damping must be a finite number >= 0, got {}", self.damping)));
        }
        if !(self.null_gain.is_finite() && (0.0..=1.0).contains(&self.null_gain)) {
            return Err(Error::Config(format!("null_gain must be in [0, 1], got {}", self.null_gain)));
        }
        if self.max_iter == 0 {
            return Err(Error::Config("max_iter must be at least 1".into()));
        }
        Ok(())
    }
}

/// How a solve went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IgmReport {
    pub iterations: usize,
    /// |p_d - p| (m) and |log(R_d Rᵀ)| (rad) at the returned q.
    pub residual_p: f64,
    pub residual_o: f64,
    /// Estimated smallest singular value of J at the returned q.
    pub sigma_min: f64,
    /// Restarts used (0: converged from the seed).
    pub restarts: usize,
}

/// Centre (world frame) and radius of a ball that holds every reachable tool
/// position: the first joint origin that no joint moves, and the sum of the
/// link lengths after it plus the tool offset (an upper bound; exact for the
/// LWR: 0.40 + 0.39 m from the shoulder). Infinite for an unbounded prismatic joint.
pub fn reach(robot: &Robot) -> (Vector3<f64>, f64) {
    let link_length = |joint: &crate::robot::Joint| {
        let m = &joint.mdh;
        match m.joint_type {
            JointType::Revolute => m.d.hypot(m.r_offset),
            JointType::Prismatic => {
                let l = &joint.limits;
                m.d.hypot((m.r_offset + l.q_min).abs().max((m.r_offset + l.q_max).abs()))
            }
        }
    };
    let r0 = robot.base().fixed_view::<3, 3>(0, 0).into_owned();
    let mut centre: Vector3<f64> = robot.base().fixed_view::<3, 1>(0, 3).into_owned();
    let joints = robot.joints();
    // A revolute first joint does not move its own origin O1: the ball is centred
    // there (the shoulder of the LWR); a prismatic one does: centre at O0.
    let first = if joints[0].mdh.joint_type == JointType::Revolute {
        centre += r0 * robot.geometry()[0].transform(0.0).1;
        1
    } else {
        0
    };
    let radius: f64 =
        joints[first..].iter().map(link_length).sum::<f64>() + robot.tool().fixed_view::<3, 1>(0, 3).norm();
    (centre, radius)
}

#[inline(always)]
fn column(jac: &[f64], k: usize) -> Vector6<f64> {
    Vector6::from_column_slice(&jac[6 * k..6 * k + 6])
}

/// Below this error norm the damping fades out (as |e|²), so the last Newton
/// steps are undamped: quadratic convergence near a singularity, and still
/// linear (not stalled) at a singular solution, where σ² shrinks like |e|.
const DAMPING_ERROR_SCALE: f64 = 1e-3;

/// Tolerance of the reach check (m).
const REACH_SLACK: f64 = 1e-9;

/// Largest joint move in one iteration (rad or m).
const MAX_JOINT_STEP: f64 = 0.3;

/// Workspace of the IGM for one robot; a warm solve allocates nothing.
#[derive(Clone, Debug)]
pub struct Igm {
    data: Data,
    jac: Vec<f64>,
    q: Vec<f64>,
    z: Vec<f64>,
    dq: Vec<f64>,
    /// Per joint: None (free) or the limit it is held at this iteration.
    held: Vec<Option<f64>>,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
    q_mid: Vec<f64>,
    /// Estimate of the weakest direction of J Jᵀ, kept between calls (warm
    /// inverse iteration).
    weak: Vector6<f64>,
    centre: Vector3<f64>,
    reach: f64,
}

impl Igm {
    pub fn new(robot: &Robot) -> Self {
        let n = robot.dof();
        let q_min: Vec<f64> = robot.joints().iter().map(|j| j.limits.q_min).collect();
        let q_max: Vec<f64> = robot.joints().iter().map(|j| j.limits.q_max).collect();
        let q_mid = q_min
            .iter()
            .zip(&q_max)
            .map(|(&a, &b)| if a.is_finite() && b.is_finite() { 0.5 * (a + b) } else { f64::NAN })
            .collect();
        let (centre, reach) = reach(robot);
        Igm {
            data: Data::new(robot),
            jac: vec![0.0; 6 * n],
            q: vec![0.0; n],
            z: vec![0.0; n],
            dq: vec![0.0; n],
            held: vec![None; n],
            q_min,
            q_max,
            q_mid,
            weak: Vector6::from_element(1.0 / 6f64.sqrt()),
            centre,
            reach,
        }
    }

    /// Centre and radius of the reach ball (see [`reach`]).
    pub fn reach(&self) -> (Vector3<f64>, f64) {
        (self.centre, self.reach)
    }

    /// The Jacobian of the last evaluation (6 × n, column-major).
    pub fn jacobian(&self) -> &[f64] {
        &self.jac
    }

    /// Refuses a target position outside the reach ball.
    pub fn check_reach(&self, target: &Matrix4<f64>) -> Result<(), IgmError> {
        let p = target.fixed_view::<3, 1>(0, 3).into_owned();
        let distance = (p - self.centre).norm();
        // Rounding slack: a DGM pose of the stretched arm may sit 1e-16 m outside.
        if distance > self.reach + REACH_SLACK {
            return Err(IgmError {
                target: pose_of(target),
                residual_p: f64::NAN,
                residual_o: f64::NAN,
                iterations: 0,
                failure: IgmFailure::OutOfReach { distance, reach: self.reach },
                context: None,
            });
        }
        Ok(())
    }

    /// σ_min(J) of the current Jacobian (all joints) for the report: inverse
    /// iteration on J Jᵀ run to convergence from the last weak direction (the
    /// two steps of `factor` only set the damping and can overestimate σ_min).
    fn sigma_min_converged(&mut self) -> f64 {
        let mut g = Matrix6::zeros();
        for k in 0..self.jac.len() / 6 {
            let c = column(&self.jac, k);
            g.syger(1.0, &c, &c, 1.0);
        }
        g.fill_upper_triangle_with_lower_triangle(); // syger writes the lower half only
        let Some(ch) = g.cholesky() else { return 0.0 };
        let mut v = self.weak;
        let mut last = f64::INFINITY;
        for _ in 0..200 {
            let w = ch.solve(&v);
            let nw = w.norm();
            if !(nw.is_finite() && nw > 0.0) {
                return 0.0;
            }
            v = w / nw;
            let rq = v.dot(&(g * v));
            if (last - rq).abs() <= 1e-13 * rq.abs().max(1e-300) {
                break;
            }
            last = rq;
        }
        self.weak = v;
        v.dot(&(g * v)).max(0.0).sqrt()
    }

    /// σ_min(J) estimate and damping λ² for the current Jacobian (free joints only),
    /// with the Cholesky factor of J Jᵀ + λ² I. `error_norm` scales the damping
    /// down as the iteration converges (pass infinity for rates).
    fn factor(&mut self, opts: &IgmOptions, error_norm: f64) -> (f64, f64, Option<Cholesky<f64, U6>>) {
        let mut g = Matrix6::zeros();
        for (k, h) in self.held.iter().enumerate() {
            if h.is_none() {
                let c = column(&self.jac, k);
                g.syger(1.0, &c, &c, 1.0);
            }
        }
        // Smallest eigenvalue of G by two steps of inverse iteration from the
        // last weak direction (cheap, and exact enough to set a smooth damping).
        let sigma = match g.cholesky() {
            Some(ch) => {
                let mut v = self.weak;
                for _ in 0..2 {
                    v = ch.solve(&v);
                    let nv = v.norm();
                    if !(nv.is_finite() && nv > 0.0) {
                        v = Vector6::from_element(1.0 / 6f64.sqrt());
                        break;
                    }
                    v /= nv;
                }
                self.weak = v;
                (v.dot(&(g * v))).max(0.0).sqrt()
            }
            None => 0.0,
        };
        let eps = opts.sigma_threshold;
        let shape = if sigma < eps { 1.0 - (sigma / eps).powi(2) } else { 0.0 };
        let lambda2 = opts.damping.powi(2) * shape * (error_norm / DAMPING_ERROR_SCALE).min(1.0).powi(2);
        // A tiny floor keeps the factorization defined at an exact singularity.
        let floor = 1e-24 * (1.0 + g.trace());
        let a = g + Matrix6::identity() * (lambda2 + floor);
        (sigma, lambda2, a.cholesky())
    }

    /// Solves the IGM for `target` (world → tool, 4 × 4) from `seed`, writing the
    /// solution into `q_out`. Allocates nothing unless it fails. With
    /// `opts.restarts > 0`, a failed attempt is retried from that many fixed
    /// spread-out configurations (still pulled towards the seed in the null
    /// space): more robust from a poor seed, but the answer may then be another
    /// branch, so path tracking keeps restarts at 0 (a failure is then an error,
    /// never a jump).
    pub fn solve(
        &mut self,
        robot: &Robot,
        target: &Matrix4<f64>,
        seed: &[f64],
        opts: &IgmOptions,
        q_out: &mut [f64],
    ) -> Result<IgmReport, IgmError> {
        self.solve_from(robot, target, seed, seed, opts, q_out)
    }

    /// As [`Igm::solve`], with the Newton start and the null-space goal apart
    /// (along a path: start at the predicted q, pull towards the previous one).
    // Per-joint loops over parallel arrays (q, start, q_min, q_max): an index reads clearer than a zip of four.
    #[allow(clippy::needless_range_loop)]
    pub fn solve_from(
        &mut self,
        robot: &Robot,
        target: &Matrix4<f64>,
        start: &[f64],
        seed: &[f64],
        opts: &IgmOptions,
        q_out: &mut [f64],
    ) -> Result<IgmReport, IgmError> {
        let n = robot.dof();
        assert_eq!(seed.len(), n, "seed must have one entry per joint");
        assert_eq!(start.len(), n, "start must have one entry per joint");
        assert_eq!(q_out.len(), n, "q_out must have one entry per joint");
        self.check_reach(target)?;
        let r_d = target.fixed_view::<3, 3>(0, 0).into_owned();
        let p_d: Vector3<f64> = target.fixed_view::<3, 1>(0, 3).into_owned();
        for j in 0..n {
            self.q[j] = start[j].clamp(self.q_min[j], self.q_max[j]);
        }
        let mut best: Option<(IgmFailure, f64, f64)> = None;
        let mut iterations = 0;
        // Fixed sequence of restart points (xorshift), the same for every call.
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        for attempt in 0..=opts.restarts {
            if attempt > 0 {
                for j in 0..n {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                    let (lo, hi) = (self.q_min[j], self.q_max[j]);
                    self.q[j] = if lo.is_finite() && hi.is_finite() {
                        lo + (hi - lo) * u
                    } else {
                        seed[j] + PI * (2.0 * u - 1.0)
                    };
                }
            }
            match self.attempt(robot, &r_d, &p_d, seed, opts) {
                Ok(mut rep) => {
                    q_out.copy_from_slice(&self.q);
                    rep.iterations += iterations;
                    rep.restarts = attempt;
                    return Ok(rep);
                }
                Err((failure, rp, ro)) => {
                    iterations += opts.max_iter;
                    if best.as_ref().is_none_or(|b| rp + ro < b.1 + b.2) {
                        best = Some((failure, rp, ro));
                    }
                }
            }
        }
        let (failure, residual_p, residual_o) = best.expect("at least one attempt");
        Err(IgmError { target: pose_of(target), residual_p, residual_o, iterations, failure, context: None })
    }

    /// One Newton run from self.q; on failure, why and the residual reached.
    // Per-joint loops over parallel arrays (q, seed, q_min, q_max, q_mid, z): an index reads clearer than a zip.
    #[allow(clippy::needless_range_loop)]
    fn attempt(
        &mut self,
        robot: &Robot,
        r_d: &Matrix3<f64>,
        p_d: &Vector3<f64>,
        seed: &[f64],
        opts: &IgmOptions,
    ) -> Result<IgmReport, (IgmFailure, f64, f64)> {
        let n = robot.dof();
        let (mut res_p, mut res_o) = (f64::INFINITY, f64::INFINITY);
        for it in 0..=opts.max_iter {
            let (r, p) = pose_jacobian(robot, &mut self.data, &self.q, &mut self.jac);
            let e_p = p_d - p;
            let e_o = log_rotation(&(r_d * r.transpose()));
            res_p = e_p.norm();
            res_o = e_o.norm();
            if !(res_p.is_finite() && res_o.is_finite()) {
                break;
            }
            if res_p < opts.tol_p && res_o < opts.tol_o {
                // σ at the solution, for the report and the rate solve.
                self.held.iter_mut().for_each(|h| *h = None);
                self.factor(opts, f64::INFINITY);
                let sigma = self.sigma_min_converged();
                return Ok(IgmReport {
                    iterations: it,
                    residual_p: res_p,
                    residual_o: res_o,
                    sigma_min: sigma,
                    restarts: 0,
                });
            }
            if it == opts.max_iter {
                break;
            }
            let scale = (opts.max_step_p / res_p).min(opts.max_step_o / res_o).min(1.0);
            let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z) * scale;
            for j in 0..n {
                let goal = match opts.objective {
                    Objective::Seed => seed[j].clamp(self.q_min[j], self.q_max[j]),
                    Objective::Limits if self.q_mid[j].is_finite() => self.q_mid[j],
                    Objective::Limits => seed[j],
                };
                self.z[j] = opts.null_gain * (goal - self.q[j]);
                self.held[j] = None;
            }
            // Active set: at most one pass per joint.
            for _ in 0..=n {
                let mut e_free = e;
                let mut jz = Vector6::zeros();
                for k in 0..n {
                    let c = column(&self.jac, k);
                    match self.held[k] {
                        Some(lim) => e_free -= c * (lim - self.q[k]),
                        None => jz += c * self.z[k],
                    }
                }
                let (_, _, ch) = self.factor(opts, e.norm());
                let Some(ch) = ch else { break };
                let y = ch.solve(&(e_free - jz));
                let mut crossed = false;
                for k in 0..n {
                    self.dq[k] = match self.held[k] {
                        Some(lim) => lim - self.q[k],
                        None => self.z[k] + column(&self.jac, k).dot(&y),
                    };
                    if self.held[k].is_none() {
                        let next = self.q[k] + self.dq[k];
                        if next > self.q_max[k] {
                            self.held[k] = Some(self.q_max[k]);
                            crossed = true;
                        } else if next < self.q_min[k] {
                            self.held[k] = Some(self.q_min[k]);
                            crossed = true;
                        }
                    }
                }
                if !crossed {
                    break;
                }
            }
            // A bounded joint step keeps the linearisation meaningful far from the
            // answer (a scaled step stays a combination of task and null moves).
            let big = self.dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let shrink = if big > MAX_JOINT_STEP { MAX_JOINT_STEP / big } else { 1.0 };
            for k in 0..n {
                self.q[k] = match (self.held[k], shrink == 1.0) {
                    (Some(lim), true) => lim,
                    _ => (self.q[k] + shrink * self.dq[k]).clamp(self.q_min[k], self.q_max[k]),
                };
            }
        }
        let at_limit: Vec<usize> = (0..n)
            .filter(|&k| {
                let span = (self.q_max[k] - self.q_min[k]).abs().min(1.0);
                let tol = 1e-9 * span;
                self.q[k] >= self.q_max[k] - tol || self.q[k] <= self.q_min[k] + tol
            })
            .collect();
        let failure =
            if at_limit.is_empty() { IgmFailure::NoConvergence } else { IgmFailure::JointLimit { joints: at_limit } };
        Err((failure, res_p, res_o))
    }

    /// Joint rates for a tool twist [v; ω] (world frame) at q:
    /// q̇ = J# [v; ω] with the σ-based damping (minimum norm).
    pub fn rates(&mut self, robot: &Robot, q: &[f64], twist: &Vector6<f64>, opts: &IgmOptions, qd: &mut [f64]) -> f64 {
        pose_jacobian(robot, &mut self.data, q, &mut self.jac);
        self.rates_at_last(twist, opts, qd)
    }

    /// As [`Igm::rates`], with the Jacobian of the last evaluation.
    fn rates_at_last(&mut self, twist: &Vector6<f64>, opts: &IgmOptions, qd: &mut [f64]) -> f64 {
        self.held.iter_mut().for_each(|h| *h = None);
        let (sigma, _, ch) = self.factor(opts, f64::INFINITY);
        let y = ch.map(|c| c.solve(twist)).unwrap_or_else(Vector6::zeros);
        for (k, v) in qd.iter_mut().enumerate() {
            *v = column(&self.jac, k).dot(&y);
        }
        sigma
    }

    /// Joint rates and accelerations for a tool twist and its derivative at q:
    /// q̇ = J# [v; ω], q̈ = J# ([a; ω̇] - J̇ q̇). Returns σ_min(J).
    #[allow(clippy::too_many_arguments)]
    pub fn rates_and_accelerations(
        &mut self,
        robot: &Robot,
        q: &[f64],
        twist: &Vector6<f64>,
        twist_dot: &Vector6<f64>,
        opts: &IgmOptions,
        qd: &mut [f64],
        qdd: &mut [f64],
    ) -> f64 {
        let sigma = self.rates(robot, q, twist, opts, qd);
        let jd = jdot_qd(robot, &mut self.data, q, qd);
        let rhs = twist_dot - Vector6::from_column_slice(&jd);
        // The factor of J Jᵀ + λ² I is unchanged (same q): solve again.
        self.rates_at_last(&rhs, opts, qdd);
        sigma
    }
}

/// (x, y, z, θ1, θ2, θ3) of a 4 × 4 transform.
pub fn pose_of(t: &Matrix4<f64>) -> [f64; 6] {
    let th = rotation_to_bryant(&t.fixed_view::<3, 3>(0, 0).into_owned());
    [t[(0, 3)], t[(1, 3)], t[(2, 3)], th[0], th[1], th[2]]
}

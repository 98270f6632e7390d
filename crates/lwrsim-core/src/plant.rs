//! Plants (docs/model.md §19–§20): what the closed loop drives. A plant integrates
//!
//!   A(q) q̈ + C(q, q̇) q̇ + G(q) + τ_fl(q̇) + τ_fm(q̇) = τ_cmd - offm
//!
//! under a held motor command and reports q, q̇, q̈ and the joint torque sensor
//! τ_s = τ_cmd - offm - diag(Ia) q̈ - τ_fm + offl.
//!
//! [`AnalyticPlant`] integrates this project's own IDM with one of two integrators:
//! - [`Integrator::TimeStepping`] (default): Moreau's midpoint time stepping
//!   (drift–kick–drift, second order for smooth motion) with Coulomb friction
//!   (motor + link) as a set-valued force solved per step (a box-constrained problem
//!   on the joint-space inertia), so stiction is exact: a joint whose net torque
//!   stays below Fc does not move at all.
//! - [`Integrator::Rk4`]: classical RK4 with sign(q̇) regularised as tanh(q̇/ε).
//!
//! docs/control.md explains the choices.

use nalgebra::DMatrix;

use crate::dynamics::{self, Data, LastInputs, Side};
use crate::error::{Error, Result};
use crate::load::ExternalLoad;
use crate::names::Named;
use crate::robot::Robot;

/// What a plant reports at a sample: encoders, their derivatives, joint torque sensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Measurement {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau_s: Vec<f64>,
}

impl Measurement {
    pub fn zeros(n: usize) -> Self {
        Measurement { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], tau_s: vec![0.0; n] }
    }
}

pub trait Plant {
    fn dof(&self) -> usize;
    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<()>;
    /// Advance by dt under the held motor command tau_cmd (already clipped/delayed).
    fn step(&mut self, tau_cmd: &[f64], dt: f64) -> Result<()>;
    fn measurement(&self) -> &Measurement;
}

/// The joint torque sensor (docs/model.md §19): τ_s = τ_m − Ia q̈ − τ_fm + offl,
/// with τ_m the motor torque applied (τ_cmd − offm), τ_fm = Fvm q̇ + τ_c the motor
/// friction and τ_c its Coulomb part (how each plant knows it: §20, §21). Every
/// plant computes its sensor torque here, in this order of operations, so that
/// the Python and the native MuJoCo plant agree to the bit.
#[inline]
pub fn sensor_torque(tau_m: f64, ia: f64, qdd: f64, fvm: f64, qd: f64, tau_c: f64, offl: f64) -> f64 {
    let tau_fm = fvm * qd + tau_c;
    tau_m - ia * qdd - tau_fm + offl
}

/// How the analytic plant integrates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Integrator {
    /// Moreau midpoint time stepping, exact Coulomb friction (stiction).
    TimeStepping,
    /// Classical RK4, Coulomb sign regularised as tanh(q̇/ε).
    Rk4,
}

impl Named for Integrator {
    const FIELD: &'static str = "integrator";
    const VALUES: &'static [Self] = &[Integrator::TimeStepping, Integrator::Rk4];
    const NAMES: &'static [&'static str] = &["time_stepping", "rk4"];
}

impl Integrator {
    pub fn parse(s: &str) -> Result<Self> {
        <Self as Named>::from_name(s).map_err(Error::Plant)
    }

    pub fn as_str(&self) -> &'static str {
        Named::name(*self)
    }
}

/// Coordinate-descent sweeps allowed for one friction problem (7 joints converge in
/// a few tens; the cap only guards against a pathological inertia matrix).
const MAX_SWEEPS: usize = 500;

/// The analytic plant: the robot's IDM integrated by this project.
#[derive(Clone, Debug)]
pub struct AnalyticPlant {
    robot: Robot,
    data: Data,
    /// (q, q̇) of the bias_and_inertia whose C q̇ + G and A data.tau and data.a hold
    /// (forgotten when anything else uses data): an arm at rest skips the pass.
    bias_at: LastInputs,
    integrator: Integrator,
    substeps: usize,
    eps: f64,
    n: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    meas: Measurement,
    // Per joint: total (motor + link) viscous and Coulomb friction, the motor offset.
    fv: Vec<f64>,
    fc: Vec<f64>,
    offm: Vec<f64>,
    // Workspace (no allocation per step). m: the step's matrix A + h/2 diag(Fv);
    // work: the matrix being factored; p, rhs, x: right-hand sides and solution;
    // s: Coulomb share per joint; stuck: joints held at rest in the current solve.
    m: DMatrix<f64>,
    work: DMatrix<f64>,
    p: Vec<f64>,
    x: Vec<f64>,
    rhs: Vec<f64>,
    s: Vec<f64>,
    stuck: Vec<bool>,
    // RK4: stage accelerations k[0..4] and velocities k[4..8], stage state qs, vs.
    // Time stepping: k[0] the midpoint velocity, vs the midpoint configuration, qs
    // the coordinate-descent solution.
    k: [Vec<f64>; 8],
    qs: Vec<f64>,
    vs: Vec<f64>,
    // External wrenches (None: none), the time since reset, the command plus τ_ext.
    external: Option<Box<ExternalLoad>>,
    time: f64,
    tau_ext: Vec<f64>,
}

impl AnalyticPlant {
    /// `substeps` integration steps per `step` call; `friction_epsilon` (rad/s) is
    /// the tanh regularisation of the RK4 integrator (unused by time stepping).
    pub fn new(robot: Robot, integrator: Integrator, substeps: usize, friction_epsilon: f64) -> Result<Self> {
        if substeps == 0 || substeps > crate::limits::MAX_SUBSTEPS {
            return Err(Error::Plant(format!(
                "substeps must be between 1 and {}, got {substeps}",
                crate::limits::MAX_SUBSTEPS
            )));
        }
        if !(friction_epsilon.is_finite() && friction_epsilon > 0.0) {
            return Err(Error::Plant(format!("friction_epsilon must be finite and > 0 rad/s, got {friction_epsilon}")));
        }
        let n = robot.dof();
        let fv = robot.joints().iter().map(|j| j.params.fvm + j.params.fvl).collect();
        let fc = robot.joints().iter().map(|j| j.params.fcm + j.params.fcl).collect();
        let offm = robot.joints().iter().map(|j| j.params.offm).collect();
        let data = Data::new(&robot);
        let z = || vec![0.0; n];
        let mut plant = AnalyticPlant {
            robot,
            data,
            bias_at: LastInputs::default(),
            integrator,
            substeps,
            eps: friction_epsilon,
            n,
            q: z(),
            v: z(),
            meas: Measurement::zeros(n),
            fv,
            fc,
            offm,
            m: DMatrix::zeros(n, n),
            work: DMatrix::zeros(n, n),
            p: z(),
            x: z(),
            rhs: z(),
            s: z(),
            stuck: vec![false; n],
            k: [z(), z(), z(), z(), z(), z(), z(), z()],
            qs: z(),
            vs: z(),
            external: None,
            time: 0.0,
            tau_ext: z(),
        };
        let q0 = vec![0.0; n];
        plant.reset(&q0, &q0)?;
        Ok(plant)
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The same plant (integrator, sub-steps, ε, external wrenches) on another robot
    /// of the same joints: a study's run with its own plant parameters.
    pub fn with_robot(&self, robot: Robot) -> Result<Self> {
        if robot.dof() != self.n {
            return Err(Error::Plant(format!("the robot has {} joints, the plant {}", robot.dof(), self.n)));
        }
        let mut plant = AnalyticPlant::new(robot, self.integrator, self.substeps, self.eps)?;
        plant.external = self.external.clone();
        Ok(plant)
    }

    /// External wrenches the arm feels from now on (src/load.rs), None: none.
    pub fn set_external(&mut self, load: Option<ExternalLoad>) {
        self.external = load.map(Box::new);
    }

    /// One sub-step under τ + τ_ext, τ_ext taken at the sub-step's midpoint (the
    /// configuration time stepping evaluates A at) and time.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn step_loaded(&mut self, tau_cmd: &[f64], h: f64) -> Result<()> {
        let mut buf = std::mem::take(&mut self.tau_ext);
        if let Some(load) = &mut self.external {
            load.add_torques_ahead(&self.robot, &self.q, &self.v, 0.5 * h, self.time + 0.5 * h, tau_cmd, &mut buf);
        }
        let r = match self.integrator {
            Integrator::TimeStepping => self.step_time_stepping(&buf, h),
            Integrator::Rk4 => self.step_rk4(&buf, h),
        };
        self.tau_ext = buf;
        r
    }

    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    pub fn substeps(&self) -> usize {
        self.substeps
    }

    pub fn friction_epsilon(&self) -> f64 {
        self.eps
    }

    /// The stiffest rate of the regularised friction at configuration q: the
    /// largest eigenvalue (1/s) of A(q)⁻¹ diag(Fv + Fc/ε), the Jacobian of
    /// q̈ with respect to q̇ at q̇ = 0. RK4 is stable for h times this below 2.78.
    pub fn friction_stiffness(&mut self, q: &[f64]) -> Result<f64> {
        check_vector("q", q, self.n)?;
        let n = self.n;
        self.bias_at.forget();
        let a = dynamics::inertia(&self.robot, &mut self.data, q).clone();
        let l = a
            .cholesky()
            .ok_or_else(|| Error::Plant("the inertia matrix A(q) is not positive definite".into()))?
            .unpack();
        // A⁻¹ D has the eigenvalues of L⁻¹ D L⁻ᵀ (symmetric).
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            n,
            (0..n).map(|i| self.fv[i] + self.fc[i] / self.eps),
        ));
        let li = l.try_inverse().ok_or_else(|| Error::Plant("singular inertia factor".into()))?;
        let s = &li * d * li.transpose();
        Ok(s.symmetric_eigenvalues().max())
    }

    /// Sub-steps per period ts that keep RK4 stable on the friction's stiffness at q.
    pub fn rk4_substeps_needed(&mut self, q: &[f64], ts: f64) -> Result<usize> {
        let x = ts * self.friction_stiffness(q)? / 2.78;
        // Beyond MAX_SUBSTEPS the answer is "more than allowed": report the limit + 1.
        let cap = crate::limits::MAX_SUBSTEPS + 1;
        Ok(crate::limits::to_count("plant.substeps", x, crate::limits::Rounding::Ceil, cap).unwrap_or(cap).max(1))
    }

    /// C(q, q̇) q̇ + G(q) into data.tau and A(q) into data.a, unless they already
    /// hold those of this very (q, q̇) (bit for bit: the same outputs).
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn bias_and_inertia(&mut self, q: &[f64], v: &[f64]) {
        if !self.bias_at.repeat(&[q, v]) {
            dynamics::bias_and_inertia(&self.robot, &mut self.data, q, v);
        }
    }

    /// Solves work · x = rhs by Cholesky (see [`cholesky_solve_dyn`]); the usual
    /// arm sizes get a copy written out row by row ([`cholesky_solve_unrolled`]).
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn solve_work(&mut self) -> Result<()> {
        let (l, rhs, x) = (self.work.as_mut_slice(), &self.rhs[..], &mut self.x[..]);
        let ok = match self.n {
            7 => cholesky_solve_unrolled!(7; 0 1 2 3 4 5 6; l, rhs, x),
            6 => cholesky_solve_unrolled!(6; 0 1 2 3 4 5; l, rhs, x),
            n => cholesky_solve_dyn(n, l, rhs, x),
        };
        if ok {
            Ok(())
        } else {
            Err(Error::Plant("the inertia matrix A(q) is not positive definite (non-physical parameters?)".into()))
        }
    }

    /// M = A + h/2 diag(Fv) from the A of the last bias_and_inertia.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn fill_m(&mut self, h: f64) {
        self.m.as_mut_slice().copy_from_slice(self.data.a.as_slice());
        for i in 0..self.n {
            self.m[(i, i)] += 0.5 * h * self.fv[i];
        }
    }

    /// Solves M y = rhs with the joints in `stuck` held at y = 0 (their rows and
    /// columns replaced by the identity), by Cholesky into x.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn solve_masked(&mut self) -> Result<()> {
        let n = self.n;
        self.work.as_mut_slice().copy_from_slice(self.m.as_slice());
        for i in 0..n {
            if self.stuck[i] {
                for j in 0..n {
                    self.work[(i, j)] = 0.0;
                    self.work[(j, i)] = 0.0;
                }
                self.work[(i, i)] = 1.0;
                self.rhs[i] = 0.0;
            }
        }
        self.solve_work()
    }

    /// Row i of M times y.
    #[inline(always)]
    fn m_row_dot(&self, i: usize, y: &[f64]) -> f64 {
        row_dot(self.m.as_slice(), self.n, i, y)
    }

    /// Minimises ½ xᵀMx - pᵀx + h Σ Fc_i |x_i| by coordinate descent (projected
    /// Gauss–Seidel on the velocities), warm-started from x. Exact zeros for the
    /// joints that stick.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn coordinate_descent(&mut self, h: f64) {
        let n = self.n;
        for _ in 0..MAX_SWEEPS {
            let mut change: f64 = 0.0;
            let mut scale: f64 = 1e-300;
            for i in 0..n {
                let mii = self.m[(i, i)];
                let r = self.p[i] - self.m_row_dot(i, &self.x) + mii * self.x[i];
                let t = h * self.fc[i];
                let xi = if r > t {
                    (r - t) / mii
                } else if r < -t {
                    (r + t) / mii
                } else {
                    0.0
                };
                change = change.max((xi - self.x[i]).abs());
                scale = scale.max(xi.abs());
                self.x[i] = xi;
            }
            if change <= 1e-15 * scale {
                break;
            }
        }
    }

    /// One step with exact Coulomb friction, drift–kick–drift (Moreau's midpoint
    /// scheme). With q_m = q + h/2 q̇, A = A(q_m), q̇_m = q̇ + h/2 q̈ (q̈ of the last
    /// step), b = τ - offm - (C q̇ + G)(q_m, q̇_m) - Fv q̇ and the viscous term
    /// trapezoidal, the new velocity solves
    ///
    ///   (A + h/2 diag(Fv)) (q̇⁺ - q̇) = h b - h Fc s,  s ∈ Sign(q̇⁺) (set-valued at 0);
    ///
    /// then q⁺ = q_m + h/2 q̇⁺. Second order where the motion is smooth; a joint at
    /// rest that stays at rest keeps q exactly.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn step_time_stepping(&mut self, tau: &[f64], h: f64) -> Result<()> {
        let n = self.n;
        {
            // Drift: q_m = q + h/2 q̇ into vs; the midpoint velocity q̇ + h/2 q̈ (q̈ of
            // the last step, for the Coriolis and centrifugal terms) into k[0].
            let (q, v, qdd) = (&self.q[..n], &self.v[..n], &self.meas.qdd[..n]);
            let (qm, vm) = (&mut self.vs[..n], &mut self.k[0][..n]);
            for i in 0..n {
                qm[i] = q[i] + 0.5 * h * v[i];
                vm[i] = v[i] + 0.5 * h * qdd[i];
            }
        }
        self.time_step_velocity(tau, h)?;
        // Kick done (q̇⁺ in x); drift: q⁺ = q_m + h/2 q̇⁺.
        let (x, qm) = (&self.x[..n], &self.vs[..n]);
        let (v, q, qdd) = (&mut self.v[..n], &mut self.q[..n], &mut self.meas.qdd[..n]);
        for i in 0..n {
            qdd[i] = (x[i] - v[i]) / h;
            q[i] = qm[i] + 0.5 * h * x[i];
            v[i] = x[i];
        }
        Ok(())
    }

    /// q̇⁺ into x and the Coulomb share s_i = (friction used)/Fc_i into s, from the
    /// state q̇ (v), the midpoint configuration q_m (vs) and velocity (k[0]).
    // Per-joint loops over parallel arrays (v, p, fc, fv, stuck, s, x, rhs) and matrix rows: an index reads
    // clearer than a zip.
    #[allow(clippy::needless_range_loop)]
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn time_step_velocity(&mut self, tau: &[f64], h: f64) -> Result<()> {
        let n = self.n;
        let tau = &tau[..n];
        // C q̇ + G and A(q) from one set of link transforms.
        if !self.bias_at.repeat(&[&self.vs, &self.k[0]]) {
            dynamics::bias_and_inertia(&self.robot, &mut self.data, &self.vs, &self.k[0]);
        }
        // h b, kept in p until the solves need it. Guess: moving joints keep their
        // direction, joints at rest stay at rest (Δq̇ = 0 for them). Solve for
        // Δq̇ = q̇⁺ - q̇ and check the guess.
        let mut stuck_count = 0;
        {
            let (v, offm, bias, fv, fc) =
                (&self.v[..n], &self.offm[..n], &self.data.tau[..n], &self.fv[..n], &self.fc[..n]);
            let (p, stuck, s, rhs) = (&mut self.p[..n], &mut self.stuck[..n], &mut self.s[..n], &mut self.rhs[..n]);
            for i in 0..n {
                p[i] = h * (tau[i] - offm[i] - bias[i] - fv[i] * v[i]);
                stuck[i] = fc[i] > 0.0 && v[i] == 0.0;
                stuck_count += stuck[i] as usize;
                s[i] = dynamics::sign(v[i]);
                rhs[i] = p[i] - h * fc[i] * s[i];
            }
        }
        // M = A + h/2 diag(Fv); with no joint at rest it is factored as it is
        // (the usual step), M itself only kept for the masked and friction solves.
        // With every joint at rest (an arm holding still) the masked system is the
        // identity with a zero right-hand side: Δq̇ = 0 without a solve, the same
        // zeros the factorisation gives.
        let all_stuck = stuck_count == n;
        let m_ready = stuck_count > 0 && !all_stuck;
        if all_stuck {
            self.x[..n].fill(0.0);
        } else if m_ready {
            self.fill_m(h);
            self.solve_masked()?;
        } else {
            let work = self.work.as_mut_slice();
            work.copy_from_slice(self.data.a.as_slice());
            let fv = &self.fv[..n];
            for i in 0..n {
                work[i * n + i] += 0.5 * h * fv[i];
            }
            self.solve_work()?;
        }
        let mut ok = true;
        {
            let (v, x, p, fc, stuck, m) =
                (&self.v[..n], &self.x[..n], &self.p[..n], &self.fc[..n], &self.stuck[..n], self.m.as_slice());
            let s = &mut self.s[..n];
            for i in 0..n {
                if stuck[i] {
                    // With every joint held, Δq̇ = 0 and M Δq̇ is exactly 0 (M is not formed).
                    let need = if all_stuck { p[i] } else { p[i] - row_dot(m, n, i, x) };
                    if need.abs() > h * fc[i] {
                        ok = false;
                        break;
                    }
                    s[i] = need / (h * fc[i]);
                } else if fc[i] > 0.0 && (v[i] + x[i]) * s[i] <= 0.0 {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            let (x, v) = (&mut self.x[..n], &self.v[..n]);
            for i in 0..n {
                x[i] += v[i];
            }
            return Ok(());
        }
        // A joint starts, stops or reverses: solve the friction problem on q̇⁺
        // (p = M q̇ + h b), then polish with an exact solve on the set it found.
        if !m_ready {
            self.fill_m(h);
        }
        for i in 0..n {
            self.rhs[i] = self.m_row_dot(i, &self.v) + self.p[i];
        }
        self.p.copy_from_slice(&self.rhs);
        self.x.copy_from_slice(&self.v);
        self.coordinate_descent(h);
        self.qs.copy_from_slice(&self.x);
        for i in 0..n {
            self.stuck[i] = self.fc[i] > 0.0 && self.x[i] == 0.0;
            self.s[i] = dynamics::sign(self.x[i]);
            self.rhs[i] = self.p[i] - h * self.fc[i] * self.s[i];
        }
        self.solve_masked()?;
        let mut ok = true;
        for i in 0..n {
            let fail = if self.stuck[i] {
                (self.p[i] - self.m_row_dot(i, &self.x)).abs() > h * self.fc[i]
            } else {
                self.fc[i] > 0.0 && self.x[i] * self.s[i] <= 0.0
            };
            if fail {
                ok = false;
                break;
            }
        }
        if !ok {
            self.x.copy_from_slice(&self.qs);
        }
        // Coulomb share actually used: Fc s = (p - M q̇⁺)/h, s in [-1, 1].
        for i in 0..n {
            self.s[i] = if self.fc[i] > 0.0 {
                ((self.p[i] - self.m_row_dot(i, &self.x)) / (h * self.fc[i])).clamp(-1.0, 1.0)
            } else {
                0.0
            };
        }
        Ok(())
    }

    /// q̈ = A⁻¹(τ - offm - C q̇ - G - Fv q̇ - Fc tanh(q̇/ε)) into out.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn acceleration(&mut self, q: &[f64], v: &[f64], tau: &[f64], out: usize) -> Result<()> {
        self.bias_and_inertia(q, v);
        for i in 0..self.n {
            let p = &self.robot.joints()[i].params;
            self.rhs[i] =
                tau[i] - p.offm - self.data.tau[i] - self.fv[i] * v[i] - self.fc[i] * (v[i] / self.eps).tanh();
        }
        self.work.as_mut_slice().copy_from_slice(self.data.a.as_slice());
        self.solve_work()?;
        self.k[out].copy_from_slice(&self.x);
        Ok(())
    }

    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn step_rk4(&mut self, tau: &[f64], h: f64) -> Result<()> {
        let n = self.n;
        let (q, v) = (std::mem::take(&mut self.q), std::mem::take(&mut self.v));
        let mut qs = std::mem::take(&mut self.qs);
        let mut vs = std::mem::take(&mut self.vs);
        // k[0..4]: accelerations at the four stages; k[4..8]: their velocities.
        let mut result = Ok(());
        for stage in 0..4 {
            let c = [0.0, 0.5, 0.5, 1.0][stage] * h;
            if stage == 0 {
                qs.copy_from_slice(&q);
                vs.copy_from_slice(&v);
            } else {
                for i in 0..n {
                    qs[i] = q[i] + c * self.k[4 + stage - 1][i];
                    vs[i] = v[i] + c * self.k[stage - 1][i];
                }
            }
            self.k[4 + stage].copy_from_slice(&vs);
            if let Err(e) = self.acceleration(&qs, &vs, tau, stage) {
                result = Err(e);
                break;
            }
        }
        let (mut q, mut v) = (q, v);
        if result.is_ok() {
            for i in 0..n {
                q[i] += h / 6.0 * (self.k[4][i] + 2.0 * self.k[5][i] + 2.0 * self.k[6][i] + self.k[7][i]);
                v[i] += h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
            }
        }
        (self.q, self.v, self.qs, self.vs) = (q, v, qs, vs);
        result
    }

    /// Fills q, q̇ and τ_s of the measurement (q̈ already set).
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    fn finish_measurement(&mut self, tau: &[f64]) {
        let n = self.n;
        let (tau, q, v, s, joints) = (&tau[..n], &self.q[..n], &self.v[..n], &self.s[..n], &self.robot.joints()[..n]);
        let meas = &mut self.meas;
        let (mq, mqd, qdd, tau_s) = (&mut meas.q[..n], &mut meas.qd[..n], &meas.qdd[..n], &mut meas.tau_s[..n]);
        for i in 0..n {
            mq[i] = q[i];
            mqd[i] = v[i];
            let p = &joints[i].params;
            let coulomb = match self.integrator {
                Integrator::TimeStepping => s[i],
                Integrator::Rk4 => (v[i] / self.eps).tanh(),
            };
            let tau_m = tau[i] - p.offm;
            tau_s[i] = sensor_torque(tau_m, p.ia, qdd[i], p.fvm, v[i], p.fcm * coulomb, p.offl);
        }
    }
}

/// Row i of the symmetric n × n matrix m (column-major buffer) times y.
#[inline(always)]
fn row_dot(m: &[f64], n: usize, i: usize, y: &[f64]) -> f64 {
    // Row i is column i, contiguous in column-major storage.
    let col = &m[i * n..(i + 1) * n];
    col.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Row I of the Cholesky factor of the matrix in `l` (rows below I already
/// factored): l[I][j] = (a_Ij - Σ_k<j l_Ik l_jk) / l_jj, l_II = √(a_II - Σ l_Ik²).
/// False if A is not positive definite.
// Indices into two rows of L at once: clearer than zips.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn cholesky_row<const N: usize, const I: usize>(l: &mut [[f64; N]; N]) -> bool {
    for j in 0..I {
        let mut v = l[I][j];
        for k in 0..j {
            v -= l[I][k] * l[j][k];
        }
        l[I][j] = v / l[j][j];
    }
    let mut d = l[I][I];
    for k in 0..I {
        d -= l[I][k] * l[I][k];
    }
    if d.is_nan() || d <= 0.0 {
        return false;
    }
    l[I][I] = d.sqrt();
    true
}

/// Row I of L y = rhs (rows above done), in place in x.
#[inline(always)]
fn forward_row<const N: usize, const I: usize>(l: &[[f64; N]; N], x: &mut [f64; N]) {
    let mut v = x[I];
    for k in 0..I {
        v -= l[I][k] * x[k];
    }
    x[I] = v / l[I][I];
}

/// Row I of Lᵀ x = y (rows below done), column-oriented: x_I, then its share
/// taken from the rows above.
#[inline(always)]
fn backward_row<const N: usize, const I: usize>(l: &[[f64; N]; N], x: &mut [f64; N]) {
    let xi = x[I] / l[I][I];
    x[I] = xi;
    for k in 0..I {
        x[k] -= l[I][k] * xi;
    }
}

/// Solves A x = rhs for a symmetric positive definite N × N A (its buffer `a`,
/// only read) by Cholesky, A = L Lᵀ, then L y = rhs and Lᵀ x = y: the
/// arithmetic of [`cholesky_solve_dyn`], operation for operation, with every row
/// written out (one call per row index, a constant) so that L and y live in
/// registers. Written out for an arm's small matrix, where nalgebra's general
/// factorisation and solves cost more than the sums; and unrolled because a
/// factor kept in memory stalled: each entry is stored alone and read back
/// two at a time, and store-to-load forwarding fails across two stores (the
/// step's solve took 13 % of a run's time for 3 % of its instructions).
/// False if A is not positive definite. A block, not a closure: a closure is a
/// function of its own, compiled for the baseline CPU even inside the x86-64-v3
/// clones of crate::isa.
macro_rules! cholesky_solve_unrolled {
    ($n:literal; $($i:literal)*; $a:expr, $rhs:expr, $x:expr) => {{
        const N: usize = $n;
        let (a, rhs, x): (&[f64], &[f64], &mut [f64]) = ($a, $rhs, $x);
        let (a, rhs, x) = (&a[..N * N], &rhs[..N], &mut x[..N]);
        let mut l = [[0.0; N]; N];
        for (i, row) in l.iter_mut().enumerate() {
            row[..=i].copy_from_slice(&a[i * N..i * N + i + 1]);
        }
        if true $(&& $crate::plant::cholesky_row::<N, $i>(&mut l))* {
            let mut y: [f64; N] = rhs.try_into().expect("N entries");
            $($crate::plant::forward_row::<N, $i>(&l, &mut y);)*
            cholesky_solve_unrolled!(@back l y; $($i)*);
            x.copy_from_slice(&y);
            true
        } else {
            false
        }
    }};
    // The backward rows in reverse order.
    (@back $l:ident $y:ident; ) => {};
    (@back $l:ident $y:ident; $first:literal $($rest:literal)*) => {
        cholesky_solve_unrolled!(@back $l $y; $($rest)*);
        $crate::plant::backward_row::<N, $first>(&$l, &mut $y);
    };
}
use cholesky_solve_unrolled;

/// Cholesky solve for any size, as [`cholesky_solve_unrolled`] computes it for 6
/// and 7 joints. Kept as its own copy: one function of `n` for both, even inlined
/// with a constant, made the whole loop 50 % slower (13.8 → 20.6 ms).
fn cholesky_solve_dyn(n: usize, l: &mut [f64], rhs: &[f64], x: &mut [f64]) -> bool {
    for i in 0..n {
        for j in 0..i {
            let mut v = l[i * n + j];
            for k in 0..j {
                v -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = v / l[j * n + j];
        }
        let mut d = l[i * n + i];
        for k in 0..i {
            d -= l[i * n + k] * l[i * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        l[i * n + i] = d.sqrt();
    }
    for i in 0..n {
        let mut v = rhs[i];
        for k in 0..i {
            v -= l[i * n + k] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
    for i in (0..n).rev() {
        let xi = x[i] / l[i * n + i];
        x[i] = xi;
        for k in 0..i {
            x[k] -= l[i * n + k] * xi;
        }
    }
    true
}

fn check_vector(name: &str, x: &[f64], n: usize) -> Result<()> {
    if x.len() != n {
        return Err(Error::Plant(format!("{name} must have {n} entries (one per joint), got {}", x.len())));
    }
    if let Some(j) = x.iter().position(|v| !v.is_finite()) {
        return Err(Error::Plant(format!("{name}[{j}] (joint {}) is {} (must be finite)", j + 1, x[j])));
    }
    Ok(())
}

impl Plant for AnalyticPlant {
    fn dof(&self) -> usize {
        self.n
    }

    /// Sets the state; the measurement reports q̈ = 0 and the sensor torque of the
    /// arm held still in that state (link-side IDM at q̈ = 0).
    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<()> {
        check_vector("q0", q0, self.n)?;
        check_vector("qd0", qd0, self.n)?;
        self.q.copy_from_slice(q0);
        self.v.copy_from_slice(qd0);
        self.meas.q.copy_from_slice(q0);
        self.meas.qd.copy_from_slice(qd0);
        self.meas.qdd.iter_mut().for_each(|x| *x = 0.0);
        self.bias_at.forget();
        let tau = dynamics::h(&self.robot, &mut self.data, q0, qd0, Side::Link, None);
        self.meas.tau_s.copy_from_slice(tau);
        self.time = 0.0;
        if let Some(load) = &mut self.external {
            // The joint torque sensors feel the wrench on the arm held still.
            load.add_torques(&self.robot, q0, 0.0, &vec![0.0; self.n], &mut self.tau_ext);
            self.meas.tau_s.iter_mut().zip(&self.tau_ext).for_each(|(s, e)| *s -= e);
        }
        Ok(())
    }

    fn step(&mut self, tau_cmd: &[f64], dt: f64) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if crate::isa::has_v3() {
            // SAFETY: this CPU has every feature step_v3 is compiled for.
            return unsafe { self.step_v3(tau_cmd, dt) };
        }
        self.step_any(tau_cmd, dt)
    }

    fn measurement(&self) -> &Measurement {
        &self.meas
    }
}

impl AnalyticPlant {
    crate::isa::v3_copy! {
        /// [`Plant::step`] compiled for x86-64-v3 (crate::isa): the same bits, faster.
        pub(crate) unsafe fn step_v3(&mut self, tau_cmd: &[f64], dt: f64) -> Result<()> {
            self.step_any(tau_cmd, dt)
        }
    }

    /// [`Plant::step`] for any CPU; inlined into each clone with what it calls.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    pub(crate) fn step_any(&mut self, tau_cmd: &[f64], dt: f64) -> Result<()> {
        if tau_cmd.len() != self.n {
            return Err(Error::Plant(format!("tau_cmd must have {} entries, got {}", self.n, tau_cmd.len())));
        }
        if let Some(j) = tau_cmd.iter().position(|v| !v.is_finite()) {
            return Err(Error::Plant(format!("tau_cmd[{j}] (joint {}) is {}", j + 1, tau_cmd[j])));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::Plant(format!("dt must be finite and > 0 s, got {dt}")));
        }
        let h = dt / self.substeps as f64;
        for _ in 0..self.substeps {
            if self.external.is_some() {
                self.step_loaded(tau_cmd, h)?;
            } else {
                match self.integrator {
                    Integrator::TimeStepping => self.step_time_stepping(tau_cmd, h)?,
                    Integrator::Rk4 => self.step_rk4(tau_cmd, h)?,
                }
            }
            self.time += h;
        }
        if let (Some(load), Integrator::Rk4) = (&mut self.external, self.integrator) {
            load.add_torques(&self.robot, &self.q, self.time, tau_cmd, &mut self.tau_ext);
        }
        if self.integrator == Integrator::Rk4 {
            // q̈ at the end of the period under the held command (and the wrenches).
            let (q, v) = (std::mem::take(&mut self.q), std::mem::take(&mut self.v));
            let tau_end = std::mem::take(&mut self.tau_ext);
            let r = self.acceleration(&q, &v, if self.external.is_some() { &tau_end } else { tau_cmd }, 0);
            self.tau_ext = tau_end;
            (self.q, self.v) = (q, v);
            r?;
            self.meas.qdd.copy_from_slice(&self.k[0]);
        }
        self.finish_measurement(tau_cmd);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::cholesky_solve_dyn;
    use nalgebra::DMatrix;

    /// A symmetric positive definite n × n matrix (B Bᵀ + n I from a fixed sequence).
    fn spd(n: usize, seed: f64) -> Vec<f64> {
        let b = DMatrix::from_fn(n, n, |i, j| ((i * n + j) as f64 * 0.7548 + seed).sin());
        let a = &b * b.transpose() + DMatrix::identity(n, n) * n as f64;
        a.as_slice().to_vec()
    }

    fn check(n: usize, solve: impl Fn(&[f64], &[f64], &mut [f64]) -> bool) {
        for seed in [0.1, 1.3, 2.9] {
            let a = spd(n, seed);
            let rhs: Vec<f64> = (0..n).map(|i| (i as f64 - 2.5) * 0.37).collect();
            let mut x = vec![0.0; n];
            assert!(solve(&a, &rhs, &mut x));
            // Independent reference: nalgebra's Cholesky.
            let am = DMatrix::from_column_slice(n, n, &a);
            let reference = am.cholesky().expect("spd").solve(&nalgebra::DVector::from_column_slice(&rhs));
            for i in 0..n {
                assert!((x[i] - reference[i]).abs() <= 1e-12 * reference.amax(), "n {n}, x[{i}]");
            }
            // The written-out rows are the general loop's operations: the same bits.
            let (mut l, mut y) = (a.clone(), vec![0.0; n]);
            assert!(cholesky_solve_dyn(n, &mut l, &rhs, &mut y));
            assert_eq!(
                x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                y.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            // Not positive definite: refused.
            let mut bad = a.clone();
            bad[(n - 1) * n + n - 1] = -1.0;
            assert!(!solve(&bad, &rhs, &mut x), "n {n}: a negative pivot is refused");
        }
    }

    #[test]
    fn written_out_cholesky_solves_as_nalgebra_and_the_general_loop() {
        check(7, |a, r, x| cholesky_solve_unrolled!(7; 0 1 2 3 4 5 6; a, r, x));
        check(6, |a, r, x| cholesky_solve_unrolled!(6; 0 1 2 3 4 5; a, r, x));
    }
}

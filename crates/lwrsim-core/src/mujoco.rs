//! The MuJoCo plant (docs/model.md §21, docs/mujoco.md): its decisions and its
//! step sequence, written against MuJoCo's calls and arrays as a trait
//! ([`Engine`]) so that this crate needs no MuJoCo. The binding supplies the
//! engine (MuJoCo's C functions and the `mujoco` package's array views) and the
//! owner ([`Owner`]: the Python `MujocoPlant` that made the model, for the rare
//! cases); the Python plant asks this module for the same rules
//! ([`StepMode::choose`], [`Coefficients`]), so both give the same numbers.

use crate::error::Error;
use crate::load::ExternalWrench;
use crate::plant::{sensor_torque, Measurement, Plant};
use crate::robot::Robot;

/// The names of the `acceleration` setting: where q̈ and the forces of a
/// measurement are evaluated.
pub const ACCELERATIONS: [&str; 2] = ["state", "step"];

/// How one control period is stepped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepMode {
    /// RK4: mj_step per substep, then mj_forward (RK4 leaves every stage at an
    /// intermediate state).
    Rk4,
    /// acceleration="state" with an Euler-type integrator: mj_step2 then
    /// mj_step1 per substep (position and velocity stages at the new state),
    /// then only the acceleration stage.
    Split,
    /// acceleration="step" (Euler-type integrators): mj_step per substep; q̈ and
    /// the forces are those of the last step, evaluated at its start.
    Step,
}

impl StepMode {
    /// The mode for an integrator (RK4 or an Euler-type one) and an
    /// `acceleration` setting (one of [`ACCELERATIONS`]).
    pub fn choose(rk4: bool, acceleration: &str) -> Result<StepMode, Error> {
        match (acceleration, rk4) {
            ("state", true) => Ok(StepMode::Rk4),
            ("state", false) => Ok(StepMode::Split),
            ("step", false) => Ok(StepMode::Step),
            ("step", true) => Err(Error::Plant(
                "acceleration='step' needs an Euler-type integrator (Euler, implicit, implicitfast): \
                 RK4 leaves MuJoCo's accelerations at an intermediate stage"
                    .into(),
            )),
            (other, _) => Err(Error::Plant(format!("acceleration: expected 'state' or 'step', got '{other}'"))),
        }
    }

    pub fn parse(s: &str) -> Result<StepMode, Error> {
        match s {
            "rk4" => Ok(StepMode::Rk4),
            "split" => Ok(StepMode::Split),
            "step" => Ok(StepMode::Step),
            other => Err(Error::Plant(format!("step mode: expected 'rk4', 'split' or 'step', got '{other}'"))),
        }
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            StepMode::Rk4 => "rk4",
            StepMode::Split => "split",
            StepMode::Step => "step",
        }
    }
}

/// MuJoCo's step h (s) and the steps per control period of dt (s), from the
/// plant's `timestep` and `substeps` settings: either one (the other follows
/// from dt), both (dt must be timestep × substeps) or neither (one step per period).
pub fn period_steps(timestep: Option<f64>, substeps: Option<usize>, dt: f64) -> Result<(f64, usize), Error> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::Plant(format!("dt: expected a finite number > 0 (s), got {dt}")));
    }
    let off = |h: f64, k: usize| (k as f64 * h - dt).abs() > 1e-9 * dt;
    match (timestep, substeps) {
        (None, k) => {
            let k = k.unwrap_or(1);
            Ok((dt / k as f64, k))
        }
        (Some(h), None) => {
            let k = ((dt / h).round() as usize).max(1);
            if off(h, k) {
                return Err(Error::Plant(format!("dt = {dt} s is not a whole number of MuJoCo steps of {h} s")));
            }
            Ok((h, k))
        }
        (Some(h), Some(k)) => {
            if off(h, k) {
                return Err(Error::Plant(format!("dt = {dt} s differs from timestep {h} s x substeps {k}")));
            }
            Ok((h, k))
        }
    }
}

/// The drive coefficients of the MuJoCo plant, per joint: the offsets (not in
/// the MJCF model), the drive inertia and the motor's share of the friction
/// for the sensor torque.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficients {
    pub offm: Vec<f64>,
    pub ia: Vec<f64>,
    /// Fvm; 0 without friction.
    pub fvm: Vec<f64>,
    /// Fcm / (Fcm + Fcl), 0 where Fcm + Fcl = 0 or without friction: MuJoCo's
    /// frictionloss constraint carries the motor's and the link's Coulomb
    /// friction at once.
    pub motor_share: Vec<f64>,
    pub offl: Vec<f64>,
}

impl Coefficients {
    /// The robot's coefficients; `friction` as in the MJCF model (false: no
    /// damping or frictionloss, so no motor friction in the sensor torque).
    pub fn of(robot: &Robot, friction: bool) -> Coefficients {
        let p = || robot.joints().iter().map(|j| &j.params);
        Coefficients {
            offm: p().map(|p| p.offm).collect(),
            ia: p().map(|p| p.ia).collect(),
            fvm: p().map(|p| if friction { p.fvm } else { 0.0 }).collect(),
            motor_share: p()
                .map(|p| {
                    let fc = p.fcm + p.fcl;
                    if friction && fc > 0.0 {
                        p.fcm / fc
                    } else {
                        0.0
                    }
                })
                .collect(),
            offl: p().map(|p| p.offl).collect(),
        }
    }

    pub fn dof(&self) -> usize {
        self.offm.len()
    }

    /// MuJoCo's control for the motor command: τ − offm.
    pub fn control(&self, tau: &[f64], ctrl: &mut [f64]) {
        for ((c, t), off) in ctrl.iter_mut().zip(tau).zip(&self.offm) {
            *c = t - off;
        }
    }

    /// τ_s (docs/model.md §19, §21) from MuJoCo's actuator force τ_a, q̈, q̇ and
    /// its joint friction force f_c (which opposes the motion): the motor
    /// friction is τ_fm = Fvm q̇ − share · f_c.
    pub fn sensor_torques(&self, actuator: &[f64], qdd: &[f64], qd: &[f64], friction: &[f64], tau_s: &mut [f64]) {
        for j in 0..tau_s.len() {
            let coulomb = -(self.motor_share[j] * friction[j]);
            tau_s[j] = sensor_torque(actuator[j], self.ia[j], qdd[j], self.fvm[j], qd[j], coulomb, self.offl[j]);
        }
    }
}

/// True if a joint is outside [q_min, q_max] (or not a number): MuJoCo then has
/// a limit row too, and the friction force must be read from the constraint rows.
pub fn beyond_limits(q: &[f64], q_min: &[f64], q_max: &[f64]) -> bool {
    q.iter().zip(q_min).zip(q_max).any(|((q, lo), hi)| !(q >= lo && q <= hi))
}

/// Adds the force and moment of `w`, scaled by s, at its point (fixed to a body
/// at xpos, orientation xmat by rows) to the body's xfrc_applied `frc` (force
/// then moment about the body's centre of mass xipos, world frame).
pub fn add_body_wrench(w: &ExternalWrench, s: f64, xpos: &[f64], xmat: &[f64], xipos: &[f64], frc: &mut [f64]) {
    let mut p = [0.0; 3];
    for (r, pr) in p.iter_mut().enumerate() {
        *pr = xpos[r] + (0..3).map(|c| xmat[3 * r + c] * w.point[c]).sum::<f64>();
    }
    let d = [p[0] - xipos[0], p[1] - xipos[1], p[2] - xipos[2]];
    let f = [w.force[0] * s, w.force[1] * s, w.force[2] * s];
    let cross = [d[1] * f[2] - d[2] * f[1], d[2] * f[0] - d[0] * f[2], d[0] * f[1] - d[1] * f[0]];
    for k in 0..3 {
        frc[k] += f[k];
        frc[3 + k] += w.moment[k] * s + cross[k];
    }
}

/// MuJoCo's calls and arrays on one model and data (each array of the n dofs).
pub trait Engine {
    /// mj_step.
    fn step(&mut self);
    /// mj_step1.
    fn step1(&mut self);
    /// mj_step2.
    fn step2(&mut self);
    /// mj_forward.
    fn forward(&mut self);
    /// mj_forwardSkip from the velocity stage on: only the acceleration stage.
    fn acceleration_stage(&mut self);
    /// Writes the external wrenches at time t into xfrc_applied, from the body
    /// poses of the last position stage (nothing where there are none).
    fn apply_wrenches(&mut self, t: f64);
    /// True if any of MuJoCo's warning counters is set.
    fn any_warning(&self) -> bool;
    fn ctrl(&mut self) -> &mut [f64];
    fn qpos(&self) -> &[f64];
    fn qvel(&self) -> &[f64];
    fn qacc(&self) -> &[f64];
    fn qfrc_actuator(&self) -> &[f64];
    fn qfrc_constraint(&self) -> &[f64];
}

/// What the plant leaves to the object that owns the MuJoCo model (the Python
/// `MujocoPlant`): the rare cases.
pub trait Owner {
    /// Sets the state (q0, q̇0) and its measurement (q̈ = 0, the sensor torque of
    /// the arm held still).
    fn reset(&mut self, q0: &[f64], qd0: &[f64], meas: &mut Measurement) -> Result<(), Error>;
    /// A new control period dt: sets MuJoCo's step and returns the steps per period.
    fn start_period(&mut self, dt: f64) -> Result<usize, Error>;
    /// The measurement with a joint beyond its limit (the friction force read
    /// apart from the limit force in the constraint rows).
    fn measurement_beyond_limit(&mut self, meas: &mut Measurement) -> Result<(), Error>;
    /// The error for the MuJoCo warning raised in the step that started at t.
    fn warning_error(&self, t: f64) -> Error;
    /// The error for a motor command that is not finite, at time t.
    fn bad_torque_error(&self, t: f64, tau: &[f64]) -> Error;
}

/// What the MuJoCo plant is made with, besides MuJoCo and its owner.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub mode: StepMode,
    pub coefficients: Coefficients,
    /// The joint ranges of the MuJoCo model.
    pub q_min: Vec<f64>,
    pub q_max: Vec<f64>,
}

impl Settings {
    pub fn check(&self) -> Result<(), Error> {
        let n = self.coefficients.dof();
        if self.q_min.len() != n || self.q_max.len() != n {
            return Err(Error::Plant(format!("q_min, q_max: expected {n} values each")));
        }
        Ok(())
    }
}

/// The MuJoCo plant: one control period is a fixed sequence of MuJoCo calls
/// ([`StepMode`]), then the measurement.
pub struct MujocoPlant<E: Engine, O: Owner> {
    engine: E,
    owner: O,
    settings: Settings,
    /// Where the last step started, for StepMode::Step (its constraint rows
    /// belong to that state).
    q_start: Vec<f64>,
    substeps: usize,
    dt: f64,
    time: f64,
    /// False until the first period after a reset has been started.
    synced: bool,
    meas: Measurement,
}

impl<E: Engine, O: Owner> MujocoPlant<E, O> {
    pub fn new(engine: E, owner: O, settings: Settings) -> Result<Self, Error> {
        settings.check()?;
        let n = settings.coefficients.dof();
        Ok(MujocoPlant {
            engine,
            owner,
            settings,
            q_start: vec![0.0; n],
            substeps: 1,
            dt: f64::NAN,
            time: 0.0,
            synced: false,
            meas: Measurement::zeros(n),
        })
    }

    pub fn owner(&self) -> &O {
        &self.owner
    }

    pub fn engine(&self) -> &E {
        &self.engine
    }

    /// One period's MuJoCo calls from time t0, `substeps` steps of h.
    fn advance(&mut self, t0: f64, h: f64) {
        let (e, k) = (&mut self.engine, self.substeps);
        match self.settings.mode {
            StepMode::Rk4 => {
                for i in 0..k {
                    e.apply_wrenches(t0 + i as f64 * h);
                    e.step();
                }
                e.forward();
            }
            StepMode::Split => {
                for i in 0..k {
                    e.apply_wrenches(t0 + i as f64 * h);
                    e.step2();
                    e.step1();
                }
                e.apply_wrenches(t0 + k as f64 * h);
                e.acceleration_stage();
            }
            StepMode::Step => {
                for i in 0..k {
                    if i + 1 == k {
                        self.q_start.copy_from_slice(e.qpos());
                    }
                    e.apply_wrenches(t0 + i as f64 * h);
                    e.step();
                }
            }
        }
    }
}

impl<E: Engine, O: Owner> Plant for MujocoPlant<E, O> {
    fn dof(&self) -> usize {
        self.settings.coefficients.dof()
    }

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<(), Error> {
        self.owner.reset(q0, qd0, &mut self.meas)?;
        self.time = 0.0;
        self.synced = false;
        Ok(())
    }

    fn step(&mut self, tau: &[f64], dt: f64) -> Result<(), Error> {
        let n = self.dof();
        if tau.len() != n {
            return Err(Error::Plant(format!("tau: expected {n} motor torques, got {}", tau.len())));
        }
        if tau.iter().any(|x| !x.is_finite()) {
            // MuJoCo would clamp an infinite torque silently.
            return Err(self.owner.bad_torque_error(self.time, tau));
        }
        if dt != self.dt || !self.synced {
            self.substeps = self.owner.start_period(dt)?;
            self.dt = dt;
            self.synced = true;
        }
        self.settings.coefficients.control(tau, self.engine.ctrl());
        let t0 = self.time;
        self.advance(t0, dt / self.substeps as f64);
        self.time += dt;
        if self.engine.any_warning() {
            return Err(self.owner.warning_error(t0));
        }
        let e = &self.engine;
        // Where the forces were evaluated.
        let s = &self.settings;
        let at = if s.mode == StepMode::Step { &self.q_start[..] } else { e.qpos() };
        if beyond_limits(at, &s.q_min, &s.q_max) {
            return self.owner.measurement_beyond_limit(&mut self.meas);
        }
        let meas = &mut self.meas;
        meas.q.copy_from_slice(e.qpos());
        meas.qd.copy_from_slice(e.qvel());
        meas.qdd.copy_from_slice(e.qacc());
        // Within the limits the only constraint rows are the friction rows, one per dof.
        s.coefficients.sensor_torques(e.qfrc_actuator(), e.qacc(), e.qvel(), e.qfrc_constraint(), &mut meas.tau_s);
        Ok(())
    }

    fn measurement(&self) -> &Measurement {
        &self.meas
    }
}

//! Many runs at once: a work-stealing pool (rayon) runs independent closed
//! loops on every core, each run's outcome kept as a row (its summary, its
//! status and message, and its log when asked), so a run that fails never
//! stops the others. A shared flag stops the batch between runs (Ctrl-C), and
//! a counter tells a progress display how many are done.
//!
//! The summary's figures are those of a single run's summary.json, made by the
//! same function ([`Summary::of`], which the Python summary calls through
//! `_core.log_figures`), so a batch row equals the single run's figures bit for
//! bit; the RMS uses numpy's pairwise summation.
//!
//! A batch is described as tables of shared pieces (references, controllers,
//! plants) and one [`RunSpec`] per run; [`Batch::run`] builds each run on its
//! worker (per-run parameters applied, the limits resolved as a single run
//! resolves them) and [`Batch::run_all`] runs them all.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

#[cfg(feature = "parallel")]
use rayon::prelude::*;

use crate::cartesian::CartesianReference;
use crate::control::{ComputedTorque, Controller, Pid};
use crate::error::{Error, Result};
use crate::fourier::FourierTrajectory;
pub use crate::log::recycle;
use crate::log::Log;
use crate::plant::{AnalyticPlant, Plant};
use crate::robot::Robot;
use crate::sensors::SensorConfig;
use crate::sim::{self, PlantLimits, SimConfig};
use crate::trajectory::{JointTrajectory, Reference};

/// Stops a batch and counts its finished runs; shared with the caller's thread.
#[derive(Debug, Default)]
pub struct Control {
    pub cancel: AtomicBool,
    pub done: AtomicUsize,
}

impl Control {
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

#[cfg(feature = "parallel")]
/// Runs `job(i)` for i in 0..count on `workers` threads (None: one per core).
/// A run not started when `control.cancel` is set comes back as None.
pub fn run_parallel<T, F>(count: usize, workers: Option<usize>, control: &Control, job: F) -> Result<Vec<Option<T>>>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(w) = workers {
        if w == 0 {
            return Err(Error::Config("workers must be >= 1".into()));
        }
        builder = builder.num_threads(w);
    }
    let pool = builder.build().map_err(|e| Error::Config(format!("cannot start the worker threads: {e}")))?;
    Ok(pool.install(|| {
        (0..count)
            .into_par_iter()
            // One run per task: runs are long (milliseconds) next to rayon's cost.
            .with_max_len(1)
            .map(|i| {
                if control.cancelled() {
                    return None;
                }
                let out = job(i);
                control.done.fetch_add(1, Ordering::Relaxed);
                Some(out)
            })
            .collect()
    }))
}

/// numpy's pairwise sum of a contiguous float64 array (blocks of 128, eight
/// accumulators), so sums here equal `np.sum` / `np.mean` to the last bit.
pub fn pairwise_sum(a: &[f64]) -> f64 {
    pairwise_sum_of(0, a.len(), &|i| a[i])
}

/// [`pairwise_sum`] of the values x(start), …, x(start + n - 1), computed as they
/// are summed (e.g. the squares of a strided column): the same additions in the
/// same order as on those values gathered into an array, so the same bits.
#[inline]
pub fn pairwise_sum_of(start: usize, n: usize, x: &impl Fn(usize) -> f64) -> f64 {
    if n < 8 {
        let mut r = 0.0;
        for i in start..start + n {
            r += x(i);
        }
        r
    } else if n <= 128 {
        let mut r = [0.0; 8];
        for (j, rj) in r.iter_mut().enumerate() {
            *rj = x(start + j);
        }
        let mut i = 8;
        while i < n - n % 8 {
            for (j, rj) in r.iter_mut().enumerate() {
                *rj += x(start + i + j);
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        while i < n {
            res += x(start + i);
            i += 1;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum_of(start, n2, x) + pairwise_sum_of(start + n2, n - n2, x)
    }
}

/// The largest |x| of each column of the row-major (rows, n) array x, in one pass
/// over the rows. (The loop stops before a non-finite state is logged, so no NaN
/// reaches a max; one would be passed over, as `f64::max` does.)
fn max_abs_by_column(x: &[f64], n: usize, rows: usize) -> Vec<f64> {
    let x = &x[..rows * n];
    if n > ROW_SUM_JOINTS {
        return (0..n).map(|j| (0..rows).fold(0.0, |m: f64, k| m.max(x[k * n + j].abs()))).collect();
    }
    let mut m = [0.0f64; ROW_SUM_JOINTS];
    for row in x.chunks_exact(n) {
        for (mj, v) in m[..n].iter_mut().zip(row) {
            let a = v.abs();
            *mj = if a > *mj { a } else { *mj }; // a select (maxsd), not a branch
        }
    }
    m[..n].to_vec()
}

/// The most columns [`pairwise_squares_by_column`] and [`max_abs_by_column`] take at once.
const ROW_SUM_JOINTS: usize = 16;

/// For each of the n ≤ 16 columns of the row-major (·, n) array x, the pairwise sum
/// of its squares over `rows` rows from `start`: [`pairwise_sum_of`]'s additions in
/// its order for every column (so the same bits as numpy's `np.sum` of the
/// column's squares), all columns in one pass over the rows; each column's largest
/// |x| into `max_abs` on the way (no NaN reaches it: the loop stops before a
/// non-finite state is logged, and a comparison would pass one over, as `f64::max`).
fn pairwise_squares_by_column(
    x: &[f64],
    n: usize,
    start: usize,
    rows: usize,
    max_abs: &mut [f64; ROW_SUM_JOINTS],
) -> [f64; ROW_SUM_JOINTS] {
    // Each value read once: its square summed, its |x| compared (the log's columns
    // are read from cache, so one pass instead of two halves the time).
    let mut sq = |k: usize, j: usize| {
        let v = x[k * n + j];
        let (a, m) = (v.abs(), max_abs[j]);
        max_abs[j] = if a > m { a } else { m }; // a select (maxsd), not a branch
        v * v
    };
    let mut res = [0.0; ROW_SUM_JOINTS];
    if rows < 8 {
        for k in start..start + rows {
            for (j, r) in res[..n].iter_mut().enumerate() {
                *r += sq(k, j);
            }
        }
    } else if rows <= 128 {
        let mut r = [[0.0; ROW_SUM_JOINTS]; 8];
        for (l, rl) in r.iter_mut().enumerate() {
            for (j, v) in rl[..n].iter_mut().enumerate() {
                *v = sq(start + l, j);
            }
        }
        let mut i = 8;
        while i < rows - rows % 8 {
            for (l, rl) in r.iter_mut().enumerate() {
                for (j, v) in rl[..n].iter_mut().enumerate() {
                    *v += sq(start + i + l, j);
                }
            }
            i += 8;
        }
        for (j, out) in res[..n].iter_mut().enumerate() {
            *out = ((r[0][j] + r[1][j]) + (r[2][j] + r[3][j])) + ((r[4][j] + r[5][j]) + (r[6][j] + r[7][j]));
        }
        while i < rows {
            for (j, out) in res[..n].iter_mut().enumerate() {
                *out += sq(start + i, j);
            }
            i += 1;
        }
    } else {
        let mut n2 = rows / 2;
        n2 -= n2 % 8;
        let a = pairwise_squares_by_column(x, n, start, n2, max_abs);
        let b = pairwise_squares_by_column(x, n, start + n2, rows - n2, max_abs);
        for j in 0..n {
            res[j] = a[j] + b[j];
        }
    }
    res
}

/// A run's figures of merit, per joint (as summary.json's "joints").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    pub samples: usize,
    pub max_position_error: Vec<f64>,
    pub rms_position_error: Vec<f64>,
    pub max_velocity_error: Vec<f64>,
    pub rms_velocity_error: Vec<f64>,
    pub max_torque: Vec<f64>,
    pub clipped_samples: Vec<usize>,
}

impl Summary {
    /// The names of the per-joint figures, in the order of [`Summary::figures`]
    /// (a batch's table has one column of each per joint).
    pub const FIGURES: [&'static str; 6] = [
        "max_position_error",
        "rms_position_error",
        "max_velocity_error",
        "rms_velocity_error",
        "max_torque",
        "clipped_samples",
    ];

    /// The per-joint figures in the order of [`Summary::FIGURES`], the clip counts as
    /// floats (empty for a run that has no samples).
    pub fn figures(&self) -> [std::borrow::Cow<'_, [f64]>; 6] {
        use std::borrow::Cow::{Borrowed, Owned};
        [
            Borrowed(&self.max_position_error[..]),
            Borrowed(&self.rms_position_error[..]),
            Borrowed(&self.max_velocity_error[..]),
            Borrowed(&self.rms_velocity_error[..]),
            Borrowed(&self.max_torque[..]),
            Owned(self.clipped_samples.iter().map(|&c| c as f64).collect()),
        ]
    }

    /// The figures of a log (empty log: no samples, empty figures): [`Summary::of_columns`].
    pub fn of(log: &Log) -> Summary {
        Summary::of_columns(log.n, log.len, &log.e, &log.ed, &log.tau_cmd, &log.clip_count)
    }

    /// The figures of `rows` samples of `n` joints from the row-major (rows, n)
    /// columns e, ė and τ_cmd and the clip counts: one pass over the rows of each,
    /// the maxima taken and the squares summed as each value is read, every column
    /// in numpy's order ([`pairwise_squares_by_column`]; no gathered copy: a 10 s
    /// log's would be 1.2 MB of fresh pages, and a pass per column reads the log n
    /// times).
    pub fn of_columns(n: usize, rows: usize, e: &[f64], ed: &[f64], tau_cmd: &[f64], clip_count: &[usize]) -> Summary {
        if rows == 0 {
            return Summary::default();
        }
        assert!(e.len() >= rows * n && ed.len() >= rows * n && tau_cmd.len() >= rows * n, "columns of rows x n");
        // Each column's RMS and largest |x|.
        let rms_max = |x: &[f64]| -> (Vec<f64>, Vec<f64>) {
            if n <= ROW_SUM_JOINTS {
                let mut max = [0.0; ROW_SUM_JOINTS];
                let sums = pairwise_squares_by_column(x, n, 0, rows, &mut max);
                (sums[..n].iter().map(|s| (s / rows as f64).sqrt()).collect(), max[..n].to_vec())
            } else {
                let sums = (0..n).map(|j| pairwise_sum_of(0, rows, &|k| x[k * n + j] * x[k * n + j]));
                (sums.map(|s| (s / rows as f64).sqrt()).collect(), max_abs_by_column(x, n, rows))
            }
        };
        let ((rms_e, me), (rms_ed, med)) = (rms_max(e), rms_max(ed));
        let mt = max_abs_by_column(tau_cmd, n, rows);
        Summary {
            samples: rows,
            max_position_error: me,
            rms_position_error: rms_e,
            max_velocity_error: med,
            rms_velocity_error: rms_ed,
            max_torque: mt,
            clipped_samples: clip_count.to_vec(),
        }
    }
}

/// Every `every`-th row of a log (the first row kept; every = 1: the log itself).
pub fn decimate(log: &Log, every: usize) -> Log {
    if every <= 1 || log.len == 0 {
        return log.clone();
    }
    let n = log.n;
    let keep: Vec<usize> = (0..log.len).step_by(every).collect();
    let rows = |v: &[f64]| -> Vec<f64> { keep.iter().flat_map(|&k| v[k * n..(k + 1) * n].iter().copied()).collect() };
    Log {
        n,
        len: keep.len(),
        t: keep.iter().map(|&k| log.t[k]).collect(),
        q_d: rows(&log.q_d),
        qd_d: rows(&log.qd_d),
        qdd_d: rows(&log.qdd_d),
        q: rows(&log.q),
        qd: rows(&log.qd),
        qdd: rows(&log.qdd),
        tau_ctrl: rows(&log.tau_ctrl),
        tau_cmd: rows(&log.tau_cmd),
        tau_applied: rows(&log.tau_applied),
        tau_s: rows(&log.tau_s),
        e: rows(&log.e),
        ed: rows(&log.ed),
        clipped: keep.iter().flat_map(|&k| log.clipped[k * n..(k + 1) * n].iter().copied()).collect(),
        clip_count: log.clip_count.clone(),
        // Sensed columns exist only where sensors were configured.
        q_sensed: if log.q_sensed.is_empty() { Vec::new() } else { rows(&log.q_sensed) },
        qd_sensed: if log.qd_sensed.is_empty() { Vec::new() } else { rows(&log.qd_sensed) },
        tau_s_sensed: if log.tau_s_sensed.is_empty() { Vec::new() } else { rows(&log.tau_s_sensed) },
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Ok,
    /// Stopped during the loop (divergence, plant or reference failure).
    Failed,
    /// Refused before the loop (its settings).
    Refused,
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::Refused => "refused",
        }
    }
}

/// One row of a batch: the status, the message (empty when ok), where it
/// stopped, the summary of the samples it ran, the log if kept, the loop's time.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub status: Status,
    pub message: String,
    pub time: Option<f64>,
    pub joint: Option<usize>,
    pub summary: Summary,
    pub log: Option<Log>,
    pub seconds: f64,
}

impl Outcome {
    /// A run refused before its loop started.
    pub fn refused(message: String) -> Outcome {
        Outcome {
            status: Status::Refused,
            message,
            time: None,
            joint: None,
            summary: Summary::default(),
            log: None,
            seconds: 0.0,
        }
    }

    /// The row of a finished loop; the log kept every `keep_every` rows (0: dropped).
    pub fn of(result: Result<Log>, keep_every: usize, seconds: f64) -> Outcome {
        let keep = |log: Log| match keep_every {
            0 => {
                recycle(log);
                None
            }
            1 => Some(log),
            k => {
                let d = decimate(&log, k);
                recycle(log);
                Some(d)
            }
        };
        match result {
            Ok(log) => Outcome {
                status: Status::Ok,
                message: String::new(),
                time: None,
                joint: None,
                summary: Summary::of(&log),
                log: keep(log),
                seconds,
            },
            Err(Error::Simulation(e)) => {
                let message = e.to_string();
                let log = *e.log;
                Outcome {
                    status: Status::Failed,
                    message,
                    time: Some(e.time),
                    joint: e.joint,
                    summary: Summary::of(&log),
                    log: keep(log),
                    seconds,
                }
            }
            Err(e) => Outcome { seconds, ..Outcome::refused(e.to_string()) },
        }
    }
}

/// A run's reference; runs that share one share this copy, each run steps its own clone.
#[derive(Clone, Debug)]
pub enum ReferenceSpec {
    Joint(JointTrajectory),
    Cartesian(Box<CartesianReference>),
    Fourier(FourierTrajectory),
}

impl ReferenceSpec {
    pub fn dof(&self) -> usize {
        match self {
            ReferenceSpec::Joint(t) => t.dof(),
            ReferenceSpec::Cartesian(c) => c.dof(),
            ReferenceSpec::Fourier(f) => f.dof(),
        }
    }

    fn build(&self) -> Box<dyn Reference + Send> {
        match self {
            ReferenceSpec::Joint(t) => Box::new(t.clone()),
            ReferenceSpec::Cartesian(c) => Box::new((**c).clone()),
            ReferenceSpec::Fourier(f) => Box::new(f.clone()),
        }
    }
}

/// A run's controller, as built once; a run with model parameters gets a
/// computed-torque controller on the re-parameterised model, same gains and friction.
#[derive(Clone, Debug)]
pub enum ControllerSpec {
    Pid(Box<Pid>),
    ComputedTorque(Box<ComputedTorque>),
    /// Commanded by the batch's policy ([`Batch::run_lockstep`]).
    Policy,
}

impl ControllerSpec {
    /// The controller of one run (Err: the refusal's message).
    fn build(&self, model_parameters: Option<&[f64]>) -> std::result::Result<Box<dyn Controller>, String> {
        match (self, model_parameters) {
            (ControllerSpec::Pid(p), None) => Ok(Box::new((**p).clone())),
            (ControllerSpec::Pid(_), Some(_)) => {
                Err("model parameters are for a computed-torque controller's model".into())
            }
            (ControllerSpec::Policy, _) => Err("this run is commanded by a policy: run the batch in lockstep".into()),
            (ControllerSpec::ComputedTorque(c), None) => Ok(Box::new((**c).clone())),
            (ControllerSpec::ComputedTorque(c), Some(chi)) => {
                let model = c.model().with_parameters(chi).map_err(|e| format!("the controller's model: {e}"))?;
                if let Some(why) = model.physical_problem() {
                    return Err(format!("the controller's model is not physical: {why}"));
                }
                let (kp, kv) = c.gains();
                let c = ComputedTorque::new(model, kp, kv, c.friction()).map_err(|e| format!("the controller: {e}"))?;
                Ok(Box::new(c))
            }
        }
    }
}

/// A run's plant: an analytic plant (each run steps its own copy, on its own
/// robot when the run has plant parameters) or one of the batch's MuJoCo plants.
#[derive(Clone, Debug)]
pub enum PlantSpec {
    Analytic(Box<AnalyticPlant>),
    Mujoco,
}

impl PlantSpec {
    /// The analytic plant of one run (Err: the refusal's message).
    fn analytic(plant: &AnalyticPlant, plant_parameters: Option<&[f64]>) -> std::result::Result<AnalyticPlant, String> {
        let Some(chi) = plant_parameters else {
            return Ok(plant.clone());
        };
        let robot = plant.robot().with_parameters(chi).map_err(|e| format!("the plant's robot: {e}"))?;
        if let Some(why) = robot.physical_problem() {
            return Err(format!("the plant's robot is not physical: {why}"));
        }
        // The run's own robot, the plant's settings and external wrenches kept.
        plant.with_robot(robot).map_err(|e| format!("the plant: {e}"))
    }
}

/// What one run is: the shared pieces are indices into the batch's tables.
#[derive(Clone, Debug)]
pub struct RunSpec {
    pub reference: usize,
    pub controller: usize,
    pub plant: usize,
    pub ts: f64,
    pub duration: f64,
    pub delay_samples: usize,
    /// Replaces the computed-torque model's standard parameters (None: as built).
    pub model_parameters: Option<Vec<f64>>,
    /// Replaces the analytic plant robot's standard parameters (None: as built).
    pub plant_parameters: Option<Vec<f64>>,
    /// The sensors between plant and controller (None: exact measurements).
    pub sensors: Option<SensorConfig>,
}

/// A plant lent to one run at a time: the caller owns the MuJoCo plants (one
/// MjData each) and hands the batch a handle per plant.
pub trait LentPlant: Send {
    fn plant(&mut self) -> &mut dyn Plant;
}

/// The MuJoCo plants of a batch and the robot they simulate (their limits).
struct MujocoPool<P> {
    robot: Robot,
    free: Mutex<Vec<P>>,
    count: usize,
}

/// Many runs: the tables of shared pieces, the runs, and how much of each log to keep.
pub struct Batch<P> {
    pub references: Vec<ReferenceSpec>,
    pub controllers: Vec<ControllerSpec>,
    pub plants: Vec<PlantSpec>,
    pub runs: Vec<RunSpec>,
    /// Keep every k-th row of each log (0: no log).
    pub keep_every: usize,
    mujoco: Option<MujocoPool<P>>,
}

impl<P: LentPlant> Batch<P> {
    pub fn new(
        references: Vec<ReferenceSpec>,
        controllers: Vec<ControllerSpec>,
        plants: Vec<PlantSpec>,
        runs: Vec<RunSpec>,
        keep_every: usize,
    ) -> Self {
        Batch { references, controllers, plants, runs, keep_every, mujoco: None }
    }

    /// Gives the batch its MuJoCo plants (all simulating `robot`); none: no pool.
    pub fn with_mujoco(mut self, robot: Robot, plants: Vec<P>) -> Self {
        if !plants.is_empty() {
            let count = plants.len();
            self.mujoco = Some(MujocoPool { robot, free: Mutex::new(plants), count });
        }
        self
    }

    /// The worker threads for `requested` (None: one per core): never more than
    /// the MuJoCo plants when a run uses them (one MjData per worker).
    pub fn workers(&self, requested: Option<usize>) -> Result<Option<usize>> {
        let uses_mujoco = self.runs.iter().any(|r| matches!(self.plants[r.plant], PlantSpec::Mujoco));
        if !uses_mujoco {
            return Ok(requested);
        }
        match &self.mujoco {
            None => Err(Error::Config("runs on the MuJoCo plant need mujoco_plants".into())),
            Some(pool) => Ok(Some(requested.unwrap_or(pool.count).min(pool.count))),
        }
    }

    #[cfg(feature = "parallel")]
    /// Runs every run on [`Batch::workers`] threads; rows in order (None: not started).
    pub fn run_all(&self, workers: Option<usize>, control: &Control) -> Result<Vec<Option<Outcome>>> {
        let threads = self.workers(workers)?;
        run_parallel(self.runs.len(), threads, control, |i| self.run(i))
    }

    #[cfg(feature = "parallel")]
    /// Run `i` as a lane of a lockstep under a policy (crate::lockstep): its
    /// reference, its analytic plant (its own parameters applied), its settings; the
    /// controller is the policy. Err: the refusal's message.
    pub fn lane(&self, i: usize) -> std::result::Result<crate::lockstep::Lane, String> {
        let spec = &self.runs[i];
        if spec.model_parameters.is_some() {
            return Err(
                "model parameters are for a computed-torque controller; this run's controller is a policy".into()
            );
        }
        let PlantSpec::Analytic(p) = &self.plants[spec.plant] else {
            return Err(
                "a policy's runs need the analytic plant (a MuJoCo plant is one per worker, not one per run)".into()
            );
        };
        let plant = PlantSpec::analytic(p, spec.plant_parameters.as_deref())?;
        let reference = self.references[spec.reference].build();
        let n = reference.dof();
        let (tau_max, qd_max) =
            sim::resolve_limits(n, None, None, PlantLimits::Robot(plant.robot()), None).map_err(|e| e.to_string())?;
        let mut cfg = SimConfig::new(spec.ts, spec.duration, tau_max, qd_max);
        cfg.delay_samples = spec.delay_samples;
        cfg.sensors = spec.sensors.clone();
        crate::lockstep::Lane::new(reference, Box::new(plant), cfg).map_err(|e| e.to_string())
    }

    #[cfg(feature = "parallel")]
    /// Every run in lockstep under `policy` (crate::lockstep): rows in order, a run
    /// that cannot be a lane refused; every row's seconds is the lockstep's wall time
    /// shared out evenly.
    pub fn run_lockstep(
        &self,
        policy: &mut (dyn crate::lockstep::Policy + Send),
        workers: Option<usize>,
        control: &Control,
    ) -> Result<Vec<Option<Outcome>>> {
        let mut rows: Vec<Option<Outcome>> = vec![None; self.runs.len()];
        let mut lanes = Vec::new();
        let mut at = Vec::new();
        for (i, row) in rows.iter_mut().enumerate() {
            match self.lane(i) {
                Ok(l) => {
                    lanes.push(l);
                    at.push(i);
                }
                Err(message) => *row = Some(Outcome::refused(message)),
            }
        }
        let (logs, seconds) = crate::lockstep::run(lanes, policy, workers, &|| control.cancelled())?;
        let share = seconds / at.len().max(1) as f64;
        for (i, log) in at.into_iter().zip(logs) {
            rows[i] = Some(Outcome::of(log, self.keep_every, share));
            control.done.fetch_add(1, Ordering::Relaxed);
        }
        Ok(rows)
    }

    /// Builds run `i` and runs it: its row (refused when its settings are).
    pub fn run(&self, i: usize) -> Outcome {
        let spec = &self.runs[i];
        let start = Instant::now();
        let mut reference = self.references[spec.reference].build();
        let mut controller = match self.controllers[spec.controller].build(spec.model_parameters.as_deref()) {
            Ok(c) => c,
            Err(message) => return Outcome::refused(message),
        };
        let n = reference.dof();
        let cfg = |limits: PlantLimits<'_>| -> Result<SimConfig> {
            let (tau_max, qd_max) = sim::resolve_limits(n, None, None, limits, None)?;
            let mut cfg = SimConfig::new(spec.ts, spec.duration, tau_max, qd_max);
            cfg.delay_samples = spec.delay_samples;
            cfg.sensors = spec.sensors.clone();
            Ok(cfg)
        };
        let out = match &self.plants[spec.plant] {
            PlantSpec::Analytic(p) => {
                let mut plant = match PlantSpec::analytic(p, spec.plant_parameters.as_deref()) {
                    Ok(p) => p,
                    Err(message) => return Outcome::refused(message),
                };
                cfg(PlantLimits::Robot(plant.robot()))
                    .and_then(|cfg| sim::simulate(reference.as_mut(), controller.as_mut(), &mut plant, &cfg))
            }
            PlantSpec::Mujoco => {
                if spec.plant_parameters.is_some() {
                    return Outcome::refused("plant parameters per run are for the analytic plant".into());
                }
                let Some(pool) = &self.mujoco else {
                    return Outcome::refused("no MuJoCo plant was given to the batch".into());
                };
                let cfg = match cfg(PlantLimits::Robot(&pool.robot)) {
                    Ok(cfg) => cfg,
                    Err(e) => return Outcome::refused(e.to_string()),
                };
                let mut lent = pool.free.lock().expect("pool").pop().expect("one MuJoCo plant per worker");
                let out = sim::simulate(reference.as_mut(), controller.as_mut(), lent.plant(), &cfg);
                pool.free.lock().expect("pool").push(lent);
                out
            }
        };
        Outcome::of(out, self.keep_every, start.elapsed().as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::{pairwise_squares_by_column, pairwise_sum_of};

    /// All columns at once give each column's own pairwise sum of squares, bit for
    /// bit, for row counts on both sides of every block boundary.
    #[test]
    fn squares_by_column_are_each_columns_pairwise_sum() {
        let mut state: u64 = 0x853C_49E6_748F_EA9B;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in [1, 6, 7, 16] {
            for rows in (0..300).chain([1023, 1024, 1025, 10_876]) {
                let x: Vec<f64> = (0..rows * n).map(|_| next() * 1e-3).collect();
                let mut max = [0.0; 16];
                let all = pairwise_squares_by_column(&x, n, 0, rows, &mut max);
                for j in 0..n {
                    let one = pairwise_sum_of(0, rows, &|k| x[k * n + j] * x[k * n + j]);
                    assert_eq!(all[j].to_bits(), one.to_bits(), "n {n}, rows {rows}, column {j}");
                    let m = (0..rows).fold(0.0, |m: f64, k| m.max(x[k * n + j].abs()));
                    assert_eq!(max[j].to_bits(), m.to_bits(), "max, n {n}, rows {rows}, column {j}");
                }
            }
        }
    }
}

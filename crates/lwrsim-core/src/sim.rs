//! The closed loop (docs/model.md §18). Each sample k (t = k Ts) runs the same
//! flat sequence of named stages, one small function each:
//!
//! ```text
//! sample_reference → start (k = 0) → check_divergence → sense → control → clip → delay → log_sample → step
//! ```
//!
//! the reference sampled, the plant's measurement checked and seen through the
//! sensors, the controller's command clipped to ±τ_max, passed through a delay
//! of `delay_samples` periods and a zero-order hold, logged, and the plant
//! advanced by Ts. Every sample is written to preallocated columns.
//!
//! The delay line starts full of the first command: the loop behaves as if the
//! controller had already been holding the arm in its initial state before t = 0
//! (zero torque would let a gravity-loaded arm drop during the first periods).

use crate::control::Controller;
use crate::error::{Error, Result};
use crate::plant::{Measurement, Plant};
use crate::robot::Robot;
use crate::sensors::{SensorConfig, Sensors};

// The pieces of a run defined below the loop, under the loop's names.
pub use crate::error::SimulationError;
pub use crate::log::Log;
pub use crate::trajectory::Reference;

/// Settings of one run.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Sampling period (s).
    pub ts: f64,
    /// Simulated time (s); samples at 0, Ts, ..., floor(duration/Ts) Ts.
    pub duration: f64,
    pub delay_samples: usize,
    /// Initial state; None: the reference at t = 0, and zero velocity.
    pub q0: Option<Vec<f64>>,
    pub qd0: Option<Vec<f64>>,
    /// Torque limits (N·m) the commands are clipped to (+inf: no clipping).
    pub tau_max: Vec<f64>,
    /// The run stops when |q̇_j| exceeds `divergence_factor` × qd_max_j.
    pub qd_max: Vec<f64>,
    pub divergence_factor: f64,
    /// Sensor models between the plant and the controller (None: exact measurements).
    pub sensors: Option<SensorConfig>,
}

impl SimConfig {
    pub fn new(ts: f64, duration: f64, tau_max: Vec<f64>, qd_max: Vec<f64>) -> Self {
        SimConfig {
            ts,
            duration,
            delay_samples: 1,
            q0: None,
            qd0: None,
            tau_max,
            qd_max,
            divergence_factor: 10.0,
            sensors: None,
        }
    }
}

/// What a plant tells of its limits (see [`resolve_limits`]).
pub enum PlantLimits<'a> {
    /// The robot it simulates.
    Robot(&'a Robot),
    /// Limits it states itself (qd_max None: unknown).
    Stated { tau_max: Vec<f64>, qd_max: Option<Vec<f64>> },
    /// Nothing.
    Unknown,
}

/// The torque limits (clipping) and speed limits (divergence) of a run of `n`
/// joints: the given ones (one entry per joint), else the plant's, else those
/// of the controller's model. An unknown qd_max is +inf (the loop then bounds
/// the speed by [`QD_BOUND_UNKNOWN`]); an unknown tau_max is an error.
pub fn resolve_limits(
    n: usize,
    tau_max: Option<Vec<f64>>,
    qd_max: Option<Vec<f64>>,
    plant: PlantLimits<'_>,
    controller_model: Option<&Robot>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let of_robot = |r: &Robot| -> (Vec<f64>, Vec<f64>) {
        (r.joints().iter().map(|j| j.limits.tau_max).collect(), r.joints().iter().map(|j| j.limits.qd_max).collect())
    };
    let known = match plant {
        PlantLimits::Robot(r) => Some(of_robot(r)),
        PlantLimits::Stated { tau_max, qd_max } => Some((tau_max, qd_max.unwrap_or_else(|| vec![f64::INFINITY; n]))),
        PlantLimits::Unknown => controller_model.map(of_robot),
    };
    let (known_tau, known_qd) = match known {
        Some((t, q)) => (Some(t), Some(q)),
        None => (None, None),
    };
    let per_joint = |name: &str, v: Vec<f64>| {
        if v.len() == n {
            Ok(v)
        } else {
            Err(Error::Config(format!("{name} must have {n} entries (one per joint), got {}", v.len())))
        }
    };
    let tau_max = match (tau_max, known_tau) {
        (Some(t), _) => per_joint("tau_max", t)?,
        (None, Some(t)) => t,
        (None, None) => {
            return Err(Error::Config(
                "tau_max is unknown: pass tau_max=, or give the plant a `robot` (or `tau_max`) attribute".into(),
            ))
        }
    };
    let qd_max = match (qd_max, known_qd) {
        (Some(q), _) => per_joint("qd_max", q)?,
        (None, Some(q)) => q,
        (None, None) => vec![f64::INFINITY; n],
    };
    Ok((tau_max, qd_max))
}

/// Speed bound used when a joint's qd_max is unknown (rad/s or m/s).
pub(crate) const QD_BOUND_UNKNOWN: f64 = 1e3;

pub(crate) fn check_config(cfg: &SimConfig, n: usize) -> Result<usize> {
    if !(cfg.ts.is_finite() && cfg.ts > 0.0) {
        return Err(Error::Config(format!("ts must be finite and > 0 s, got {}", cfg.ts)));
    }
    if !(cfg.duration.is_finite() && cfg.duration >= 0.0) {
        return Err(Error::Config(format!("duration must be finite and >= 0 s, got {}", cfg.duration)));
    }
    // One rule for the log's size (crate::limits), checked before it is allocated.
    let rows = crate::limits::sample_count(cfg.duration, cfg.ts, n).map_err(|e| Error::Config(e.to_string()))?;
    crate::limits::check_integer(
        "timing.delay_samples",
        cfg.delay_samples as i128,
        0,
        crate::limits::MAX_DELAY_SAMPLES as i128,
    )
    .map_err(|e| Error::Config(e.to_string()))?;
    for (name, v) in [("tau_max", &cfg.tau_max), ("qd_max", &cfg.qd_max)] {
        if v.len() != n {
            return Err(Error::Config(format!("{name} must have {n} entries, got {}", v.len())));
        }
        if let Some(j) = v.iter().position(|x| x.is_nan() || *x <= 0.0) {
            return Err(Error::Config(format!("{name}[{j}] (joint {}) must be > 0, got {}", j + 1, v[j])));
        }
    }
    for (name, v) in [("q0", &cfg.q0), ("qd0", &cfg.qd0)] {
        if let Some(v) = v {
            if v.len() != n {
                return Err(Error::Config(format!("{name} must have {n} entries, got {}", v.len())));
            }
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::Config(format!("{name}[{j}] (joint {}) is {} (must be finite)", j + 1, v[j])));
            }
        }
    }
    if cfg.delay_samples >= rows.max(2) {
        return Err(Error::Config(format!(
            "delay_samples ({}) must be smaller than the number of samples of the run ({rows})",
            cfg.delay_samples
        )));
    }
    if cfg.divergence_factor.is_nan() || cfg.divergence_factor <= 0.0 {
        return Err(Error::Config("divergence_factor must be > 0".into()));
    }
    Ok(rows)
}

/// Why a run stopped at a sample: the joint concerned (if one) and the message.
pub(crate) struct Stop {
    joint: Option<usize>,
    message: String,
}

impl Stop {
    pub(crate) fn new(joint: Option<usize>, message: String) -> Self {
        Stop { joint, message }
    }
}

/// The desired motion of one sample.
pub(crate) struct Desired {
    pub(crate) q: Vec<f64>,
    pub(crate) qd: Vec<f64>,
    pub(crate) qdd: Vec<f64>,
}

/// The delay of `delay_samples` periods: a ring of the last d commands, the
/// oldest applied next. It starts full of the first command (see the module
/// documentation).
pub(crate) struct DelayLine {
    slots: Vec<f64>,
    head: usize,
    d: usize,
    n: usize,
}

impl DelayLine {
    pub(crate) fn new(d: usize, n: usize) -> Self {
        DelayLine { slots: vec![0.0; d.max(1) * n], head: 0, d, n }
    }

    /// Takes in the clipped command of sample k and gives out the one applied now.
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    pub(crate) fn pass(&mut self, k: usize, tau_c: &[f64], tau_a: &mut [f64]) {
        if self.d == 0 {
            copy_row(tau_a, tau_c);
            return;
        }
        if k == 0 {
            for slot in self.slots.chunks_mut(self.n) {
                slot.copy_from_slice(tau_c);
            }
        }
        let slot = &mut self.slots[self.head * self.n..(self.head + 1) * self.n];
        copy_row(tau_a, slot);
        copy_row(slot, tau_c);
        self.head += 1;
        if self.head == self.d {
            self.head = 0;
        }
    }
}

// The stages of one sample, in the order the loop runs them.

/// reference: q_d, q̇_d, q̈_d at t, which must be finite.
#[cfg_attr(target_arch = "x86_64", inline(always))]
pub(crate) fn sample_reference(
    reference: &mut dyn Reference,
    t: f64,
    r: &mut Desired,
) -> std::result::Result<(), Stop> {
    reference.sample(t, &mut r.q, &mut r.qd, &mut r.qdd).map_err(|msg| Stop::new(None, format!("reference: {msg}")))?;
    match (0..r.q.len()).find(|&j| !(r.q[j].is_finite() && r.qd[j].is_finite() && r.qdd[j].is_finite())) {
        Some(j) => Err(Stop::new(Some(j), "the reference is not finite".into())),
        None => Ok(()),
    }
}

/// start (sample 0 only): the plant put in its initial state (the reference's
/// first q and zero velocity unless given), the controller reset at the period.
fn start(
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    cfg: &SimConfig,
    q_d: &[f64],
) -> std::result::Result<(), Stop> {
    reset_plant(plant, cfg, q_d)?;
    controller.set_period(cfg.ts);
    controller.reset();
    Ok(())
}

/// The plant's part of `start`: its initial state, the reference's first q and zero
/// velocity unless the run gives them.
pub(crate) fn reset_plant(plant: &mut dyn Plant, cfg: &SimConfig, q_d: &[f64]) -> std::result::Result<(), Stop> {
    let q0 = cfg.q0.as_deref().unwrap_or(q_d);
    let zeros = vec![0.0; q_d.len()];
    let qd0 = cfg.qd0.as_deref().unwrap_or(&zeros);
    plant.reset(q0, qd0).map_err(|e| Stop::new(None, format!("plant reset: {e}")))
}

/// check_divergence: the first joint whose measured state is non-finite or too fast.
#[cfg_attr(target_arch = "x86_64", inline(always))]
pub(crate) fn check_divergence(m: &Measurement, bound: &[f64]) -> std::result::Result<(), Stop> {
    for (j, (&q, &qd)) in m.q.iter().zip(&m.qd).enumerate() {
        if !q.is_finite() || !qd.is_finite() {
            return Err(Stop::new(Some(j), format!("the state is not finite (q = {q}, qd = {qd})")));
        }
        if qd.abs() > bound[j] {
            return Err(Stop::new(
                Some(j),
                format!("|qd| = {:.6e} exceeds {:.6e} (the simulation diverged)", qd.abs(), bound[j]),
            ));
        }
    }
    Ok(())
}

/// sense: what the controller sees, the sensors' view of m when configured.
#[cfg_attr(target_arch = "x86_64", inline(always))]
pub(crate) fn sense<'a>(
    sensors: &'a mut Option<Sensors>,
    m: &'a Measurement,
    log: &mut Log,
    k: usize,
) -> &'a Measurement {
    match sensors {
        Some(s) => sense_and_log(s, m, log, k),
        None => m,
    }
}

/// The sensors' view of m at sample k, logged (out of the loop's body: a run
/// without sensors pays one branch).
#[inline(never)]
fn sense_and_log<'a>(s: &'a mut Sensors, m: &Measurement, log: &mut Log, k: usize) -> &'a Measurement {
    let ms = s.sense(m);
    let row = k * log.n..(k + 1) * log.n;
    log.q_sensed[row.clone()].copy_from_slice(&ms.q);
    log.qd_sensed[row.clone()].copy_from_slice(&ms.qd);
    log.tau_s_sensed[row].copy_from_slice(&ms.tau_s);
    ms
}

/// control: the controller's command, which must be finite.
#[cfg_attr(target_arch = "x86_64", inline(always))]
fn control(
    controller: &mut dyn Controller,
    r: &Desired,
    seen: &Measurement,
    tau: &mut [f64],
) -> std::result::Result<(), Stop> {
    controller.command(&r.q, &r.qd, &r.qdd, seen, tau);
    match tau.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(j) => Err(match controller.failure() {
            Some(msg) => Stop::new(None, msg),
            None => Stop::new(Some(j), format!("the controller's command is {}", tau[j])),
        }),
    }
}

/// clip: the command limited to ±τ_max, the clipped joints counted in the log.
#[cfg_attr(target_arch = "x86_64", inline(always))]
pub(crate) fn clip(tau: &[f64], tau_max: &[f64], tau_c: &mut [f64], log: &mut Log, k: usize) {
    let n = tau.len();
    let (tau_max, tau_c) = (&tau_max[..n], &mut tau_c[..n]);
    let flags = &mut log.clipped[k * n..(k + 1) * n];
    let counts = &mut log.clip_count[..n];
    for j in 0..n {
        let lim = tau_max[j];
        tau_c[j] = tau[j].clamp(-lim, lim);
        let clipped = tau_c[j] != tau[j];
        flags[j] = clipped;
        counts[j] += clipped as usize;
    }
}

/// One row of a signal: dst = src, as a fixed-size copy for the usual arm sizes
/// (a few moves instead of a call to memcpy per signal and sample).
#[inline(always)]
fn copy_row(dst: &mut [f64], src: &[f64]) {
    match (<&mut [f64; 7]>::try_from(&mut *dst), <&[f64; 7]>::try_from(src)) {
        (Ok(d), Ok(s)) => *d = *s,
        _ => dst.copy_from_slice(src),
    }
}

/// log: row k of every signal.
#[cfg_attr(target_arch = "x86_64", inline(always))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn log_sample(
    log: &mut Log,
    k: usize,
    t: f64,
    r: &Desired,
    m: &Measurement,
    tau: &[f64],
    tau_c: &[f64],
    tau_a: &[f64],
) {
    let n = log.n;
    let row = k * n..(k + 1) * n;
    log.t[k] = t;
    copy_row(&mut log.q_d[row.clone()], &r.q);
    copy_row(&mut log.qd_d[row.clone()], &r.qd);
    copy_row(&mut log.qdd_d[row.clone()], &r.qdd);
    copy_row(&mut log.q[row.clone()], &m.q);
    copy_row(&mut log.qd[row.clone()], &m.qd);
    copy_row(&mut log.qdd[row.clone()], &m.qdd);
    copy_row(&mut log.tau_s[row.clone()], &m.tau_s);
    copy_row(&mut log.tau_ctrl[row.clone()], tau);
    copy_row(&mut log.tau_cmd[row.clone()], tau_c);
    copy_row(&mut log.tau_applied[row.clone()], tau_a);
    let (e, ed) = (&mut log.e[row.clone()], &mut log.ed[row]);
    let (qd_ref, q, qd) = (&r.qd[..n], &m.q[..n], &m.qd[..n]);
    for (j, q_ref) in r.q[..n].iter().enumerate() {
        e[j] = q_ref - q[j];
        ed[j] = qd_ref[j] - qd[j];
    }
    log.len = k + 1;
}

/// step: the plant advanced by Ts under the applied (delayed, held) command.
#[cfg_attr(target_arch = "x86_64", inline(always))]
pub(crate) fn step(plant: &mut dyn Plant, tau_a: &[f64], ts: f64) -> std::result::Result<(), Stop> {
    plant.step(tau_a, ts).map_err(|e| Stop::new(None, format!("plant: {e}")))
}

/// Runs the closed loop. Allocates the log once; the per-sample loop allocates nothing
/// (with Rust plants, references and controllers).
pub fn simulate(
    reference: &mut dyn Reference,
    controller: &mut dyn Controller,
    plant: &mut dyn Plant,
    cfg: &SimConfig,
) -> Result<Log> {
    simulate_checked(reference, controller, plant, cfg, &mut |_, _| Ok(()))
}

/// Samples between two calls of the `check` hook of [`simulate_checked`].
pub const CHECK_EVERY: usize = 2000;

/// [`simulate`], calling `check(k, rows)` before sample 0 and every [`CHECK_EVERY`]
/// samples (an interrupt check, a progress bar); an Err(message) from it stops
/// the run at that sample.
pub fn simulate_checked(
    reference: &mut dyn Reference,
    controller: &mut dyn Controller,
    plant: &mut dyn Plant,
    cfg: &SimConfig,
    check: &mut dyn FnMut(usize, usize) -> std::result::Result<(), String>,
) -> Result<Log> {
    let n = plant.dof();
    if reference.dof() != n {
        return Err(Error::Config(format!("the reference has {} joints, the plant {n}", reference.dof())));
    }
    if let Some(c) = controller.dof_hint() {
        if c != n {
            return Err(Error::Config(format!("the controller has {c} joints, the plant {n}")));
        }
    }
    let rows = check_config(cfg, n)?;
    let bound: Vec<f64> =
        cfg.qd_max.iter().map(|v| if v.is_finite() { cfg.divergence_factor * v } else { QD_BOUND_UNKNOWN }).collect();
    let mut log = Log::with_capacity(rows, n);
    let sensors = match &cfg.sensors {
        Some(s) => Some(Sensors::new(s, n, cfg.ts)?),
        None => None,
    };
    if sensors.is_some() {
        log.size_sensed_columns();
    }
    let mut run = Run {
        rows,
        bound,
        sensors,
        desired: Desired { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n] },
        tau: vec![0.0; n],
        tau_c: vec![0.0; n],
        tau_a: vec![0.0; n],
        delay: DelayLine::new(cfg.delay_samples, n),
        log,
    };
    #[cfg(target_arch = "x86_64")]
    if crate::isa::has_v3() {
        // SAFETY: this CPU has every feature samples_v3 is compiled for.
        return unsafe { samples_v3(&mut run, reference, controller, plant, cfg, check) };
    }
    samples(&mut run, reference, controller, plant, cfg, check)
}

/// What the samples of a run share: its buffers and its log.
struct Run {
    rows: usize,
    bound: Vec<f64>,
    sensors: Option<Sensors>,
    desired: Desired,
    tau: Vec<f64>,
    tau_c: Vec<f64>,
    tau_a: Vec<f64>,
    delay: DelayLine,
    log: Log,
}

crate::isa::v3_copy! {
    /// [`samples`] compiled for x86-64-v3 (crate::isa): the same bits, faster.
    unsafe fn samples_v3(
        run: &mut Run,
        reference: &mut dyn Reference,
        controller: &mut dyn Controller,
        plant: &mut dyn Plant,
        cfg: &SimConfig,
        check: &mut dyn FnMut(usize, usize) -> std::result::Result<(), String>,
    ) -> Result<Log> {
        samples(run, reference, controller, plant, cfg, check)
    }
}

/// The loop over a run's samples, for any CPU (inlined into each clone).
#[cfg_attr(target_arch = "x86_64", inline(always))]
fn samples(
    run: &mut Run,
    reference: &mut dyn Reference,
    controller: &mut dyn Controller,
    plant: &mut dyn Plant,
    cfg: &SimConfig,
    check: &mut dyn FnMut(usize, usize) -> std::result::Result<(), String>,
) -> Result<Log> {
    for k in 0..run.rows {
        let t = k as f64 * cfg.ts;
        if let Err(stop) = sample(run, k, t, reference, controller, plant, cfg, check) {
            return Err(stopped_at(&mut run.log, t, stop));
        }
    }
    Ok(std::mem::take(&mut run.log))
}

/// One sample, stage by stage (see the functions above); a stage's Stop ends the run.
#[cfg_attr(target_arch = "x86_64", inline(always))]
#[allow(clippy::too_many_arguments)]
fn sample(
    run: &mut Run,
    k: usize,
    t: f64,
    reference: &mut dyn Reference,
    controller: &mut dyn Controller,
    plant: &mut dyn Plant,
    cfg: &SimConfig,
    check: &mut dyn FnMut(usize, usize) -> std::result::Result<(), String>,
) -> std::result::Result<(), Stop> {
    let Run { rows, bound, sensors, desired, tau, tau_c, tau_a, delay, log } = run;
    if k.is_multiple_of(CHECK_EVERY) {
        check(k, *rows).map_err(|msg| Stop::new(None, msg))?;
    }
    sample_reference(reference, t, desired)?;
    if k == 0 {
        start(plant, controller, cfg, &desired.q)?;
    }
    let m = plant.measurement();
    check_divergence(m, bound)?;
    let seen = sense(sensors, m, log, k);
    control(controller, desired, seen, tau)?;
    clip(tau, &cfg.tau_max, tau_c, log, k);
    delay.pass(k, tau_c, tau_a);
    log_sample(log, k, t, desired, m, tau, tau_c, tau_a);
    if k + 1 < *rows {
        step(plant, tau_a, cfg.ts)?;
    }
    Ok(())
}

/// The error of a run stopped at time t: the log truncated to the samples before it.
pub(crate) fn stopped_at(log: &mut Log, t: f64, stop: Stop) -> Error {
    log.truncate();
    let log = Box::new(std::mem::take(log));
    Error::Simulation(Box::new(SimulationError { time: t, joint: stop.joint, message: stop.message, log }))
}

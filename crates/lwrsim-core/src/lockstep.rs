//! Many runs advanced in lockstep under one policy that commands them all at once:
//! a vectorised controller (one call per sample for every run, with (runs, n)
//! arrays, the way learning and Monte Carlo users step many simulations). Each run
//! is the closed loop of [`crate::sim`], stage for stage, with the controller stage
//! taken out: every sample, all runs are sensed (in parallel), the policy is called
//! once, then all runs are clipped, delayed, logged and stepped (in parallel).
//!
//! A run that stops (divergence, a non-finite command) leaves the lockstep with its
//! log so far; the others go on. The runs share the sampling period.

use std::time::Instant;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::log::Log;
use crate::plant::{Measurement, Plant};
use crate::sensors::Sensors;
use crate::sim::{self, DelayLine, Desired, SimConfig, Stop};
use crate::trajectory::Reference;

/// What the policy sees at a sample, one row per run (row-major runs × n): the
/// sensed q, q̇, q̈, τ_s and the reference q_d, q̇_d, q̈_d; `active[i]` is false for
/// a run that has stopped or ended (its rows hold its last values).
#[derive(Clone, Debug)]
pub struct Observations {
    pub runs: usize,
    pub n: usize,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau_s: Vec<f64>,
    pub q_d: Vec<f64>,
    pub qd_d: Vec<f64>,
    pub qdd_d: Vec<f64>,
    pub active: Vec<bool>,
}

impl Observations {
    fn new(runs: usize, n: usize) -> Self {
        let z = || vec![0.0; runs * n];
        Observations {
            runs,
            n,
            q: z(),
            qd: z(),
            qdd: z(),
            tau_s: z(),
            q_d: z(),
            qd_d: z(),
            qdd_d: z(),
            active: vec![true; runs],
        }
    }
}

/// A controller of many runs at once.
pub trait Policy {
    /// The commands of every run at time t, written into `tau` (runs × n; rows of
    /// inactive runs are ignored). An Err stops every run still active, with its message.
    fn command(&mut self, t: f64, obs: &Observations, tau: &mut [f64]) -> std::result::Result<(), String>;
}

/// One run of the lockstep: the loop's state between samples.
pub struct Lane {
    reference: Box<dyn Reference + Send>,
    plant: Box<dyn Plant + Send>,
    cfg: SimConfig,
    rows: usize,
    bound: Vec<f64>,
    log: Log,
    sensors: Option<Sensors>,
    desired: Desired,
    seen: Measurement,
    tau_c: Vec<f64>,
    tau_a: Vec<f64>,
    delay: DelayLine,
    /// Some once the run has ended (its log) or stopped (the error).
    done: Option<Result<Log>>,
}

impl Lane {
    /// A run of the lockstep; its settings checked as a single run's are.
    pub fn new(reference: Box<dyn Reference + Send>, plant: Box<dyn Plant + Send>, cfg: SimConfig) -> Result<Self> {
        let n = plant.dof();
        if reference.dof() != n {
            return Err(Error::Config(format!("the reference has {} joints, the plant {n}", reference.dof())));
        }
        let rows = sim::check_config(&cfg, n)?;
        let bound = cfg
            .qd_max
            .iter()
            .map(|v| if v.is_finite() { cfg.divergence_factor * v } else { sim::QD_BOUND_UNKNOWN })
            .collect();
        let mut log = Log::with_capacity(rows, n);
        let sensors = match &cfg.sensors {
            Some(s) => Some(Sensors::new(s, n, cfg.ts)?),
            None => None,
        };
        if sensors.is_some() {
            for c in log.columns_mut().1 {
                c.resize(rows * n, 0.0);
            }
        }
        Ok(Lane {
            reference,
            plant,
            delay: DelayLine::new(cfg.delay_samples, n),
            cfg,
            rows,
            bound,
            log,
            sensors,
            desired: Desired { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n] },
            seen: Measurement::zeros(n),
            tau_c: vec![0.0; n],
            tau_a: vec![0.0; n],
            done: None,
        })
    }

    fn active(&self) -> bool {
        self.done.is_none()
    }

    fn stop(&mut self, t: f64, stop: Stop) {
        self.done = Some(Err(sim::stopped_at(&mut self.log, t, stop)));
    }

    /// The stages before the controller at sample k: reference, start, divergence, sense.
    fn observe(&mut self, k: usize) {
        if !self.active() {
            return;
        }
        if k >= self.rows {
            self.done = Some(Ok(std::mem::take(&mut self.log)));
            return;
        }
        let t = k as f64 * self.cfg.ts;
        let r = (|| -> std::result::Result<(), Stop> {
            sim::sample_reference(self.reference.as_mut(), t, &mut self.desired)?;
            if k == 0 {
                sim::reset_plant(self.plant.as_mut(), &self.cfg, &self.desired.q)?;
            }
            let m = self.plant.measurement();
            sim::check_divergence(m, &self.bound)?;
            let seen = sim::sense(&mut self.sensors, m, &mut self.log, k);
            self.seen.q.copy_from_slice(&seen.q);
            self.seen.qd.copy_from_slice(&seen.qd);
            self.seen.qdd.copy_from_slice(&seen.qdd);
            self.seen.tau_s.copy_from_slice(&seen.tau_s);
            Ok(())
        })();
        if let Err(stop) = r {
            self.stop(t, stop);
        }
    }

    /// The stages after the controller at sample k: the command checked, clipped,
    /// delayed, logged, and the plant stepped.
    fn actuate(&mut self, k: usize, tau: &[f64]) {
        if !self.active() {
            return;
        }
        let t = k as f64 * self.cfg.ts;
        if let Some(j) = tau.iter().position(|x| !x.is_finite()) {
            return self.stop(t, Stop::new(Some(j), format!("the policy's command is {}", tau[j])));
        }
        sim::clip(tau, &self.cfg.tau_max, &mut self.tau_c, &mut self.log, k);
        self.delay.pass(k, &self.tau_c, &mut self.tau_a);
        let m = self.plant.measurement();
        sim::log_sample(&mut self.log, k, t, &self.desired, m, tau, &self.tau_c, &self.tau_a);
        if k + 1 < self.rows {
            if let Err(stop) = sim::step(self.plant.as_mut(), &self.tau_a, self.cfg.ts) {
                self.stop(t, stop);
            }
        }
    }
}

/// Runs `lanes` in lockstep under `policy` on `workers` threads (None: one per
/// core); each run's log or error in order, and the loop's wall time. `cancel`
/// is polled between samples (Ctrl-C): runs still going stop there.
pub fn run(
    mut lanes: Vec<Lane>,
    policy: &mut (dyn Policy + Send),
    workers: Option<usize>,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Result<(Vec<Result<Log>>, f64)> {
    let Some(first) = lanes.first() else {
        return Ok((Vec::new(), 0.0));
    };
    let (ts, n) = (first.cfg.ts, first.plant.dof());
    if let Some(i) = lanes.iter().position(|l| l.cfg.ts != ts || l.plant.dof() != n) {
        return Err(Error::Config(format!(
            "run {i}: runs in lockstep share the sampling period and the joint count ({ts} s, {n} joints)"
        )));
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(w) = workers {
        builder = builder.num_threads(w.max(1));
    }
    let pool = builder.build().map_err(|e| Error::Config(format!("cannot start the worker threads: {e}")))?;
    let runs = lanes.len();
    let rows = lanes.iter().map(|l| l.rows).max().unwrap_or(0);
    let mut obs = Observations::new(runs, n);
    let mut tau = vec![0.0; runs * n];
    let start = Instant::now();
    pool.install(|| {
        for k in 0..=rows {
            lanes.par_iter_mut().for_each(|l| l.observe(k));
            let mut any = false;
            for (i, l) in lanes.iter().enumerate() {
                obs.active[i] = l.active();
                if !l.active() {
                    continue;
                }
                any = true;
                let row = i * n..(i + 1) * n;
                obs.q[row.clone()].copy_from_slice(&l.seen.q);
                obs.qd[row.clone()].copy_from_slice(&l.seen.qd);
                obs.qdd[row.clone()].copy_from_slice(&l.seen.qdd);
                obs.tau_s[row.clone()].copy_from_slice(&l.seen.tau_s);
                obs.q_d[row.clone()].copy_from_slice(&l.desired.q);
                obs.qd_d[row.clone()].copy_from_slice(&l.desired.qd);
                obs.qdd_d[row].copy_from_slice(&l.desired.qdd);
            }
            if !any {
                break;
            }
            let t = k as f64 * ts;
            let failed = if cancel() {
                Some("stopped: interrupted".to_string())
            } else {
                policy.command(t, &obs, &mut tau).err()
            };
            if let Some(msg) = failed {
                for l in lanes.iter_mut().filter(|l| l.active()) {
                    l.stop(t, Stop::new(None, msg.clone()));
                }
                break;
            }
            lanes.par_iter_mut().zip(tau.par_chunks(n)).for_each(|(l, tau)| l.actuate(k, tau));
        }
    });
    let seconds = start.elapsed().as_secs_f64();
    let out = lanes.into_iter().map(|l| l.done.unwrap_or_else(|| Err(Error::Config("the run never ended".into()))));
    Ok((out.collect(), seconds))
}

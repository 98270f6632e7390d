//! Many runs at once: a work-stealing pool (rayon) runs independent closed
//! loops on every core, each run's outcome kept as a row (its summary, its
//! status and message, and its log when asked), so a run that fails never
//! stops the others. A shared flag stops the batch between runs (Ctrl-C), and
//! a counter tells a progress display how many are done.
//!
//! The summary's figures are those of a single run's summary.json, computed the
//! same way, so a batch row equals the single run's figures bit for bit: the
//! RMS uses numpy's pairwise summation (what `np.mean` does on a contiguous
//! column).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::sim::Log;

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
    let n = a.len();
    if n < 8 {
        let mut r = 0.0;
        for x in a {
            r += x;
        }
        r
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - n % 8 {
            for j in 0..8 {
                r[j] += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        while i < n {
            res += a[i];
            i += 1;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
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
    /// The figures of a log (empty log: no samples, empty figures). Maxima in one
    /// pass over the rows (the order does not matter to a max); each RMS over its
    /// column gathered contiguous, summed in numpy's order.
    pub fn of(log: &Log) -> Summary {
        let (n, rows) = (log.n, log.len);
        if rows == 0 {
            return Summary::default();
        }
        // The loop stops before a non-finite state is logged, so no NaN reaches a max.
        // One pass over the rows: the maxima, and the squared errors gathered by column.
        let (mut me, mut med, mut mt) = (vec![0.0f64; n], vec![0.0f64; n], vec![0.0f64; n]);
        let (mut e2, mut ed2) = (vec![0.0; rows * n], vec![0.0; rows * n]);
        for k in 0..rows {
            let r = k * n..(k + 1) * n;
            let (e, ed, t) = (&log.e[r.clone()], &log.ed[r.clone()], &log.tau_cmd[r]);
            for j in 0..n {
                me[j] = me[j].max(e[j].abs());
                med[j] = med[j].max(ed[j].abs());
                mt[j] = mt[j].max(t[j].abs());
                e2[j * rows + k] = e[j] * e[j];
                ed2[j * rows + k] = ed[j] * ed[j];
            }
        }
        let rms = |x: &[f64], j: usize| (pairwise_sum(&x[j * rows..(j + 1) * rows]) / rows as f64).sqrt();
        let rms_e: Vec<f64> = (0..n).map(|j| rms(&e2, j)).collect();
        let rms_ed: Vec<f64> = (0..n).map(|j| rms(&ed2, j)).collect();
        Summary {
            samples: rows,
            max_position_error: me,
            rms_position_error: rms_e,
            max_velocity_error: med,
            rms_velocity_error: rms_ed,
            max_torque: mt,
            clipped_samples: log.clip_count.clone(),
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

thread_local! {
    /// The last log of a run whose log was not kept, on this worker thread.
    static SPARE: std::cell::RefCell<Option<Log>> = const { std::cell::RefCell::new(None) };
}

/// Gives a log's buffers back for the next run on this thread (their pages
/// already mapped: a 10 s run's log is 8 MB, and faulting in fresh pages costs
/// about a tenth of its loop and serialises the workers on the kernel's locks).
pub fn recycle(log: Log) {
    SPARE.with(|s| *s.borrow_mut() = Some(log));
}

/// The spare log of this thread, resized for `rows` samples of `n` joints. Only
/// rows the loop writes are ever read (a stopped run is truncated).
pub(crate) fn recycled_log(rows: usize, n: usize) -> Option<Log> {
    let mut log = SPARE.with(|s| s.borrow_mut().take())?;
    let m = rows * n;
    log.n = n;
    log.len = 0;
    log.t.resize(rows, 0.0);
    let (written, sensed) = log.columns_mut();
    for c in written {
        c.resize(m, 0.0);
    }
    // A run without sensors logs no sensed columns (the simulation sizes them when it has sensors).
    for c in sensed {
        c.clear();
    }
    log.clipped.resize(m, false);
    log.clip_count.clear();
    log.clip_count.resize(n, 0);
    Some(log)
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

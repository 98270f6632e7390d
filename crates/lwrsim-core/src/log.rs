//! The log of a run: one row per sample, each signal a row-major (N, n) column
//! buffer allocated once before the loop, and the spare log a worker thread keeps
//! for its next run. Plain data: the closed loop ([`crate::sim`]) writes it, a
//! stopped run's error carries it ([`crate::error`]), the batch keeps or recycles it.

/// The log of a run: one row per sample, each signal a row-major (N, n) column
/// buffer allocated once before the loop.
#[derive(Clone, Debug, Default)]
pub struct Log {
    pub n: usize,
    pub len: usize,
    pub t: Vec<f64>,
    pub q_d: Vec<f64>,
    pub qd_d: Vec<f64>,
    pub qdd_d: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// Controller output before clipping.
    pub tau_ctrl: Vec<f64>,
    /// Clipped command (what enters the delay line).
    pub tau_cmd: Vec<f64>,
    /// Command held over [t_k, t_k + Ts) (the delayed one).
    pub tau_applied: Vec<f64>,
    pub tau_s: Vec<f64>,
    pub e: Vec<f64>,
    pub ed: Vec<f64>,
    pub clipped: Vec<bool>,
    /// Clipped samples per joint.
    pub clip_count: Vec<usize>,
    /// What the controller saw (with sensors configured; empty otherwise).
    pub q_sensed: Vec<f64>,
    pub qd_sensed: Vec<f64>,
    pub tau_s_sensed: Vec<f64>,
}

impl Log {
    pub(crate) fn with_capacity(rows: usize, n: usize) -> Self {
        // A batch worker's last log, reused: fresh pages cost more than the loop's writes.
        if let Some(log) = recycled_log(rows, n) {
            return log;
        }
        let mut log =
            Log { n, t: vec![0.0; rows], clipped: vec![false; rows * n], clip_count: vec![0; n], ..Log::default() };
        // Zeroed allocations (pages mapped as the loop first writes them); the sensed
        // columns stay empty unless the run has sensors.
        for c in log.columns_mut().0 {
            *c = vec![0.0; rows * n];
        }
        log
    }

    /// Every (N, n) column of numbers: those the loop always writes, then the sensed
    /// ones. The one list that allocating, reusing and truncating a log go through;
    /// the pattern names every field, so a new column cannot be left out.
    pub(crate) fn columns_mut(&mut self) -> ([&mut Vec<f64>; 12], [&mut Vec<f64>; 3]) {
        let Log {
            n: _,
            len: _,
            t: _,
            q_d,
            qd_d,
            qdd_d,
            q,
            qd,
            qdd,
            tau_ctrl,
            tau_cmd,
            tau_applied,
            tau_s,
            e,
            ed,
            clipped: _,
            clip_count: _,
            q_sensed,
            qd_sensed,
            tau_s_sensed,
        } = self;
        (
            [q_d, qd_d, qdd_d, q, qd, qdd, tau_ctrl, tau_cmd, tau_applied, tau_s, e, ed],
            [q_sensed, qd_sensed, tau_s_sensed],
        )
    }

    /// Drops the rows past `len` (after a run stopped early).
    pub(crate) fn truncate(&mut self) {
        let (r, m) = (self.len, self.len * self.n);
        self.t.truncate(r);
        let (written, sensed) = self.columns_mut();
        for c in written.into_iter().chain(sensed) {
            c.truncate(m);
        }
        self.clipped.truncate(m);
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

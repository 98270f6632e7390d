//! The log of a run: one row per sample, each signal a row-major (N, n) column
//! buffer allocated once before the loop, and the spare log a worker thread keeps
//! for its next run. Plain data: the closed loop ([`crate::sim`]) writes it, a
//! stopped run's error carries it ([`crate::error`]), the batch keeps or recycles it;
//! the column buffers of logs that died, for the next ([`give_back_column`]).

use std::sync::Mutex;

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
        // Buffers of logs that died (their pages mapped, their old numbers left to be
        // overwritten), or zeroed allocations (pages mapped as the loop first writes
        // them); the sensed columns stay empty unless the run has sensors.
        for c in log.columns_mut().0 {
            *c = pooled_column(rows * n);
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

    /// Sizes the sensed columns for a run with sensors (zeroed, from the pool).
    pub(crate) fn size_sensed_columns(&mut self) {
        let m = self.t.len() * self.n;
        for c in self.columns_mut().1 {
            if c.capacity() < m {
                *c = pooled_column(m);
            }
            c.clear();
            c.resize(m, 0.0);
        }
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

/// Column buffers given back when what held them died (the arrays a binding
/// made of a log: lwrsim-py's `PooledColumn`), for the next run's log: in a
/// process that runs again and again, a 10 s log's 8 MB of fresh pages cost about
/// a quarter of `lwrsim.run` on a virtual machine (a page fault each 4 KiB, and
/// the allocator gives freed blocks this large back to the system at once).
static POOL: Mutex<Vec<Vec<f64>>> = Mutex::new(Vec::new());

/// What the pool keeps at most: a few runs' logs.
const POOL_BYTES: usize = 64 << 20;

/// Below this a buffer comes from the allocator's heap, its pages already mapped.
const POOLED_MIN_BYTES: usize = 64 << 10;

/// Gives a column buffer back for a later log (dropped if small or the pool is full).
/// Its numbers are kept: a later log writes every row it reads, so filling the
/// buffer with zeros first (8 MB for a 10 s log) would be wasted.
pub fn give_back_column(column: Vec<f64>) {
    let bytes = column.capacity() * std::mem::size_of::<f64>();
    if bytes < POOLED_MIN_BYTES {
        return;
    }
    if let Ok(mut pool) = POOL.lock() {
        let held: usize = pool.iter().map(|c| c.capacity() * std::mem::size_of::<f64>()).sum();
        if held + bytes <= POOL_BYTES {
            pool.push(column);
        }
    }
}

/// A column of m numbers: the smallest pooled buffer that holds them, with a dead
/// log's numbers where it had them (zeros past those), or a fresh zeroed one. The
/// loop writes every row before anything reads it (a stopped run is truncated), so
/// the old numbers are never seen.
fn pooled_column(m: usize) -> Vec<f64> {
    let found = POOL.lock().ok().and_then(|mut pool| {
        let i = (0..pool.len()).filter(|&i| pool[i].capacity() >= m).min_by_key(|&i| pool[i].capacity())?;
        Some(pool.swap_remove(i))
    });
    match found {
        Some(mut c) => {
            if c.len() >= m {
                c.truncate(m);
            } else {
                c.resize(m, 0.0);
            }
            c
        }
        None => vec![0.0; m],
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_given_back_is_a_later_logs_column() {
        let (rows, n) = (4099, 3); // 96 KiB a column: pooled
        let given = vec![7.0; rows * n];
        let at = given.as_ptr();
        give_back_column(given);
        let mut log = Log::with_capacity(rows, n);
        let (written, _) = log.columns_mut();
        let reused: Vec<&mut Vec<f64>> = written.into_iter().filter(|c| c.as_ptr() == at).collect();
        assert_eq!(reused.len(), 1, "the buffer given back is one of the new log's columns");
        assert_eq!(reused[0].len(), rows * n);
        assert!(reused[0].iter().all(|&x| x == 7.0), "its numbers kept, not filled again");
    }

    #[test]
    fn small_columns_are_left_to_the_allocator() {
        let small = vec![1.0; 100];
        let at = small.as_ptr();
        give_back_column(small);
        assert!(POOL.lock().unwrap().iter().all(|c| c.as_ptr() != at));
    }
}

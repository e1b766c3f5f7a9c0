//! Progress of long jobs as a callback (as SB3's `BaseCallback`): libraries report, the
//! caller decides what to show. The `pherl` command line implements [`Progress`] with a
//! bar on a terminal and plain lines otherwise; tests and library users pass
//! [`NoProgress`].
//!
//! A job is reported as `start`, any number of `update`/`advance`, then `finish`; one
//! job at a time per [`Progress`] value (a reproduction runs its training and evaluation
//! jobs one after the other). Every method has an empty default, so an implementation
//! overrides only what it shows. Implementations must be `Sync`: evaluation calls
//! [`Progress::advance`] from worker threads.
//!
//! Progress never changes results: a job computes the same with any implementation.

/// Receives the progress of long jobs (see the module docs).
pub trait Progress: Sync {
    /// A job starts: `total` units (`unit`, e.g. `agent-steps`, `runs`), of which `done`
    /// are already done (a resumed run); `what` names it (e.g. `train`).
    fn start(&self, what: &str, unit: &str, total: u64, done: u64) {
        let _ = (what, unit, total, done);
    }

    /// `done` units of the job are done now. `status` is a short line (rates, rewards;
    /// may be empty); an `important` update (an evaluation) should be shown even where
    /// the display is throttled.
    fn update(&self, done: u64, status: &str, important: bool) {
        let _ = (done, status, important);
    }

    /// `n` more units are done (for units that finish on several threads).
    fn advance(&self, n: u64) {
        let _ = n;
    }

    /// The job ended.
    fn finish(&self) {}

    /// A line of its own about the job (e.g. what is about to be trained, and where).
    fn message(&self, line: &str) {
        let _ = line;
    }
}

/// Shows nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoProgress;

impl Progress for NoProgress {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Records every call, as a caller's implementation would.
    #[derive(Default)]
    struct Log(Mutex<Vec<String>>);

    impl Progress for Log {
        fn start(&self, what: &str, unit: &str, total: u64, done: u64) {
            self.0
                .lock()
                .unwrap()
                .push(format!("start {what} {done}/{total} {unit}"));
        }
        fn advance(&self, n: u64) {
            self.0.lock().unwrap().push(format!("+{n}"));
        }
    }

    fn job(p: &dyn Progress) {
        p.start("eval", "runs", 2, 0);
        std::thread::scope(|s| {
            s.spawn(|| p.advance(1));
            s.spawn(|| p.advance(1));
        });
        p.update(2, "", true); // not overridden by `Log`: the default ignores it
        p.finish();
    }

    #[test]
    fn defaults_ignore_and_overrides_receive() {
        job(&NoProgress);
        let log = Log::default();
        job(&log);
        assert_eq!(*log.0.lock().unwrap(), ["start eval 0/2 runs", "+1", "+1"]);
    }
}

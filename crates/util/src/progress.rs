//! Progress of long jobs as a callback (as SB3's `BaseCallback`): libraries report, the
//! caller decides what to show. The `pherl` command line implements [`Progress`] with a
//! bar on a terminal and plain lines otherwise; tests and library users pass
//! [`NoProgress`].
//!
//! A job is reported as `start`, any number of `update`/`advance`, then `finish`; one
//! job at a time per [`Progress`] value. Jobs that run at the same time (a reproduction's
//! concurrent trainings) each report to a handle of their own from
//! [`Progress::concurrent`]. Every method has an empty default, so an implementation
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

    /// A handle for one of several jobs that run at the same time, named `label` (e.g.
    /// `grid/perl`); each concurrent job reports its `start` … `finish` to its own
    /// handle, from its own thread. The default shows the handle's jobs as
    /// [`Progress::message`] lines prefixed `[label]`: the start, every important update,
    /// at most one other line per [`JOB_LINE_EVERY`], and the end.
    fn concurrent<'a>(&'a self, label: &str) -> Box<dyn Progress + Send + 'a> {
        Box::new(Prefixed::new(self, label))
    }
}

/// How often [`Progress::concurrent`]'s default lines may repeat per job.
pub const JOB_LINE_EVERY: std::time::Duration = std::time::Duration::from_secs(10);

/// The state of the job a [`Prefixed`] handle shows.
struct PrefixedJob {
    what: String,
    unit: String,
    total: u64,
    done: u64,
    started: std::time::Instant,
    last_line: std::time::Instant,
}

/// [`Progress::concurrent`]'s default: a job's progress as `[label]` lines on the inner
/// progress's [`Progress::message`].
pub struct Prefixed<'a, P: ?Sized> {
    inner: &'a P,
    label: String,
    job: std::sync::Mutex<Option<PrefixedJob>>,
}

impl<'a, P: Progress + ?Sized> Prefixed<'a, P> {
    /// Lines labelled `label` on `inner`.
    pub fn new(inner: &'a P, label: &str) -> Self {
        Prefixed {
            inner,
            label: label.to_string(),
            job: std::sync::Mutex::new(None),
        }
    }

    fn with_job(&self, f: impl FnOnce(&mut PrefixedJob) -> Option<String>) {
        let line = {
            let mut g = self.job.lock().unwrap_or_else(|e| e.into_inner());
            g.as_mut().and_then(f)
        };
        if let Some(line) = line {
            self.inner.message(&format!("[{}] {line}", self.label));
        }
    }
}

impl PrefixedJob {
    /// The progress line when due (or `force`d).
    fn line(&mut self, status: &str, force: bool) -> Option<String> {
        if !(force || self.last_line.elapsed() >= JOB_LINE_EVERY) {
            return None;
        }
        self.last_line = std::time::Instant::now();
        let sep = if status.is_empty() { "" } else { "  " };
        Some(format!(
            "{}: {}/{} {}{sep}{status}",
            self.what, self.done, self.total, self.unit
        ))
    }
}

impl<P: Progress + ?Sized> Progress for Prefixed<'_, P> {
    fn start(&self, what: &str, unit: &str, total: u64, done: u64) {
        let now = std::time::Instant::now();
        *self.job.lock().unwrap_or_else(|e| e.into_inner()) = Some(PrefixedJob {
            what: what.to_string(),
            unit: unit.to_string(),
            total,
            done,
            started: now,
            last_line: now,
        });
        self.inner.message(&format!(
            "[{}] {what}: {total} {unit} ({done} done)",
            self.label
        ));
    }

    fn update(&self, done: u64, status: &str, important: bool) {
        self.with_job(|j| {
            j.done = done;
            j.line(status, important)
        });
    }

    fn advance(&self, n: u64) {
        self.with_job(|j| {
            j.done += n;
            j.line("", false)
        });
    }

    fn finish(&self) {
        let job = self.job.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(j) = job {
            self.inner.message(&format!(
                "[{}] {}: done, {}/{} {} in {:.0} s",
                self.label,
                j.what,
                j.done,
                j.total,
                j.unit,
                j.started.elapsed().as_secs_f64()
            ));
        }
    }

    fn message(&self, line: &str) {
        self.inner.message(&format!("[{}] {line}", self.label));
    }

    /// A job of this one's: a handle of the inner progress labelled `{label}/{sub}`.
    fn concurrent<'b>(&'b self, sub: &str) -> Box<dyn Progress + Send + 'b> {
        self.inner.concurrent(&format!("{}/{sub}", self.label))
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

    /// Keeps `message` lines only.
    #[derive(Default)]
    struct Lines(Mutex<Vec<String>>);

    impl Progress for Lines {
        fn message(&self, line: &str) {
            self.0.lock().unwrap().push(line.to_string());
        }
    }

    #[test]
    fn concurrent_jobs_report_as_prefixed_lines() {
        let lines = Lines::default();
        std::thread::scope(|s| {
            for label in ["a", "b"] {
                let p = lines.concurrent(label);
                s.spawn(move || {
                    p.message("hello");
                    p.start("train", "steps", 10, 0);
                    p.update(5, "fast", false); // throttled
                    p.update(10, "eval 1.0", true);
                    p.finish();
                });
            }
        });
        let got = lines.0.into_inner().unwrap();
        for label in ["a", "b"] {
            let mine: Vec<&String> = got
                .iter()
                .filter(|l| l.starts_with(&format!("[{label}] ")))
                .collect();
            assert_eq!(mine.len(), 4, "{got:?}");
            assert_eq!(mine[0], &format!("[{label}] hello"));
            assert_eq!(mine[1], &format!("[{label}] train: 10 steps (0 done)"));
            assert_eq!(mine[2], &format!("[{label}] train: 10/10 steps  eval 1.0"));
            assert!(mine[3].starts_with(&format!("[{label}] train: done, 10/10 steps in ")));
        }
        assert_eq!(got.len(), 8);
    }

    #[test]
    fn defaults_ignore_and_overrides_receive() {
        job(&NoProgress);
        let log = Log::default();
        job(&log);
        assert_eq!(*log.0.lock().unwrap(), ["start eval 0/2 runs", "+1", "+1"]);
    }
}

//! The command line's [`Progress`]: an `indicatif` bar on a terminal, plain lines on
//! stderr otherwise (at most one every 5 s, plus every important update and the last),
//! or nothing. The libraries only call the callback; `indicatif` lives here alone.
//!
//! Jobs that run at the same time ([`Progress::concurrent`]: `reproduce`'s concurrent
//! trainings) get a bar each, labelled, stacked in one `MultiProgress` on a terminal,
//! and `[label]`-prefixed lines otherwise (at most one per job every 10 s, plus every
//! evaluation, the start and the end).

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use pherl_util::Progress;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How often plain lines may repeat.
const LINE_EVERY: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Bar,
    Lines,
    Off,
}

/// The job being shown.
struct Job {
    what: String,
    unit: String,
    total: u64,
    done: u64,
    bar: Option<ProgressBar>,
    last_line: Instant,
}

/// Progress on stderr (see the module docs).
pub struct TermProgress {
    mode: Mode,
    /// Every bar, and lines printed above them (bar mode).
    multi: MultiProgress,
    job: Mutex<Option<Job>>,
}

/// A bar with `unit`'s template, at `done` of `total`, labelled `prefix`.
fn new_bar(prefix: &str, unit: &str, total: u64, done: u64) -> ProgressBar {
    let b = ProgressBar::new(total);
    let template = format!(
        "{{prefix}} [{{bar:30}}] {{human_pos}}/{{human_len}} {unit}, {{elapsed}} elapsed, eta {{eta}}  {{msg}}"
    );
    b.set_style(
        ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    b.set_prefix(prefix.to_string());
    b.set_position(done);
    b
}

/// One of several concurrent jobs on a terminal: its own bar in the `MultiProgress`.
struct JobBar {
    multi: MultiProgress,
    label: String,
    bar: Mutex<Option<(ProgressBar, String)>>,
}

impl JobBar {
    fn with_bar(&self, f: impl FnOnce(&ProgressBar)) {
        let g = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((b, _)) = g.as_ref() {
            f(b);
        }
    }
}

impl Progress for JobBar {
    fn start(&self, what: &str, unit: &str, total: u64, done: u64) {
        let b = self.multi.add(new_bar(
            &format!("{} {what}", self.label),
            unit,
            total,
            done,
        ));
        let old = self
            .bar
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .replace((b, unit.to_string()));
        if let Some((old, _)) = old {
            old.finish_and_clear();
        }
    }

    fn update(&self, done: u64, status: &str, _important: bool) {
        self.with_bar(|b| {
            b.set_position(done);
            b.set_message(status.to_string());
        });
    }

    fn advance(&self, n: u64) {
        self.with_bar(|b| b.inc(n));
    }

    fn finish(&self) {
        let bar = self.bar.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some((b, unit)) = bar {
            // The live area keeps the running jobs only; a line says this one ended.
            b.finish_and_clear();
            let _ = self.multi.println(format!(
                "{}: done, {}/{} {unit} in {:.0} s",
                b.prefix(),
                b.position(),
                b.length().unwrap_or(0),
                b.elapsed().as_secs_f64()
            ));
        }
    }

    fn message(&self, line: &str) {
        let _ = self.multi.println(format!("[{}] {line}", self.label));
    }
}

impl Drop for JobBar {
    /// A job that ended without `finish` (an error, a cancellation) leaves no bar behind.
    fn drop(&mut self) {
        let bar = self.bar.get_mut().unwrap_or_else(|e| e.into_inner()).take();
        if let Some((b, _)) = bar {
            b.abandon();
            self.multi.remove(&b);
        }
    }
}

impl TermProgress {
    /// Shows progress when `enabled`: a bar if stderr is a terminal, lines otherwise.
    pub fn new(enabled: bool) -> Self {
        let mode = match (enabled, std::io::stderr().is_terminal()) {
            (false, _) => Mode::Off,
            (true, true) => Mode::Bar,
            (true, false) => Mode::Lines,
        };
        TermProgress {
            mode,
            multi: MultiProgress::new(),
            job: Mutex::new(None),
        }
    }

    fn with_job(&self, f: impl FnOnce(&mut Job)) {
        if self.mode == Mode::Off {
            return;
        }
        let mut g = self.job.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(job) = g.as_mut() {
            f(job);
        }
    }
}

impl Job {
    /// A plain line when due (or forced).
    fn line(&mut self, status: &str, force: bool) {
        if self.bar.is_some() {
            return;
        }
        if force || self.done >= self.total || self.last_line.elapsed() >= LINE_EVERY {
            let sep = if status.is_empty() { "" } else { "  " };
            eprintln!(
                "{}: {}/{} {}{sep}{status}",
                self.what, self.done, self.total, self.unit
            );
            self.last_line = Instant::now();
        }
    }
}

impl Progress for TermProgress {
    fn start(&self, what: &str, unit: &str, total: u64, done: u64) {
        if self.mode == Mode::Off {
            return;
        }
        let bar =
            (self.mode == Mode::Bar).then(|| self.multi.add(new_bar(what, unit, total, done)));
        if bar.is_none() {
            eprintln!("{what}: {total} {unit} ({done} done)");
        }
        let mut g = self.job.lock().unwrap_or_else(|e| e.into_inner());
        *g = Some(Job {
            what: what.to_string(),
            unit: unit.to_string(),
            total,
            done,
            bar,
            last_line: Instant::now(),
        });
    }

    fn update(&self, done: u64, status: &str, important: bool) {
        self.with_job(|job| {
            job.done = done;
            if let Some(b) = &job.bar {
                b.set_position(done);
                b.set_message(status.to_string());
            }
            job.line(status, important);
        });
    }

    fn advance(&self, n: u64) {
        self.with_job(|job| {
            job.done += n;
            if let Some(b) = &job.bar {
                b.inc(n);
            }
            job.line("", false);
        });
    }

    fn finish(&self) {
        if self.mode == Mode::Off {
            return;
        }
        let mut g = self.job.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(b) = g.take().and_then(|j| j.bar) {
            b.finish();
        }
    }

    fn message(&self, line: &str) {
        if self.mode == Mode::Off {
            return;
        }
        match self.mode {
            // Above every bar (this one's and concurrent jobs').
            Mode::Bar => {
                let _ = self.multi.println(line);
            }
            _ => eprintln!("{line}"),
        }
    }

    fn concurrent<'a>(&'a self, label: &str) -> Box<dyn Progress + Send + 'a> {
        match self.mode {
            Mode::Bar => Box::new(JobBar {
                multi: self.multi.clone(),
                label: label.to_string(),
                bar: Mutex::new(None),
            }),
            _ => Box::new(pherl_util::progress::Prefixed::new(self, label)),
        }
    }
}

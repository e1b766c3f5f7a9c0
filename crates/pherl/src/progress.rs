//! The command line's [`Progress`]: an `indicatif` bar on a terminal, plain lines on
//! stderr otherwise (at most one every 5 s, plus every important update and the last),
//! or nothing. The libraries only call the callback; `indicatif` lives here alone.

use indicatif::{ProgressBar, ProgressStyle};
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
    job: Mutex<Option<Job>>,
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
            job: Mutex::new(None),
        }
    }

    /// A bar if stderr is a terminal, nothing otherwise.
    pub fn bar_on_terminal() -> Self {
        let mut p = Self::new(true);
        if p.mode == Mode::Lines {
            p.mode = Mode::Off;
        }
        p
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
        let bar = (self.mode == Mode::Bar).then(|| {
            let b = ProgressBar::new(total);
            let template = format!(
                "{{prefix}} [{{bar:30}}] {{human_pos}}/{{human_len}} {unit}, {{elapsed}} elapsed, eta {{eta}}  {{msg}}"
            );
            b.set_style(
                ProgressStyle::with_template(&template)
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            b.set_prefix(what.to_string());
            b.set_position(done);
            b
        });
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
        let g = self.job.lock().unwrap_or_else(|e| e.into_inner());
        match g.as_ref().and_then(|j| j.bar.as_ref()) {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }
}

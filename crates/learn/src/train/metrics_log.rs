//! The run's logs: rows appended to `metrics.csv` and `metrics.jsonl` (cut back to the
//! last checkpoint on resume) and the status line reported to the caller's progress.

use crate::checkpoint;
use crate::error::LearnError;
use pherl_util::Progress;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// One logged row of `metrics.csv` / `metrics.jsonl`.
pub(super) type Row = Vec<(String, f64)>;

/// Appends metric rows to `metrics.csv` and `metrics.jsonl`.
pub(super) struct MetricsLog {
    csv: std::fs::File,
    jsonl: std::fs::File,
    header_written: bool,
}

impl MetricsLog {
    /// Opens the logs, keeping only rows of iterations `≤ keep` (a resume discards rows a
    /// killed run wrote after its last checkpoint); `None` starts them afresh.
    pub(super) fn open(dir: &Path, keep: Option<u64>) -> Result<Self, LearnError> {
        let csv_path = dir.join("metrics.csv");
        let jsonl_path = dir.join("metrics.jsonl");
        let mut header_written = false;
        for (path, is_csv) in [(&csv_path, true), (&jsonl_path, false)] {
            let kept = match (keep, std::fs::read_to_string(path)) {
                (Some(k), Ok(text)) => {
                    let mut lines = text.lines();
                    let mut kept = String::new();
                    if is_csv && let Some(h) = lines.next() {
                        kept.push_str(h);
                        kept.push('\n');
                        header_written = true;
                    }
                    for line in lines {
                        if row_iteration(line, is_csv).is_some_and(|it| it <= k) {
                            kept.push_str(line);
                            kept.push('\n');
                        }
                    }
                    kept
                }
                _ => String::new(),
            };
            checkpoint::atomic_write(path, kept.as_bytes())?;
        }
        let open = |p: &Path| {
            std::fs::OpenOptions::new()
                .append(true)
                .open(p)
                .map_err(|e| LearnError::io(p, e))
        };
        Ok(MetricsLog {
            csv: open(&csv_path)?,
            jsonl: open(&jsonl_path)?,
            header_written,
        })
    }

    pub(super) fn write(&mut self, dir: &Path, row: &Row) -> Result<(), LearnError> {
        let mut csv = String::new();
        if !self.header_written {
            csv.push_str(
                &row.iter()
                    .map(|(k, _)| k.as_str())
                    .collect::<Vec<_>>()
                    .join(","),
            );
            csv.push('\n');
            self.header_written = true;
        }
        let cell = |v: f64| {
            if v.is_finite() {
                format!("{v}")
            } else {
                String::new()
            }
        };
        csv.push_str(
            &row.iter()
                .map(|(_, v)| cell(*v))
                .collect::<Vec<_>>()
                .join(","),
        );
        csv.push('\n');
        let json: serde_json::Map<String, serde_json::Value> = row
            .iter()
            .map(|(k, v)| {
                (
                    k.clone(),
                    serde_json::Number::from_f64(*v)
                        .map_or(serde_json::Value::Null, serde_json::Value::Number),
                )
            })
            .collect();
        let line = format!("{}\n", serde_json::Value::Object(json));
        self.csv
            .write_all(csv.as_bytes())
            .map_err(|e| LearnError::io(dir.join("metrics.csv"), e))?;
        self.jsonl
            .write_all(line.as_bytes())
            .map_err(|e| LearnError::io(dir.join("metrics.jsonl"), e))?;
        Ok(())
    }
}

/// The `iteration` column of a logged row (the first CSV cell / the JSON field).
fn row_iteration(line: &str, is_csv: bool) -> Option<u64> {
    if is_csv {
        line.split(',').next()?.parse().ok()
    } else {
        serde_json::from_str::<serde_json::Value>(line)
            .ok()?
            .get("iteration")?
            .as_f64()
            .map(|v| v as u64)
    }
}

/// Training's progress reports: rate, rewards and evaluations as the status line of one
/// `train` job of the caller's [`Progress`].
pub(super) struct Reporter<'a> {
    progress: &'a dyn Progress,
    start: Instant,
    start_steps: u64,
}

impl<'a> Reporter<'a> {
    pub(super) fn new(progress: &'a dyn Progress, total: u64, steps: u64) -> Self {
        progress.start("train", "agent-steps", total, steps);
        Reporter {
            progress,
            start: Instant::now(),
            start_steps: steps,
        }
    }

    pub(super) fn update(&mut self, steps: u64, _total: u64, train_reward: f64, eval: Option<f64>) {
        let rate = (steps - self.start_steps) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        // The mean over the training episodes finished so far: `n/a` before the first.
        let mean = if train_reward.is_nan() {
            "n/a".to_string()
        } else {
            format!("{train_reward:.3}")
        };
        let mut msg = format!("{rate:.0} steps/s  mean reward {mean}");
        if let Some(e) = eval {
            msg.push_str(&format!("  eval {e:.3}"));
        }
        self.progress.update(steps, &msg, eval.is_some());
    }

    pub(super) fn finish(&self) {
        self.progress.finish();
    }
}

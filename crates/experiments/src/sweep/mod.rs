//! `pherl sweep`: many reproduce runs from one sweep file — a base config and axes of
//! overrides ([`spec`]) expanded into cells, each a full reproduce run in its own folder
//! `cells/<id>`, then one summary over them ([`summary`]).
//!
//! The layout of an output folder, the same whether the cells ran here ([`run_local`]) or
//! as Ray tasks (`python -m pherl.sweep --ray`, which runs [`run_cell`] in the workers and
//! copies each cell's folder back):
//! - `plan.json`: the axes and the cells (id, label, axis values);
//! - `cells/<id>/`: a reproduce output (results.csv, summary.csv, report.md, plots,
//!   checkpoints), `config.yaml` (what the cell ran) and, written last, `cell.json`;
//! - `sweep.csv`, `sweep.md`, `plots/`: the summary.
//!
//! Resumable: a cell whose `cell.json` is there is never recomputed, and an unfinished
//! cell resumes inside (reproduce reuses finished trainings and evaluations). A cell's id
//! is the hash of the config it runs, so changing an axis value or the base makes new
//! cells and never reuses a stale one.

pub mod overrides;
pub mod spec;
pub mod summary;
pub mod tree;

pub use spec::{Axis, Cell, Report, Search, Sweep};

use crate::error::{ExperimentError, Result};
use crate::output::{atomic_write, read_json, write_json};
use crate::{ReproduceConfig, reproduce};
use pherl_util::progress::{NoProgress, Progress};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use tree::Tree;

/// The marker of a finished cell, written last into its folder.
pub const CELL_RECORD: &str = "cell.json";

/// What a finished cell's `cell.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellRecord {
    /// The cell's id (its folder's name).
    pub id: String,
    /// `name=value ...`.
    pub label: String,
    /// Evaluation runs in the cell.
    pub runs: usize,
}

/// `out/cells/<id>`.
pub fn cell_dir(out: &Path, id: &str) -> PathBuf {
    out.join("cells").join(id)
}

/// Whether `cell` is finished in `out` (its `cell.json` is there and names it).
pub fn is_done(out: &Path, cell: &Cell) -> bool {
    read_json::<CellRecord>(&cell_dir(out, &cell.id).join(CELL_RECORD))
        .is_ok_and(|r| r.id == cell.id)
}

/// Runs one cell into `dir` on `threads` threads: its config (`config.yaml`), the
/// reproduce run, then `cell.json`. Runs that finished in `dir` before are reused.
pub fn run_cell(
    id: &str,
    label: &str,
    config_yaml: &str,
    dir: &Path,
    threads: usize,
    progress: &dyn Progress,
) -> Result<CellRecord> {
    let mut cfg = ReproduceConfig::from_yaml_str(config_yaml, &format!("cell {id}"))?;
    cfg.threads = threads;
    cfg.parallel_trainings = 0;
    atomic_write(&dir.join("config.yaml"), config_yaml.as_bytes())?;
    let s = reproduce(&cfg, dir, progress)?;
    let record = CellRecord {
        id: id.to_string(),
        label: label.to_string(),
        runs: s.runs_total,
    };
    write_json(&dir.join(CELL_RECORD), &record)?;
    Ok(record)
}

/// The plan as `plan.json` holds it.
#[derive(Debug, Serialize)]
struct PlanFile<'a> {
    file: String,
    base: &'a str,
    axes: Vec<PlanAxis<'a>>,
    cells: Vec<PlanCell<'a>>,
}

#[derive(Debug, Serialize)]
struct PlanAxis<'a> {
    key: &'a str,
    name: &'a str,
}

#[derive(Debug, Serialize)]
struct PlanCell<'a> {
    id: &'a str,
    label: String,
    values: &'a [Tree],
}

/// Writes `out/plan.json`.
pub fn write_plan(sweep: &Sweep, out: &Path) -> Result<()> {
    let plan = PlanFile {
        file: sweep.file.display().to_string(),
        base: &sweep.base.0,
        axes: sweep
            .axes
            .iter()
            .map(|a| PlanAxis {
                key: &a.key,
                name: &a.name,
            })
            .collect(),
        cells: sweep
            .cells
            .iter()
            .map(|c| PlanCell {
                id: &c.id,
                label: sweep.label(c),
                values: &c.values,
            })
            .collect(),
    };
    write_json(&out.join("plan.json"), &plan)
}

/// What [`run_local`] did.
#[derive(Debug, Clone)]
pub struct SweepRun {
    /// Cells in the sweep.
    pub cells_total: usize,
    /// Cells computed by this call (the rest were finished before).
    pub cells_computed: usize,
    /// The summary's files.
    pub summary: summary::SummaryFiles,
    /// Wall-clock seconds of this call.
    pub wall_s: f64,
}

/// Runs every unfinished cell of `sweep` into `out`, `jobs` cells at a time (each on
/// one thread; 0 = one per core), then writes the summary. On a cell's error the cells
/// running finish, no new one starts, and the error is returned (finished cells stay).
pub fn run_local(
    sweep: &Sweep,
    out: &Path,
    jobs: usize,
    progress: &dyn Progress,
) -> Result<SweepRun> {
    let t0 = Instant::now();
    std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
    write_plan(sweep, out)?;
    let pending: Vec<&Cell> = sweep.cells.iter().filter(|c| !is_done(out, c)).collect();
    let total = sweep.cells.len();
    progress.message(&format!(
        "sweep: {total} cells, {} finished before, {} to run",
        total - pending.len(),
        pending.len()
    ));
    let jobs = match jobs {
        0 => std::thread::available_parallelism().map_or(1, usize::from),
        j => j,
    }
    .min(pending.len().max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(total - pending.len());
    let failed: Mutex<Option<ExperimentError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    if failed.lock().map_or(true, |f| f.is_some()) {
                        return;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(cell) = pending.get(k) else { return };
                    let label = sweep.label(cell);
                    let t = Instant::now();
                    let dir = cell_dir(out, &cell.id);
                    match run_cell(&cell.id, &label, &cell.config_yaml, &dir, 1, &NoProgress) {
                        Ok(r) => {
                            let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                            progress.message(&format!(
                                "[{n}/{total}] cell {} ({label}): {} runs in {:.1} s",
                                cell.id,
                                r.runs,
                                t.elapsed().as_secs_f64()
                            ));
                        }
                        Err(e) => {
                            let e = ExperimentError::Cell {
                                cell: format!("{} ({label})", cell.id),
                                source: Box::new(e),
                            };
                            if let Ok(mut f) = failed.lock() {
                                f.get_or_insert(e);
                            }
                            return;
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failed.into_inner().ok().flatten() {
        return Err(e);
    }
    let summary = summary::write(sweep, out)?;
    Ok(SweepRun {
        cells_total: total,
        cells_computed: pending.len(),
        summary,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

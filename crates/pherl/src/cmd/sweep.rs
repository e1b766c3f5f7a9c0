//! `pherl sweep FILE [--out DIR] [--jobs N] [--ray ADDRESS]`: a sweep of reproduce runs
//! (`pherl_experiments::sweep`), here on every core or, with `--ray`, as Ray tasks through
//! the Python package (`python -m pherl.sweep`, the same cells and the same layout of
//! results). Resumable: a finished cell is never recomputed; the output folder is locked
//! while it runs.

use crate::progress::TermProgress;
use anyhow::{Context, Result, bail};
use pherl_experiments::sweep::{Sweep, run_local};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The arguments of `pherl sweep`.
#[derive(clap::Args)]
pub struct Args {
    /// The sweep file (see configs/sweep-quick.yaml).
    pub file: PathBuf,
    /// Output folder (default: the file's `output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Cells run at once, each on one thread (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Run the cells on the Ray cluster at this address (HOST:PORT of its head).
    #[arg(long)]
    pub ray: Option<String>,
}

/// Parses the sweep file at `path` and the base config it names.
pub fn parse(path: &Path) -> Result<Sweep> {
    let text = crate::config_file::read_config_text(path)?;
    Ok(Sweep::parse(&text, path, |base| {
        crate::config_file::read_config_text(base).map_err(|e| {
            pherl_experiments::ExperimentError::Parse {
                path: path.display().to_string(),
                message: format!("base: {e:#}"),
            }
        })
    })?)
}

pub fn run(args: Args) -> Result<()> {
    let sweep = parse(&args.file)?;
    let Some(out) = args.out.clone().or_else(|| sweep.output.clone()) else {
        bail!(
            "{}: no output folder: give --out DIR or `output:` in the sweep file",
            args.file.display()
        );
    };
    if let Some(address) = &args.ray {
        return run_on_ray(&args.file, &out, address);
    }
    let _lock = crate::out_lock::lock_out_dir(&out, "sweep")?;
    let s = run_local(&sweep, &out, args.jobs, &TermProgress::new(true))?;
    println!(
        "{}",
        std::fs::read_to_string(&s.summary.markdown).unwrap_or_default()
    );
    println!(
        "{} cells ({} computed now, {} finished before) in {:.1} s",
        s.cells_total,
        s.cells_computed,
        s.cells_total - s.cells_computed,
        s.wall_s
    );
    println!(
        "summary: {}, {}\nplots: {}/plots/ ({} files)\ncells: {}/cells/<id>/",
        s.summary.markdown.display(),
        s.summary.csv.display(),
        out.display(),
        s.summary.plots.len(),
        out.display()
    );
    Ok(())
}

/// The Python that runs `pherl.sweep`: `$PHERL_PYTHON`, else `python3`.
fn python() -> String {
    std::env::var("PHERL_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// Hands the sweep to `python -m pherl.sweep` (which needs the pherl package and Ray in
/// that Python) and returns its outcome.
fn run_on_ray(file: &Path, out: &Path, address: &str) -> Result<()> {
    let py = python();
    let probe = Command::new(&py)
        .args([
            "-c",
            "import importlib.util as u, sys; sys.exit(0 if u.find_spec('pherl') else 3)",
        ])
        .status()
        .with_context(|| {
            format!("--ray runs the sweep through pherl's Python package: cannot start `{py}` (set PHERL_PYTHON to the Python that has pherl and Ray)")
        })?;
    if probe.code() == Some(3) {
        bail!(
            "--ray runs the sweep through pherl's Python package, which `{py}` does not have: pip install 'pherl[ray]' (or set PHERL_PYTHON)"
        );
    }
    let status = Command::new(&py)
        .args(["-m", "pherl.sweep"])
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--ray", address])
        .status()
        .with_context(|| format!("cannot start `{py} -m pherl.sweep`"))?;
    if !status.success() {
        // pherl.sweep printed its one error line; exit as it did, without a second.
        std::process::exit(status.code().unwrap_or(1));
    }
    Ok(())
}

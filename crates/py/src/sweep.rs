//! The sweep's native half for `pherl.sweep` (python/pherl/sweep.py), which runs cells as
//! Ray tasks: the plan (cells with their configs and whether they are finished), one cell
//! run into a folder (in a Ray worker), and the summary. The same functions as
//! `pherl sweep` runs locally (`pherl_experiments::sweep`), so both give the same files.

use pherl_experiments::ExperimentError;
use pherl_experiments::sweep::{self, Sweep};
use pherl_util::NoProgress;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

/// The largest sweep or base config read (bytes), as the CLI's.
const MAX_CONFIG_BYTES: u64 = 8 * 1024 * 1024;

fn read_bounded(path: &Path) -> Result<String, ExperimentError> {
    let io = |e| ExperimentError::io(path, e);
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(ExperimentError::Parse {
            path: path.display().to_string(),
            message: "not a regular file".into(),
        });
    }
    if meta.len() > MAX_CONFIG_BYTES {
        return Err(ExperimentError::Parse {
            path: path.display().to_string(),
            message: format!(
                "{} bytes, over the {MAX_CONFIG_BYTES}-byte limit of a config",
                meta.len()
            ),
        });
    }
    std::fs::read_to_string(path).map_err(io)
}

fn to_py(e: ExperimentError) -> PyErr {
    match e {
        ExperimentError::Io { .. } => PyOSError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

fn load(file: &str) -> PyResult<Sweep> {
    let path = PathBuf::from(file);
    let text = read_bounded(&path).map_err(to_py)?;
    Sweep::parse(&text, &path, read_bounded).map_err(to_py)
}

/// The plan of the sweep file `file` for the output folder `out` (or the file's
/// `output` when `out` is None): `{"out": str, "cells": [{"id", "label", "config_yaml",
/// "done"}]}`. Writes nothing (the caller locks the folder first).
#[pyfunction]
#[pyo3(signature = (file, out=None))]
pub fn sweep_plan<'py>(
    py: Python<'py>,
    file: &str,
    out: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = load(file)?;
    let out = match (out, &s.output) {
        (Some(o), _) => PathBuf::from(o),
        (None, Some(o)) => o.clone(),
        (None, None) => {
            return Err(PyValueError::new_err(format!(
                "{file}: no output folder: give out= (--out) or `output:` in the sweep file"
            )));
        }
    };
    let cells = pyo3::types::PyList::empty(py);
    for c in &s.cells {
        let d = PyDict::new(py);
        d.set_item("id", &c.id)?;
        d.set_item("label", s.label(c))?;
        d.set_item("config_yaml", &c.config_yaml)?;
        d.set_item("done", sweep::is_done(&out, c))?;
        cells.append(d)?;
    }
    let d = PyDict::new(py);
    d.set_item("out", out.display().to_string())?;
    d.set_item("cells", cells)?;
    Ok(d)
}

/// Runs one cell into `dir` on `threads` threads (the GIL released): its config, the
/// reproduce run, then `cell.json`. Returns the number of evaluation runs.
#[pyfunction]
#[pyo3(signature = (cell_id, label, config_yaml, dir, threads=1))]
pub fn sweep_run_cell(
    py: Python<'_>,
    cell_id: &str,
    label: &str,
    config_yaml: &str,
    dir: &str,
    threads: usize,
) -> PyResult<usize> {
    let dir = PathBuf::from(dir);
    py.detach(|| sweep::run_cell(cell_id, label, config_yaml, &dir, threads, &NoProgress))
        .map(|r| r.runs)
        .map_err(to_py)
}

/// Writes `out/plan.json` and the summary of the sweep `file` in `out` (every cell must
/// be finished) and returns `{"csv", "markdown", "plots", "best"}`.
#[pyfunction]
pub fn sweep_summarize<'py>(
    py: Python<'py>,
    file: &str,
    out: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let s = load(file)?;
    let out = PathBuf::from(out);
    let f = py
        .detach(|| {
            sweep::write_plan(&s, &out)?;
            sweep::summary::write(&s, &out)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("csv", f.csv.display().to_string())?;
    d.set_item("markdown", f.markdown.display().to_string())?;
    d.set_item(
        "plots",
        f.plots
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("best", f.best)?;
    Ok(d)
}

/// The name of the marker file a finished cell's folder holds (written last).
#[pyfunction]
pub fn sweep_cell_record() -> &'static str {
    sweep::CELL_RECORD
}

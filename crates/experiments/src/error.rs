//! The crate's one error type: every way an evaluation or a reproduction can fail, each
//! with a message naming the file, the key or the run concerned.

use std::path::PathBuf;
use thiserror::Error;

/// Everything that can go wrong in `pherl-experiments`.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// A config file could not be parsed (unknown key, wrong type, bad YAML).
    #[error("{path}: {message}")]
    Parse {
        /// The file (or `<string>`).
        path: String,
        /// The parser's message, with line and allowed keys where it gives them.
        message: String,
    },
    /// A config value is out of its allowed range or set.
    #[error("{key} = {value}, but must be {allowed}")]
    Invalid {
        /// Dotted path of the key (e.g. `scenarios.highway.trials[3].vehicles`).
        key: String,
        /// The value given.
        value: String,
        /// The allowed range or set, in words.
        allowed: String,
    },
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A result file exists but cannot be read back (truncated, another version).
    #[error("{}: unreadable result file: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The environment (scenario) could not be built or behaved unexpectedly.
    #[error("scenario `{scenario}`: {message}")]
    Env {
        /// Scenario name.
        scenario: String,
        /// What went wrong.
        message: String,
    },
    /// Training or loading a learned policy failed.
    #[error("{method} on `{scenario}`: {source}")]
    Learn {
        /// Scenario name.
        scenario: String,
        /// Method (`irl` or `perl`).
        method: String,
        /// The learner's error.
        source: Box<pherl_learn::LearnError>,
    },
    /// A metric could not be computed from the records (NaN, negative input).
    #[error("metric `{metric}`: {message}")]
    Metric {
        /// Metric name.
        metric: &'static str,
        /// Why.
        message: String,
    },
    /// A cell of a sweep failed.
    #[error("sweep cell {cell}: {source}")]
    Cell {
        /// The cell's id and label.
        cell: String,
        /// What went wrong in it.
        source: Box<ExperimentError>,
    },
    /// A plot could not be drawn.
    #[error("plot {}: {message}", path.display())]
    Plot {
        /// The output file.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
}

impl ExperimentError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.into(),
            source,
        }
    }

    /// An out-of-range value.
    pub fn invalid(
        key: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        ExperimentError::Invalid {
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, ExperimentError>;

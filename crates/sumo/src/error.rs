//! The crate's error type. Every error about a file names the file and, where there is
//! one, the line and the XML element.

use std::path::PathBuf;
use thiserror::Error;

/// Everything that can go wrong exporting, importing, running or comparing.
#[derive(Debug, Error)]
pub enum SumoError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file is not well-formed XML (truncated, not XML at all, ...).
    #[error("{file}:{line}:{column}: not well-formed XML: {message}")]
    Xml {
        /// The file (as given).
        file: String,
        /// 1-based line.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The parser's message.
        message: String,
    },
    /// An element pherl does not model (traffic lights, pedestrians, ...): refused, never
    /// dropped silently.
    #[error("{file}:{line}: <{element}>: {message}")]
    Unsupported {
        /// The file.
        file: String,
        /// 1-based line of the element.
        line: u32,
        /// The element's name (and id where it has one).
        element: String,
        /// What pherl cannot model and what to do.
        message: String,
    },
    /// An element with a missing or bad attribute, or a dangling reference.
    #[error("{file}:{line}: <{element}>: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// 1-based line of the element.
        line: u32,
        /// The element's name (and id where it has one).
        element: String,
        /// What is wrong.
        message: String,
    },
    /// pherl's network description YAML could not be read.
    #[error("{file}: {message}")]
    Yaml {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// A SUMO program (`sumo`, `netconvert`) could not be found.
    #[error(
        "cannot find `{tool}`{tried}: install SUMO (`python3 -m venv .venv && .venv/bin/pip install eclipse-sumo==1.28.0`, then put .venv/bin on PATH) or pass its path"
    )]
    ToolMissing {
        /// The program.
        tool: String,
        /// Where it was looked for.
        tried: String,
    },
    /// A SUMO program ran and failed.
    #[error("`{command}` failed ({status}): {output}")]
    ToolFailed {
        /// The command line.
        command: String,
        /// Exit status.
        status: String,
        /// The end of its output.
        output: String,
    },
    /// The simulator refused the network, the demand or the config.
    #[error("traffic simulator: {0}")]
    Traffic(#[from] pherl_traffic::TrafficError),
    /// The scenario config was refused.
    #[error("{0}")]
    Env(#[from] pherl_env::EnvError),
    /// Anything else that is wrong with the inputs.
    #[error("{0}")]
    Other(String),
}

impl SumoError {
    /// An [`SumoError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SumoError::Io {
            path: path.into(),
            source,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = SumoError> = std::result::Result<T, E>;

//! Typed errors of the learner: bad configs, unreadable or mismatched checkpoints, I/O.

use std::path::PathBuf;

/// A config that cannot be parsed or holds a value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The YAML text does not parse into a [`crate::LearnConfig`] (syntax error, unknown
    /// key, unknown algorithm, wrong type); the message names the place.
    #[error("invalid learner config: {0}")]
    Parse(String),
    /// A field holds a value outside its allowed range.
    #[error("learner config field `{field}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// Dotted path of the field, e.g. `ppo.minibatch_size`.
        field: String,
        /// The value found.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
}

/// Everything that can go wrong in training, checkpointing and policy loading.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The config is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A checkpoint or policy file is truncated, corrupt or not ours.
    #[error("{}: not a valid pherl checkpoint: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The file was written for another scenario.
    #[error("{}: written for scenario `{found}`, expected `{expected}`", path.display())]
    ScenarioMismatch {
        /// The file.
        path: PathBuf,
        /// The scenario asked for.
        expected: String,
        /// The scenario recorded in the file.
        found: String,
    },
    /// The file's network does not fit the environment's spaces.
    #[error("{}: {what} is {found} in the checkpoint but {expected} in the environment", path.display())]
    SpecMismatch {
        /// The file.
        path: PathBuf,
        /// Which size (`observation dim`, `action count`).
        what: &'static str,
        /// The environment's size.
        expected: usize,
        /// The checkpoint's size.
        found: usize,
    },
    /// Resuming with a config that differs from the checkpoint's in a field that matters.
    #[error(
        "{}: cannot resume: config field `{field}` is {given} but the checkpoint was trained with {recorded}; use another output directory or the same config",
        path.display()
    )]
    ConfigMismatch {
        /// The checkpoint file.
        path: PathBuf,
        /// Dotted field path.
        field: String,
        /// Value in the given config (JSON).
        given: String,
        /// Value recorded in the checkpoint (JSON).
        recorded: String,
    },
    /// No policy or checkpoint file in a directory.
    #[error("{}: no policy found (expected best.safetensors or checkpoint.safetensors)", dir.display())]
    NoPolicy {
        /// The directory searched.
        dir: PathBuf,
    },
    /// The environments could not be built or disagree.
    #[error("environment: {0}")]
    Env(String),
    /// Training diverged (a loss or parameter became NaN or infinite).
    #[error("training diverged at step {step}: {what} is not finite")]
    Diverged {
        /// Agent-steps done.
        step: u64,
        /// Which quantity.
        what: String,
    },
    /// The caller cancelled training ([`crate::train::RunControl::cancel`]); the last
    /// checkpoint stays, and training again resumes from it.
    #[error("training cancelled at step {step} (resumes from the last checkpoint)")]
    Cancelled {
        /// Agent-steps done when it stopped.
        step: u64,
    },
}

impl LearnError {
    /// An [`LearnError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        LearnError::Io {
            path: path.into(),
            source,
        }
    }

    /// A [`LearnError::Corrupt`] for `path`.
    pub fn corrupt(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        LearnError::Corrupt {
            path: path.into(),
            reason: reason.into(),
        }
    }
}

//! The crate's error type: bad configuration (with the full key path and the allowed
//! range), and errors passed up from the simulator and the pheromone field.

use thiserror::Error;

/// Everything that can go wrong building or configuring an environment.
///
/// Nothing in this crate panics on user input; it returns one of these instead.
#[derive(Debug, Error)]
pub enum EnvError {
    /// The YAML text could not be parsed into a scenario configuration (syntax errors,
    /// unknown keys, wrong types, unknown `kind`).
    #[error("scenario config: {0}")]
    Yaml(String),

    /// A value is out of its allowed range. `key` is the full path, e.g.
    /// `highway.blockage.length_min`.
    #[error("{key}: {message}")]
    Invalid {
        /// Full key path of the offending value.
        key: String,
        /// What is allowed and what was given.
        message: String,
    },

    /// The simulator rejected the scenario it was given.
    #[error("traffic simulator: {0}")]
    Traffic(#[from] pherl_traffic::TrafficError),

    /// The pheromone field rejected its configuration.
    #[error("pheromone field: {0}")]
    Pheromone(#[from] pherl_pheromone::PheromoneError),

    /// A vectorised environment could not be built.
    #[error("vectorised environment: {0}")]
    VecEnv(#[from] crate::vec_env::VecEnvError),
}

impl EnvError {
    /// An [`EnvError::Invalid`] for `key`: "must be {allowed}, got {got}".
    pub fn invalid(
        key: impl Into<String>,
        allowed: impl std::fmt::Display,
        got: impl std::fmt::Display,
    ) -> Self {
        EnvError::Invalid {
            key: key.into(),
            message: format!("must be {allowed}, got {got}"),
        }
    }
}

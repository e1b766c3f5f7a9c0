//! What every learner shares: Table 4.1's learner-side [`PheromoneIntegration`], the
//! run-level settings a learner is built with ([`LearnerContext`]) and the range checks
//! of config fields. A leaf module: the learners and the config import it, it imports
//! none of them. (The [`Algorithm`](crate::Algorithm)s are the registry's, in
//! [`crate::config`].)

use crate::error::ConfigError;
use serde::{Deserialize, Serialize};

/// Table 4.1's learner-side pheromone integration (methods 3 and 4 are env switches).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PheromoneIntegration {
    /// No learner-side integration (methods 3 + 4 only: the thesis's PERL).
    None,
    /// Method 1 (§4.3.1): `pheromone_scale · action_pheromone` added to the action
    /// logits (PPO) or to the action vector (TD3) before the action is chosen.
    LogitNoise,
    /// Method 2 (§4.3.2): exploration scaled by the local pheromone level `p̄` (mean of
    /// the slot's `action_pheromone` row): PPO samples at temperature
    /// `exp(-pheromone_scale · p̄)`, TD3's exploration noise std is multiplied by it.
    Exploration,
}

/// The run-level settings a learner is built with (the shared part of
/// [`crate::LearnConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnerContext {
    /// Environment copies stepped together.
    pub num_envs: usize,
    /// Table 4.1 method 1 / 2, or none.
    pub integration: PheromoneIntegration,
    /// Strength `c` of methods 1 and 2.
    pub pheromone_scale: f32,
    /// Method 1 with PPO: the pheromone term is part of the policy in the loss too.
    pub pheromone_in_loss: bool,
    /// Threads of the learner's SGD (0: all cores; at most 2 are used). Results are
    /// bit-identical for every value (see `par.rs`).
    pub threads: usize,
}

pub(crate) fn int(field: &str, v: u64, lo: u64, hi: u64) -> Result<(), ConfigError> {
    if v < lo || v > hi {
        return Err(ConfigError::OutOfRange {
            field: field.into(),
            value: v.to_string(),
            allowed: format!("{lo}..={hi}"),
        });
    }
    Ok(())
}

pub(crate) fn real(field: &str, v: f32, lo: f32, hi: f32, closed: bool) -> Result<(), ConfigError> {
    let ok = v.is_finite() && v >= lo && v <= hi && (closed || v > lo);
    if !ok {
        let open = if closed { "[" } else { "(" };
        return Err(ConfigError::OutOfRange {
            field: field.into(),
            value: v.to_string(),
            allowed: format!("a finite number in {open}{lo}, {hi}]"),
        });
    }
    Ok(())
}

pub(crate) fn positive(field: &str, v: f32, hi: f32) -> Result<(), ConfigError> {
    real(field, v, 0.0, hi, false)
}

pub(crate) fn hidden(field: &str, h: &[usize]) -> Result<(), ConfigError> {
    if h.len() > 8 || h.iter().any(|&w| w == 0 || w > 4096) {
        return Err(ConfigError::OutOfRange {
            field: field.into(),
            value: format!("{h:?}"),
            allowed: "at most 8 layers, each 1..=4096 wide".into(),
        });
    }
    Ok(())
}

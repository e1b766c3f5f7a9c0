//! The run config of `pherl train` / `pherl eval`: a `scenario:` section (pherl-env) and
//! an optional `learn:` section (pherl-learn). Unknown top-level keys are errors.
//!
//! Without `learn:`, the thesis's learner for the scenario is used: PPO on the highway
//! (Table 6.6), TD3 at junctions (Tables 6.10, 6.14).

use anyhow::{Context, Result};
use pherl_env::ScenarioConfig;
use pherl_learn::{Algorithm, LearnConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A whole run: what to simulate and how to learn it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The scenario (highway, intersection or grid) and its parameters.
    pub scenario: ScenarioConfig,
    /// The learner; defaults to the thesis's for the scenario.
    #[serde(default)]
    pub learn: Option<LearnConfig>,
}

impl RunConfig {
    /// Reads, parses and validates `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let cfg: RunConfig = crate::config_file::read_yaml(path)?;
        cfg.scenario
            .validate()
            .with_context(|| format!("{}: scenario", path.display()))?;
        if let Some(learn) = &cfg.learn {
            learn
                .validate()
                .with_context(|| format!("{}: learn", path.display()))?;
        }
        Ok(cfg)
    }

    /// The learner config, resolved: the file's, or the thesis's for the scenario kind.
    pub fn learn_resolved(&self) -> LearnConfig {
        self.learn.clone().unwrap_or_else(|| {
            LearnConfig::new(match self.scenario {
                ScenarioConfig::Highway(_) => Algorithm::Ppo,
                ScenarioConfig::Intersection(_) | ScenarioConfig::Grid(_) => Algorithm::Td3,
            })
        })
    }
}

//! The run config of `pherl train` / `pherl eval`: a `scenario:` section (pherl-env) and
//! an optional `learn:` section (pherl-learn). Unknown top-level keys are errors.
//!
//! Without `learn:`, the thesis's learner for the scenario is used
//! ([`pherl_experiments::thesis::default_learn`]: PPO on the highway, Table 6.6; TD3 at
//! junctions, Tables 6.10, 6.14; PPO for a scenario the thesis does not evaluate).

use anyhow::{Context, Result};
use pherl_env::ScenarioConfig;
use pherl_experiments::config::MetricConfig;
use pherl_experiments::{PolicyKind, ReproduceConfig, ScenarioPlan, Trial};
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
    /// The evaluation protocol of `pherl eval`; defaults to 5 seeds × the 10-trial grid.
    #[serde(default)]
    pub eval: Option<EvalSection>,
}

/// `eval:` of a run config: seeds and trials (§6.4).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSection {
    /// Evaluation seeds (default 0..5).
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// Trials: vehicle count (per flow at junctions) and insertion speed (default: the
    /// 10-trial grid of `configs/reproduce.yaml`).
    #[serde(default = "Trial::thesis_grid")]
    pub trials: Vec<Trial>,
}

fn default_seeds() -> Vec<u64> {
    (0..5).collect()
}

impl Default for EvalSection {
    fn default() -> Self {
        EvalSection {
            seeds: default_seeds(),
            trials: Trial::thesis_grid(),
        }
    }
}

impl RunConfig {
    /// Reads, parses and validates `path`.
    pub fn read(path: &Path) -> Result<Self> {
        Self::from_text(&crate::config_file::read_config_text(path)?, path)
    }

    /// Parses and validates `text`, read from `path`: the scenario, the learner (every
    /// learner's section, the unused ones too, so a typo there is not silently kept) and
    /// the `eval:` protocol (so `train` never records a `run.yaml` that `eval` refuses).
    pub fn from_text(text: &str, path: &Path) -> Result<Self> {
        if crate::cmd::signals::is_signals_config(text) {
            anyhow::bail!(
                "{}: scenario kind `signals` (traffic lights as agents) runs under `pherl eval --policy fixed_time|max_pressure|random` and `pherl bench signals`; no learner trains it yet",
                path.display()
            );
        }
        let cfg: RunConfig = crate::config_file::parse_yaml(text, path)?;
        cfg.scenario
            .validate()
            .with_context(|| format!("{}: scenario", path.display()))?;
        if let Some(learn) = &cfg.learn {
            learn
                .validate()
                .with_context(|| format!("{}: learn", path.display()))?;
            for &unused in Algorithm::ALL.iter().filter(|&&a| a != learn.algorithm) {
                learn.validate_section(unused).with_context(|| {
                    format!(
                        "{}: learn (the {} section, unused with algorithm {})",
                        path.display(),
                        unused.name(),
                        learn.algorithm.name()
                    )
                })?;
            }
        }
        if cfg.eval.is_some() {
            cfg.to_protocol()
                .with_context(|| format!("{}: eval", path.display()))?;
        }
        Ok(cfg)
    }

    /// The learner config, resolved: the file's, or the thesis's for the scenario kind.
    pub fn learn_resolved(&self) -> LearnConfig {
        self.learn
            .clone()
            .unwrap_or_else(|| pherl_experiments::thesis::default_learn(self.scenario.kind()))
    }

    /// The run as a one-scenario evaluation protocol (what `pherl eval` runs).
    pub fn to_protocol(&self) -> Result<ReproduceConfig> {
        let eval = self.eval.clone().unwrap_or_default();
        let cfg = ReproduceConfig {
            seeds: eval.seeds,
            scenarios: vec![ScenarioPlan {
                name: self.scenario.kind().to_string(),
                scenario: self.scenario.clone(),
                trials: eval.trials,
                snapshot_steps: Vec::new(),
                learn: self.learn_resolved(),
            }],
            output: "results/eval".into(),
            methods: PolicyKind::ALL.to_vec(),
            threads: 0,
            parallel_trainings: 0,
            metrics: MetricConfig::default(),
            reward_profiles: vec![pherl_env::RewardProfile::AsPrinted],
            record: Vec::new(),
            eval_backend: Default::default(),
        };
        cfg.validate().context("eval")?;
        Ok(cfg)
    }
}

//! The learner's YAML config: algorithm, thesis hyperparameters (Tables 6.6, 6.10,
//! 6.14), the run's schedule, and Table 4.1's pheromone-integration methods 1 and 2.
//!
//! Where the thesis is silent the defaults follow RLlib, whose PPO defaults Table 6.6
//! reproduces exactly (minibatch 128, 30 SGD iterations, lr 5e-5, batch 4000, clip 0.3,
//! γ 0.99): GAE λ = 1, value coefficient 1, entropy 0, adaptive KL penalty 0.2 with
//! target 0.01. Exceptions, stated here:
//! - hidden layers are 64×64 (RLlib: 256×256 for PPO, 400×300 for TD3; set `hidden`),
//!   and advantages are normalised per train batch (both as SB3, the framework the
//!   thesis actually used, §5.2.2);
//! - **no value-error clamp** (`vf_loss_clip: null`, SB3's `clip_range_vf=None`; RLlib
//!   clamps the squared error at `vf_clip_param = 10`). The clamp zeroes the value
//!   gradient of every row with `|V − R| > √10 ≈ 3.2`, which at the thesis's reward
//!   scales is most rows: measured on the 3-lane highway (`pherl-bench`'s `examples/learning_diag`),
//!   64–81 % of rows with the IRL reward (−1 per step, returns ≈ −36) and up to 11 %
//!   with eq. 6.6 (the stuck-behind-the-blockage rows), and the clamped critic's mean
//!   drifted to −97 while the returns averaged −36. Set `vf_loss_clip: 10` for RLlib's
//!   behaviour.
//!
//! Steps are **agent-steps** (one decision of one agent), as in the budgets.
//!
//! The learner registry is the `learners!` invocation below (the macro is in
//! `registry.rs`): `LearnConfig`'s shared fields and one line per learner, from which
//! [`Algorithm`], each learner's section of [`LearnConfig`] and [`new_learner`] follow.

use crate::error::ConfigError;
use serde::{Deserialize, Serialize};

pub use crate::common::{LearnerContext, PheromoneIntegration};
use crate::common::{int, real};
pub use crate::dqn::DqnConfig;
pub use crate::ppo::PpoConfig;
pub use crate::td3::{Td3Config, Td3Discrete};

crate::registry::learners! {
    /// The learner's whole config, as read from the `learn:` part of a YAML file: the
    /// run's settings, then one section per registered learner (`ppo:`, `td3:`, `dqn:`).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct LearnConfig {
        /// The learner ([`Algorithm::name`]: `ppo`, `td3`, `dqn`).
        pub algorithm: Algorithm,
        /// Agent-steps to train (thesis: 1e6; 5e6 for the grid).
        #[serde(default = "d_total_steps")]
        pub total_steps: u64 = d_total_steps(),
        /// Environment copies stepped together.
        #[serde(default = "d_num_envs")]
        pub num_envs: usize = d_num_envs(),
        /// Threads stepping environments, evaluating and splitting each SGD update (actor ‖
        /// critic, critic 1 ‖ critic 2; at most 2 there) (0 = all cores). Never changes results.
        #[serde(default)]
        pub threads: usize = 0,
        /// Seed of every random draw of the run.
        #[serde(default)]
        pub seed: u64 = 0,
        /// Agent-steps between evaluations and checkpoints (thesis: 1e5).
        #[serde(default = "d_eval_every")]
        pub eval_every: u64 = d_eval_every(),
        /// Greedy episodes per evaluation, on seeds distinct from training (at least 1:
        /// `best.safetensors` is the best-evaluated policy, so a run without evaluations
        /// would have none).
        #[serde(default = "d_eval_episodes")]
        pub eval_episodes: usize = d_eval_episodes(),
        /// Evaluate PPO by **sampling** its policy (RLlib's default, `explore: true`) instead
        /// of acting greedily (SB3's `EvalCallback` default, the thesis's framework §5.2.2).
        /// Measured on the highway (`pherl-bench`'s `examples/learning_diag`): the greedy version of a PPO
        /// policy can leave a vehicle stuck behind the blockage for the whole episode (one
        /// seed costs thousands), while the sampled policy PPO optimises never is, so greedy
        /// evaluation scores swing by ±5000 between evaluations of similar policies. TD3 is
        /// deterministic and ignores this. Default false (greedy).
        #[serde(default)]
        pub eval_stochastic: bool = false,
        /// Stop after this many evaluations without improvement of the mean evaluation
        /// reward (§6.4.1: 5); 0 disables early stopping.
        #[serde(default = "d_patience")]
        pub early_stop_patience: u32 = d_patience(),
        /// Table 4.1 method 1 / 2, or none.
        #[serde(default = "d_integration")]
        pub pheromone_integration: PheromoneIntegration = d_integration(),
        /// Strength `c` of methods 1 and 2.
        #[serde(default = "d_scale")]
        pub pheromone_scale: f32 = d_scale(),
        /// Method 1 with PPO: the pheromone term is part of the policy in the loss too
        /// (`true`, consistent importance ratios), or only perturbs sampling while the loss
        /// sees the bare network (`false`, the "mixed messages" of §4.3.1).
        #[serde(default = "d_true")]
        pub pheromone_in_loss: bool = d_true(),
    }
    registered {
        /// Proximal Policy Optimisation, discrete actions (§2.8.3, Table 6.6).
        Ppo(ppo: PpoConfig) = "ppo", "PPO",
        /// Twin Delayed DDPG on an `action_count`-vector whose argmax is executed (§2.8.4,
        /// Tables 5.1, 6.10, 6.14).
        Td3(td3: Td3Config) = "td3", "TD3",
        /// Double DQN with a target network, ε-greedy over legal actions and masked
        /// targets (not in the thesis; issue 30).
        Dqn(dqn: crate::dqn::DqnConfig) = "dqn", "DQN",
    }
}

fn d_total_steps() -> u64 {
    1_000_000
}
fn d_num_envs() -> usize {
    4
}
fn d_eval_every() -> u64 {
    100_000
}
fn d_eval_episodes() -> usize {
    10
}
fn d_patience() -> u32 {
    5
}
fn d_integration() -> PheromoneIntegration {
    PheromoneIntegration::None
}
fn d_scale() -> f32 {
    1.0
}
fn d_true() -> bool {
    true
}

impl LearnConfig {
    /// Parses YAML (unknown keys are errors) and validates.
    pub fn from_yaml_str(text: &str) -> Result<Self, ConfigError> {
        // The options of every pherl config reader (`pherl_env::yaml_options`; learn does
        // not depend on the env crate): YAML 1.2 booleans only (`yes`/`off` for a boolean
        // is an error), and a tag the reader does not know (`total_steps: !foo 3`) is an
        // error instead of being dropped.
        let mut options = serde_saphyr::Options::default();
        options.strict_booleans = true;
        options.reject_unsupported_tags = true;
        let cfg: LearnConfig = serde_saphyr::from_str_with_options(text, options)
            .map_err(|e| ConfigError::Parse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The config as YAML (all fields, defaults resolved).
    pub fn to_yaml_string(&self) -> String {
        serde_saphyr::to_string(self).unwrap_or_else(|e| format!("# unserialisable config: {e}\n"))
    }

    /// The run-level settings its learner is built with.
    pub fn context(&self) -> LearnerContext {
        LearnerContext {
            num_envs: self.num_envs,
            integration: self.pheromone_integration,
            pheromone_scale: self.pheromone_scale,
            pheromone_in_loss: self.pheromone_in_loss,
            threads: self.threads,
        }
    }

    /// Checks every field against its allowed range (of the sections, the selected
    /// learner's; [`validate_section`](Self::validate_section) checks another).
    pub fn validate(&self) -> Result<(), ConfigError> {
        int("total_steps", self.total_steps, 1, u64::MAX / 4)?;
        int("num_envs", self.num_envs as u64, 1, 4096)?;
        int("threads", self.threads as u64, 0, 1024)?;
        int("eval_every", self.eval_every, 1, u64::MAX / 4)?;
        int("eval_episodes", self.eval_episodes as u64, 1, 100_000)?;
        real("pheromone_scale", self.pheromone_scale, 0.0, 100.0, true)?;
        self.validate_section(self.algorithm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_thesis_tables() {
        let c = LearnConfig::from_yaml_str("algorithm: ppo\n").unwrap();
        assert_eq!(c.ppo.minibatch_size, 128);
        assert_eq!(c.ppo.sgd_iters, 30);
        assert_eq!(c.ppo.lr, 5e-5);
        assert_eq!(c.ppo.train_batch_size, 4000);
        assert_eq!(c.ppo.clip, 0.3);
        assert_eq!(c.ppo.gamma, 0.99);
        assert_eq!(c.td3.buffer_size, 1_000_000);
        assert_eq!(c.td3.learning_starts, 18_000);
        assert_eq!(c.td3.lr, 1e-3);
        assert_eq!(c.td3.batch_size, 512);
        assert_eq!(
            c.ppo.vf_loss_clip, None,
            "SB3's default, see the module doc"
        );
        assert!(!c.eval_stochastic);
        assert_eq!(c.early_stop_patience, 5);
        assert_eq!(c.eval_every, 100_000);
        assert_eq!(c, LearnConfig::new(Algorithm::Ppo));
    }

    #[test]
    fn yaml_round_trip() {
        let mut c = LearnConfig::new(Algorithm::Td3);
        c.pheromone_integration = PheromoneIntegration::Exploration;
        c.ppo.vf_loss_clip = Some(10.0);
        c.eval_stochastic = true;
        let back = LearnConfig::from_yaml_str(&c.to_yaml_string()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn bad_configs_name_the_field() {
        let err = |y: &str| LearnConfig::from_yaml_str(y).unwrap_err().to_string();
        assert!(
            err("algorithm: sac\n").contains("sac"),
            "{}",
            err("algorithm: sac\n")
        );
        let e = err("algorithm: ppo\nppo:\n  minibatch_size: 5000\n");
        assert!(
            e.contains("ppo.minibatch_size") && e.contains("4000"),
            "{e}"
        );
        let e = err("algorithm: ppo\nppo:\n  lr: -0.001\n");
        assert!(e.contains("ppo.lr") && e.contains("(0, 1]"), "{e}");
        let e = err("algorithm: td3\ntd3:\n  lr: .nan\n");
        assert!(e.contains("td3.lr"), "{e}");
        let e = err("algorithm: ppo\nppo:\n  minibatch: 64\n");
        assert!(e.contains("minibatch"), "{e}");
        let e = err("algorithm: ppo\nlearning_rate: 1\n");
        assert!(e.contains("learning_rate"), "{e}");
        let e = err("algorithm: td3\ntd3:\n  buffer_size: 100\n");
        assert!(e.contains("td3.buffer_size"), "{e}");
        let e = err("algorithm: dqn\ndqn:\n  target_update_every: 0\n");
        assert!(
            e.contains("dqn.target_update_every") && e.contains("1..="),
            "{e}"
        );
        let e = err("algorithm: dqn\ndqn:\n  epsilon_end: 1.5\n");
        assert!(e.contains("dqn.epsilon_end"), "{e}");
        let e = err("algorithm: ppo\npheromone_integration: reward\n");
        assert!(e.contains("reward"), "{e}");
        let e = err("algorithm: ppo\nnum_envs: 0\n");
        assert!(e.contains("num_envs") && e.contains("1..=4096"), "{e}");
        assert!(matches!(
            LearnConfig::from_yaml_str("algorithm: [\n"),
            Err(ConfigError::Parse(_))
        ));
    }

    #[test]
    fn every_registered_learner_reads_by_name_and_has_a_valid_default() {
        for &a in Algorithm::ALL {
            let c = LearnConfig::from_yaml_str(&format!("algorithm: {}\n", a.name())).unwrap();
            assert_eq!(c, LearnConfig::new(a), "{}", a.name());
            for &b in Algorithm::ALL {
                c.validate_section(b).unwrap();
            }
            assert!(c.cost_per_agent_step() >= 1, "{}", a.name());
            assert!(c.stop_rule().starts_with(a.label()), "{}", c.stop_rule());
        }
        // An unknown name is an error listing every registered one.
        let e = LearnConfig::from_yaml_str("algorithm: sac\n")
            .unwrap_err()
            .to_string();
        for &a in Algorithm::ALL {
            assert!(e.contains(a.name()), "{e}");
        }
    }

    #[test]
    fn no_evaluation_is_refused() {
        // No evaluation episode would leave no best policy (`best.safetensors`).
        let e = LearnConfig::from_yaml_str("algorithm: ppo\neval_episodes: 0\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("eval_episodes") && e.contains("1..=100000"),
            "{e}"
        );
    }

    #[test]
    fn unknown_tags_are_refused() {
        // A tag the reader does not know is refused, not dropped: `!foo 3000` is no number.
        let e = LearnConfig::from_yaml_str("algorithm: ppo\ntotal_steps: !foo 3000\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("!foo") && e.contains("total_steps"), "{e}");
    }
}

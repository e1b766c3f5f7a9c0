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
//!   scales is most rows: measured on the 3-lane highway (`examples/learning_diag`),
//!   64–81 % of rows with the IRL reward (−1 per step, returns ≈ −36) and up to 11 %
//!   with eq. 6.6 (the stuck-behind-the-blockage rows), and the clamped critic's mean
//!   drifted to −97 while the returns averaged −36. Set `vf_loss_clip: 10` for RLlib's
//!   behaviour.
//!
//! Steps are **agent-steps** (one decision of one agent), as in the budgets.

use crate::error::ConfigError;
use crate::nn::Activation;
use serde::{Deserialize, Serialize};

/// Which learner trains the shared policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Proximal Policy Optimisation, discrete actions (§2.8.3, Table 6.6).
    Ppo,
    /// Twin Delayed DDPG on an `action_count`-vector whose argmax is executed (§2.8.4,
    /// Tables 5.1, 6.10, 6.14).
    Td3,
}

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

/// How TD3 learns a discrete action from its actor's vector (see [`crate::td3`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Td3Discrete {
    /// The critics learn Q of the executed action (stored as its corner of `[-1, 1]^A`);
    /// the actor ascends the expected Q under `softmax(μ(s)/τ)`.
    Expected,
    /// The critics learn Q of the perturbed vector itself; the actor ascends
    /// `Q1(s, μ(s))` by the deterministic policy gradient (TD3 as published).
    Vector,
}

/// PPO hyperparameters (Table 6.6 and RLlib defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Agent-steps collected per iteration (Table 6.6: 4000).
    pub train_batch_size: usize,
    /// SGD minibatch size (Table 6.6: 128).
    pub minibatch_size: usize,
    /// Passes over the train batch per iteration (Table 6.6: 30).
    pub sgd_iters: usize,
    /// Adam learning rate α (Table 6.6: 5e-5).
    pub lr: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Surrogate clipping ε (Table 6.6: 0.3).
    pub clip: f32,
    /// Discount γ (Table 6.6: 0.99).
    pub gamma: f32,
    /// GAE λ (RLlib default 1.0).
    pub gae_lambda: f32,
    /// Value-loss coefficient.
    pub vf_coef: f32,
    /// Squared value error clamped at this (RLlib `vf_clip_param`); `null` (the default,
    /// as SB3) disables. See the module doc for why it is off.
    pub vf_loss_clip: Option<f32>,
    /// Entropy-bonus coefficient.
    pub ent_coef: f32,
    /// Initial coefficient of the KL(old ‖ new) penalty; 0 disables it.
    pub kl_coef: f32,
    /// KL target of the adaptive penalty (×1.5 above 2·target, ×0.5 below target/2).
    pub kl_target: f32,
    /// Normalise advantages to zero mean, unit std over the train batch.
    pub normalize_advantages: bool,
    /// Clip the global gradient norm; `null` disables.
    pub max_grad_norm: Option<f32>,
    /// Hidden layer widths of the policy and the value network.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            train_batch_size: 4000,
            minibatch_size: 128,
            sgd_iters: 30,
            lr: 5e-5,
            adam_eps: 1e-8,
            clip: 0.3,
            gamma: 0.99,
            gae_lambda: 1.0,
            vf_coef: 1.0,
            vf_loss_clip: None,
            ent_coef: 0.0,
            kl_coef: 0.2,
            kl_target: 0.01,
            normalize_advantages: true,
            max_grad_norm: None,
            hidden: vec![64, 64],
            activation: Activation::Tanh,
        }
    }
}

/// TD3 hyperparameters (Tables 6.10 / 6.14 and Fujimoto et al. 2018 defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Replay capacity in transitions (Table 6.10: 1e6; Table 6.14: 5e6).
    pub buffer_size: usize,
    /// Agent-steps of uniform random actions before learning (Table 6.10: 18000;
    /// Table 6.14: 180000).
    pub learning_starts: u64,
    /// Adam learning rate of actor and critics (Tables 6.10 / 6.14: 1e-3).
    pub lr: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Minibatch size (Tables 6.10 / 6.14: 512).
    pub batch_size: usize,
    /// Discount γ (0.99).
    pub gamma: f32,
    /// Polyak factor of the target networks.
    pub tau: f32,
    /// Critic updates per actor (and target) update.
    pub policy_delay: u32,
    /// Std of the Gaussian exploration noise on the action vector.
    pub exploration_noise: f32,
    /// ε-greedy exploration over **legal** actions (see [`crate::td3`]): after
    /// `learning_starts`, each decision is, with probability ε, a legal action drawn
    /// uniformly. ε falls linearly from `epsilon_start` to `epsilon_end` over
    /// `epsilon_decay_steps` agent-steps after `learning_starts`, then stays.
    /// `epsilon_start = epsilon_end = 0` is the Gaussian-only exploration of Fujimoto et
    /// al.
    pub epsilon_start: f32,
    /// Final ε of the schedule.
    pub epsilon_end: f32,
    /// Coefficient of the actor's action penalty `action_l2 · mean_batch ‖μ(s)‖²`,
    /// which keeps its tanh out of saturation (see [`crate::td3`]); 0 disables.
    pub action_l2: f32,
    /// How the discrete action is learned (see [`crate::td3`]): `expected` (default) or
    /// `vector` (Fujimoto et al.'s deterministic policy gradient on the raw vector).
    pub discrete: Td3Discrete,
    /// Temperature τ of `expected`'s softmax over the actor's vector.
    pub actor_temperature: f32,
    /// Agent-steps after `learning_starts` over which ε falls to `epsilon_end` (0: at
    /// once).
    pub epsilon_decay_steps: u64,
    /// Std of the target-policy smoothing noise.
    pub target_noise: f32,
    /// Clip of the target-policy smoothing noise.
    pub target_noise_clip: f32,
    /// Agent-steps collected per gradient step (replay ratio).
    pub train_every: u64,
    /// Agent-steps per logged iteration.
    pub steps_per_iteration: u64,
    /// Clip the global gradient norm of each network; `null` disables.
    pub max_grad_norm: Option<f32>,
    /// Hidden layer widths of the actor and both critics.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            buffer_size: 1_000_000,
            learning_starts: 18_000,
            lr: 1e-3,
            adam_eps: 1e-8,
            batch_size: 512,
            gamma: 0.99,
            tau: 0.005,
            policy_delay: 2,
            exploration_noise: 0.1,
            epsilon_start: 1.0,
            epsilon_end: 0.1,
            epsilon_decay_steps: 100_000,
            action_l2: 0.1,
            discrete: Td3Discrete::Expected,
            actor_temperature: 1.0,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            train_every: 16,
            steps_per_iteration: 1000,
            max_grad_norm: None,
            hidden: vec![64, 64],
            activation: Activation::Relu,
        }
    }
}

/// The learner's whole config, as read from the `learn:` part of a YAML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnConfig {
    /// `ppo` or `td3`.
    pub algorithm: Algorithm,
    /// Agent-steps to train (thesis: 1e6; 5e6 for the grid).
    #[serde(default = "d_total_steps")]
    pub total_steps: u64,
    /// Environment copies stepped together.
    #[serde(default = "d_num_envs")]
    pub num_envs: usize,
    /// Threads stepping environments and evaluating (0 = all cores). Never changes results.
    #[serde(default)]
    pub threads: usize,
    /// Seed of every random draw of the run.
    #[serde(default)]
    pub seed: u64,
    /// Agent-steps between evaluations and checkpoints (thesis: 1e5).
    #[serde(default = "d_eval_every")]
    pub eval_every: u64,
    /// Greedy episodes per evaluation, on seeds distinct from training (0 = none).
    #[serde(default = "d_eval_episodes")]
    pub eval_episodes: usize,
    /// Evaluate PPO by **sampling** its policy (RLlib's default, `explore: true`) instead
    /// of acting greedily (SB3's `EvalCallback` default, the thesis's framework §5.2.2).
    /// Measured on the highway (`examples/learning_diag`): the greedy version of a PPO
    /// policy can leave a vehicle stuck behind the blockage for the whole episode (one
    /// seed costs thousands), while the sampled policy PPO optimises never is, so greedy
    /// evaluation scores swing by ±5000 between evaluations of similar policies. TD3 is
    /// deterministic and ignores this. Default false (greedy).
    #[serde(default)]
    pub eval_stochastic: bool,
    /// Stop after this many evaluations without improvement of the mean evaluation
    /// reward (§6.4.1: 5); 0 disables early stopping.
    #[serde(default = "d_patience")]
    pub early_stop_patience: u32,
    /// Table 4.1 method 1 / 2, or none.
    #[serde(default = "d_integration")]
    pub pheromone_integration: PheromoneIntegration,
    /// Strength `c` of methods 1 and 2.
    #[serde(default = "d_scale")]
    pub pheromone_scale: f32,
    /// Method 1 with PPO: the pheromone term is part of the policy in the loss too
    /// (`true`, consistent importance ratios), or only perturbs sampling while the loss
    /// sees the bare network (`false`, the "mixed messages" of §4.3.1).
    #[serde(default = "d_true")]
    pub pheromone_in_loss: bool,
    /// PPO section.
    #[serde(default)]
    pub ppo: PpoConfig,
    /// TD3 section.
    #[serde(default)]
    pub td3: Td3Config,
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
    /// Thesis defaults for `algorithm`.
    pub fn new(algorithm: Algorithm) -> Self {
        LearnConfig {
            algorithm,
            total_steps: d_total_steps(),
            num_envs: d_num_envs(),
            threads: 0,
            seed: 0,
            eval_every: d_eval_every(),
            eval_episodes: d_eval_episodes(),
            early_stop_patience: d_patience(),
            eval_stochastic: false,
            pheromone_integration: d_integration(),
            pheromone_scale: d_scale(),
            pheromone_in_loss: true,
            ppo: PpoConfig::default(),
            td3: Td3Config::default(),
        }
    }

    /// Parses YAML (unknown keys are errors) and validates.
    pub fn from_yaml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: LearnConfig =
            serde_saphyr::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The config as YAML (all fields, defaults resolved).
    pub fn to_yaml_string(&self) -> String {
        serde_saphyr::to_string(self).unwrap_or_else(|e| format!("# unserialisable config: {e}\n"))
    }

    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        int("total_steps", self.total_steps, 1, u64::MAX / 4)?;
        int("num_envs", self.num_envs as u64, 1, 4096)?;
        int("threads", self.threads as u64, 0, 1024)?;
        int("eval_every", self.eval_every, 1, u64::MAX / 4)?;
        int("eval_episodes", self.eval_episodes as u64, 0, 100_000)?;
        real("pheromone_scale", self.pheromone_scale, 0.0, 100.0, true)?;
        match self.algorithm {
            Algorithm::Ppo => self.ppo.validate(),
            Algorithm::Td3 => self.td3.validate(),
        }
    }
}

impl PpoConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        int(
            "ppo.train_batch_size",
            self.train_batch_size as u64,
            1,
            1 << 24,
        )?;
        if self.minibatch_size == 0 || self.minibatch_size > self.train_batch_size {
            return Err(ConfigError::OutOfRange {
                field: "ppo.minibatch_size".into(),
                value: self.minibatch_size.to_string(),
                allowed: format!("1..=ppo.train_batch_size ({})", self.train_batch_size),
            });
        }
        int("ppo.sgd_iters", self.sgd_iters as u64, 1, 10_000)?;
        positive("ppo.lr", self.lr, 1.0)?;
        positive("ppo.adam_eps", self.adam_eps, 1.0)?;
        positive("ppo.clip", self.clip, 10.0)?;
        real("ppo.gamma", self.gamma, 0.0, 1.0, true)?;
        real("ppo.gae_lambda", self.gae_lambda, 0.0, 1.0, true)?;
        real("ppo.vf_coef", self.vf_coef, 0.0, 1e6, true)?;
        if let Some(c) = self.vf_loss_clip {
            positive("ppo.vf_loss_clip", c, 1e12)?;
        }
        real("ppo.ent_coef", self.ent_coef, 0.0, 1e6, true)?;
        real("ppo.kl_coef", self.kl_coef, 0.0, 1e6, true)?;
        positive("ppo.kl_target", self.kl_target, 1e6)?;
        if let Some(c) = self.max_grad_norm {
            positive("ppo.max_grad_norm", c, 1e12)?;
        }
        hidden("ppo.hidden", &self.hidden)
    }
}

impl Td3Config {
    fn validate(&self) -> Result<(), ConfigError> {
        int("td3.batch_size", self.batch_size as u64, 1, 1 << 20)?;
        if self.buffer_size < self.batch_size || self.buffer_size > 1 << 30 {
            return Err(ConfigError::OutOfRange {
                field: "td3.buffer_size".into(),
                value: self.buffer_size.to_string(),
                allowed: format!("td3.batch_size ({})..=2^30", self.batch_size),
            });
        }
        positive("td3.lr", self.lr, 1.0)?;
        positive("td3.adam_eps", self.adam_eps, 1.0)?;
        real("td3.gamma", self.gamma, 0.0, 1.0, true)?;
        positive("td3.tau", self.tau, 1.0)?;
        int("td3.policy_delay", self.policy_delay as u64, 1, 1000)?;
        real(
            "td3.exploration_noise",
            self.exploration_noise,
            0.0,
            10.0,
            true,
        )?;
        real("td3.epsilon_start", self.epsilon_start, 0.0, 1.0, true)?;
        real("td3.epsilon_end", self.epsilon_end, 0.0, 1.0, true)?;
        int(
            "td3.epsilon_decay_steps",
            self.epsilon_decay_steps,
            0,
            u64::MAX / 4,
        )?;
        real("td3.action_l2", self.action_l2, 0.0, 100.0, true)?;
        positive("td3.actor_temperature", self.actor_temperature, 100.0)?;
        real("td3.target_noise", self.target_noise, 0.0, 10.0, true)?;
        real(
            "td3.target_noise_clip",
            self.target_noise_clip,
            0.0,
            10.0,
            true,
        )?;
        int("td3.train_every", self.train_every, 1, 1 << 20)?;
        int(
            "td3.steps_per_iteration",
            self.steps_per_iteration,
            1,
            1 << 30,
        )?;
        if let Some(c) = self.max_grad_norm {
            positive("td3.max_grad_norm", c, 1e12)?;
        }
        hidden("td3.hidden", &self.hidden)
    }
}

fn int(field: &str, v: u64, lo: u64, hi: u64) -> Result<(), ConfigError> {
    if v < lo || v > hi {
        return Err(ConfigError::OutOfRange {
            field: field.into(),
            value: v.to_string(),
            allowed: format!("{lo}..={hi}"),
        });
    }
    Ok(())
}

fn real(field: &str, v: f32, lo: f32, hi: f32, closed: bool) -> Result<(), ConfigError> {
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

fn positive(field: &str, v: f32, hi: f32) -> Result<(), ConfigError> {
    real(field, v, 0.0, hi, false)
}

fn hidden(field: &str, h: &[usize]) -> Result<(), ConfigError> {
    if h.len() > 8 || h.iter().any(|&w| w == 0 || w > 4096) {
        return Err(ConfigError::OutOfRange {
            field: field.into(),
            value: format!("{h:?}"),
            allowed: "at most 8 layers, each 1..=4096 wide".into(),
        });
    }
    Ok(())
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
            err("algorithm: dqn\n").contains("dqn"),
            "{}",
            err("algorithm: dqn\n")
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
        let e = err("algorithm: ppo\npheromone_integration: reward\n");
        assert!(e.contains("reward"), "{e}");
        let e = err("algorithm: ppo\nnum_envs: 0\n");
        assert!(e.contains("num_envs") && e.contains("1..=4096"), "{e}");
        assert!(matches!(
            LearnConfig::from_yaml_str("algorithm: [\n"),
            Err(ConfigError::Parse(_))
        ));
    }
}

//! pherl-learn: PPO, TD3 and DQN with parameters shared by all agents, generic over
//! [`pherl_env_api::MultiAgentEnv`]; it knows no traffic (it depends on `pherl-env-api` only,
//! so the compiler enforces it).
//!
//! - [`config`]: the YAML [`LearnConfig`] with the thesis's defaults (Tables 6.6, 6.10,
//!   6.14) and [`LearnConfig::validate`], and the registry of learners (one line each:
//!   [`Algorithm`], the config's sections and [`new_learner`] follow from it).
//! - [`ppo`], [`td3`] and [`dqn`]: the algorithms, each readable top to bottom, each with its
//!   config section ([`PpoConfig`], [`Td3Config`], [`DqnConfig`]) and its [`Learner`] implementation
//!   (which saves and loads its own named [`tensors`]).
//! - [`learner`]: the [`Learner`] trait and what a learner's config section provides
//!   ([`LearnerSection`]); [`rollout`]: how learners step the envs ([`rollout::EpisodeTracker`]);
//!   [`common`]: what learners and config share.
//! - [`train()`]: vectorised training with evaluation, early stopping (§6.4.1),
//!   checkpoints and bit-identical resume; [`load_policy`] and [`Policy::act`] for
//!   greedy evaluation by other crates.
//! - [`nn`]: the hand-written MLP, Adam and initialisers; [`gae`], [`buffer`].
//! - [`toy`]: tiny envs with known optima for tests.
//!
//! It does not build scenarios (that is `pherl-env`), run the thesis's evaluation
//! protocol (that is `pherl-experiments`), or parse command lines (that is `pherl`).
//! Table 4.1's methods 3 and 4 (pheromones in the observation and the reward) are env
//! switches; methods 1 and 2 are [`PheromoneIntegration`] here.

#[cfg(feature = "bench")]
#[doc(hidden)]
pub mod bench_support;
pub mod buffer;
pub mod checkpoint;
pub mod common;
pub mod config;
pub mod dqn;
pub mod error;
pub mod gae;
pub mod learner;
pub mod nn;
mod par;
pub mod policy;
pub mod ppo;
mod registry;
pub mod rollout;
pub mod td3;
pub mod tensors;
pub mod toy;
pub mod train;

pub use checkpoint::{FileContents, load_policy, load_policy_file, read_contents};
pub use config::{
    Algorithm, DqnConfig, LearnConfig, LearnerContext, PheromoneIntegration, PpoConfig, Td3Config,
    Td3Discrete, new_learner,
};
pub use error::{ConfigError, LearnError};
pub use learner::{Learner, LearnerSection};
pub use pherl_util::{NoProgress, Progress};
pub use policy::{ActionRule, Policy};
pub use train::{
    EpisodeResult, Evaluation, RunControl, STRUCTURAL_KEYS, TrainOptions, TrainSummary, eval_seed,
    evaluate_episode, evaluate_episode_with, train, train_with,
};

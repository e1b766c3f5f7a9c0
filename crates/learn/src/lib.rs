//! pherl-learn: PPO and TD3 with parameters shared by all agents, generic over
//! [`pherl_env_api::MultiAgentEnv`]; it knows no traffic (it depends on `pherl-env-api` only,
//! so the compiler enforces it).
//!
//! - [`config`]: the YAML [`LearnConfig`] with the thesis's defaults (Tables 6.6, 6.10,
//!   6.14) and [`LearnConfig::validate`].
//! - [`ppo`] and [`td3`]: the algorithms, each readable top to bottom.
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
pub mod config;
pub mod error;
pub mod gae;
pub mod nn;
pub mod policy;
pub mod ppo;
pub mod td3;
pub mod toy;
pub mod train;

pub use checkpoint::{FileContents, load_policy, load_policy_file, read_contents};
pub use config::{Algorithm, LearnConfig, PheromoneIntegration, PpoConfig, Td3Config};
pub use error::{ConfigError, LearnError};
pub use pherl_util::{NoProgress, Progress};
pub use policy::Policy;
pub use train::{
    EpisodeResult, Evaluation, TrainOptions, TrainSummary, eval_seed, run_episode,
    run_episode_with, train,
};

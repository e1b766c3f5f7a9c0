//! pherl-env: the thesis's traffic scenarios (§6.4) as multi-agent environments.
//!
//! Owns the environment API every learner steps ([`api`]), vectors of environments
//! stepped in parallel ([`vec_env`]), and — built on the `pheromone` and `traffic`
//! crates — the highway, single-intersection and grid scenarios: their YAML
//! configuration ([`config`]), zones, perception and diffusion graphs ([`zones`]),
//! observations, action masks and rewards ([`obs`], [`highway`], [`junction`]), one type
//! over all of them ([`ScenarioEnv`], built by [`make_env`]) and benchmarks ([`bench`]).
//! It does not learn (that is `pherl-learn`) and does not simulate vehicles itself (that
//! is `pherl-traffic`).
//!
//! # Example
//!
//! ```
//! use pherl_env::*;
//!
//! let cfg = ScenarioConfig::from_yaml_str("kind: highway\nlanes: 2\ndemand: {vehicles: 10}\n")?;
//! let mut env = make_env(&cfg)?;
//! let mut out = StepOut::new(env.spec());
//! env.reset(7, &mut out);
//! let mut actions = vec![0u32; env.spec().num_slots]; // everyone stays
//! while !out.episode_done {
//!     env.step(&actions, &mut out);
//!     actions.fill(obs::STAY);
//! }
//! assert!(env.all_arrived());
//! # Ok::<(), EnvError>(())
//! ```

#![warn(missing_docs)]

pub mod api;
pub mod bench;
mod common;
pub mod config;
pub mod error;
pub mod highway;
pub mod junction;
pub mod obs;
pub mod scenario;
pub mod vec_env;
pub mod zones;

pub use api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut, masked_argmax};
pub use common::EpisodeStats;
pub use config::{Control, ScenarioConfig};
pub use error::EnvError;
pub use highway::HighwayEnv;
pub use junction::JunctionEnv;
pub use scenario::{ScenarioEnv, make_env, make_vec_env};
pub use vec_env::{VecEnv, VecEnvError, episode_seed};

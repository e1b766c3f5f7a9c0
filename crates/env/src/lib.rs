//! pherl-env: the thesis's traffic scenarios (§6.4) as multi-agent environments.
//!
//! Implements the environment API every learner steps (the `pherl-env-api` crate,
//! re-exported here as [`api`] and [`vec_env`] so that `pherl_env::MultiAgentEnv` and
//! the old module paths keep working) with — built on the `pheromone` and `traffic`
//! crates — the highway, single-intersection and grid scenarios: their YAML
//! configuration ([`config`]), zones, perception and diffusion graphs ([`zones`]),
//! observations, action masks and rewards ([`obs`], [`highway`], [`junction`]), one type
//! over all of them ([`ScenarioEnv`], built by [`make_env`]), and the [`World`] they read
//! and command (pherl's simulator by default, [`world`]). It does not learn (that is `pherl-learn`) and does not simulate
//! vehicles itself (that is `pherl-traffic`).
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
//! let mut actions = vec![0u32; env.spec().num_slots];
//! while !out.episode_done {
//!     actions.fill(obs::STAY); // everyone stays in lane
//!     env.step(&actions, &mut out);
//! }
//! assert!(env.all_arrived());
//! # Ok::<(), EnvError>(())
//! ```
//!
//! # Episode semantics (all scenarios)
//!
//! - Slot `i` is vehicle `i` of the demand; an agent exists from the step its vehicle is
//!   inserted (first observation, reward 0) until it arrives (`terminated`, last reward)
//!   or the step limit (`truncated`). `reset` reports no agents: vehicles enter during
//!   steps. A vehicle inserted in the very last step of a truncated episode is never
//!   reported.
//! - One step: mask check (illegal → neutral action + penalty, §5.4.3) → commands to the
//!   simulator → one simulator step (Δt = `step_length`) → field update every
//!   `update_every` steps (deposit of each running vehicle's features in its zone,
//!   eq. 4.1, eq. 4.2, eq. 4.3; evaporation eq. 4.4; diffusion eq. 4.5) → rewards and
//!   observations from the updated field.
//! - The episode ends when every vehicle of the demand has arrived, or after `max_steps`
//!   steps (§6.4).
//! - Pheromones in the observation and in the reward are two switches
//!   (`pheromone.in_observation`, `pheromone.in_reward`, Table 4.1 methods 3 and 4); IRL
//!   (§6.2.3) is both off. The field keeps running either way (for the metrics and
//!   [`StepOut::action_pheromone`]).
//! - `control: builtin` runs the simulator's own models (the "SUMO" baseline, §6.2.1):
//!   actions are ignored and never penalised; observations and rewards are computed.
//! - Seeds: an episode seed derives independent streams for the simulator, the
//!   blockages, the field initialisation and random depart lanes; [`VecEnv`] derives
//!   episode seeds from the base seed, copy index and episode counter only, so results do
//!   not depend on the thread count.
//! - Global state ([`MultiAgentEnv::state`], for centralised critics): the pheromone
//!   field after the latest update, one value in `[-1, 1]` per zone in zone order, named
//!   `pheromone_{zone label}` ([`MultiAgentEnv::state_space`]); the same in every scenario.
//! - Stepping allocates nothing (tested); resets rebuild the simulator.
//!
//! # Readings of the thesis (where it is ambiguous)
//!
//! Documented where implemented: the blockage of Table 6.4 ([`config::BlockageConfig`],
//! [`highway`]), lane and zone conventions ([`zones`]), the junction booleans of Table
//! 6.8 ([`obs::JunctionFlags`]), the joint illegal-action rules of §5.4.4 and the
//! neutral `go` ([`junction`]), action pheromones for eq. 6.1, eq. 6.2 ([`obs`]), reward
//! timing ([`obs`]).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod agents;
mod common;
pub mod config;
pub mod error;
pub mod highway;
pub mod junction;
pub mod merge;
pub mod obs;
pub mod scenario;
pub mod scene;
pub mod signals;
pub mod slot_env;
pub mod world;
pub mod zones;

/// The environment API (moved to the leaf crate `pherl-env-api`; re-exported so that
/// `pherl_env::api::…` paths keep compiling).
pub use pherl_env_api::api;
/// Vectorised environments (moved to `pherl-env-api`; re-exported at the old path).
pub use pherl_env_api::vec_env;

pub use api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut, masked_argmax};
pub use common::EpisodeStats;
pub use config::{
    Control, KindInfo, RewardProfile, Scenario, ScenarioConfig, ScenarioKind, yaml_options,
};
pub use error::EnvError;
pub use highway::HighwayEnv;
pub use junction::JunctionEnv;
pub use scenario::{ScenarioEnv, make_env, make_vec_env};
pub use signals::{SignalReward, SignalsConfig, SignalsEnv};
pub use vec_env::{VecEnv, VecEnvError, episode_seed};
pub use world::World;

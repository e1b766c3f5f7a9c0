//! pherl-env-api: the multi-agent environment API, and nothing else.
//!
//! Every learner and policy steps an environment through this crate only; the scenarios
//! that implement it (highway, intersection, grid) live in `pherl-env`, the learners in
//! `pherl-learn`. Keeping the API in a leaf crate (it depends on no other pherl crate)
//! lets the compiler enforce that the learners know no traffic, and lets any other
//! implementation (a toy env, a SUMO bridge, a Python binding) depend on the API alone.
//!
//! - [`api`]: the [`MultiAgentEnv`] trait, its spaces ([`EnvSpec`], [`BoxSpace`]) and the
//!   per-slot step buffers ([`StepOut`]); the episode semantics are documented there.
//! - [`vec_env`]: [`VecEnv`], K copies stepped in parallel with auto-reset.
//! - [`seed`]: the one SplitMix64 mixer and the episode seeds derived with it.
//! - [`contract`]: [`check_contract`], the public checker of the API's rules that every
//!   implementation runs in its tests (as PettingZoo's `parallel_api_test`).
//!
//! # Example
//!
//! ```
//! use pherl_env_api::*;
//!
//! /// One agent, two actions; action 1 pays 1, the episode lasts 3 steps.
//! struct Coin { spec: EnvSpec }
//!
//! impl MultiAgentEnv for Coin {
//!     fn spec(&self) -> &EnvSpec { &self.spec }
//!     fn reset(&mut self, _seed: u64, out: &mut StepOut) {
//!         out.clear();
//!         out.active[0] = true;
//!         out.action_mask.fill(true);
//!     }
//!     fn step(&mut self, actions: &[u32], out: &mut StepOut) {
//!         out.step += 1;
//!         out.reward[0] = actions[0] as f32;
//!         if out.step == self.spec.max_steps {
//!             out.active[0] = false;
//!             out.truncated[0] = true;
//!             out.episode_done = true;
//!         }
//!     }
//! }
//!
//! let spec = EnvSpec {
//!     observation: BoxSpace { low: vec![0.0], high: vec![1.0], names: vec!["x".into()] },
//!     action_count: 2,
//!     action_names: vec!["zero".into(), "one".into()],
//!     neutral_action: 0,
//!     num_slots: 1,
//!     max_steps: 3,
//! };
//! let mut env = Coin { spec };
//! let mut out = StepOut::new(env.spec());
//! env.reset(7, &mut out);
//! let mut total = 0.0;
//! while !out.episode_done {
//!     env.step(&[1], &mut out);
//!     total += out.reward[0];
//! }
//! assert_eq!(total, 3.0);
//! ```

#![warn(missing_docs)]

pub mod api;
pub mod contract;
pub mod seed;
pub mod vec_env;

pub use api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut, masked_argmax};
pub use contract::{
    ContractConfig, ContractMonitor, ContractReport, ContractViolation, check_contract, check_spec,
};
pub use seed::{episode_seed, splitmix64};
pub use vec_env::{VecEnv, VecEnvError};

//! pherl-env: the thesis's traffic scenarios (§6.4) as multi-agent environments.
//!
//! Owns the environment API every learner steps ([`api`]), vectors of environments
//! stepped in parallel ([`vec_env`]), and — built on the `pheromone` and `traffic`
//! crates — the highway, single-intersection and grid scenarios: zones, observations,
//! action masks and rewards. It does not learn (that is `pherl-learn`) and does not
//! simulate vehicles itself (that is `pherl-traffic`).

pub mod api;
pub mod vec_env;

pub use api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut, masked_argmax};
pub use vec_env::{VecEnv, VecEnvError, episode_seed};

//! The [`Learner`] trait every algorithm implements, and the registry that maps an
//! [`Algorithm`] to its implementation — the only place the shared code (training loop,
//! checkpoints, policy files) branches on the algorithm.
//!
//! Adding a learner (SAC, DQN, …): one file `sac.rs` with the learner, its `SacConfig`
//! (with `validate`) and `impl<E: MultiAgentEnv> Learner<E>`; then its `Algorithm`
//! variant, its `LearnConfig` section, and one arm in each function below.

use crate::common::{Algorithm, LearnerContext};
use crate::config::LearnConfig;
use crate::error::LearnError;
use crate::nn::Activation;
use crate::policy::{ActionRule, Policy};
use crate::ppo::Ppo;
use crate::rollout::{EpisodeTracker, Metrics};
use crate::td3::Td3;
use crate::tensors::{Scalars, Tensors};
use pherl_env_api::{EnvSpec, MultiAgentEnv, VecEnv};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// A learning algorithm training one policy shared by all agents of `E`.
///
/// The training loop ([`crate::train()`]) calls [`Learner::iteration`] until a segment's
/// step budget is spent, evaluates [`Learner::policy`], and checkpoints with
/// [`Learner::save`]; a resumed run builds a fresh learner and calls [`Learner::load`]
/// with what `save` wrote, after which it must compute exactly what the saved one would
/// have (bit-identical resume).
pub trait Learner<E: MultiAgentEnv> {
    /// Collects experience from `venv` (stepping it only through
    /// [`EpisodeTracker::step`]) and trains; at most about `limit` agent-steps. Returns
    /// the iteration's metrics, `agent_steps` among them.
    fn iteration(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
        limit: u64,
    ) -> Metrics;

    /// The current policy, acting greedily.
    fn policy(&self) -> Policy;

    /// Everything needed to continue training: its named tensors and scalars.
    fn save<'a>(&'a self, tensors: &mut Tensors<'a>, scalars: &mut Scalars);

    /// Restores what [`Learner::save`] wrote (into a learner built with the same config
    /// and spec); a missing or mis-sized entry is [`LearnError::Corrupt`] naming `path`.
    fn load(
        &mut self,
        tensors: &mut Tensors<'_>,
        scalars: &Scalars,
        path: &Path,
    ) -> Result<(), LearnError>;
}

/// A fresh learner of `cfg.algorithm` for `spec`, initialised from `rng`.
pub fn new_learner<E: MultiAgentEnv>(
    spec: &EnvSpec,
    cfg: &LearnConfig,
    rng: &mut ChaCha8Rng,
) -> Box<dyn Learner<E>> {
    let ctx: LearnerContext = cfg.context();
    match cfg.algorithm {
        Algorithm::Ppo => Box::new(Ppo::new(spec, &cfg.ppo, &ctx, rng)),
        Algorithm::Td3 => Box::new(Td3::new(spec, &cfg.td3, &ctx, rng)),
    }
}

/// Hidden widths and activation of `cfg.algorithm`'s actor.
pub(crate) fn actor_hidden(cfg: &LearnConfig) -> (Vec<usize>, Activation) {
    match cfg.algorithm {
        Algorithm::Ppo => (cfg.ppo.hidden.clone(), cfg.ppo.activation),
        Algorithm::Td3 => (cfg.td3.hidden.clone(), cfg.td3.activation),
    }
}

/// The output activation of `algorithm`'s actor and how its outputs choose an action.
pub(crate) fn actor_form(algorithm: Algorithm) -> (Activation, ActionRule) {
    match algorithm {
        Algorithm::Ppo => (Activation::Identity, ActionRule::MaskedLogits),
        Algorithm::Td3 => (Activation::Tanh, ActionRule::VectorArgmax),
    }
}

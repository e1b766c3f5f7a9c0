//! The [`Learner`] trait every algorithm implements, and [`LearnerSection`], what its
//! section of [`LearnConfig`](crate::LearnConfig) provides to the registry (`learners!`
//! in [`crate::config`], the only place the shared code — training loop, checkpoints,
//! policy files — branches on the algorithm).
//!
//! Adding a learner (SAC, …; `dqn.rs` is the shortest worked example): one file `sac.rs`
//! with the learner, its `SacConfig`
//! (`Default`, serde, `impl LearnerSection`) and `impl<E: MultiAgentEnv> Learner<E>`; then
//! one registration line in `crate::config` (see `docs/EXTENDING.md`).

use crate::common::LearnerContext;
use crate::error::{ConfigError, LearnError};
use crate::nn::Activation;
use crate::policy::{ActionRule, Policy};
use crate::rollout::{EpisodeTracker, Metrics};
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

/// What a learner's config section (`ppo:`, `td3:`) provides; the registry's
/// [`LearnConfig`](crate::LearnConfig) methods and [`new_learner`](crate::new_learner)
/// dispatch to it. Besides the trait, a section is `Default` (the thesis's values) and
/// serde-(de)serialisable with `deny_unknown_fields`.
pub trait LearnerSection {
    /// Checks every field; errors name the key path (`ppo.lr`) and the allowed range.
    fn validate(&self) -> Result<(), ConfigError>;
    /// A fresh learner of this config for `spec`, initialised from `rng`.
    fn new_learner<E: MultiAgentEnv>(
        &self,
        spec: &EnvSpec,
        ctx: &LearnerContext,
        rng: &mut ChaCha8Rng,
    ) -> Box<dyn Learner<E>>;
    /// Hidden widths and activation of the actor.
    fn actor_hidden(&self) -> (Vec<usize>, Activation);
    /// The output activation of the actor and how its outputs choose an action.
    fn actor_form() -> (Activation, ActionRule);
    /// Relative cost of training one agent-step, in units of PPO's at its defaults (the
    /// order parallel trainings start in: the longest expected first).
    fn cost_per_agent_step(&self) -> u64;
    /// Where training stops relative to its agent-step budget, as a sentence for the
    /// `pherl train` banner, e.g. `TD3 stops at the environment step that reaches it`.
    fn stop_rule(&self) -> String;
}

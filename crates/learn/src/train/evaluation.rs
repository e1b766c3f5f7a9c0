//! Greedy (or sampled) evaluation episodes on seeds disjoint from training, run in
//! parallel across env copies, and the seeds of evaluation episodes and training segments.

use crate::policy::Policy;
use pherl_env_api::{MultiAgentEnv, StepOut, episode_seed};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Result of one greedy episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeResult {
    /// Reward summed over all agents and steps.
    pub reward: f64,
    /// Steps until the episode ended.
    pub steps: u32,
}

/// Runs one evaluation episode of `env` from `seed` with `policy` acting greedily.
pub fn evaluate_episode<E: MultiAgentEnv>(
    env: &mut E,
    policy: &mut Policy,
    seed: u64,
) -> EpisodeResult {
    evaluate_episode_with(env, policy, seed, false)
}

/// Like [`evaluate_episode`]; with `stochastic` a PPO policy samples its actions
/// ([`Policy::act_stochastic`]) from an RNG seeded by `seed`.
pub fn evaluate_episode_with<E: MultiAgentEnv>(
    env: &mut E,
    policy: &mut Policy,
    seed: u64,
    stochastic: bool,
) -> EpisodeResult {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5341_4D50_4C45_4421);
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    env.reset(seed, &mut out);
    let mut reward = 0.0;
    // The env promises to end by `max_steps`; the cap guards against one that does not.
    while !out.episode_done && out.step <= spec.max_steps {
        if stochastic {
            policy.act_stochastic(&out, &mut actions, &mut rng);
        } else {
            policy.act(&out, &mut actions);
        }
        env.step(&actions, &mut out);
        reward += out.reward.iter().map(|&r| r as f64).sum::<f64>();
    }
    EpisodeResult {
        reward,
        steps: out.step,
    }
}

/// Seed of evaluation episode `e` of a run seeded `seed` (the same every evaluation).
pub fn eval_seed(seed: u64, e: usize) -> u64 {
    episode_seed(seed ^ 0x4556_414C_5345_4544, usize::MAX, e as u64)
}

/// Base seed of training segment `k`'s env copies.
pub(super) fn segment_seed(seed: u64, k: u64) -> u64 {
    episode_seed(seed ^ 0x5345_474D_454E_5453, usize::MAX - 1, k)
}

/// Rewards of `episodes` greedy episodes, episode `e` run by copy `e % envs.len()`.
pub(super) fn evaluate<E: MultiAgentEnv>(
    envs: &mut [E],
    policy: &Policy,
    episodes: usize,
    seed: u64,
    stochastic: bool,
    pool: Option<&rayon::ThreadPool>,
) -> Vec<f64> {
    let p = envs.len();
    let work = |(j, env): (usize, &mut E)| -> Vec<(usize, f64)> {
        let mut pol = policy.clone();
        (j..episodes)
            .step_by(p)
            .map(|e| {
                let r = evaluate_episode_with(env, &mut pol, eval_seed(seed, e), stochastic);
                (e, r.reward)
            })
            .collect()
    };
    let parts: Vec<Vec<(usize, f64)>> = match pool {
        Some(pool) => pool.install(|| envs.par_iter_mut().enumerate().map(work).collect()),
        None => envs.iter_mut().enumerate().map(work).collect(),
    };
    let mut rewards = vec![0.0; episodes];
    for (e, r) in parts.into_iter().flatten() {
        rewards[e] = r;
    }
    rewards
}

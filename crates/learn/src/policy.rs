//! A trained policy acting greedily on a [`StepOut`], and the action-selection helpers
//! that PPO, TD3, DQN and the greedy policy share (masked softmax, sampling, Table 4.1's
//! pheromone terms).
//!
//! Greedy actions: PPO (and DQN, whose outputs are Q-values) takes the legal action of
//! largest logit (plus
//! `pheromone_scale · action_pheromone` under method 1; method 2's temperature does not
//! change an argmax). TD3 takes the argmax of its action vector (plus the method-1 term)
//! **without** the mask: an illegal argmax is executed by the env as its neutral action
//! and penalised (§5.4.3), which is how the thesis's TD3 met masks (Table 5.1 reading).
//! Inactive slots get the neutral action.

use crate::common::PheromoneIntegration;
use crate::nn::{Mlp, MlpScratch};
use pherl_env_api::StepOut;
use rand::Rng;

/// How a policy's network outputs choose an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionRule {
    /// Logits of a masked softmax (PPO): greedy is the legal action of largest logit,
    /// stochastic samples the masked softmax.
    MaskedLogits,
    /// An action vector whose argmax is executed, mask not applied (TD3, Table 5.1);
    /// deterministic.
    VectorArgmax,
}

/// A greedy, parameter-shared policy for every agent of a scenario.
#[derive(Debug, Clone)]
pub struct Policy {
    pub(crate) rule: ActionRule,
    pub(crate) net: Mlp,
    pub(crate) params: Vec<f32>,
    pub(crate) obs_dim: usize,
    pub(crate) action_count: usize,
    pub(crate) neutral_action: u32,
    pub(crate) integration: PheromoneIntegration,
    pub(crate) pheromone_scale: f32,
    scratch: MlpScratch,
    rows: Vec<usize>,
    tmp_mask: Vec<bool>,
    tmp_u: Vec<f32>,
    tmp_logp: Vec<f32>,
}

impl Policy {
    /// Wraps a network (`obs_dim → … → action_count`).
    pub(crate) fn new(
        rule: ActionRule,
        net: Mlp,
        params: Vec<f32>,
        neutral_action: u32,
        integration: PheromoneIntegration,
        pheromone_scale: f32,
    ) -> Self {
        let scratch = MlpScratch::new(&net, 1);
        let net_out = net.output_dim();
        Policy {
            rule,
            obs_dim: net.input_dim(),
            action_count: net.output_dim(),
            net,
            params,
            neutral_action,
            integration,
            pheromone_scale,
            scratch,
            rows: Vec::new(),
            tmp_mask: vec![false; net_out],
            tmp_u: vec![0.0; net_out],
            tmp_logp: vec![0.0; net_out],
        }
    }

    /// How its outputs choose an action.
    pub fn rule(&self) -> ActionRule {
        self.rule
    }

    /// Observation width it expects.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Number of actions it chooses from.
    pub fn action_count(&self) -> usize {
        self.action_count
    }

    /// Writes one greedy action per slot of `out` into `actions` (`num_slots` long);
    /// inactive slots get the neutral action. Allocates only when `out` has more active
    /// slots than any earlier call.
    ///
    /// # Panics
    /// If `out` or `actions` do not match the policy's sizes (check with `load_policy`).
    pub fn act(&mut self, out: &StepOut, actions: &mut [u32]) {
        self.act_with(out, actions, None);
    }

    /// Like [`Policy::act`], but a PPO policy **samples** each action from its masked
    /// softmax (the stochastic policy it trained with) using `rng`; TD3 is deterministic
    /// and acts greedily.
    pub fn act_stochastic<R: Rng>(&mut self, out: &StepOut, actions: &mut [u32], rng: &mut R) {
        self.act_with(out, actions, Some(rng as &mut dyn rand::RngCore));
    }

    fn act_with(
        &mut self,
        out: &StepOut,
        actions: &mut [u32],
        mut rng: Option<&mut dyn rand::RngCore>,
    ) {
        let (d, a) = (self.obs_dim, self.action_count);
        assert_eq!(actions.len(), out.active.len(), "one action per slot");
        assert_eq!(out.obs.len(), out.active.len() * d, "observation width");
        actions.fill(self.neutral_action);
        self.rows.clear();
        self.rows
            .extend((0..out.active.len()).filter(|&s| out.active[s]));
        let n = self.rows.len();
        if n == 0 {
            return;
        }
        if n > self.scratch.capacity() {
            self.scratch = MlpScratch::new(&self.net, n.next_power_of_two());
        }
        let input = self.scratch.input_mut(n);
        for (j, &s) in self.rows.iter().enumerate() {
            input[j * d..(j + 1) * d].copy_from_slice(&out.obs[s * d..(s + 1) * d]);
        }
        let y = self.net.forward(&self.params, n, &mut self.scratch);
        let c = match self.integration {
            PheromoneIntegration::LogitNoise => self.pheromone_scale,
            _ => 0.0,
        };
        for (j, &s) in self.rows.iter().enumerate() {
            let z = &y[j * a..(j + 1) * a];
            let p = &out.action_pheromone[s * a..(s + 1) * a];
            let m = &out.action_mask[s * a..(s + 1) * a];
            actions[s] = match (self.rule, rng.as_deref_mut()) {
                (ActionRule::MaskedLogits, Some(rng)) => {
                    let (mask, u, logp) = (&mut self.tmp_mask, &mut self.tmp_u, &mut self.tmp_logp);
                    effective_mask(m, self.neutral_action, mask);
                    for k in 0..a {
                        u[k] = z[k] + c * p[k];
                    }
                    masked_log_softmax(u, mask, logp);
                    sample_categorical(logp, rng)
                }
                (ActionRule::MaskedLogits, None) => {
                    masked_argmax_with(z, p, c, m).unwrap_or(self.neutral_action as usize)
                }
                (ActionRule::VectorArgmax, _) => argmax_with(z, p, c),
            } as u32;
        }
    }
}

/// Index of the largest `z + c·p` among legal entries (ties low), `None` if none legal.
pub(crate) fn masked_argmax_with(z: &[f32], p: &[f32], c: f32, mask: &[bool]) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for k in 0..z.len() {
        let v = z[k] + c * p[k];
        if mask[k] && best.is_none_or(|(_, b)| v > b) {
            best = Some((k, v));
        }
    }
    best.map(|(k, _)| k)
}

/// Index of the largest `z + c·p` (ties low).
pub(crate) fn argmax_with(z: &[f32], p: &[f32], c: f32) -> usize {
    let mut best = 0;
    let mut bv = f32::NEG_INFINITY;
    for k in 0..z.len() {
        let v = z[k] + c * p[k];
        if v > bv {
            best = k;
            bv = v;
        }
    }
    best
}

/// The mask a learner uses for a slot: its own, or only the neutral action when the env
/// left nothing legal (so the policy has no choice and gets no gradient).
pub(crate) fn effective_mask(mask: &[bool], neutral: u32, out: &mut [bool]) {
    if mask.iter().any(|&m| m) {
        out.copy_from_slice(mask);
    } else {
        out.fill(false);
        out[neutral as usize] = true;
    }
}

/// Method 2's exploration factor `exp(-scale · p̄)`, `p̄` the mean of the slot's
/// `action_pheromone` row (low, congested pheromone → more exploration).
pub(crate) fn pheromone_temperature(pheromone: &[f32], scale: f32) -> f32 {
    let mean = pheromone.iter().sum::<f32>() / pheromone.len().max(1) as f32;
    (-scale * mean).exp()
}

/// Masked log-softmax of `u`: `logp[k] = u_k − logsumexp_{legal}(u)` for legal `k`,
/// `-inf` for illegal ones (probability exactly 0). Needs one legal entry.
pub(crate) fn masked_log_softmax(u: &[f32], mask: &[bool], logp: &mut [f32]) {
    let mut max = f32::NEG_INFINITY;
    for k in 0..u.len() {
        if mask[k] && u[k] > max {
            max = u[k];
        }
    }
    let mut sum = 0.0f32;
    for k in 0..u.len() {
        if mask[k] {
            sum += (u[k] - max).exp();
        }
    }
    let lse = max + sum.ln();
    for k in 0..u.len() {
        logp[k] = if mask[k] {
            u[k] - lse
        } else {
            f32::NEG_INFINITY
        };
    }
}

/// Draws an action from `exp(logp)` by inverse CDF over legal entries; an illegal entry
/// (`-inf`) is never returned. Falls back to the last legal entry on rounding.
pub(crate) fn sample_categorical<R: Rng + ?Sized>(logp: &[f32], rng: &mut R) -> usize {
    let u: f32 = rng.random();
    let mut cum = 0.0f32;
    let mut last_legal = 0;
    for (k, &lp) in logp.iter().enumerate() {
        if lp == f32::NEG_INFINITY {
            continue;
        }
        last_legal = k;
        cum += lp.exp();
        if u < cum {
            return k;
        }
    }
    last_legal
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    proptest! {
        #[test]
        fn masked_actions_are_never_sampled(
            logits in proptest::collection::vec(-30.0f32..30.0, 1..6),
            mask_bits in any::<u8>(),
            seed in any::<u64>(),
        ) {
            let a = logits.len();
            let raw: Vec<bool> = (0..a).map(|k| mask_bits >> k & 1 == 1).collect();
            let mut mask = vec![false; a];
            effective_mask(&raw, 0, &mut mask);
            let mut logp = vec![0.0; a];
            masked_log_softmax(&logits, &mask, &mut logp);
            let total: f32 = logp.iter().map(|l| l.exp()).sum();
            prop_assert!((total - 1.0).abs() < 1e-4);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for _ in 0..200 {
                let k = sample_categorical(&logp, &mut rng);
                prop_assert!(mask[k], "sampled masked action {} of {:?}", k, mask);
            }
        }
    }

    #[test]
    fn sampling_follows_the_probabilities() {
        let mut logp = [0.0f32; 3];
        masked_log_softmax(&[0.0, (3.0f32).ln(), 5.0], &[true, true, false], &mut logp);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut counts = [0usize; 3];
        for _ in 0..40_000 {
            counts[sample_categorical(&logp, &mut rng)] += 1;
        }
        assert_eq!(counts[2], 0);
        let frac = counts[1] as f64 / 40_000.0;
        assert!((frac - 0.75).abs() < 0.01, "{frac}");
    }

    #[test]
    fn greedy_choices() {
        assert_eq!(
            masked_argmax_with(&[1.0, 3.0, 2.0], &[0.0; 3], 0.0, &[true, false, true]),
            Some(2)
        );
        assert_eq!(
            masked_argmax_with(&[1.0, 0.0], &[0.0, 2.0], 1.0, &[true, true]),
            Some(1)
        );
        assert_eq!(argmax_with(&[0.2, 0.9], &[0.0, 0.0], 0.0), 1);
        assert!((pheromone_temperature(&[1.0, -1.0, 0.0], 2.0) - 1.0).abs() < 1e-6);
        assert!(pheromone_temperature(&[-1.0], 1.0) > 1.0);
    }
}

//! PPO for discrete actions with one policy and one value network shared by all agents
//! (§2.8.3, Table 6.6), in the style of CleanRL's `ppo.py`, readable top to bottom:
//!
//! 1. **Collect** `train_batch_size` agent-steps from the vectorised envs. Every active
//!    slot samples from the masked softmax of its logits (illegal actions get probability
//!    0 and no gradient, §5.4.3). Each agent's steps are linked into a trajectory; a
//!    trajectory ends terminated (no bootstrap), truncated by the env's step limit
//!    (bootstrap from the final observation), or cut by the end of the rollout (bootstrap
//!    from the current observation).
//! 2. **Advantages**: GAE(λ) over those trajectories ([`crate::gae`]), normalised.
//! 3. **Update**: `sgd_iters` passes of shuffled minibatches of `minibatch_size`, each an
//!    Adam step on `L = −min(r·A, clip(r, 1±ε)·A) − c_H·H + β_KL·KL(old‖new)
//!    + c_V·min((V − R)², vf_loss_clip)` (RLlib's form; Table 6.6's numbers).
//! 4. **Adapt** the KL coefficient: ×1.5 if the iteration's mean KL > 2·target, ×0.5 if
//!    < target/2.
//!
//! Table 4.1 methods: under `logit_noise` the logits are `z + c·action_pheromone` when
//! sampling (and in the loss when `pheromone_in_loss`); under `exploration` they are
//! divided by the temperature `exp(−c·p̄)` when sampling and in the loss.

use crate::buffer::RolloutBuffer;
use crate::common::{LearnerContext, PheromoneIntegration, hidden, int, positive, real};
use crate::error::{ConfigError, LearnError};
use crate::gae::NO_NEXT;
use crate::learner::{Learner, LearnerSection};
use crate::nn::{Activation, Adam, LayerInit, Mlp, MlpScratch, clip_scale};
use crate::par::Par;
use crate::policy::{
    ActionRule, Policy, effective_mask, masked_log_softmax, pheromone_temperature,
    sample_categorical,
};
use crate::rollout::{EpisodeTracker, Metrics};
use crate::tensors::{Scalars, Tensors, load_adam, save_adam};
use pherl_env_api::{EnvSpec, MultiAgentEnv, VecEnv};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// PPO hyperparameters (Table 6.6 and RLlib defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Agent-steps collected per iteration (Table 6.6: 4000).
    pub train_batch_size: usize,
    /// SGD minibatch size (Table 6.6: 128).
    pub minibatch_size: usize,
    /// Passes over the train batch per iteration (Table 6.6: 30).
    pub sgd_iters: usize,
    /// Adam learning rate α (Table 6.6: 5e-5).
    pub lr: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Surrogate clipping ε (Table 6.6: 0.3).
    pub clip: f32,
    /// Discount γ (Table 6.6: 0.99).
    pub gamma: f32,
    /// GAE λ (RLlib default 1.0).
    pub gae_lambda: f32,
    /// Value-loss coefficient.
    pub vf_coef: f32,
    /// Squared value error clamped at this (RLlib `vf_clip_param`); `null` (the default,
    /// as SB3) disables. See the module doc for why it is off.
    pub vf_loss_clip: Option<f32>,
    /// Entropy-bonus coefficient.
    pub ent_coef: f32,
    /// Initial coefficient of the KL(old ‖ new) penalty; 0 disables it.
    pub kl_coef: f32,
    /// KL target of the adaptive penalty (×1.5 above 2·target, ×0.5 below target/2).
    pub kl_target: f32,
    /// Normalise advantages to zero mean, unit std over the train batch.
    pub normalize_advantages: bool,
    /// Clip the global gradient norm; `null` disables.
    pub max_grad_norm: Option<f32>,
    /// Hidden layer widths of the policy and the value network.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            train_batch_size: 4000,
            minibatch_size: 128,
            sgd_iters: 30,
            lr: 5e-5,
            adam_eps: 1e-8,
            clip: 0.3,
            gamma: 0.99,
            gae_lambda: 1.0,
            vf_coef: 1.0,
            vf_loss_clip: None,
            ent_coef: 0.0,
            kl_coef: 0.2,
            kl_target: 0.01,
            normalize_advantages: true,
            max_grad_norm: None,
            hidden: vec![64, 64],
            activation: Activation::Tanh,
        }
    }
}

impl PpoConfig {
    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        int(
            "ppo.train_batch_size",
            self.train_batch_size as u64,
            1,
            1 << 24,
        )?;
        if self.minibatch_size == 0 || self.minibatch_size > self.train_batch_size {
            return Err(ConfigError::OutOfRange {
                field: "ppo.minibatch_size".into(),
                value: self.minibatch_size.to_string(),
                allowed: format!("1..=ppo.train_batch_size ({})", self.train_batch_size),
            });
        }
        int("ppo.sgd_iters", self.sgd_iters as u64, 1, 10_000)?;
        positive("ppo.lr", self.lr, 1.0)?;
        positive("ppo.adam_eps", self.adam_eps, 1.0)?;
        positive("ppo.clip", self.clip, 10.0)?;
        real("ppo.gamma", self.gamma, 0.0, 1.0, true)?;
        real("ppo.gae_lambda", self.gae_lambda, 0.0, 1.0, true)?;
        real("ppo.vf_coef", self.vf_coef, 0.0, 1e6, true)?;
        if let Some(c) = self.vf_loss_clip {
            positive("ppo.vf_loss_clip", c, 1e12)?;
        }
        real("ppo.ent_coef", self.ent_coef, 0.0, 1e6, true)?;
        real("ppo.kl_coef", self.kl_coef, 0.0, 1e6, true)?;
        positive("ppo.kl_target", self.kl_target, 1e6)?;
        if let Some(c) = self.max_grad_norm {
            positive("ppo.max_grad_norm", c, 1e12)?;
        }
        hidden("ppo.hidden", &self.hidden)
    }
}

/// Loss terms of one minibatch (means over its rows).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MinibatchStats {
    /// The total loss that was differentiated.
    pub loss: f64,
    /// Clipped-surrogate loss.
    pub policy_loss: f64,
    /// Value loss (clamped squared error).
    pub value_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Mean KL(old ‖ new).
    pub kl: f64,
    /// Fraction of rows whose ratio was clipped.
    pub clip_frac: f64,
    /// Fraction of rows whose squared value error exceeded `vf_loss_clip` (clamped: no
    /// value gradient). Near 1 means the critic cannot learn at this reward scale.
    pub vf_clip_frac: f64,
}

/// The PPO learner: networks, optimisers, rollout buffer and scratch.
pub struct Ppo {
    cfg: PpoConfig,
    integration: PheromoneIntegration,
    /// Method-1 coefficient when sampling.
    c_sample: f32,
    /// Method-1 coefficient in the loss (0 unless `pheromone_in_loss`).
    c_loss: f32,
    /// Method-2 scale (0 unless `exploration`).
    c_temp: f32,
    neutral: u32,
    obs_dim: usize,
    n_actions: usize,
    num_slots: usize,
    pub(crate) actor: Mlp,
    pub(crate) critic: Mlp,
    pub(crate) actor_params: Vec<f32>,
    pub(crate) critic_params: Vec<f32>,
    pub(crate) actor_opt: Adam,
    pub(crate) critic_opt: Adam,
    pub(crate) kl_coef: f32,
    pub(crate) buf: RolloutBuffer,
    // Acting scratch (one row per slot of every env copy).
    act_actor: MlpScratch,
    act_critic: MlpScratch,
    act_rows: Vec<(usize, usize, usize)>,
    boot_rows: Vec<(usize, usize, usize)>,
    link: Vec<u32>,
    actions: Vec<u32>,
    mask_tmp: Vec<bool>,
    u_tmp: Vec<f32>,
    logp_tmp: Vec<f32>,
    // Minibatch scratch.
    mb_actor: MlpScratch,
    mb_critic: MlpScratch,
    d_logits: Vec<f32>,
    d_values: Vec<f32>,
    actor_grads: Vec<f32>,
    critic_grads: Vec<f32>,
    perm: Vec<usize>,
    /// The SGD threads (actor ‖ critic).
    pub(crate) par: Par,
}

impl Ppo {
    /// A fresh learner for `spec`, initialised from `rng` (orthogonal init, CleanRL
    /// gains: √2 hidden, 0.01 policy head, 1 value head).
    pub fn new(spec: &EnvSpec, p: &PpoConfig, cfg: &LearnerContext, rng: &mut ChaCha8Rng) -> Self {
        let p = p.clone();
        let (d, a) = (spec.observation.dim(), spec.action_count);
        let sizes = |out: usize| {
            let mut s = vec![d];
            s.extend(&p.hidden);
            s.push(out);
            s
        };
        let actor = Mlp::new(&sizes(a), p.activation, Activation::Identity);
        let critic = Mlp::new(&sizes(1), p.activation, Activation::Identity);
        let gain = std::f32::consts::SQRT_2;
        let actor_params = actor.init(
            LayerInit::Orthogonal(gain),
            LayerInit::Orthogonal(0.01),
            rng,
        );
        let critic_params =
            critic.init(LayerInit::Orthogonal(gain), LayerInit::Orthogonal(1.0), rng);
        let (c_sample, c_loss, c_temp) = match cfg.integration {
            PheromoneIntegration::None => (0.0, 0.0, 0.0),
            PheromoneIntegration::LogitNoise => {
                let c = cfg.pheromone_scale;
                (c, if cfg.pheromone_in_loss { c } else { 0.0 }, 0.0)
            }
            PheromoneIntegration::Exploration => (0.0, 0.0, cfg.pheromone_scale),
        };
        let rows = cfg.num_envs * spec.num_slots;
        let mb = p.minibatch_size;
        Ppo {
            integration: cfg.integration,
            c_sample,
            c_loss,
            c_temp,
            neutral: spec.neutral_action,
            obs_dim: d,
            n_actions: a,
            num_slots: spec.num_slots,
            actor_opt: Adam::new(actor.num_params(), p.lr, p.adam_eps),
            critic_opt: Adam::new(critic.num_params(), p.lr, p.adam_eps),
            kl_coef: p.kl_coef,
            buf: RolloutBuffer::new(d, a, p.train_batch_size + rows),
            act_actor: MlpScratch::new(&actor, rows),
            act_critic: MlpScratch::new(&critic, rows),
            act_rows: Vec::with_capacity(rows),
            boot_rows: Vec::with_capacity(rows),
            link: vec![NO_NEXT; rows],
            actions: vec![spec.neutral_action; rows],
            mask_tmp: vec![false; a],
            u_tmp: vec![0.0; a],
            logp_tmp: vec![0.0; a],
            mb_actor: MlpScratch::new(&actor, mb),
            mb_critic: MlpScratch::new(&critic, mb),
            d_logits: vec![0.0; mb * a],
            d_values: vec![0.0; mb],
            actor_grads: vec![0.0; actor.num_params()],
            critic_grads: vec![0.0; critic.num_params()],
            perm: Vec::with_capacity(p.train_batch_size + rows),
            par: Par::new(cfg.threads),
            actor,
            critic,
            actor_params,
            critic_params,
            cfg: p,
        }
    }

    /// The current policy, acting greedily.
    pub fn policy(&self) -> Policy {
        // The policy applies the scale only under method 1 (logit noise).
        Policy::new(
            ActionRule::MaskedLogits,
            self.actor.clone(),
            self.actor_params.clone(),
            self.neutral,
            self.integration,
            self.c_sample,
        )
    }

    /// One PPO iteration: collect a train batch, compute advantages, update.
    fn iterate<E: MultiAgentEnv>(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
    ) -> Metrics {
        let t0 = std::time::Instant::now();
        self.collect(venv, rng, episodes);
        self.buf.finish(
            self.cfg.gamma,
            self.cfg.gae_lambda,
            self.cfg.normalize_advantages,
        );
        let t1 = std::time::Instant::now();
        let s = self.update(rng);
        // Adaptive KL penalty (RLlib).
        if s.kl > 2.0 * self.cfg.kl_target as f64 {
            self.kl_coef *= 1.5;
        } else if s.kl < 0.5 * self.cfg.kl_target as f64 {
            self.kl_coef *= 0.5;
        }
        let value_mean =
            self.buf.values.iter().map(|&v| v as f64).sum::<f64>() / self.buf.len().max(1) as f64;
        vec![
            ("agent_steps", self.buf.len() as f64),
            ("loss", s.loss),
            ("policy_loss", s.policy_loss),
            ("value_loss", s.value_loss),
            ("entropy", s.entropy),
            ("kl", s.kl),
            ("kl_coef", self.kl_coef as f64),
            ("clip_frac", s.clip_frac),
            ("vf_clip_frac", s.vf_clip_frac),
            ("value_mean", value_mean),
            ("collect_s", (t1 - t0).as_secs_f64()),
            ("sgd_s", t1.elapsed().as_secs_f64()),
        ]
    }

    /// Fills the rollout buffer with at least `train_batch_size` agent-steps.
    fn collect<E: MultiAgentEnv>(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
    ) {
        let (d, a, n) = (self.obs_dim, self.n_actions, self.num_slots);
        self.buf.clear();
        self.link.fill(NO_NEXT);
        loop {
            // 1. Every active agent of every copy decides, in one batched forward pass.
            self.act_rows.clear();
            for (i, out) in venv.outs().iter().enumerate() {
                if out.episode_done {
                    continue; // this copy resets on the next step; its actions are ignored
                }
                self.act_rows
                    .extend((0..n).filter(|&s| out.active[s]).map(|s| (i, s, 0)));
            }
            let rows = self.act_rows.len();
            let input_a = self.act_actor.input_mut(rows);
            for (j, &(i, s, _)) in self.act_rows.iter().enumerate() {
                input_a[j * d..(j + 1) * d]
                    .copy_from_slice(&venv.outs()[i].obs[s * d..(s + 1) * d]);
            }
            self.act_critic
                .input_mut(rows)
                .copy_from_slice(self.act_actor.input(rows));
            self.actor
                .forward(&self.actor_params, rows, &mut self.act_actor);
            self.critic
                .forward(&self.critic_params, rows, &mut self.act_critic);
            self.actions.fill(self.neutral);
            for j in 0..rows {
                let (i, s, _) = self.act_rows[j];
                let out = &venv.outs()[i];
                let z = &self.act_actor.output(rows)[j * a..(j + 1) * a];
                let pher = &out.action_pheromone[s * a..(s + 1) * a];
                effective_mask(
                    &out.action_mask[s * a..(s + 1) * a],
                    self.neutral,
                    &mut self.mask_tmp,
                );
                let temp = if self.c_temp != 0.0 {
                    pheromone_temperature(pher, self.c_temp)
                } else {
                    1.0
                };
                // Sample from softmax((z + c_sample·p) / τ) over legal actions.
                for k in 0..a {
                    self.u_tmp[k] = (z[k] + self.c_sample * pher[k]) / temp;
                }
                masked_log_softmax(&self.u_tmp, &self.mask_tmp, &mut self.logp_tmp);
                let action = sample_categorical(&self.logp_tmp, rng);
                // The log-probabilities the loss will compare against (c_loss may be 0).
                if self.c_loss != self.c_sample {
                    for k in 0..a {
                        self.u_tmp[k] = (z[k] + self.c_loss * pher[k]) / temp;
                    }
                    masked_log_softmax(&self.u_tmp, &self.mask_tmp, &mut self.logp_tmp);
                }
                let value = self.act_critic.output(rows)[j];
                let row = self.buf.push(
                    &out.obs[s * d..(s + 1) * d],
                    &self.mask_tmp,
                    pher,
                    temp,
                    action as u32,
                    self.logp_tmp[action],
                    &self.logp_tmp,
                    value,
                );
                let slot = i * n + s;
                if self.link[slot] != NO_NEXT {
                    self.buf.next[self.link[slot] as usize] = row as u32;
                }
                self.link[slot] = NO_NEXT;
                self.act_rows[j].2 = row;
                self.actions[slot] = action as u32;
            }

            // 2. Step every copy.
            episodes.step(venv, &self.actions);

            // 3. Rewards and trajectory ends of the decisions just executed.
            self.boot_rows.clear();
            for &(i, s, row) in &self.act_rows {
                let out = &venv.outs()[i];
                self.buf.rewards[row] = out.reward[s];
                if out.terminated[s] {
                    self.buf.terminal[row] = true;
                } else if out.truncated[s] {
                    self.boot_rows.push((i, s, row)); // bootstrap from the final observation
                } else if out.active[s] {
                    self.link[i * n + s] = row as u32; // continues at the next decision
                } else {
                    // Vanished without a flag (an env bug): safest not to bootstrap.
                    self.buf.terminal[row] = true;
                }
            }
            let full = self.buf.len() >= self.cfg.train_batch_size;
            if full {
                // Cut every continuing trajectory here: bootstrap from its current obs.
                for (slot, l) in self.link.iter_mut().enumerate() {
                    if *l != NO_NEXT {
                        self.boot_rows.push((slot / n, slot % n, *l as usize));
                        *l = NO_NEXT;
                    }
                }
            }
            self.bootstrap(venv);
            if full {
                return;
            }
        }
    }

    /// `bootstrap[row] = V(obs row of (env, slot))` for every entry of `boot_rows`.
    fn bootstrap<E: MultiAgentEnv>(&mut self, venv: &VecEnv<E>) {
        let d = self.obs_dim;
        let rows = self.boot_rows.len();
        if rows == 0 {
            return;
        }
        let input = self.act_critic.input_mut(rows);
        for (j, &(i, s, _)) in self.boot_rows.iter().enumerate() {
            input[j * d..(j + 1) * d].copy_from_slice(&venv.outs()[i].obs[s * d..(s + 1) * d]);
        }
        let v = self
            .critic
            .forward(&self.critic_params, rows, &mut self.act_critic);
        for (j, &(_, _, row)) in self.boot_rows.iter().enumerate() {
            self.buf.bootstrap[row] = v[j];
        }
    }

    /// `sgd_iters` epochs of shuffled minibatches; returns the mean minibatch stats.
    fn update(&mut self, rng: &mut ChaCha8Rng) -> MinibatchStats {
        let par = self.par.clone();
        par.install(|| self.update_epochs(rng))
    }

    fn update_epochs(&mut self, rng: &mut ChaCha8Rng) -> MinibatchStats {
        let n = self.buf.len();
        let mb = self.cfg.minibatch_size;
        let n_mb = n / mb; // the remainder rows sit out this epoch (a different set each epoch)
        self.perm.clear();
        self.perm.extend(0..n);
        let mut sum = MinibatchStats::default();
        for _epoch in 0..self.cfg.sgd_iters {
            for k in (1..n).rev() {
                self.perm.swap(k, rng.random_range(0..=k));
            }
            for b in 0..n_mb {
                let s = self.minibatch(b * mb, true);
                let scale = clip_scale(
                    &[&self.actor_grads, &self.critic_grads],
                    self.cfg.max_grad_norm,
                );
                self.actor_opt
                    .step(&mut self.actor_params, &self.actor_grads, scale);
                self.critic_opt
                    .step(&mut self.critic_params, &self.critic_grads, scale);
                sum.loss += s.loss;
                sum.policy_loss += s.policy_loss;
                sum.value_loss += s.value_loss;
                sum.entropy += s.entropy;
                sum.kl += s.kl;
                sum.clip_frac += s.clip_frac;
                sum.vf_clip_frac += s.vf_clip_frac;
            }
        }
        let k = (self.cfg.sgd_iters * n_mb).max(1) as f64;
        MinibatchStats {
            loss: sum.loss / k,
            policy_loss: sum.policy_loss / k,
            value_loss: sum.value_loss / k,
            entropy: sum.entropy / k,
            kl: sum.kl / k,
            clip_frac: sum.clip_frac / k,
            vf_clip_frac: sum.vf_clip_frac / k,
        }
    }

    /// Threads the SGD runs on (1 or 2).
    #[cfg_attr(not(feature = "bench"), allow(dead_code))]
    pub(crate) fn sgd_threads(&self) -> usize {
        self.par.threads()
    }

    /// Minibatch size (benches).
    #[cfg(feature = "bench")]
    pub(crate) fn minibatch_size(&self) -> usize {
        self.cfg.minibatch_size
    }

    /// Minibatches in buffer order (benches).
    #[cfg(feature = "bench")]
    pub(crate) fn set_identity_perm(&mut self) {
        self.perm.clear();
        self.perm.extend(0..self.buf.len());
    }

    /// One SGD step on the minibatch at `start` of the current permutation; its loss (benches).
    #[cfg(feature = "bench")]
    pub(crate) fn sgd_step(&mut self, start: usize) -> f64 {
        let s = self.minibatch(start, true);
        let scale = clip_scale(
            &[&self.actor_grads, &self.critic_grads],
            self.cfg.max_grad_norm,
        );
        self.actor_opt
            .step(&mut self.actor_params, &self.actor_grads, scale);
        self.critic_opt
            .step(&mut self.critic_params, &self.critic_grads, scale);
        s.loss
    }

    /// Policy and value forward of the first `rows` buffer rows (benches).
    #[cfg(feature = "bench")]
    pub(crate) fn forward_rows(&mut self, rows: usize) -> f32 {
        let d = self.obs_dim;
        self.act_actor
            .input_mut(rows)
            .copy_from_slice(&self.buf.obs[..rows * d]);
        self.act_critic
            .input_mut(rows)
            .copy_from_slice(&self.buf.obs[..rows * d]);
        let z = self
            .actor
            .forward(&self.actor_params, rows, &mut self.act_actor)[0];
        z + self
            .critic
            .forward(&self.critic_params, rows, &mut self.act_critic)[0]
    }

    /// Loss of the minibatch `perm[start .. start + minibatch_size]` and, when `grads`,
    /// its gradients in `actor_grads` / `critic_grads`: the policy half and the value
    /// half are independent and run on the two SGD threads (see `par.rs`).
    pub(crate) fn minibatch(&mut self, start: usize, grads: bool) -> MinibatchStats {
        let mb = self.cfg.minibatch_size;
        let rows = Rows {
            buf: &self.buf,
            idx: &self.perm[start..start + mb],
            d: self.obs_dim,
            a: self.n_actions,
        };
        let coefs = PolicyCoefs {
            eps: self.cfg.clip,
            ent_coef: self.cfg.ent_coef,
            kl_coef: self.kl_coef,
            c_loss: self.c_loss,
        };
        let (vf_coef, vf_clip) = (self.cfg.vf_coef, self.cfg.vf_loss_clip);
        let (actor, actor_params, mb_actor) = (&self.actor, &self.actor_params, &mut self.mb_actor);
        let (u_tmp, logp_tmp, d_logits) = (&mut self.u_tmp, &mut self.logp_tmp, &mut self.d_logits);
        let actor_grads = grads.then_some(&mut self.actor_grads[..]);
        let (critic, critic_params, mb_critic) =
            (&self.critic, &self.critic_params, &mut self.mb_critic);
        let d_values = &mut self.d_values;
        let critic_grads = grads.then_some(&mut self.critic_grads[..]);
        let (mut st, (value_loss, vf_clip_frac)) = self.par.join(
            || {
                policy_half(
                    actor,
                    actor_params,
                    mb_actor,
                    &rows,
                    &coefs,
                    u_tmp,
                    logp_tmp,
                    d_logits,
                    actor_grads,
                )
            },
            || {
                value_half(
                    critic,
                    critic_params,
                    mb_critic,
                    &rows,
                    (vf_coef, vf_clip),
                    d_values,
                    critic_grads,
                )
            },
        );
        let m = mb as f64;
        st.value_loss = value_loss / m;
        st.vf_clip_frac = vf_clip_frac / m;
        st.loss = st.policy_loss - self.cfg.ent_coef as f64 * st.entropy
            + self.kl_coef as f64 * st.kl
            + vf_coef as f64 * st.value_loss;
        st
    }
}

/// The minibatch rows of the rollout buffer.
struct Rows<'a> {
    buf: &'a RolloutBuffer,
    idx: &'a [usize],
    d: usize,
    a: usize,
}

impl Rows<'_> {
    /// Writes the rows' observations into `scratch`'s input.
    fn gather(&self, scratch: &mut MlpScratch) {
        let d = self.d;
        let input = scratch.input_mut(self.idx.len());
        for (j, &t) in self.idx.iter().enumerate() {
            input[j * d..(j + 1) * d].copy_from_slice(&self.buf.obs[t * d..(t + 1) * d]);
        }
    }
}

/// Coefficients of the policy half of the loss.
struct PolicyCoefs {
    eps: f32,
    ent_coef: f32,
    kl_coef: f32,
    c_loss: f32,
}

/// Policy half of a minibatch: forward, clipped surrogate, entropy and KL terms (means
/// in the returned stats; value fields left 0) and, with `grads`, backward into it.
#[allow(clippy::too_many_arguments)]
fn policy_half(
    actor: &Mlp,
    params: &[f32],
    scratch: &mut MlpScratch,
    rows: &Rows<'_>,
    k: &PolicyCoefs,
    u_tmp: &mut [f32],
    logp_tmp: &mut [f32],
    d_logits: &mut [f32],
    grads: Option<&mut [f32]>,
) -> MinibatchStats {
    let (a, mb, buf) = (rows.a, rows.idx.len(), rows.buf);
    rows.gather(scratch);
    actor.forward(params, mb, scratch);
    let logits = scratch.output(mb);
    let (eps, ent_coef, kl_coef) = (k.eps, k.ent_coef, k.kl_coef);
    let inv_m = 1.0 / mb as f32;
    let mut st = MinibatchStats::default();
    for (j, &t) in rows.idx.iter().enumerate() {
        let mask = &buf.mask[t * a..(t + 1) * a];
        let pher = &buf.pheromone[t * a..(t + 1) * a];
        let old = &buf.logp_all[t * a..(t + 1) * a];
        let temp = buf.temperature[t];
        for kk in 0..a {
            u_tmp[kk] = (logits[j * a + kk] + k.c_loss * pher[kk]) / temp;
        }
        masked_log_softmax(u_tmp, mask, logp_tmp);
        let act = buf.actions[t] as usize;
        let adv = buf.advantages[t];
        // Clipped surrogate: −min(r·A, clip(r)·A); its gradient w.r.t. log π(a).
        let ratio = (logp_tmp[act] - buf.logp[t]).exp();
        let surr1 = ratio * adv;
        let surr2 = ratio.clamp(1.0 - eps, 1.0 + eps) * adv;
        let g_logp = if surr1 <= surr2 { -adv * ratio } else { 0.0 };
        st.policy_loss += -(surr1.min(surr2)) as f64;
        st.clip_frac += ((ratio - 1.0).abs() > eps) as u8 as f64;
        // Entropy H = −Σ π log π and KL(old ‖ new) = Σ π_old (log π_old − log π).
        let mut h = 0.0f32;
        let mut kl = 0.0f32;
        for kk in 0..a {
            if mask[kk] {
                let p = logp_tmp[kk].exp();
                h -= p * logp_tmp[kk];
                kl += old[kk].exp() * (old[kk] - logp_tmp[kk]);
            }
        }
        st.entropy += h as f64;
        st.kl += kl as f64;
        // ∂L/∂u_k = g·(δ_ka − π_k) + c_H·π_k(log π_k + H) + β·(π_k − π_old,k); ∂u/∂z = 1/τ.
        for kk in 0..a {
            d_logits[j * a + kk] = if mask[kk] {
                let p = logp_tmp[kk].exp();
                let dlogp = if kk == act { 1.0 - p } else { -p };
                let du = g_logp * dlogp
                    + ent_coef * p * (logp_tmp[kk] + h)
                    + kl_coef * (p - old[kk].exp());
                du * inv_m / temp
            } else {
                0.0
            };
        }
    }
    let m = mb as f64;
    st.policy_loss /= m;
    st.entropy /= m;
    st.kl /= m;
    st.clip_frac /= m;
    if let Some(g) = grads {
        g.fill(0.0);
        actor.backward(params, mb, scratch, &d_logits[..mb * a], Some(g), None);
    }
    st
}

/// Value half of a minibatch: forward, `c_V · min((V − R)², vf_loss_clip)` and, with
/// `grads`, backward into it. Returns the sums (not means) of the value loss and of the
/// clamped rows.
fn value_half(
    critic: &Mlp,
    params: &[f32],
    scratch: &mut MlpScratch,
    rows: &Rows<'_>,
    (vf_coef, vf_clip): (f32, Option<f32>),
    d_values: &mut [f32],
    grads: Option<&mut [f32]>,
) -> (f64, f64) {
    let (mb, buf) = (rows.idx.len(), rows.buf);
    rows.gather(scratch);
    let values = critic.forward(params, mb, scratch);
    let inv_m = 1.0 / mb as f32;
    let (mut loss, mut clipped) = (0.0f64, 0.0f64);
    for (j, &t) in rows.idx.iter().enumerate() {
        let e = values[j] - buf.returns[t];
        let (vl, dv) = match vf_clip {
            Some(c) if e * e > c => {
                clipped += 1.0;
                (c, 0.0)
            }
            _ => (e * e, 2.0 * e),
        };
        loss += vl as f64;
        d_values[j] = vf_coef * dv * inv_m;
    }
    if let Some(g) = grads {
        g.fill(0.0);
        critic.backward(params, mb, scratch, &d_values[..mb], Some(g), None);
    }
    (loss, clipped)
}

impl LearnerSection for PpoConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        PpoConfig::validate(self)
    }
    fn new_learner<E: MultiAgentEnv>(
        &self,
        spec: &EnvSpec,
        ctx: &LearnerContext,
        rng: &mut ChaCha8Rng,
    ) -> Box<dyn Learner<E>> {
        Box::new(Ppo::new(spec, self, ctx, rng))
    }
    fn actor_hidden(&self) -> (Vec<usize>, Activation) {
        (self.hidden.clone(), self.activation)
    }
    fn actor_form() -> (Activation, ActionRule) {
        (Activation::Identity, ActionRule::MaskedLogits)
    }
    /// 1: the unit (an SGD pass over each train batch).
    fn cost_per_agent_step(&self) -> u64 {
        1
    }
    /// An iteration is one whole train batch, as RLlib and SB3 do (issue 13).
    fn stop_rule(&self) -> String {
        format!(
            "PPO stops at the end of the iteration (at least ppo.train_batch_size = {} \
             agent-steps) that reaches it",
            self.train_batch_size
        )
    }
}

impl<E: MultiAgentEnv> Learner<E> for Ppo {
    fn iteration(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
        _limit: u64,
    ) -> Metrics {
        // A PPO iteration is a whole train batch, whatever the limit.
        self.iterate(venv, rng, episodes)
    }

    fn policy(&self) -> Policy {
        Ppo::policy(self)
    }

    /// Both networks, both optimisers and the adaptive KL coefficient.
    fn save<'a>(&'a self, t: &mut Tensors<'a>, s: &mut Scalars) {
        t.put_mlp("actor", &self.actor, &self.actor_params);
        t.put_mlp("critic", &self.critic, &self.critic_params);
        save_adam(t, s, "actor", &self.actor_opt);
        save_adam(t, s, "critic", &self.critic_opt);
        s.put_f32("kl_coef", self.kl_coef);
    }

    fn load(&mut self, t: &mut Tensors<'_>, s: &Scalars, path: &Path) -> Result<(), LearnError> {
        self.actor_params = t.take_mlp(path, "actor", &self.actor)?;
        self.critic_params = t.take_mlp(path, "critic", &self.critic)?;
        load_adam(t, s, path, "actor", &mut self.actor_opt)?;
        load_adam(t, s, path, "critic", &mut self.critic_opt)?;
        self.kl_coef = s.get_f32(path, "kl_coef")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::toy::Corridor;
    use rand::SeedableRng;

    /// A tiny PPO with a filled, finished buffer whose old log-probs differ from the
    /// current policy's, so that some ratios are clipped.
    fn tiny(integration: PheromoneIntegration) -> Ppo {
        let env = Corridor::new(3, 4, 1, 20);
        let mut cfg = crate::LearnConfig::new(crate::Algorithm::Ppo);
        cfg.num_envs = 2;
        cfg.ppo.hidden = vec![5, 4];
        cfg.ppo.train_batch_size = 24;
        cfg.ppo.minibatch_size = 16;
        cfg.ppo.ent_coef = 0.05;
        cfg.ppo.kl_coef = 0.3;
        cfg.ppo.vf_loss_clip = Some(0.5);
        cfg.ppo.clip = 0.15;
        cfg.pheromone_integration = integration;
        cfg.pheromone_scale = 0.7;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut ppo = Ppo::new(env.spec(), &cfg.ppo, &cfg.context(), &mut rng);
        // Make the policy non-trivial, then collect with it.
        for p in ppo.actor_params.iter_mut() {
            *p += rng.random_range(-0.5..0.5);
        }
        let mut venv = VecEnv::new(vec![env.clone(), env], 3, 1).unwrap();
        venv.reset();
        let mut tracker = EpisodeTracker::new(2);
        ppo.collect(&mut venv, &mut rng, &mut tracker);
        ppo.buf.finish(0.9, 0.8, true);
        for p in ppo.actor_params.iter_mut() {
            *p += rng.random_range(-0.3..0.3);
        }
        ppo.perm = (0..ppo.buf.len()).rev().collect();
        ppo
    }

    #[test]
    fn loss_gradients_match_finite_differences() {
        for integration in [
            PheromoneIntegration::None,
            PheromoneIntegration::LogitNoise,
            PheromoneIntegration::Exploration,
        ] {
            let mut ppo = tiny(integration);
            let s = ppo.minibatch(0, true);
            assert!(
                s.clip_frac > 0.0 && s.clip_frac < 1.0,
                "some but not all rows clipped: {s:?}"
            );
            let (ga, gc) = (ppo.actor_grads.clone(), ppo.critic_grads.clone());
            let eps = 1e-3f32;
            let mut worst = 0.0f32;
            for which in 0..2 {
                let n = if which == 0 { ga.len() } else { gc.len() };
                for k in 0..n {
                    let p = if which == 0 {
                        &mut ppo.actor_params
                    } else {
                        &mut ppo.critic_params
                    };
                    let orig = p[k];
                    p[k] = orig + eps;
                    let lp = ppo.minibatch(0, false).loss;
                    let p = if which == 0 {
                        &mut ppo.actor_params
                    } else {
                        &mut ppo.critic_params
                    };
                    p[k] = orig - eps;
                    let lm = ppo.minibatch(0, false).loss;
                    let p = if which == 0 {
                        &mut ppo.actor_params
                    } else {
                        &mut ppo.critic_params
                    };
                    p[k] = orig;
                    let fd = ((lp - lm) / (2.0 * eps as f64)) as f32;
                    let g = if which == 0 { ga[k] } else { gc[k] };
                    let err = (fd - g).abs() / (1e-2 + fd.abs().max(g.abs()));
                    worst = worst.max(err);
                    assert!(
                        err < 0.05,
                        "{integration:?} net {which} param {k}: fd {fd} vs analytic {g}"
                    );
                }
            }
            assert!(worst < 0.05);
        }
    }

    #[test]
    fn masked_actions_get_no_gradient_and_are_never_taken() {
        let ppo = tiny(PheromoneIntegration::None);
        let a = 3;
        for t in 0..ppo.buf.len() {
            assert!(
                ppo.buf.mask[t * a + ppo.buf.actions[t] as usize],
                "row {t} took a masked action"
            );
            for k in 0..a {
                if !ppo.buf.mask[t * a + k] {
                    assert_eq!(ppo.buf.logp_all[t * a + k], f32::NEG_INFINITY);
                }
            }
        }
        let mut ppo = ppo;
        ppo.minibatch(0, true);
        for j in 0..ppo.cfg.minibatch_size {
            let t = ppo.perm[j];
            for k in 0..a {
                if !ppo.buf.mask[t * a + k] {
                    assert_eq!(ppo.d_logits[j * a + k], 0.0);
                }
            }
        }
    }

    #[test]
    fn trajectories_link_per_agent_and_end_correctly() {
        let ppo = tiny(PheromoneIntegration::None);
        let b = &ppo.buf;
        let mut has_pred = vec![false; b.len()];
        for t in 0..b.len() {
            if b.next[t] != NO_NEXT {
                let k = b.next[t] as usize;
                assert!(k > t && !has_pred[k], "one successor, later in the buffer");
                has_pred[k] = true;
                assert!(!b.terminal[t]);
                // Same agent: the corridor cell moves by at most one between its steps.
                let cell = |r: usize| {
                    b.obs[r * 4..(r + 1) * 4]
                        .iter()
                        .position(|&x| x == 1.0)
                        .unwrap()
                };
                assert!((cell(k) as i64 - cell(t) as i64).abs() <= 1);
            }
        }
        assert!(b.terminal.iter().any(|&x| x), "some agents arrived");
    }
}

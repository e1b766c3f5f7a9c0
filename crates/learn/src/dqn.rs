//! Double DQN (van Hasselt et al. 2016, on Mnih et al. 2015's DQN) with one Q-network
//! shared by all agents: a learner for discrete decisions that respects action masks
//! (issue 30, item 2). Not in the thesis, which trains TD3 at its junctions (§5.4,
//! Table 5.1); here as the standard discrete off-policy learner to compare TD3 with.
//!
//! Readable top to bottom:
//! 1. **Act**: before `learning_starts` agent-steps, a uniform **legal** action; after,
//!    with probability ε (linear schedule `dqn.epsilon_*` after `learning_starts`, as
//!    TD3's) a uniform legal action, else the legal action of largest `Q(s, ·)`. Masks
//!    are respected everywhere: an illegal action is never chosen (a slot whose mask is
//!    all false gets the neutral action, [`effective_mask`]). Under Table 4.1 method 1
//!    the greedy choice is the legal argmax of `Q + c·action_pheromone` (as the greedy
//!    [`Policy`] does); under method 2 ε is scaled by `exp(−c·p̄)` (capped at 1), as TD3's.
//! 2. **Store** `(s, a, r, s', mask(s'), terminated)` per agent in the replay ring (the
//!    row's action part is `[a, mask(s')…]`: the executed index, then the next state's
//!    legal actions as 1/0); `s'` is the final observation on truncation (bootstrapped),
//!    unused on termination.
//! 3. **Train** one gradient step per `train_every` agent-steps once learning started:
//!    the double-DQN target `y = r + γ(1 − d)·Q'(s', argmax_{a' legal in s'} Q(s', a'))`
//!    — the online network picks among the **legal** actions of `s'` only (an illegal
//!    action's value is never learned from data, so an unmasked argmax would bootstrap
//!    from an arbitrary number), the target network `Q'` evaluates it; Huber loss
//!    (δ = 1, SB3's `smooth_l1_loss`) on `Q(s, a)`; a hard copy `Q' ← Q` every
//!    `target_update_every` gradient steps (Mnih et al.).
//!
//! Defaults where the thesis has no DQN: the replay, warm-up, learning rate, batch,
//! γ, replay ratio and network of TD3's Table 6.10 (so that a DQN-vs-TD3 comparison
//! changes the algorithm only); ε from 1 to 0.05 over 1e5 agent-steps, the gradient-norm
//! clip 10 and the Huber loss as SB3's DQN. Evaluation is greedy; `eval_stochastic: true`
//! would sample a softmax of the Q-values (the policy's `MaskedLogits` rule), not ε-greedy.

use crate::buffer::ReplayBuffer;
use crate::common::{LearnerContext, PheromoneIntegration, hidden, int, positive, real};
use crate::error::{ConfigError, LearnError};
use crate::learner::{Learner, LearnerSection};
use crate::nn::{Activation, Adam, LayerInit, Mlp, MlpScratch, clip_scale};
use crate::par::Par;
use crate::policy::{
    ActionRule, Policy, effective_mask, masked_argmax_with, pheromone_temperature,
};
use crate::rollout::{EpisodeTracker, Metrics};
use crate::tensors::{Scalars, Tensors, load_adam, save_adam};
use pherl_env_api::{EnvSpec, MultiAgentEnv, VecEnv};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// DQN hyperparameters (see the module doc for where each default comes from).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Replay capacity in transitions (as TD3, Table 6.10: 1e6).
    pub buffer_size: usize,
    /// Agent-steps of uniform legal actions before learning (as TD3: 18000).
    pub learning_starts: u64,
    /// Adam learning rate (as TD3: 1e-3).
    pub lr: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Minibatch size (as TD3: 512).
    pub batch_size: usize,
    /// Discount γ (0.99).
    pub gamma: f32,
    /// ε of the ε-greedy exploration at `learning_starts`.
    pub epsilon_start: f32,
    /// Final ε of the linear schedule.
    pub epsilon_end: f32,
    /// Agent-steps after `learning_starts` over which ε falls to `epsilon_end` (0: at once).
    pub epsilon_decay_steps: u64,
    /// Gradient steps between hard copies of the online network into the target.
    pub target_update_every: u64,
    /// Agent-steps collected per gradient step (replay ratio; as TD3's default 16).
    pub train_every: u64,
    /// Agent-steps per logged iteration.
    pub steps_per_iteration: u64,
    /// Clip the gradient's global norm; `null` disables (SB3: 10).
    pub max_grad_norm: Option<f32>,
    /// Hidden layer widths of the Q-network.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            buffer_size: 1_000_000,
            learning_starts: 18_000,
            lr: 1e-3,
            adam_eps: 1e-8,
            batch_size: 512,
            gamma: 0.99,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_steps: 100_000,
            target_update_every: 500,
            train_every: 16,
            steps_per_iteration: 1000,
            max_grad_norm: Some(10.0),
            hidden: vec![64, 64],
            activation: Activation::Relu,
        }
    }
}

impl DqnConfig {
    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        int("dqn.batch_size", self.batch_size as u64, 1, 1 << 20)?;
        if self.buffer_size < self.batch_size || self.buffer_size > 1 << 30 {
            return Err(ConfigError::OutOfRange {
                field: "dqn.buffer_size".into(),
                value: self.buffer_size.to_string(),
                allowed: format!("dqn.batch_size ({})..=2^30", self.batch_size),
            });
        }
        positive("dqn.lr", self.lr, 1.0)?;
        positive("dqn.adam_eps", self.adam_eps, 1.0)?;
        real("dqn.gamma", self.gamma, 0.0, 1.0, true)?;
        real("dqn.epsilon_start", self.epsilon_start, 0.0, 1.0, true)?;
        real("dqn.epsilon_end", self.epsilon_end, 0.0, 1.0, true)?;
        int(
            "dqn.epsilon_decay_steps",
            self.epsilon_decay_steps,
            0,
            u64::MAX / 4,
        )?;
        int(
            "dqn.target_update_every",
            self.target_update_every,
            1,
            1 << 30,
        )?;
        int("dqn.train_every", self.train_every, 1, 1 << 20)?;
        int(
            "dqn.steps_per_iteration",
            self.steps_per_iteration,
            1,
            1 << 30,
        )?;
        if let Some(c) = self.max_grad_norm {
            positive("dqn.max_grad_norm", c, 1e12)?;
        }
        hidden("dqn.hidden", &self.hidden)
    }
}

/// The DQN learner: online and target Q-networks, optimiser, replay and scratch.
pub struct Dqn {
    cfg: DqnConfig,
    integration: PheromoneIntegration,
    c: f32,
    neutral: u32,
    obs_dim: usize,
    n_actions: usize,
    num_slots: usize,
    net: Mlp,
    pub(crate) params: Vec<f32>,
    pub(crate) target: Vec<f32>,
    opt: Adam,
    pub(crate) replay: ReplayBuffer,
    /// Agent-steps collected so far.
    pub(crate) steps: u64,
    /// Gradient steps taken.
    pub(crate) updates: u64,
    /// Agent-steps since learning started not yet paid for by updates.
    credit: u64,
    // Acting scratch.
    act: MlpScratch,
    rows: Vec<(usize, usize)>,
    staged_obs: Vec<f32>,
    actions: Vec<u32>,
    mask_tmp: Vec<bool>,
    zeros: Vec<f32>,
    row_tmp: Vec<f32>,
    // Minibatch scratch.
    idx: Vec<usize>,
    batch_act: Vec<u32>,
    batch_rew: Vec<f32>,
    batch_term: Vec<f32>,
    batch_next_mask: Vec<bool>,
    mb_q: MlpScratch,
    mb_next: MlpScratch,
    mb_next_target: MlpScratch,
    y: Vec<f32>,
    d_q: Vec<f32>,
    grads: Vec<f32>,
    pub(crate) par: Par,
    sum_loss: f64,
    sum_q: f64,
    n_updates: u64,
}

impl Dqn {
    /// A fresh learner for `spec` (PyTorch-default init), from `rng`.
    pub fn new(spec: &EnvSpec, p: &DqnConfig, ctx: &LearnerContext, rng: &mut ChaCha8Rng) -> Self {
        let p = p.clone();
        let (d, a) = (spec.observation.dim(), spec.action_count);
        let mut sizes = vec![d];
        sizes.extend(&p.hidden);
        sizes.push(a);
        let net = Mlp::new(&sizes, p.activation, Activation::Identity);
        let init = LayerInit::TorchDefault;
        let params = net.init(init, init, rng);
        let rows = ctx.num_envs * spec.num_slots;
        let b = p.batch_size;
        let c = match ctx.integration {
            PheromoneIntegration::None => 0.0,
            _ => ctx.pheromone_scale,
        };
        Dqn {
            integration: ctx.integration,
            c,
            neutral: spec.neutral_action,
            obs_dim: d,
            n_actions: a,
            num_slots: spec.num_slots,
            opt: Adam::new(net.num_params(), p.lr, p.adam_eps),
            replay: ReplayBuffer::new(p.buffer_size, d, 1 + a),
            steps: 0,
            updates: 0,
            credit: 0,
            act: MlpScratch::new(&net, rows),
            rows: Vec::with_capacity(rows),
            staged_obs: vec![0.0; rows * d],
            actions: vec![spec.neutral_action; rows],
            mask_tmp: vec![false; a],
            zeros: vec![0.0; d],
            row_tmp: vec![0.0; 1 + a],
            idx: vec![0; b],
            batch_act: vec![0; b],
            batch_rew: vec![0.0; b],
            batch_term: vec![0.0; b],
            batch_next_mask: vec![false; b * a],
            mb_q: MlpScratch::new(&net, b),
            mb_next: MlpScratch::new(&net, b),
            mb_next_target: MlpScratch::new(&net, b),
            y: vec![0.0; b],
            d_q: vec![0.0; b * a],
            grads: vec![0.0; net.num_params()],
            par: Par::new(ctx.threads),
            sum_loss: 0.0,
            sum_q: 0.0,
            n_updates: 0,
            target: params.clone(),
            params,
            net,
            cfg: p,
        }
    }

    /// ε of the exploration schedule at the current step count.
    pub fn epsilon(&self) -> f32 {
        let c = &self.cfg;
        let t = self.steps.saturating_sub(c.learning_starts);
        if t >= c.epsilon_decay_steps {
            return c.epsilon_end;
        }
        let left = 1.0 - t as f64 / c.epsilon_decay_steps as f64;
        (c.epsilon_end as f64 + (c.epsilon_start as f64 - c.epsilon_end as f64) * left) as f32
    }

    /// The Q-network, acting greedily: the legal action of largest Q.
    pub fn policy(&self) -> Policy {
        Policy::new(
            ActionRule::MaskedLogits,
            self.net.clone(),
            self.params.clone(),
            self.neutral,
            self.integration,
            self.c,
        )
    }

    /// Collects up to `steps_per_iteration` agent-steps (fewer if `limit` is smaller),
    /// training as it goes.
    fn iterate<E: MultiAgentEnv>(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
        limit: u64,
    ) -> Metrics {
        let t0 = std::time::Instant::now();
        let mut sgd_s = 0.0;
        let target = self.cfg.steps_per_iteration.min(limit.max(1));
        let mut collected = 0u64;
        (self.sum_loss, self.sum_q, self.n_updates) = (0.0, 0.0, 0);
        while collected < target {
            let n = self.act_and_store(venv, rng, episodes) as u64;
            collected += n;
            self.steps += n;
            if self.steps > self.cfg.learning_starts && !self.replay.is_empty() {
                self.credit += n;
                let ts = std::time::Instant::now();
                let par = self.par.clone();
                par.install(|| {
                    while self.credit >= self.cfg.train_every {
                        self.credit -= self.cfg.train_every;
                        self.update(rng);
                    }
                });
                sgd_s += ts.elapsed().as_secs_f64();
            }
        }
        let nu = self.n_updates.max(1) as f64;
        vec![
            ("agent_steps", collected as f64),
            ("epsilon", f64::from(self.epsilon())),
            ("q_loss", self.sum_loss / nu),
            ("q_mean", self.sum_q / nu),
            ("updates", self.updates as f64),
            ("replay_len", self.replay.len() as f64),
            ("collect_s", t0.elapsed().as_secs_f64() - sgd_s),
            ("sgd_s", sgd_s),
        ]
    }

    /// One step of every copy: choose legal actions, step, store the transitions.
    /// Returns the number of agent-steps.
    fn act_and_store<E: MultiAgentEnv>(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
    ) -> usize {
        let (d, a, n) = (self.obs_dim, self.n_actions, self.num_slots);
        self.rows.clear();
        for (i, out) in venv.outs().iter().enumerate() {
            if !out.episode_done {
                self.rows
                    .extend((0..n).filter(|&s| out.active[s]).map(|s| (i, s)));
            }
        }
        let rows = self.rows.len();
        let input = self.act.input_mut(rows);
        for (j, &(i, s)) in self.rows.iter().enumerate() {
            input[j * d..(j + 1) * d].copy_from_slice(&venv.outs()[i].obs[s * d..(s + 1) * d]);
        }
        let random = self.steps < self.cfg.learning_starts;
        if !random {
            self.net.forward(&self.params, rows, &mut self.act);
        }
        let epsilon = self.epsilon();
        let c = match self.integration {
            PheromoneIntegration::LogitNoise => self.c,
            _ => 0.0,
        };
        self.actions.fill(self.neutral);
        for j in 0..rows {
            let (i, s) = self.rows[j];
            let out = &venv.outs()[i];
            let pher = &out.action_pheromone[s * a..(s + 1) * a];
            effective_mask(
                &out.action_mask[s * a..(s + 1) * a],
                self.neutral,
                &mut self.mask_tmp,
            );
            let explore = random || {
                let temp = match self.integration {
                    PheromoneIntegration::Exploration => pheromone_temperature(pher, self.c),
                    _ => 1.0,
                };
                let eps = (epsilon * temp).min(1.0);
                eps > 0.0 && rng.random::<f32>() < eps
            };
            let k = if explore {
                legal_draw(&self.mask_tmp, rng)
            } else {
                let q = &self.act.output(rows)[j * a..(j + 1) * a];
                masked_argmax_with(q, pher, c, &self.mask_tmp).unwrap_or(self.neutral as usize)
            };
            self.actions[i * n + s] = k as u32;
            self.staged_obs[j * d..(j + 1) * d].copy_from_slice(&out.obs[s * d..(s + 1) * d]);
        }

        episodes.step(venv, &self.actions);

        for (j, &(i, s)) in self.rows.iter().enumerate() {
            let out = &venv.outs()[i];
            let obs = &self.staged_obs[j * d..(j + 1) * d];
            let row = &mut self.row_tmp;
            row[0] = self.actions[i * n + s] as f32;
            let r = out.reward[s];
            let bootstrap = !out.terminated[s] && (out.truncated[s] || out.active[s]);
            if bootstrap {
                effective_mask(
                    &out.action_mask[s * a..(s + 1) * a],
                    self.neutral,
                    &mut self.mask_tmp,
                );
                for k in 0..a {
                    row[1 + k] = if self.mask_tmp[k] { 1.0 } else { 0.0 };
                }
                let next = &out.obs[s * d..(s + 1) * d];
                self.replay.push(obs, row, r, next, false);
            } else {
                // Terminated (or vanished without a flag, an env bug: safest not to
                // bootstrap); the next state's mask is unused.
                row[1..].fill(0.0);
                self.replay.push(obs, row, r, &self.zeros, true);
            }
        }
        rows
    }

    /// Fills the minibatch: sampled `s` into `mb_q`, `s'` into both next scratches, and
    /// the double-DQN target `y` (see the module doc).
    fn sample_batch(&mut self, rng: &mut ChaCha8Rng) {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = 1 + a;
        self.replay.sample_indices(rng, &mut self.idx);
        let r = &self.replay;
        r.prefetch(&self.idx);
        let obs_in = self.mb_q.input_mut(b);
        let next_in = self.mb_next.input_mut(b);
        for (j, &t) in self.idx.iter().enumerate() {
            obs_in[j * d..(j + 1) * d].copy_from_slice(&r.obs[t * d..(t + 1) * d]);
            next_in[j * d..(j + 1) * d].copy_from_slice(&r.next_obs[t * d..(t + 1) * d]);
            let row = &r.actions[t * w..(t + 1) * w];
            self.batch_act[j] = row[0] as u32;
            for k in 0..a {
                self.batch_next_mask[j * a + k] = row[1 + k] > 0.5;
            }
            self.batch_rew[j] = r.rewards[t];
            self.batch_term[j] = r.terminated[t];
        }
        self.mb_next_target
            .input_mut(b)
            .copy_from_slice(self.mb_next.input(b));
        let net = &self.net;
        let (p, pt) = (&self.params, &self.target);
        let (s1, s2) = (&mut self.mb_next, &mut self.mb_next_target);
        let (q_next, q_next_t) = self
            .par
            .join(|| net.forward(p, b, s1), || net.forward(pt, b, s2));
        let g = self.cfg.gamma;
        for j in 0..b {
            self.y[j] = if self.batch_term[j] > 0.5 {
                self.batch_rew[j]
            } else {
                let row = j * a..(j + 1) * a;
                let m = &self.batch_next_mask[row.clone()];
                let best = masked_argmax_with(&q_next[row.clone()], &q_next[row], 0.0, m)
                    .unwrap_or(self.neutral as usize);
                self.batch_rew[j] + g * q_next_t[j * a + best]
            };
        }
    }

    /// Huber loss (δ = 1) of `Q(s, a)` against `y` on the sampled batch, and its
    /// gradient in `grads`.
    fn loss_and_grads(&mut self) -> f64 {
        let (a, b) = (self.n_actions, self.cfg.batch_size);
        let q = self
            .net
            .forward_par(&self.par, &self.params, b, &mut self.mb_q);
        self.d_q.fill(0.0);
        let mut loss = 0.0f64;
        for j in 0..b {
            let k = j * a + self.batch_act[j] as usize;
            let e = q[k] - self.y[j];
            self.sum_q += f64::from(q[k]) / b as f64;
            let (l, g) = if e.abs() <= 1.0 {
                (0.5 * e * e, e)
            } else {
                (e.abs() - 0.5, e.signum())
            };
            loss += f64::from(l);
            self.d_q[k] = g / b as f32;
        }
        self.grads.fill(0.0);
        self.net.backward_par(
            &self.par,
            &self.params,
            b,
            &mut self.mb_q,
            &self.d_q,
            Some(&mut self.grads),
            None,
        );
        loss / b as f64
    }

    /// One gradient step and, every `target_update_every`, the target's copy.
    pub(crate) fn update(&mut self, rng: &mut ChaCha8Rng) {
        self.sample_batch(rng);
        self.sum_loss += self.loss_and_grads();
        let s = clip_scale(&[&self.grads], self.cfg.max_grad_norm);
        self.opt.step(&mut self.params, &self.grads, s);
        self.updates += 1;
        self.n_updates += 1;
        if self.updates.is_multiple_of(self.cfg.target_update_every) {
            self.target.copy_from_slice(&self.params);
        }
    }
}

/// A uniform draw among the legal actions of `mask` (which has at least one).
fn legal_draw(mask: &[bool], rng: &mut ChaCha8Rng) -> usize {
    let legal = mask.iter().filter(|&&m| m).count();
    let pick = rng.random_range(0..legal.max(1));
    mask.iter()
        .enumerate()
        .filter(|(_, m)| **m)
        .nth(pick)
        .map_or(0, |(k, _)| k)
}

impl LearnerSection for DqnConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        DqnConfig::validate(self)
    }
    fn new_learner<E: MultiAgentEnv>(
        &self,
        spec: &EnvSpec,
        ctx: &LearnerContext,
        rng: &mut ChaCha8Rng,
    ) -> Box<dyn Learner<E>> {
        Box::new(Dqn::new(spec, self, ctx, rng))
    }
    fn actor_hidden(&self) -> (Vec<usize>, Activation) {
        (self.hidden.clone(), self.activation)
    }
    /// The Q-values are the outputs; greedy is the legal action of largest Q.
    fn actor_form() -> (Activation, ActionRule) {
        (Activation::Identity, ActionRule::MaskedLogits)
    }
    /// One network update (a forward of `s'` on two networks, a forward and backward of
    /// `s`) per `train_every` agent-steps, against TD3's two critics and half an actor:
    /// about half TD3's weight at the same `train_every` (`32 / train_every`, at least 1).
    fn cost_per_agent_step(&self) -> u64 {
        (32 / self.train_every).max(1)
    }
    fn stop_rule(&self) -> String {
        "DQN stops at the environment step that reaches it".to_string()
    }
}

impl<E: MultiAgentEnv> Learner<E> for Dqn {
    fn iteration(
        &mut self,
        venv: &mut VecEnv<E>,
        rng: &mut ChaCha8Rng,
        episodes: &mut EpisodeTracker,
        limit: u64,
    ) -> Metrics {
        self.iterate(venv, rng, episodes, limit)
    }

    fn policy(&self) -> Policy {
        Dqn::policy(self)
    }

    /// Online and target networks, the optimiser, the replay ring and the counters. The
    /// online Q-network is named `actor` (the greedy policy, which policy files and
    /// `load_policy_file` read by that name).
    fn save<'a>(&'a self, t: &mut Tensors<'a>, s: &mut Scalars) {
        t.put_mlp("actor", &self.net, &self.params);
        t.put_mlp("actor_target", &self.net, &self.target);
        save_adam(t, s, "actor", &self.opt);
        let r = &self.replay;
        let n = r.len();
        t.put("replay.obs", vec![n, r.obs_dim], &r.obs[..]);
        t.put("replay.actions", vec![n, r.act_dim], &r.actions[..]);
        t.put("replay.rewards", vec![n], &r.rewards[..]);
        t.put("replay.next_obs", vec![n, r.obs_dim], &r.next_obs[..]);
        t.put("replay.terminated", vec![n], &r.terminated[..]);
        s.put("replay.pos", r.pos as u64);
        s.put("replay.len", n as u64);
        s.put("steps", self.steps);
        s.put("updates", self.updates);
        s.put("credit", self.credit);
    }

    fn load(&mut self, t: &mut Tensors<'_>, s: &Scalars, path: &Path) -> Result<(), LearnError> {
        self.params = t.take_mlp(path, "actor", &self.net)?;
        self.target = t.take_mlp(path, "actor_target", &self.net)?;
        load_adam(t, s, path, "actor", &mut self.opt)?;
        let (n, pos) = (
            s.get_usize(path, "replay.len")?,
            s.get_usize(path, "replay.pos")?,
        );
        let cap = self.replay.capacity;
        if n > cap || (n < cap && pos != 0) || pos >= cap.max(1) {
            return Err(LearnError::corrupt(
                path,
                "replay buffer size or position out of range",
            ));
        }
        let (d, w) = (self.replay.obs_dim, self.replay.act_dim);
        self.replay.obs = t.take(path, "replay.obs", n * d)?;
        self.replay.actions = t.take(path, "replay.actions", n * w)?;
        self.replay.rewards = t.take(path, "replay.rewards", n)?;
        self.replay.next_obs = t.take(path, "replay.next_obs", n * d)?;
        self.replay.terminated = t.take(path, "replay.terminated", n)?;
        // Every stored action must be a legal index of this spec.
        let a = self.n_actions;
        if self
            .replay
            .actions
            .chunks(w)
            .any(|row| !(row[0] >= 0.0 && (row[0] as usize) < a && row[0].fract() == 0.0))
        {
            return Err(LearnError::corrupt(path, "replay action out of range"));
        }
        self.replay.pos = pos;
        self.replay.reserve_ring();
        self.steps = s.get(path, "steps")?;
        self.updates = s.get(path, "updates")?;
        self.credit = s.get(path, "credit")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::toy::Corridor;
    use rand::SeedableRng;

    fn tiny(learning_starts: u64) -> (Dqn, VecEnv<Corridor>, ChaCha8Rng, EpisodeTracker) {
        let env = Corridor::new(3, 4, 1, 20);
        let mut cfg = crate::LearnConfig::new(crate::Algorithm::Dqn);
        cfg.num_envs = 2;
        cfg.dqn.hidden = vec![8];
        cfg.dqn.batch_size = 16;
        cfg.dqn.buffer_size = 1000;
        cfg.dqn.learning_starts = learning_starts;
        cfg.dqn.train_every = 1;
        cfg.dqn.epsilon_decay_steps = 50;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let dqn = Dqn::new(env.spec(), &cfg.dqn, &cfg.context(), &mut rng);
        let mut venv = VecEnv::new(vec![env.clone(), env], 1, 1).unwrap();
        venv.reset();
        (dqn, venv, rng, EpisodeTracker::new(2))
    }

    #[test]
    fn actions_and_targets_respect_the_masks() {
        let (mut dqn, mut venv, mut rng, mut tr) = tiny(20);
        // Make the masked action (`left` in cell 0) the network's favourite everywhere:
        // its output bias for action 2 is huge. A greedy step must still avoid it.
        let last_bias = dqn.params.len() - 3;
        dqn.params[last_bias + 2] = 1e6;
        dqn.target.copy_from_slice(&dqn.params);
        dqn.iterate(&mut venv, &mut rng, &mut tr, 400);
        assert!(dqn.updates > 0);
        let (d, w) = (4, 4);
        let r = &dqn.replay;
        for t in 0..r.len() {
            let row = &r.actions[t * w..(t + 1) * w];
            // In cell 0 (obs one-hot at 0) `left` is masked: never chosen there.
            if r.obs[t * d] == 1.0 {
                assert_ne!(row[0], 2.0, "a masked action was chosen");
            }
            if r.terminated[t] == 0.0 && r.next_obs[t * d] == 1.0 {
                assert_eq!(row[3], 0.0, "the next state's mask is stored");
            }
        }
        // The target's argmax never picks a masked action: with `left` masked in s' the
        // target is Q'(s', best legal), far below the huge bias.
        dqn.sample_batch(&mut rng);
        for j in 0..dqn.cfg.batch_size {
            if dqn.batch_term[j] == 0.0 && !dqn.batch_next_mask[j * 3 + 2] {
                assert!(dqn.y[j] < 1e5, "target bootstrapped a masked action");
            }
        }
    }

    #[test]
    fn epsilon_falls_linearly_after_learning_starts() {
        let (mut dqn, ..) = tiny(20);
        let c = dqn.cfg.clone();
        dqn.steps = 10;
        assert_eq!(dqn.epsilon(), c.epsilon_start);
        dqn.steps = c.learning_starts + c.epsilon_decay_steps / 2;
        let mid = (c.epsilon_start + c.epsilon_end) / 2.0;
        assert!((dqn.epsilon() - mid).abs() < 1e-6, "{}", dqn.epsilon());
        dqn.steps = c.learning_starts + 10 * c.epsilon_decay_steps;
        assert_eq!(dqn.epsilon(), c.epsilon_end);
    }

    #[test]
    fn the_target_network_is_copied_every_target_update_every_steps() {
        let (mut dqn, mut venv, mut rng, mut tr) = tiny(20);
        dqn.cfg.target_update_every = 7;
        dqn.iterate(&mut venv, &mut rng, &mut tr, 60);
        let u = dqn.updates;
        assert!(u >= 7, "{u} updates");
        // Step until the next sync: params and target differ just before, agree at it.
        while !(dqn.updates + 1).is_multiple_of(7) {
            dqn.update(&mut rng);
        }
        assert_ne!(dqn.params, dqn.target);
        dqn.update(&mut rng);
        assert_eq!(dqn.params, dqn.target);
    }
}

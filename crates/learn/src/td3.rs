//! TD3 (Fujimoto et al. 2018; §2.8.4, Tables 6.10 / 6.14) with one actor and twin
//! critics shared by all agents, in the style of CleanRL's `td3_continuous_action.py`,
//! made to learn a **discrete** action without collapsing to a constant one.
//!
//! **Discrete actions (the Table 5.1 reading).** The thesis's junction agents take "a
//! vector of size 2" from TD3: the actor outputs an `action_count`-vector in `[-1, 1]`
//! (tanh) and the env executes its **argmax**; that form is kept. The greedy policy does
//! not apply the mask: an illegal argmax is executed as the env's neutral action and
//! penalised (§5.4.3), as for every learner.
//!
//! TD3 as published (`td3.discrete: vector`) collapses to a constant action here: the
//! env sees only the argmax, so the critic's Q of a vector is flat off the boundary and
//! the tanh saturates (why and the measurements: `docs/decisions/2026-12-21-discrete-td3.md`).
//!
//! **The discrete TD3 used here** (`td3.discrete: expected`, the default), keeping
//! everything else of TD3 (twin critics and their minimum, target smoothing, delayed
//! actor and target updates):
//! - the critics learn Q of the **executed** action: the replay stores the executed
//!   action's corner `c_k` of `[-1, 1]^A` (+1 at `k`, −1 elsewhere), the vector every
//!   vector with argmax `k` stands for, so the critic learns exactly the Q the env has;
//!   the smoothed target action `ã` is snapped to the corner of its argmax likewise;
//! - the actor ascends the **expected** Q under a softmax of its vector,
//!   `Σ_k softmax(μ(s)/τ)_k · Q1(s, c_k)` (all-action / "mean actor-critic" gradient,
//!   Allen et al. 2017), which is never flat: it moves the vector towards the action the
//!   critic values most wherever the actor stands; `action_l2 · ‖μ(s)‖²` (as OpenAI
//!   baselines' DDPG `action_l2`) keeps the tanh out of saturation, so the actor can
//!   follow the critic when its estimate changes;
//! - exploration is ε-greedy over **legal** actions on top of the Gaussian noise:
//!   after `learning_starts`, each decision is with probability ε (linear schedule
//!   `td3.epsilon_*`, as DQN's) a legal action drawn uniformly (stored as a uniform
//!   random vector whose argmax it is; its corner under `expected`), so that every
//!   state the current policy visits keeps data on every legal action. Drawing among
//!   legal actions follows §5.4.3's masking (exploring an illegal action only teaches
//!   the penalty, which the warm-up's uniform vectors already do).
//!
//! `discrete: vector` with `action_l2: 0`, `epsilon_start: 0`, `epsilon_end: 0` is TD3
//! as published, bit for bit. Method 2 (`exploration`) scales ε by the same factor
//! `exp(−c·p̄)` as σ (capped at 1).
//!
//! Readable top to bottom:
//! 1. **Act**: before `learning_starts` agent-steps, uniform random vectors; after, with
//!    probability ε a uniform legal action as above, else `clip(μ(s) + N(0, σ), −1, 1)`
//!    (σ and ε scaled by `exp(−c·p̄)` under Table 4.1 method 2; `+ c·action_pheromone`
//!    then clip under method 1, not on ε-draws). Execute the argmax.
//! 2. **Store** `(s, a, r, s', terminated)` per agent (`a` the executed corner under
//!    `expected`, the vector under `vector`): `s'` is the next observation, the final
//!    one on truncation (bootstrapped), unused on termination.
//! 3. **Train** one gradient step per `train_every` agent-steps once learning started:
//!    target `y = r + γ(1 − d)·min(Q1'(s', ã), Q2'(s', ã))` with smoothed target action
//!    `ã = clip(μ'(s') + clip(N(0, σ̃), ±c̃), −1, 1)` (its corner under `expected`);
//!    both critics on MSE; every `policy_delay` steps the actor (on the expected-Q loss,
//!    or on `−Q1(s, μ(s))` under `vector`, plus the `action_l2` term) and Polyak updates
//!    of all targets.

use crate::buffer::ReplayBuffer;
use crate::common::{LearnerContext, PheromoneIntegration, hidden, int, positive, real};
use crate::error::{ConfigError, LearnError};
use crate::learner::{Learner, LearnerSection};
use crate::nn::{Activation, Adam, LayerInit, Mlp, MlpScratch, clip_scale};
use crate::par::Par;
use crate::policy::{ActionRule, Policy, argmax_with, effective_mask, pheromone_temperature};
use crate::rollout::{EpisodeTracker, Metrics};
use crate::tensors::{Scalars, Tensors, load_adam, save_adam};
use pherl_env_api::{EnvSpec, MultiAgentEnv, VecEnv};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How TD3 learns a discrete action from its actor's vector (see [`crate::td3`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Td3Discrete {
    /// The critics learn Q of the executed action (stored as its corner of `[-1, 1]^A`);
    /// the actor ascends the expected Q under `softmax(μ(s)/τ)`.
    Expected,
    /// The critics learn Q of the perturbed vector itself; the actor ascends
    /// `Q1(s, μ(s))` by the deterministic policy gradient (TD3 as published).
    Vector,
}

/// TD3 hyperparameters (Tables 6.10 / 6.14 and Fujimoto et al. 2018 defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Replay capacity in transitions (Table 6.10: 1e6; Table 6.14: 5e6).
    pub buffer_size: usize,
    /// Agent-steps of uniform random actions before learning (Table 6.10: 18000;
    /// Table 6.14: 180000).
    pub learning_starts: u64,
    /// Adam learning rate of actor and critics (Tables 6.10 / 6.14: 1e-3).
    pub lr: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Minibatch size (Tables 6.10 / 6.14: 512).
    pub batch_size: usize,
    /// Discount γ (0.99).
    pub gamma: f32,
    /// Polyak factor of the target networks.
    pub tau: f32,
    /// Critic updates per actor (and target) update.
    pub policy_delay: u32,
    /// Std of the Gaussian exploration noise on the action vector.
    pub exploration_noise: f32,
    /// ε-greedy exploration over **legal** actions (see [`crate::td3`]): after
    /// `learning_starts`, each decision is, with probability ε, a legal action drawn
    /// uniformly. ε falls linearly from `epsilon_start` to `epsilon_end` over
    /// `epsilon_decay_steps` agent-steps after `learning_starts`, then stays.
    /// `epsilon_start = epsilon_end = 0` is the Gaussian-only exploration of Fujimoto et
    /// al.
    pub epsilon_start: f32,
    /// Final ε of the schedule.
    pub epsilon_end: f32,
    /// Coefficient of the actor's action penalty `action_l2 · mean_batch ‖μ(s)‖²`,
    /// which keeps its tanh out of saturation (see [`crate::td3`]); 0 disables.
    pub action_l2: f32,
    /// How the discrete action is learned (see [`crate::td3`]): `expected` (default) or
    /// `vector` (Fujimoto et al.'s deterministic policy gradient on the raw vector).
    pub discrete: Td3Discrete,
    /// Temperature τ of `expected`'s softmax over the actor's vector.
    pub actor_temperature: f32,
    /// Agent-steps after `learning_starts` over which ε falls to `epsilon_end` (0: at
    /// once).
    pub epsilon_decay_steps: u64,
    /// Std of the target-policy smoothing noise.
    pub target_noise: f32,
    /// Clip of the target-policy smoothing noise.
    pub target_noise_clip: f32,
    /// Agent-steps collected per gradient step (replay ratio; default 16, the ratio the
    /// committed results were trained with; why: `docs/decisions/2026-12-21-td3-train-every.md`).
    pub train_every: u64,
    /// Agent-steps per logged iteration.
    pub steps_per_iteration: u64,
    /// Clip the global gradient norm of each network; `null` disables.
    pub max_grad_norm: Option<f32>,
    /// Hidden layer widths of the actor and both critics.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            buffer_size: 1_000_000,
            learning_starts: 18_000,
            lr: 1e-3,
            adam_eps: 1e-8,
            batch_size: 512,
            gamma: 0.99,
            tau: 0.005,
            policy_delay: 2,
            exploration_noise: 0.1,
            epsilon_start: 1.0,
            epsilon_end: 0.1,
            epsilon_decay_steps: 100_000,
            action_l2: 0.1,
            discrete: Td3Discrete::Expected,
            actor_temperature: 1.0,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            train_every: 16,
            steps_per_iteration: 1000,
            max_grad_norm: None,
            hidden: vec![64, 64],
            activation: Activation::Relu,
        }
    }
}

impl Td3Config {
    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        int("td3.batch_size", self.batch_size as u64, 1, 1 << 20)?;
        if self.buffer_size < self.batch_size || self.buffer_size > 1 << 30 {
            return Err(ConfigError::OutOfRange {
                field: "td3.buffer_size".into(),
                value: self.buffer_size.to_string(),
                allowed: format!("td3.batch_size ({})..=2^30", self.batch_size),
            });
        }
        positive("td3.lr", self.lr, 1.0)?;
        positive("td3.adam_eps", self.adam_eps, 1.0)?;
        real("td3.gamma", self.gamma, 0.0, 1.0, true)?;
        positive("td3.tau", self.tau, 1.0)?;
        int("td3.policy_delay", self.policy_delay as u64, 1, 1000)?;
        real(
            "td3.exploration_noise",
            self.exploration_noise,
            0.0,
            10.0,
            true,
        )?;
        real("td3.epsilon_start", self.epsilon_start, 0.0, 1.0, true)?;
        real("td3.epsilon_end", self.epsilon_end, 0.0, 1.0, true)?;
        int(
            "td3.epsilon_decay_steps",
            self.epsilon_decay_steps,
            0,
            u64::MAX / 4,
        )?;
        real("td3.action_l2", self.action_l2, 0.0, 100.0, true)?;
        positive("td3.actor_temperature", self.actor_temperature, 100.0)?;
        real("td3.target_noise", self.target_noise, 0.0, 10.0, true)?;
        real(
            "td3.target_noise_clip",
            self.target_noise_clip,
            0.0,
            10.0,
            true,
        )?;
        int("td3.train_every", self.train_every, 1, 1 << 20)?;
        int(
            "td3.steps_per_iteration",
            self.steps_per_iteration,
            1,
            1 << 30,
        )?;
        if let Some(c) = self.max_grad_norm {
            positive("td3.max_grad_norm", c, 1e12)?;
        }
        hidden("td3.hidden", &self.hidden)
    }
}

/// The TD3 learner: actor, twin critics, their targets, optimisers, replay and scratch.
pub struct Td3 {
    cfg: Td3Config,
    integration: PheromoneIntegration,
    c: f32,
    neutral: u32,
    obs_dim: usize,
    n_actions: usize,
    num_slots: usize,
    pub(crate) actor: Mlp,
    pub(crate) critic: Mlp,
    pub(crate) actor_params: Vec<f32>,
    pub(crate) actor_target: Vec<f32>,
    pub(crate) q1_params: Vec<f32>,
    pub(crate) q1_target: Vec<f32>,
    pub(crate) q2_params: Vec<f32>,
    pub(crate) q2_target: Vec<f32>,
    pub(crate) actor_opt: Adam,
    pub(crate) q1_opt: Adam,
    pub(crate) q2_opt: Adam,
    pub(crate) replay: ReplayBuffer,
    /// Agent-steps collected so far (drives `learning_starts`).
    pub(crate) steps: u64,
    /// Gradient steps taken.
    pub(crate) updates: u64,
    /// Agent-steps collected since learning started and not yet paid for by updates.
    pub(crate) credit: u64,
    // Acting scratch.
    act: MlpScratch,
    rows: Vec<(usize, usize)>,
    staged_obs: Vec<f32>,
    staged_act: Vec<f32>,
    actions: Vec<u32>,
    mask_tmp: Vec<bool>,
    zeros: Vec<f32>,
    // Minibatch scratch.
    idx: Vec<usize>,
    /// The sampled transitions' observations, actions, rewards and terminations,
    /// gathered once per batch (after a prefetch of their rows) from
    /// the replay buffer (random rows of up to 5e6: each row read once, not once per
    /// network input built from it).
    batch_obs: Vec<f32>,
    batch_act: Vec<f32>,
    batch_rew: Vec<f32>,
    batch_term: Vec<f32>,
    mb_actor: MlpScratch,
    mb_q1: MlpScratch,
    mb_q2: MlpScratch,
    /// Q1 of every action's corner per batch row (`expected` actor loss).
    mb_qall: MlpScratch,
    y: Vec<f32>,
    d_q: Vec<f32>,
    d_in: Vec<f32>,
    d_a: Vec<f32>,
    actor_grads: Vec<f32>,
    /// Critic 1's gradients.
    q_grads: Vec<f32>,
    /// Critic 2's output gradient and gradients (the twin critics step in parallel).
    d_q2: Vec<f32>,
    q2_grads: Vec<f32>,
    /// The SGD threads (critic 1 ‖ critic 2).
    pub(crate) par: Par,
    // Running sums for the iteration's metrics.
    sum_q_loss: f64,
    sum_actor_loss: f64,
    sum_q: f64,
    n_q: u64,
    n_actor: u64,
}

impl Td3 {
    /// A fresh learner for `spec` (PyTorch-default init, as CleanRL), from `rng`.
    pub fn new(spec: &EnvSpec, p: &Td3Config, cfg: &LearnerContext, rng: &mut ChaCha8Rng) -> Self {
        let p = p.clone();
        let (d, a) = (spec.observation.dim(), spec.action_count);
        let sizes = |inp: usize, out: usize| {
            let mut s = vec![inp];
            s.extend(&p.hidden);
            s.push(out);
            s
        };
        let actor = Mlp::new(&sizes(d, a), p.activation, Activation::Tanh);
        let critic = Mlp::new(&sizes(d + a, 1), p.activation, Activation::Identity);
        let init = LayerInit::TorchDefault;
        let actor_params = actor.init(init, init, rng);
        let q1_params = critic.init(init, init, rng);
        let q2_params = critic.init(init, init, rng);
        let rows = cfg.num_envs * spec.num_slots;
        let b = p.batch_size;
        let c = match cfg.integration {
            PheromoneIntegration::None => 0.0,
            _ => cfg.pheromone_scale,
        };
        Td3 {
            integration: cfg.integration,
            c,
            neutral: spec.neutral_action,
            obs_dim: d,
            n_actions: a,
            num_slots: spec.num_slots,
            actor_opt: Adam::new(actor.num_params(), p.lr, p.adam_eps),
            q1_opt: Adam::new(critic.num_params(), p.lr, p.adam_eps),
            q2_opt: Adam::new(critic.num_params(), p.lr, p.adam_eps),
            replay: ReplayBuffer::new(p.buffer_size, d, a),
            steps: 0,
            updates: 0,
            credit: 0,
            act: MlpScratch::new(&actor, rows),
            rows: Vec::with_capacity(rows),
            staged_obs: vec![0.0; rows * d],
            staged_act: vec![0.0; rows * a],
            actions: vec![spec.neutral_action; rows],
            mask_tmp: vec![false; a],
            zeros: vec![0.0; d],
            idx: vec![0; b],
            batch_obs: vec![0.0; b * d],
            batch_act: vec![0.0; b * a],
            batch_rew: vec![0.0; b],
            batch_term: vec![0.0; b],
            mb_actor: MlpScratch::new(&actor, b),
            mb_q1: MlpScratch::new(&critic, b),
            mb_q2: MlpScratch::new(&critic, b),
            mb_qall: MlpScratch::new(&critic, b * a),
            y: vec![0.0; b],
            d_q: vec![0.0; b],
            d_in: vec![0.0; b * (d + a)],
            d_a: vec![0.0; b * a],
            actor_grads: vec![0.0; actor.num_params()],
            q_grads: vec![0.0; critic.num_params()],
            d_q2: vec![0.0; b],
            q2_grads: vec![0.0; critic.num_params()],
            par: Par::new(cfg.threads),
            sum_q_loss: 0.0,
            sum_actor_loss: 0.0,
            sum_q: 0.0,
            n_q: 0,
            n_actor: 0,
            actor_target: actor_params.clone(),
            q1_target: q1_params.clone(),
            q2_target: q2_params.clone(),
            actor_params,
            q1_params,
            q2_params,
            actor,
            critic,
            cfg: p,
        }
    }

    /// Threads the SGD runs on (1 or 2).
    #[cfg_attr(not(feature = "bench"), allow(dead_code))]
    pub(crate) fn sgd_threads(&self) -> usize {
        self.par.threads()
    }

    /// ε of the exploration schedule at the current step count (see the module doc).
    pub fn epsilon(&self) -> f32 {
        let c = &self.cfg;
        let t = self.steps.saturating_sub(c.learning_starts);
        if t >= c.epsilon_decay_steps {
            return c.epsilon_end;
        }
        let left = 1.0 - t as f64 / c.epsilon_decay_steps as f64;
        (c.epsilon_end as f64 + (c.epsilon_start as f64 - c.epsilon_end as f64) * left) as f32
    }

    /// The current actor, acting greedily (argmax of its action vector).
    pub fn policy(&self) -> Policy {
        // The policy applies the scale only under method 1 (logit noise).
        Policy::new(
            ActionRule::VectorArgmax,
            self.actor.clone(),
            self.actor_params.clone(),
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
        (
            self.sum_q_loss,
            self.sum_actor_loss,
            self.sum_q,
            self.n_q,
            self.n_actor,
        ) = (0.0, 0.0, 0.0, 0, 0);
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
        let nq = self.n_q.max(1) as f64;
        vec![
            ("agent_steps", collected as f64),
            ("epsilon", f64::from(self.epsilon())),
            ("critic_loss", self.sum_q_loss / nq),
            (
                "actor_loss",
                if self.n_actor > 0 {
                    self.sum_actor_loss / self.n_actor as f64
                } else {
                    f64::NAN
                },
            ),
            ("q_mean", self.sum_q / nq),
            ("updates", self.updates as f64),
            ("replay_len", self.replay.len() as f64),
            ("collect_s", t0.elapsed().as_secs_f64() - sgd_s),
            ("sgd_s", sgd_s),
        ]
    }

    /// One step of every copy: choose action vectors, execute their argmax, store the
    /// transitions. Returns the number of agent-steps.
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
            self.actor.forward(&self.actor_params, rows, &mut self.act);
        }
        let epsilon = self.epsilon();
        self.actions.fill(self.neutral);
        for j in 0..rows {
            let (i, s) = self.rows[j];
            let out = &venv.outs()[i];
            let pher = &out.action_pheromone[s * a..(s + 1) * a];
            let x = &mut self.staged_act[j * a..(j + 1) * a];
            let mut eps_draw = false;
            if !random {
                let temp = match self.integration {
                    PheromoneIntegration::Exploration => pheromone_temperature(pher, self.c),
                    _ => 1.0,
                };
                let eps = (epsilon * temp).min(1.0);
                if eps > 0.0 && rng.random::<f32>() < eps {
                    let mask = &mut self.mask_tmp;
                    effective_mask(&out.action_mask[s * a..(s + 1) * a], self.neutral, mask);
                    random_vector_for(legal_draw(mask, rng), x, rng);
                    eps_draw = true;
                } else {
                    let sigma = self.cfg.exploration_noise * temp;
                    let mu = &self.act.output(rows)[j * a..(j + 1) * a];
                    for k in 0..a {
                        let eps: f32 = StandardNormal.sample(rng);
                        x[k] = (mu[k] + sigma * eps).clamp(-1.0, 1.0);
                    }
                }
            } else {
                x.iter_mut().for_each(|v| *v = rng.random_range(-1.0..=1.0));
            }
            if self.integration == PheromoneIntegration::LogitNoise && !eps_draw {
                for k in 0..a {
                    x[k] = (x[k] + self.c * pher[k]).clamp(-1.0, 1.0);
                }
            }
            let k = argmax_with(x, pher, 0.0);
            self.actions[i * n + s] = k as u32;
            if self.cfg.discrete == Td3Discrete::Expected {
                corner(k, x);
            }
            self.staged_obs[j * d..(j + 1) * d].copy_from_slice(&out.obs[s * d..(s + 1) * d]);
        }

        episodes.step(venv, &self.actions);

        for (j, &(i, s)) in self.rows.iter().enumerate() {
            let out = &venv.outs()[i];
            let obs = &self.staged_obs[j * d..(j + 1) * d];
            let act = &self.staged_act[j * a..(j + 1) * a];
            let r = out.reward[s];
            let next = &out.obs[s * d..(s + 1) * d];
            if out.terminated[s] {
                self.replay.push(obs, act, r, &self.zeros, true);
            } else if out.truncated[s] || out.active[s] {
                self.replay.push(obs, act, r, next, false);
            } else {
                // Vanished without a flag (an env bug): safest not to bootstrap.
                self.replay.push(obs, act, r, &self.zeros, true);
            }
        }
        rows
    }

    /// Fills the minibatch: sampled rows into the critics' inputs (`[s | a]`) and the
    /// smoothed TD target `y`.
    pub(crate) fn sample_batch(&mut self, rng: &mut ChaCha8Rng) {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = d + a;
        self.replay.sample_indices(rng, &mut self.idx);
        let r = &self.replay;
        r.prefetch(&self.idx);
        // One gather of the sampled rows: (s, a, r, done) into the batch, s' straight
        // into the target actor's input.
        let next_in = self.mb_actor.input_mut(b);
        for (j, &t) in self.idx.iter().enumerate() {
            self.batch_obs[j * d..(j + 1) * d].copy_from_slice(&r.obs[t * d..(t + 1) * d]);
            self.batch_act[j * a..(j + 1) * a].copy_from_slice(&r.actions[t * a..(t + 1) * a]);
            self.batch_rew[j] = r.rewards[t];
            self.batch_term[j] = r.terminated[t];
            next_in[j * d..(j + 1) * d].copy_from_slice(&r.next_obs[t * d..(t + 1) * d]);
        }
        // Target actions ã = clip(μ'(s') + clip(N(0, σ̃), ±c̃), −1, 1).
        self.actor
            .forward_par(&self.par, &self.actor_target, b, &mut self.mb_actor);
        let (sn, nc) = (self.cfg.target_noise, self.cfg.target_noise_clip);
        for j in 0..b {
            let next = &self.mb_actor.input(b)[j * d..(j + 1) * d];
            let mu = &self.mb_actor.output(b)[j * a..(j + 1) * a];
            let row1 = &mut self.mb_q1.input_mut(b)[j * w..(j + 1) * w];
            row1[..d].copy_from_slice(next);
            for k in 0..a {
                let eps: f32 = StandardNormal.sample(rng);
                row1[d + k] = (mu[k] + (sn * eps).clamp(-nc, nc)).clamp(-1.0, 1.0);
            }
            if self.cfg.discrete == Td3Discrete::Expected {
                let x = &mut row1[d..];
                corner(argmax_with(x, x, 0.0), x);
            }
        }
        self.mb_q2.input_mut(b).copy_from_slice(self.mb_q1.input(b));
        // The twin target critics in one pass over the shared input, one per thread.
        let critic = &self.critic;
        let (q1t, q2t) = (&self.q1_target, &self.q2_target);
        let (s1, s2) = (&mut self.mb_q1, &mut self.mb_q2);
        let (q1, q2) = self
            .par
            .join(|| critic.forward(q1t, b, s1), || critic.forward(q2t, b, s2));
        let g = self.cfg.gamma;
        for j in 0..b {
            self.y[j] = self.batch_rew[j] + g * (1.0 - self.batch_term[j]) * q1[j].min(q2[j]);
        }
    }

    /// Mean squared TD error of critic `which` (1 or 2) on the sampled batch and, when
    /// `grads`, its gradient in `q_grads` (critic 1) or `q2_grads` (critic 2).
    #[cfg(test)]
    pub(crate) fn critic_loss(&mut self, which: u8, grads: bool) -> f64 {
        let b = self.cfg.batch_size;
        self.fill_critic_input(which);
        let (params, scratch, d_q, g) = if which == 1 {
            (
                &self.q1_params,
                &mut self.mb_q1,
                &mut self.d_q,
                &mut self.q_grads,
            )
        } else {
            (
                &self.q2_params,
                &mut self.mb_q2,
                &mut self.d_q2,
                &mut self.q2_grads,
            )
        };
        let loss = critic_half(
            &self.critic,
            params,
            scratch,
            &self.y,
            d_q,
            grads.then_some(g),
        );
        let q = scratch.output(b);
        for &v in q {
            self.sum_q += v as f64 / b as f64 / 2.0;
        }
        loss
    }

    /// Writes the sampled `[s | a]` rows into critic `which`'s minibatch input.
    fn fill_critic_input(&mut self, which: u8) {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = d + a;
        let scratch = if which == 1 {
            &mut self.mb_q1
        } else {
            &mut self.mb_q2
        };
        let input = scratch.input_mut(b);
        for j in 0..b {
            input[j * w..j * w + d].copy_from_slice(&self.batch_obs[j * d..(j + 1) * d]);
            input[j * w + d..(j + 1) * w].copy_from_slice(&self.batch_act[j * a..(j + 1) * a]);
        }
    }

    /// One gradient step of both critics on the sampled batch, fused: the `[s | a]`
    /// input is built once and the twin critics' forward, backward and Adam steps run as
    /// one pass, one critic per SGD thread (they share nothing but the input and the
    /// target `y`; each clips its own gradient norm). Returns both losses.
    fn critics_step(&mut self) -> (f64, f64) {
        let b = self.cfg.batch_size;
        self.fill_critic_input(1);
        self.mb_q2.input_mut(b).copy_from_slice(self.mb_q1.input(b));
        let clip = self.cfg.max_grad_norm;
        let (critic, y) = (&self.critic, &self.y);
        let (p1, s1, d1, g1, o1) = (
            &mut self.q1_params,
            &mut self.mb_q1,
            &mut self.d_q,
            &mut self.q_grads,
            &mut self.q1_opt,
        );
        let (p2, s2, d2, g2, o2) = (
            &mut self.q2_params,
            &mut self.mb_q2,
            &mut self.d_q2,
            &mut self.q2_grads,
            &mut self.q2_opt,
        );
        let step = |p: &mut Vec<f32>,
                    s: &mut MlpScratch,
                    d: &mut Vec<f32>,
                    g: &mut Vec<f32>,
                    o: &mut Adam| {
            let loss = critic_half(critic, p, s, y, d, Some(g));
            let scale = clip_scale(&[g], clip);
            o.step(p, g, scale);
            loss
        };
        let (l1, l2) = self
            .par
            .join(|| step(p1, s1, d1, g1, o1), || step(p2, s2, d2, g2, o2));
        // Q means in the order of the sequential critic steps (critic 1's rows, then 2's).
        for &v in self.mb_q1.output(b).iter().chain(self.mb_q2.output(b)) {
            self.sum_q += v as f64 / b as f64 / 2.0;
        }
        (l1, l2)
    }

    /// Actor loss on the sampled batch and, when `grads`, its gradient in `actor_grads`:
    /// the `expected` loss ([`Td3::expected_actor_loss`]) or, under `vector`,
    /// `−mean Q1(s, μ(s)) + action_l2 · mean ‖μ(s)‖²` (through Q1's input gradient).
    pub(crate) fn actor_loss(&mut self, grads: bool) -> f64 {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = d + a;
        self.mb_actor
            .input_mut(b)
            .copy_from_slice(&self.batch_obs[..b * d]);
        self.actor
            .forward_par(&self.par, &self.actor_params, b, &mut self.mb_actor);
        if self.cfg.discrete == Td3Discrete::Expected {
            return self.expected_actor_loss(grads);
        }
        let qin = self.mb_q1.input_mut(b);
        for j in 0..b {
            qin[j * w..j * w + d].copy_from_slice(&self.mb_actor.input(b)[j * d..(j + 1) * d]);
            qin[j * w + d..(j + 1) * w]
                .copy_from_slice(&self.mb_actor.output(b)[j * a..(j + 1) * a]);
        }
        let q = self
            .critic
            .forward_par(&self.par, &self.q1_params, b, &mut self.mb_q1);
        let l2 = self.cfg.action_l2;
        let mut loss = -q.iter().map(|&v| v as f64).sum::<f64>() / b as f64;
        if l2 > 0.0 {
            let mu = self.mb_actor.output(b);
            loss += l2 as f64 * mu.iter().map(|&v| (v * v) as f64).sum::<f64>() / b as f64;
        }
        if grads {
            self.d_q.fill(-1.0 / b as f32);
            self.critic.backward_par(
                &self.par,
                &self.q1_params,
                b,
                &mut self.mb_q1,
                &self.d_q,
                None,
                Some(&mut self.d_in),
            );
            for j in 0..b {
                self.d_a[j * a..(j + 1) * a].copy_from_slice(&self.d_in[j * w + d..(j + 1) * w]);
            }
            if l2 > 0.0 {
                let mu = self.mb_actor.output(b);
                for (g, &m) in self.d_a.iter_mut().zip(mu) {
                    *g += 2.0 * l2 * m / b as f32;
                }
            }
            self.actor_grads.fill(0.0);
            self.actor.backward_par(
                &self.par,
                &self.actor_params,
                b,
                &mut self.mb_actor,
                &self.d_a,
                Some(&mut self.actor_grads),
                None,
            );
        }
        loss
    }

    /// The `expected` actor loss on the batch whose actor outputs `mb_actor` holds:
    /// `−mean_j Σ_k p_jk Q1(s_j, c_k) + action_l2 · mean_j ‖μ_j‖²`, `p_j = softmax(μ_j / τ)`,
    /// `c_k` action `k`'s corner. Its gradient in `μ_jk` is
    /// `−p_jk (Q_jk − Σ_l p_jl Q_jl) / (τ b) + 2 action_l2 μ_jk / b`: it moves the vector
    /// towards the action the critic values most wherever the actor stands (the
    /// deterministic policy gradient through an argmax is zero away from the boundary).
    fn expected_actor_loss(&mut self, grads: bool) -> f64 {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = d + a;
        let qin = self.mb_qall.input_mut(b * a);
        for j in 0..b {
            let s = &self.mb_actor.input(b)[j * d..(j + 1) * d];
            for k in 0..a {
                let r = (j * a + k) * w;
                qin[r..r + d].copy_from_slice(s);
                corner(k, &mut qin[r + d..r + w]);
            }
        }
        let q = self
            .critic
            .forward_par(&self.par, &self.q1_params, b * a, &mut self.mb_qall);
        let (tau, l2) = (self.cfg.actor_temperature, self.cfg.action_l2);
        let mu = self.mb_actor.output(b);
        let mut loss = 0.0f64;
        let mut p = [0.0f32; 16];
        let mut p_vec = Vec::new();
        let p: &mut [f32] = if a <= 16 {
            &mut p[..a]
        } else {
            p_vec.resize(a, 0.0);
            &mut p_vec
        };
        for j in 0..b {
            let (m, qj) = (&mu[j * a..(j + 1) * a], &q[j * a..(j + 1) * a]);
            let top = m.iter().fold(f32::NEG_INFINITY, |x, &y| x.max(y));
            let mut z = 0.0;
            for k in 0..a {
                p[k] = ((m[k] - top) / tau).exp();
                z += p[k];
            }
            let mut mean_q = 0.0;
            for k in 0..a {
                p[k] /= z;
                mean_q += p[k] * qj[k];
            }
            loss -= mean_q as f64;
            for k in 0..a {
                loss += (l2 * m[k] * m[k]) as f64;
                self.d_a[j * a + k] = (-p[k] * (qj[k] - mean_q) / tau + 2.0 * l2 * m[k]) / b as f32;
            }
        }
        if grads {
            self.actor_grads.fill(0.0);
            self.actor.backward_par(
                &self.par,
                &self.actor_params,
                b,
                &mut self.mb_actor,
                &self.d_a,
                Some(&mut self.actor_grads),
                None,
            );
        }
        loss / b as f64
    }

    /// One gradient step of both critics and, every `policy_delay` steps, of the actor
    /// and the targets.
    pub(crate) fn update(&mut self, rng: &mut ChaCha8Rng) {
        self.sample_batch(rng);
        let clip = self.cfg.max_grad_norm;
        let (l1, l2) = self.critics_step();
        self.sum_q_loss += l1 + l2;
        self.n_q += 1;
        self.updates += 1;
        if self.updates.is_multiple_of(self.cfg.policy_delay as u64) {
            self.sum_actor_loss += self.actor_loss(true);
            self.n_actor += 1;
            let s = clip_scale(&[&self.actor_grads], clip);
            self.actor_opt
                .step(&mut self.actor_params, &self.actor_grads, s);
            let tau = self.cfg.tau;
            polyak(&mut self.actor_target, &self.actor_params, tau);
            polyak(&mut self.q1_target, &self.q1_params, tau);
            polyak(&mut self.q2_target, &self.q2_params, tau);
        }
    }
}

impl LearnerSection for Td3Config {
    fn validate(&self) -> Result<(), ConfigError> {
        Td3Config::validate(self)
    }
    fn new_learner<E: MultiAgentEnv>(
        &self,
        spec: &EnvSpec,
        ctx: &LearnerContext,
        rng: &mut ChaCha8Rng,
    ) -> Box<dyn Learner<E>> {
        Box::new(Td3::new(spec, self, ctx, rng))
    }
    fn actor_hidden(&self) -> (Vec<usize>, Activation) {
        (self.hidden.clone(), self.activation)
    }
    fn actor_form() -> (Activation, ActionRule) {
        (Activation::Tanh, ActionRule::VectorArgmax)
    }
    /// A gradient step every `train_every` agent-steps: `64 / train_every` (at least 1),
    /// 4 at the default 16 (the weight the scheduler gave TD3 before it read
    /// `train_every`).
    fn cost_per_agent_step(&self) -> u64 {
        (64 / self.train_every).max(1)
    }
    /// Its last iteration collects only what is left of the budget (issue 13).
    fn stop_rule(&self) -> String {
        "TD3 stops at the environment step that reaches it".to_string()
    }
}

impl<E: MultiAgentEnv> Learner<E> for Td3 {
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
        Td3::policy(self)
    }

    /// Actor, critics, their targets, the three optimisers, the replay buffer and the
    /// step counters.
    fn save<'a>(&'a self, t: &mut Tensors<'a>, s: &mut Scalars) {
        t.put_mlp("actor", &self.actor, &self.actor_params);
        t.put_mlp("actor_target", &self.actor, &self.actor_target);
        t.put_mlp("q1", &self.critic, &self.q1_params);
        t.put_mlp("q1_target", &self.critic, &self.q1_target);
        t.put_mlp("q2", &self.critic, &self.q2_params);
        t.put_mlp("q2_target", &self.critic, &self.q2_target);
        save_adam(t, s, "actor", &self.actor_opt);
        save_adam(t, s, "q1", &self.q1_opt);
        save_adam(t, s, "q2", &self.q2_opt);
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
        self.actor_params = t.take_mlp(path, "actor", &self.actor)?;
        self.actor_target = t.take_mlp(path, "actor_target", &self.actor)?;
        self.q1_params = t.take_mlp(path, "q1", &self.critic)?;
        self.q1_target = t.take_mlp(path, "q1_target", &self.critic)?;
        self.q2_params = t.take_mlp(path, "q2", &self.critic)?;
        self.q2_target = t.take_mlp(path, "q2_target", &self.critic)?;
        load_adam(t, s, path, "actor", &mut self.actor_opt)?;
        load_adam(t, s, path, "q1", &mut self.q1_opt)?;
        load_adam(t, s, path, "q2", &mut self.q2_opt)?;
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
        let (d, a) = (self.replay.obs_dim, self.replay.act_dim);
        self.replay.obs = t.take(path, "replay.obs", n * d)?;
        self.replay.actions = t.take(path, "replay.actions", n * a)?;
        self.replay.rewards = t.take(path, "replay.rewards", n)?;
        self.replay.next_obs = t.take(path, "replay.next_obs", n * d)?;
        self.replay.terminated = t.take(path, "replay.terminated", n)?;
        self.replay.pos = pos;
        self.replay.reserve_ring();
        self.steps = s.get(path, "steps")?;
        self.updates = s.get(path, "updates")?;
        self.credit = s.get(path, "credit")?;
        Ok(())
    }
}

/// Forward of one critic on the `[s | a]` rows already in `scratch`, the mean squared
/// error to `y`, its output gradient in `d_q` and, with `grads`, backward into it.
fn critic_half(
    critic: &Mlp,
    params: &[f32],
    scratch: &mut MlpScratch,
    y: &[f32],
    d_q: &mut [f32],
    grads: Option<&mut [f32]>,
) -> f64 {
    let b = y.len();
    let q = critic.forward(params, b, scratch);
    let mut loss = 0.0f64;
    for j in 0..b {
        let e = q[j] - y[j];
        loss += (e * e) as f64;
        d_q[j] = 2.0 * e / b as f32;
    }
    if let Some(g) = grads {
        g.fill(0.0);
        critic.backward(params, b, scratch, &d_q[..b], Some(g), None);
    }
    loss / b as f64
}

fn legal_draw(mask: &[bool], rng: &mut ChaCha8Rng) -> usize {
    let legal = mask.iter().filter(|&&m| m).count();
    let pick = rng.random_range(0..legal);
    mask.iter()
        .enumerate()
        .filter(|(_, m)| **m)
        .nth(pick)
        .map_or(0, |(k, _)| k)
}

/// Fills `x` with a uniform random vector in `[-1, 1]^A` whose argmax is `k`: a uniform
/// draw with its largest entry swapped into place `k` (so, given `k`, the vector is
/// uniform over the cone where `k` wins).
fn random_vector_for(k: usize, x: &mut [f32], rng: &mut ChaCha8Rng) {
    x.iter_mut().for_each(|v| *v = rng.random_range(-1.0..=1.0));
    let top = argmax_with(x, x, 0.0);
    x.swap(k, top);
}

/// The corner of `[-1, 1]^A` that stands for action `k`: +1 at `k`, −1 elsewhere.
fn corner(k: usize, x: &mut [f32]) {
    x.iter_mut().for_each(|v| *v = -1.0);
    x[k] = 1.0;
}

/// `target = τ·online + (1 − τ)·target`.
fn polyak(target: &mut [f32], online: &[f32], tau: f32) {
    for (t, &o) in target.iter_mut().zip(online) {
        *t = tau * o + (1.0 - tau) * *t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::toy::Corridor;
    use rand::SeedableRng;

    fn tiny() -> (Td3, ChaCha8Rng) {
        tiny_with(Td3Discrete::Expected)
    }

    fn tiny_with(discrete: Td3Discrete) -> (Td3, ChaCha8Rng) {
        let env = Corridor::new(3, 4, 1, 20);
        let mut cfg = crate::LearnConfig::new(crate::Algorithm::Td3);
        cfg.td3.discrete = discrete;
        cfg.num_envs = 2;
        cfg.td3.hidden = vec![6, 5];
        cfg.td3.activation = Activation::Tanh; // smooth, for finite differences
        cfg.td3.batch_size = 16;
        cfg.td3.buffer_size = 1000;
        cfg.td3.learning_starts = 20;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut td3 = Td3::new(env.spec(), &cfg.td3, &cfg.context(), &mut rng);
        let mut venv = VecEnv::new(vec![env.clone(), env], 1, 1).unwrap();
        venv.reset();
        let mut tr = EpisodeTracker::new(2);
        td3.iterate(&mut venv, &mut rng, &mut tr, 300);
        for p in td3.q1_target.iter_mut().chain(td3.actor_target.iter_mut()) {
            *p += rng.random_range(-0.2..0.2);
        }
        (td3, rng)
    }

    fn check(
        name: &str,
        analytic: &[f32],
        params: &mut [f32],
        mut loss: impl FnMut(&[f32]) -> f64,
    ) {
        let eps = 1e-3f32;
        for k in 0..analytic.len() {
            let orig = params[k];
            params[k] = orig + eps;
            let lp = loss(params);
            params[k] = orig - eps;
            let lm = loss(params);
            params[k] = orig;
            let fd = ((lp - lm) / (2.0 * eps as f64)) as f32;
            let err = (fd - analytic[k]).abs() / (1e-2 + fd.abs().max(analytic[k].abs()));
            assert!(
                err < 0.05,
                "{name} param {k}: fd {fd} vs analytic {}",
                analytic[k]
            );
        }
    }

    #[test]
    fn critic_and_actor_gradients_match_finite_differences() {
        for discrete in [Td3Discrete::Expected, Td3Discrete::Vector] {
            gradients_match(discrete);
        }
    }

    fn gradients_match(discrete: Td3Discrete) {
        let (mut td3, mut rng) = tiny_with(discrete);
        assert!(td3.replay.len() >= 60);
        td3.sample_batch(&mut rng);
        td3.critic_loss(1, true);
        let g = td3.q_grads.clone();
        let mut p = td3.q1_params.clone();
        check("critic", &g, &mut p, |p| {
            td3.q1_params.copy_from_slice(p);
            td3.critic_loss(1, false)
        });
        td3.actor_loss(true);
        let g = td3.actor_grads.clone();
        let mut p = td3.actor_params.clone();
        check("actor", &g, &mut p, |p| {
            td3.actor_params.copy_from_slice(p);
            td3.actor_loss(false)
        });
    }

    #[test]
    fn epsilon_schedule_and_legal_draws() {
        let (mut td3, mut rng) = tiny();
        let c = td3.cfg.clone();
        td3.steps = 0;
        assert_eq!(td3.epsilon(), c.epsilon_start);
        td3.steps = c.learning_starts + c.epsilon_decay_steps / 2;
        let mid = (c.epsilon_start + c.epsilon_end) / 2.0;
        assert!((td3.epsilon() - mid).abs() < 1e-6, "{}", td3.epsilon());
        td3.steps = c.learning_starts + 10 * c.epsilon_decay_steps;
        assert_eq!(td3.epsilon(), c.epsilon_end);
        // Draws never pick an illegal action; their vectors' argmax is the draw.
        let mask = [false, true, true];
        let mut x = [0.0f32; 3];
        let mut seen = [0; 3];
        for _ in 0..300 {
            let k = legal_draw(&mask, &mut rng);
            random_vector_for(k, &mut x, &mut rng);
            assert_eq!(argmax_with(&x, &x, 0.0), k);
            assert!(x.iter().all(|v| (-1.0..=1.0).contains(v)));
            seen[k] += 1;
        }
        assert_eq!(seen[0], 0);
        assert!(seen[1] > 100 && seen[2] > 100, "{seen:?}");
    }

    #[test]
    fn expected_mode_stores_corners_of_the_executed_action() {
        let (td3, _) = tiny();
        for row in td3.replay.actions.chunks(3) {
            let mut sorted = row.to_vec();
            sorted.sort_by(f32::total_cmp);
            assert_eq!(sorted, vec![-1.0, -1.0, 1.0], "{row:?}");
        }
    }

    #[test]
    fn transitions_store_next_obs_and_termination() {
        let (td3, _) = tiny();
        let r = &td3.replay;
        let (d, mut term) = (4, 0);
        for t in 0..r.len() {
            if r.terminated[t] == 1.0 {
                term += 1;
                assert_eq!(r.rewards[t], 1.0, "only arrivals terminate");
                assert!(r.next_obs[t * d..(t + 1) * d].iter().all(|&x| x == 0.0));
            } else {
                assert_eq!(
                    r.next_obs[t * d..(t + 1) * d].iter().sum::<f32>(),
                    1.0,
                    "a one-hot next obs"
                );
            }
            assert!(
                r.actions[t * 3..(t + 1) * 3]
                    .iter()
                    .all(|x| (-1.0..=1.0).contains(x))
            );
        }
        assert!(term > 0);
    }
}

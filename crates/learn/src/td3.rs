//! TD3 (Fujimoto et al. 2018; §2.8.4, Tables 6.10 / 6.14) with one actor and twin
//! critics shared by all agents, in the style of CleanRL's `td3_continuous_action.py`.
//!
//! **Discrete actions (the Table 5.1 reading).** The thesis's junction agents take "a
//! vector of size 2" from TD3. Here the actor outputs an `action_count`-vector in
//! `[-1, 1]` (tanh), exploration adds Gaussian noise to it, the critics learn Q of that
//! vector, and the env executes its **argmax**. The mask is not applied: an illegal
//! argmax is executed as the env's neutral action and penalised (§5.4.3), as for every
//! learner.
//!
//! Readable top to bottom:
//! 1. **Act**: before `learning_starts` agent-steps, uniform random vectors; after,
//!    `clip(μ(s) + N(0, σ), −1, 1)` (σ scaled by `exp(−c·p̄)` under Table 4.1 method 2;
//!    `+ c·action_pheromone` then clip under method 1). Execute the argmax.
//! 2. **Store** `(s, a, r, s', terminated)` per agent: `s'` is the next observation, the
//!    final one on truncation (bootstrapped), unused on termination.
//! 3. **Train** one gradient step per `train_every` agent-steps once learning started:
//!    target `y = r + γ(1 − d)·min(Q1'(s', ã), Q2'(s', ã))` with smoothed target action
//!    `ã = clip(μ'(s') + clip(N(0, σ̃), ±c̃), −1, 1)`; both critics on MSE; every
//!    `policy_delay` steps the actor on `−Q1(s, μ(s))` and Polyak updates of all targets.

use crate::buffer::ReplayBuffer;
use crate::config::{Algorithm, LearnConfig, PheromoneIntegration, Td3Config};
use crate::nn::{Activation, Adam, LayerInit, Mlp, MlpScratch, clip_scale};
use crate::policy::{Policy, argmax_with, pheromone_temperature};
use crate::train::{EpisodeTracker, Metrics};
use pherl_env_api::{EnvSpec, MultiAgentEnv, VecEnv};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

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
    zeros: Vec<f32>,
    // Minibatch scratch.
    idx: Vec<usize>,
    mb_actor: MlpScratch,
    mb_q1: MlpScratch,
    mb_q2: MlpScratch,
    y: Vec<f32>,
    d_q: Vec<f32>,
    d_in: Vec<f32>,
    d_a: Vec<f32>,
    actor_grads: Vec<f32>,
    q_grads: Vec<f32>,
    // Running sums for the iteration's metrics.
    sum_q_loss: f64,
    sum_actor_loss: f64,
    sum_q: f64,
    n_q: u64,
    n_actor: u64,
}

impl Td3 {
    /// A fresh learner for `spec` (PyTorch-default init, as CleanRL), from `rng`.
    pub fn new(spec: &EnvSpec, cfg: &LearnConfig, rng: &mut ChaCha8Rng) -> Self {
        let p = cfg.td3.clone();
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
        let c = match cfg.pheromone_integration {
            PheromoneIntegration::None => 0.0,
            _ => cfg.pheromone_scale,
        };
        Td3 {
            integration: cfg.pheromone_integration,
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
            zeros: vec![0.0; d],
            idx: vec![0; b],
            mb_actor: MlpScratch::new(&actor, b),
            mb_q1: MlpScratch::new(&critic, b),
            mb_q2: MlpScratch::new(&critic, b),
            y: vec![0.0; b],
            d_q: vec![0.0; b],
            d_in: vec![0.0; b * (d + a)],
            d_a: vec![0.0; b * a],
            actor_grads: vec![0.0; actor.num_params()],
            q_grads: vec![0.0; critic.num_params()],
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

    /// The current actor, acting greedily (argmax of its action vector).
    pub fn policy(&self) -> Policy {
        // The policy applies the scale only under method 1 (logit noise).
        Policy::new(
            Algorithm::Td3,
            self.actor.clone(),
            self.actor_params.clone(),
            self.neutral,
            self.integration,
            self.c,
        )
    }

    /// Collects up to `steps_per_iteration` agent-steps (fewer if `limit` is smaller),
    /// training as it goes.
    pub(crate) fn iteration<E: MultiAgentEnv>(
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
                while self.credit >= self.cfg.train_every {
                    self.credit -= self.cfg.train_every;
                    self.update(rng);
                }
                sgd_s += ts.elapsed().as_secs_f64();
            }
        }
        let nq = self.n_q.max(1) as f64;
        vec![
            ("agent_steps", collected as f64),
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
        self.actions.fill(self.neutral);
        for j in 0..rows {
            let (i, s) = self.rows[j];
            let out = &venv.outs()[i];
            let pher = &out.action_pheromone[s * a..(s + 1) * a];
            let x = &mut self.staged_act[j * a..(j + 1) * a];
            if random {
                x.iter_mut().for_each(|v| *v = rng.random_range(-1.0..=1.0));
            } else {
                let sigma = match self.integration {
                    PheromoneIntegration::Exploration => {
                        self.cfg.exploration_noise * pheromone_temperature(pher, self.c)
                    }
                    _ => self.cfg.exploration_noise,
                };
                let mu = &self.act.output(rows)[j * a..(j + 1) * a];
                for k in 0..a {
                    let eps: f32 = StandardNormal.sample(rng);
                    x[k] = (mu[k] + sigma * eps).clamp(-1.0, 1.0);
                }
            }
            if self.integration == PheromoneIntegration::LogitNoise {
                for k in 0..a {
                    x[k] = (x[k] + self.c * pher[k]).clamp(-1.0, 1.0);
                }
            }
            self.actions[i * n + s] = argmax_with(x, pher, 0.0) as u32;
            self.staged_obs[j * d..(j + 1) * d].copy_from_slice(&out.obs[s * d..(s + 1) * d]);
        }

        venv.step(&self.actions);
        episodes.observe(venv);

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
        // Target actions ã = clip(μ'(s') + clip(N(0, σ̃), ±c̃), −1, 1).
        let input = self.mb_actor.input_mut(b);
        for (j, &t) in self.idx.iter().enumerate() {
            input[j * d..(j + 1) * d].copy_from_slice(&self.replay.next_obs[t * d..(t + 1) * d]);
        }
        self.actor
            .forward(&self.actor_target, b, &mut self.mb_actor);
        let (sn, nc) = (self.cfg.target_noise, self.cfg.target_noise_clip);
        for j in 0..b {
            let next = &self.replay.next_obs[self.idx[j] * d..(self.idx[j] + 1) * d];
            let mu = &self.mb_actor.output(b)[j * a..(j + 1) * a];
            let row1 = &mut self.mb_q1.input_mut(b)[j * w..(j + 1) * w];
            row1[..d].copy_from_slice(next);
            for k in 0..a {
                let eps: f32 = StandardNormal.sample(rng);
                row1[d + k] = (mu[k] + (sn * eps).clamp(-nc, nc)).clamp(-1.0, 1.0);
            }
        }
        self.mb_q2.input_mut(b).copy_from_slice(self.mb_q1.input(b));
        let q1 = self.critic.forward(&self.q1_target, b, &mut self.mb_q1);
        let q2 = self.critic.forward(&self.q2_target, b, &mut self.mb_q2);
        let g = self.cfg.gamma;
        for j in 0..b {
            let t = self.idx[j];
            self.y[j] =
                self.replay.rewards[t] + g * (1.0 - self.replay.terminated[t]) * q1[j].min(q2[j]);
        }
    }

    /// Mean squared TD error of critic `which` (1 or 2) on the sampled batch and, when
    /// `grads`, its gradient in `q_grads`.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn critic_loss(&mut self, which: u8, grads: bool) -> f64 {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = d + a;
        let (params, scratch) = if which == 1 {
            (&self.q1_params, &mut self.mb_q1)
        } else {
            (&self.q2_params, &mut self.mb_q2)
        };
        let input = scratch.input_mut(b);
        for (j, &t) in self.idx.iter().enumerate() {
            input[j * w..j * w + d].copy_from_slice(&self.replay.obs[t * d..(t + 1) * d]);
            input[j * w + d..(j + 1) * w].copy_from_slice(&self.replay.actions[t * a..(t + 1) * a]);
        }
        let q = self.critic.forward(params, b, scratch);
        let mut loss = 0.0f64;
        for j in 0..b {
            let e = q[j] - self.y[j];
            loss += (e * e) as f64;
            self.d_q[j] = 2.0 * e / b as f32;
            self.sum_q += q[j] as f64 / b as f64 / 2.0;
        }
        if grads {
            self.q_grads.fill(0.0);
            self.critic
                .backward(params, b, scratch, &self.d_q, Some(&mut self.q_grads), None);
        }
        loss / b as f64
    }

    /// Actor loss `−mean Q1(s, μ(s))` on the sampled batch and, when `grads`, its
    /// gradient in `actor_grads` (through Q1's input gradient).
    pub(crate) fn actor_loss(&mut self, grads: bool) -> f64 {
        let (d, a, b) = (self.obs_dim, self.n_actions, self.cfg.batch_size);
        let w = d + a;
        let input = self.mb_actor.input_mut(b);
        for (j, &t) in self.idx.iter().enumerate() {
            input[j * d..(j + 1) * d].copy_from_slice(&self.replay.obs[t * d..(t + 1) * d]);
        }
        self.actor
            .forward(&self.actor_params, b, &mut self.mb_actor);
        let qin = self.mb_q1.input_mut(b);
        for j in 0..b {
            qin[j * w..j * w + d].copy_from_slice(&self.mb_actor.input(b)[j * d..(j + 1) * d]);
            qin[j * w + d..(j + 1) * w]
                .copy_from_slice(&self.mb_actor.output(b)[j * a..(j + 1) * a]);
        }
        let q = self.critic.forward(&self.q1_params, b, &mut self.mb_q1);
        let loss = -q.iter().map(|&v| v as f64).sum::<f64>() / b as f64;
        if grads {
            self.d_q.fill(-1.0 / b as f32);
            self.critic.backward(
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
            self.actor_grads.fill(0.0);
            self.actor.backward(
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

    /// One gradient step of both critics and, every `policy_delay` steps, of the actor
    /// and the targets.
    pub(crate) fn update(&mut self, rng: &mut ChaCha8Rng) {
        self.sample_batch(rng);
        let clip = self.cfg.max_grad_norm;
        let l1 = self.critic_loss(1, true);
        let s = clip_scale(&[&self.q_grads], clip);
        self.q1_opt.step(&mut self.q1_params, &self.q_grads, s);
        let l2 = self.critic_loss(2, true);
        let s = clip_scale(&[&self.q_grads], clip);
        self.q2_opt.step(&mut self.q2_params, &self.q_grads, s);
        self.sum_q_loss += l1 + l2;
        self.n_q += 1;
        self.updates += 1;
        if self.updates % self.cfg.policy_delay as u64 == 0 {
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
        let env = Corridor::new(3, 4, 1, 20);
        let mut cfg = LearnConfig::new(Algorithm::Td3);
        cfg.num_envs = 2;
        cfg.td3.hidden = vec![6, 5];
        cfg.td3.activation = Activation::Tanh; // smooth, for finite differences
        cfg.td3.batch_size = 16;
        cfg.td3.buffer_size = 1000;
        cfg.td3.learning_starts = 20;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut td3 = Td3::new(env.spec(), &cfg, &mut rng);
        let mut venv = VecEnv::new(vec![env.clone(), env], 1, 1).unwrap();
        venv.reset();
        let mut tr = EpisodeTracker::new(2);
        td3.iteration(&mut venv, &mut rng, &mut tr, 60);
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
        let (mut td3, mut rng) = tiny();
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

//! Hooks for `pherl-bench`'s `benches/learn.rs` (and its `learning_diag` example):
//! learners on synthetic data at a scenario's shapes, so the SGD hot paths can be timed
//! without an environment. They reach into the learners' internals, so they stay in this
//! crate, compiled only with the `bench` feature. Not a stable API.

use crate::config::new_learner;
use crate::config::{Algorithm, LearnConfig};
use crate::dqn::Dqn;
use crate::learner::Learner;
use crate::ppo::Ppo;
use crate::rollout::{EpisodeTracker, Metrics};
use crate::td3::Td3;
use pherl_env_api::{BoxSpace, EnvSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn spec(obs_dim: usize, actions: usize, slots: usize) -> EnvSpec {
    EnvSpec {
        observation: BoxSpace {
            low: vec![-1.0; obs_dim],
            high: vec![1.0; obs_dim],
            names: (0..obs_dim).map(|i| format!("x{i}")).collect(),
        },
        action_count: actions,
        action_names: (0..actions).map(|i| format!("a{i}")).collect(),
        neutral_action: 0,
        num_slots: slots,
        max_steps: 1000,
    }
}

/// PPO with a full synthetic train batch.
pub struct PpoBench {
    ppo: Ppo,
    rng: ChaCha8Rng,
    n_mb: usize,
    next: usize,
}

impl PpoBench {
    /// PPO at `cfg` (its `ppo` section) for observations of `obs_dim` and `actions`.
    pub fn new(cfg: &LearnConfig, obs_dim: usize, actions: usize, slots: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut ppo = Ppo::new(
            &spec(obs_dim, actions, slots),
            &cfg.ppo,
            &cfg.context(),
            &mut rng,
        );
        let n = cfg.ppo.train_batch_size;
        let lp = -(actions as f32).ln();
        let mask = vec![true; actions];
        let pher = vec![0.0; actions];
        let logp_all = vec![lp; actions];
        for t in 0..n {
            let obs: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            let row = ppo.buf.push(
                &obs,
                &mask,
                &pher,
                1.0,
                rng.random_range(0..actions as u32),
                lp,
                &logp_all,
                0.0,
            );
            ppo.buf.rewards[row] = rng.random_range(-1.0..1.0);
            if t % 50 == 49 {
                ppo.buf.terminal[row] = true;
            } else {
                ppo.buf.next[row] = row as u32 + 1;
            }
        }
        ppo.buf.next[n - 1] = crate::gae::NO_NEXT;
        ppo.buf.finish(0.99, 1.0, true);
        ppo.set_identity_perm();
        PpoBench {
            ppo,
            rng,
            n_mb: n / cfg.ppo.minibatch_size,
            next: 0,
        }
    }

    /// One minibatch: forward, loss, backward, Adam (the PPO hot loop body).
    pub fn minibatch_update(&mut self) -> f64 {
        let mb = self.ppo.minibatch_size();
        let s = self.ppo.sgd_step(self.next * mb);
        self.next = (self.next + 1) % self.n_mb;
        let _ = &mut self.rng;
        s
    }

    /// `n` minibatch updates inside the SGD pool, as the training loop runs them; the sum
    /// of their losses.
    pub fn minibatch_updates(&mut self, n: usize) -> f64 {
        let par = self.ppo.par.clone();
        par.install(|| (0..n).map(|_| self.minibatch_update()).sum())
    }

    /// Threads each minibatch update runs on (actor ‖ critic: 1 or 2).
    pub fn sgd_threads(&self) -> usize {
        self.ppo.sgd_threads()
    }

    /// One batched forward of policy and value for `rows` agents (acting).
    pub fn act_forward(&mut self, rows: usize) -> f32 {
        self.ppo.forward_rows(rows)
    }
}

/// TD3 with a synthetic replay buffer.
pub struct Td3Bench {
    td3: Td3,
    rng: ChaCha8Rng,
}

impl Td3Bench {
    /// TD3 at `cfg` (its `td3` section), replay filled with `fill` random transitions.
    pub fn new(cfg: &LearnConfig, obs_dim: usize, actions: usize, fill: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut td3 = Td3::new(
            &spec(obs_dim, actions, 4),
            &cfg.td3,
            &cfg.context(),
            &mut rng,
        );
        for _ in 0..fill {
            let o: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            let a: Vec<f32> = (0..actions).map(|_| rng.random_range(-1.0..1.0)).collect();
            let o2: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            td3.replay.push(
                &o,
                &a,
                rng.random_range(-1.0..1.0),
                &o2,
                rng.random_bool(0.05),
            );
        }
        Td3Bench { td3, rng }
    }

    /// One TD3 gradient step (both critics; actor and targets every `policy_delay`).
    pub fn update(&mut self) {
        self.td3.update(&mut self.rng);
    }

    /// `n` gradient steps inside the SGD pool, as the training loop runs them.
    pub fn updates(&mut self, n: usize) {
        let par = self.td3.par.clone();
        par.install(|| (0..n).for_each(|_| self.update()));
    }

    /// Threads each update runs on (critic 1 ‖ critic 2: 1 or 2).
    pub fn sgd_threads(&self) -> usize {
        self.td3.sgd_threads()
    }
}

/// DQN with a synthetic replay buffer (actions uniform, next states all legal).
pub struct DqnBench {
    dqn: Dqn,
    rng: ChaCha8Rng,
}

impl DqnBench {
    /// DQN at `cfg` (its `dqn` section), replay filled with `fill` random transitions.
    pub fn new(cfg: &LearnConfig, obs_dim: usize, actions: usize, fill: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut dqn = Dqn::new(
            &spec(obs_dim, actions, 4),
            &cfg.dqn,
            &cfg.context(),
            &mut rng,
        );
        for _ in 0..fill {
            let o: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut a = vec![1.0f32; 1 + actions];
            a[0] = rng.random_range(0..actions) as f32;
            let o2: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            dqn.replay.push(
                &o,
                &a,
                rng.random_range(-1.0..1.0),
                &o2,
                rng.random_bool(0.05),
            );
        }
        DqnBench { dqn, rng }
    }

    /// `n` gradient steps inside the SGD pool, as the training loop runs them.
    pub fn updates(&mut self, n: usize) {
        let par = self.dqn.par.clone();
        par.install(|| (0..n).for_each(|_| self.dqn.update(&mut self.rng)));
    }

    /// Threads each update runs on (1 or 2: the two forwards of `s'` in parallel).
    pub fn sgd_threads(&self) -> usize {
        self.dqn.par.threads()
    }
}

/// DQN at its defaults (TD3's Table 6.10 budget values) at 64×64.
pub fn intersection_dqn() -> LearnConfig {
    LearnConfig::new(Algorithm::Dqn)
}

/// The thesis's highway PPO config (Table 6.6) at 64×64.
pub fn highway_ppo() -> LearnConfig {
    LearnConfig::new(Algorithm::Ppo)
}

/// The thesis's intersection TD3 config (Table 6.10) at 64×64.
pub fn intersection_td3() -> LearnConfig {
    LearnConfig::new(Algorithm::Td3)
}

/// A learner stepped one iteration at a time on fixed env copies (no segments, no
/// files): for diagnostics that evaluate between iterations (`examples/learning_diag`).
pub struct Stepper<E: pherl_env_api::MultiAgentEnv> {
    learner: Box<dyn Learner<E>>,
    venv: pherl_env_api::VecEnv<E>,
    rng: ChaCha8Rng,
    tracker: EpisodeTracker,
}

impl<E: pherl_env_api::MultiAgentEnv> Stepper<E> {
    /// `cfg.algorithm` on `envs` (reset with base seed `cfg.seed`), initialised from
    /// `cfg.seed` as [`crate::train()`] does.
    pub fn new(envs: Vec<E>, cfg: &LearnConfig) -> Self {
        let n = envs.len();
        let spec = envs[0].spec().clone();
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let learner = new_learner::<E>(&spec, cfg, &mut rng);
        let mut venv = pherl_env_api::VecEnv::new(envs, cfg.seed ^ 0xD1A6, 1).expect("same specs");
        venv.reset();
        Stepper {
            learner,
            venv,
            rng,
            tracker: EpisodeTracker::new(n),
        }
    }

    /// One learner iteration; its named metrics.
    pub fn iteration(&mut self) -> Metrics {
        let m = self
            .learner
            .iteration(&mut self.venv, &mut self.rng, &mut self.tracker, u64::MAX);
        let _ = self.tracker.take();
        m
    }

    /// The current greedy policy.
    pub fn policy(&self) -> crate::Policy {
        self.learner.policy()
    }

    /// The env copies.
    pub fn venv(&self) -> &pherl_env_api::VecEnv<E> {
        &self.venv
    }
}

/// The matrix kernel's speed at each product a TD3 update runs at the thesis's shapes
/// (batch 512, 64 × 64 hidden layers, the intersection's 9 + 2 inputs): microseconds
/// and GMAC/s per call, the best of `reps` repetitions (the least disturbed on a shared
/// machine), plus the backward pass's 512 × 64 transpose. One line each on stdout.
pub fn kernel_shapes(reps: usize) {
    use crate::nn::kernel::{Init, gemm, gemm_at, transpose};
    use std::time::Instant;
    // (name, rows, k, n, Aᵀ form): C (rows × n) = A (rows × k) · B (k × n).
    let shapes: [(&str, usize, usize, usize, bool); 9] = [
        ("forward, first layer 512x11x64", 512, 11, 64, false),
        ("forward, hidden layer 512x64x64", 512, 64, 64, false),
        ("forward, critic output 512x64x1", 512, 64, 1, false),
        ("forward, actor output 512x64x2", 512, 64, 2, false),
        ("weight grad, hidden 64x512x64", 64, 512, 64, false),
        ("weight grad, first 11x512x64", 11, 512, 64, false),
        ("weight grad, output 64x512x1 (Aᵀ)", 64, 512, 1, true),
        ("input grad, hidden 512x64x64", 512, 64, 64, false),
        ("input grad, output 512x1x64", 512, 1, 64, false),
    ];
    for (name, rows, k, n, at) in shapes {
        let a: Vec<f32> = (0..rows * k).map(|i| (i % 7) as f32 * 0.1).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
        let mut c = vec![0.0f32; rows * n];
        let bias = vec![0.5f32; n];
        let calls = (20_000_000 / (rows * k * n)).max(1);
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t = Instant::now();
            for _ in 0..calls {
                if at {
                    gemm_at(&a, &b, &mut c, rows, k, n, Init::Accumulate);
                } else {
                    gemm(&a, &b, &mut c, rows, k, n, Init::Bias(&bias));
                }
                std::hint::black_box(&mut c);
            }
            best = best.min(t.elapsed().as_secs_f64() / calls as f64);
        }
        let gmac = (rows * k * n) as f64 / best / 1e9;
        println!("{name:36} {:9.2} us {gmac:7.1} GMAC/s", best * 1e6);
    }
    let x: Vec<f32> = (0..512 * 64).map(|i| i as f32).collect();
    let mut xt = vec![0.0f32; 512 * 64];
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        for _ in 0..100 {
            transpose(&x, &mut xt, 512, 64);
            std::hint::black_box(&mut xt);
        }
        best = best.min(t.elapsed().as_secs_f64() / 100.0);
    }
    println!("{:36} {:9.2} us", "transpose 512x64", best * 1e6);
}

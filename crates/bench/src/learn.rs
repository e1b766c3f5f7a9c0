//! SGD updates per second of each learner at the thesis's shapes (`pherl bench learn`),
//! on 1 and 2 threads, beside the agent-steps per second of its scenario's env, so that
//! the split of a 1M-agent-step run between SGD and simulation is visible.
//!
//! - PPO, Table 6.6, the highway's shapes (obs 6, 3 actions, 64×64 tanh, minibatch 128):
//!   one update is one minibatch (forward, loss, backward, Adam); a run does
//!   `sgd_iters / minibatch_size` of them per agent-step (30 / 128: 234k per 1M).
//! - TD3, Table 6.10, the intersection's shapes (obs 9, 2 actions, 64×64 ReLU, batch
//!   512): one update is both critics' step plus, every `policy_delay`-th, the actor's
//!   and the targets'; a run does `(1M − learning_starts) / train_every` of them.
//! - PPO at the junctions' shapes (obs 9, 2 actions), Table 6.6's config otherwise.
//! - DQN at its defaults, the same shapes and budget values as TD3 (batch 512, replay
//!   ratio 16): one update is a forward of `s'` on the online and target networks, and
//!   a forward, backward and Adam step on `s`; as many per run as TD3's.

use std::time::Instant;

use pherl_learn::bench_support::{
    DqnBench, PpoBench, Td3Bench, highway_ppo, intersection_dqn, intersection_td3,
};

use crate::env::process_cpu_seconds;

/// Result of one learner case on one thread count.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnBenchResult {
    /// Case name, e.g. `ppo-highway-mb128`.
    pub case: String,
    /// SGD threads (the learner's `threads`).
    pub threads: usize,
    /// Updates per second (wall).
    pub updates_per_sec: f64,
    /// Updates per second per core: `updates_per_sec / threads`.
    pub updates_per_sec_per_core: f64,
    /// Updates per CPU-second of the process (`None` without `/proc/self/stat`).
    pub updates_per_cpu_sec: Option<f64>,
    /// Updates a run of 1M agent-steps does at the thesis's config.
    pub updates_per_million_agent_steps: f64,
    /// Seconds of SGD in such a run at this rate.
    pub sgd_seconds_per_million: f64,
    /// The scenario case of `pherl bench env` whose agent-steps this learner trains on.
    pub env_case: &'static str,
}

/// Times `f(batch)` (which runs `batch` updates) for at least `min_seconds`.
fn time(min_seconds: f64, batch: usize, mut f: impl FnMut(usize)) -> (f64, Option<f64>) {
    f(batch); // warm-up
    let cpu0 = process_cpu_seconds();
    let t0 = Instant::now();
    let mut n = 0usize;
    while n == 0 || t0.elapsed().as_secs_f64() < min_seconds {
        f(batch);
        n += batch;
    }
    let s = t0.elapsed().as_secs_f64();
    let cpu = match (cpu0, process_cpu_seconds()) {
        (Some(a), Some(b)) if b > a => Some(n as f64 / (b - a)),
        _ => None,
    };
    (n as f64 / s, cpu)
}

/// PPO, TD3 and DQN on 1 and 2 threads, each for at least `min_seconds`.
pub fn run_learn_benchmarks(min_seconds: f64) -> Vec<LearnBenchResult> {
    let mut out = Vec::new();
    for threads in [1, 2] {
        let mut cfg = highway_ppo();
        cfg.threads = threads;
        let per_m = 1e6 * cfg.ppo.sgd_iters as f64 / cfg.ppo.minibatch_size as f64;
        let mut b = PpoBench::new(&cfg, 6, 3, 20);
        let t = b.sgd_threads();
        let (rate, cpu) = time(min_seconds, 100, |n| {
            std::hint::black_box(b.minibatch_updates(n));
        });
        out.push(result(
            "ppo-highway-mb128",
            t,
            rate,
            cpu,
            per_m,
            "highway-3l-1000m-100a/single",
        ));
    }
    // Discrete PPO with parameter sharing (IPPO) at the junctions' shapes (obs 9,
    // 2 actions), Table 6.6's config otherwise: to compare with TD3 per agent-step.
    for threads in [1, 2] {
        let mut cfg = highway_ppo();
        cfg.threads = threads;
        let per_m = 1e6 * cfg.ppo.sgd_iters as f64 / cfg.ppo.minibatch_size as f64;
        let mut b = PpoBench::new(&cfg, 9, 2, 20);
        let t = b.sgd_threads();
        let (rate, cpu) = time(min_seconds, 100, |n| {
            std::hint::black_box(b.minibatch_updates(n));
        });
        out.push(result(
            "ppo-intersection-mb128",
            t,
            rate,
            cpu,
            per_m,
            "intersection-100a/single",
        ));
    }
    for threads in [1, 2] {
        let mut cfg = intersection_td3();
        cfg.threads = threads;
        let per_m = (1e6 - cfg.td3.learning_starts as f64) / cfg.td3.train_every as f64;
        let mut b = Td3Bench::new(&cfg, 9, 2, 20_000);
        let t = b.sgd_threads();
        let (rate, cpu) = time(min_seconds, 20, |n| b.updates(n));
        out.push(result(
            "td3-intersection-b512",
            t,
            rate,
            cpu,
            per_m,
            "intersection-100a/single",
        ));
    }
    for threads in [1, 2] {
        let mut cfg = intersection_dqn();
        cfg.threads = threads;
        let per_m = (1e6 - cfg.dqn.learning_starts as f64) / cfg.dqn.train_every as f64;
        let mut b = DqnBench::new(&cfg, 9, 2, 20_000);
        let t = b.sgd_threads();
        let (rate, cpu) = time(min_seconds, 20, |n| b.updates(n));
        out.push(result(
            "dqn-intersection-b512",
            t,
            rate,
            cpu,
            per_m,
            "intersection-100a/single",
        ));
    }
    out
}

fn result(
    case: &str,
    threads: usize,
    rate: f64,
    cpu: Option<f64>,
    per_m: f64,
    env_case: &'static str,
) -> LearnBenchResult {
    LearnBenchResult {
        case: case.to_string(),
        threads,
        updates_per_sec: rate,
        updates_per_sec_per_core: rate / threads as f64,
        updates_per_cpu_sec: cpu,
        updates_per_million_agent_steps: per_m,
        sgd_seconds_per_million: per_m / rate,
        env_case,
    }
}

//! Learners reach the known optimum of tiny toy envs within a few thousand agent-steps.

mod common;
use common::*;
use pherl_env_api::{MultiAgentEnv, StepOut};
use pherl_learn::ppo::Ppo;
use pherl_learn::td3::Td3;
use pherl_learn::toy::{Bandit, Corridor};
use pherl_learn::{Algorithm, LearnConfig, Policy, load_policy, run_episode, train};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Greedy reward of the untrained policy `train` starts from (same seed, same init), to
/// show that reaching the optimum took learning.
fn untrained_reward<E: MultiAgentEnv>(env: &mut E, cfg: &LearnConfig) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut policy: Policy = match cfg.algorithm {
        Algorithm::Ppo => Ppo::new(env.spec(), cfg, &mut rng).policy(),
        Algorithm::Td3 => Td3::new(env.spec(), cfg, &mut rng).policy(),
    };
    run_episode(env, &mut policy, pherl_learn::eval_seed(cfg.seed, 0)).reward
}

/// The greedy policy in `dir` pulls arm 1 for every agent of a bandit.
fn assert_bandit_solved(dir: &std::path::Path, env: &mut Bandit) {
    let mut policy = load_policy(dir, "bandit", env.spec()).unwrap();
    let mut out = StepOut::new(env.spec());
    env.reset(123, &mut out);
    let mut actions = vec![0; env.spec().num_slots];
    policy.act(&out, &mut actions);
    assert!(
        actions.iter().all(|&a| a == 1),
        "greedy actions {actions:?}"
    );
}

/// Trains `cfg` on the 4-agent bandit for 2000 agent-steps: the untrained policy is below
/// 90 % of the optimum, the best evaluation above 95 %, and the greedy policy pulls arm 1.
fn assert_learns_bandit(name: &str, mut cfg: LearnConfig) {
    let dir = tmp_dir(name);
    cfg.total_steps = 2000;
    cfg.eval_every = 1000;
    let make = |_| Bandit::new(4, 8, true, 0.2);
    let opt = make(0).optimal_return() as f64;
    assert!(untrained_reward(&mut make(0), &cfg) < 0.9 * opt);
    let s = train(make, &cfg, &dir, "bandit", quiet()).unwrap();
    let best = s.best_eval_reward.unwrap();
    assert!(best > 0.95 * opt, "best eval {best}");
    assert_bandit_solved(&dir, &mut make(0));
}

fn corridor(_: usize) -> Corridor {
    Corridor::new(4, 6, 2, 40)
}

/// Trains `cfg` on the corridor for 6000 agent-steps: the untrained policy is at least 0.5
/// below the optimal return, the best evaluation reaches it.
fn assert_learns_corridor(name: &str, mut cfg: LearnConfig) {
    let dir = tmp_dir(name);
    cfg.total_steps = 6000;
    cfg.eval_every = 1000;
    let opt = corridor(0).optimal_return() as f64;
    assert!(untrained_reward(&mut corridor(0), &cfg) < opt - 0.5);
    let s = train(corridor, &cfg, &dir, "corridor", quiet()).unwrap();
    let best = s.best_eval_reward.unwrap();
    assert!(
        (best - opt).abs() < 1e-4,
        "best eval {best}, optimum {opt}; {:?}",
        s.evaluations
    );
}

#[test]
fn ppo_solves_the_bandit() {
    assert_learns_bandit("ppo-bandit", small_ppo());
}

#[test]
fn td3_solves_the_bandit() {
    let mut cfg = small_td3();
    cfg.seed = 1; // seed 0 happens to start on arm 1
    assert_learns_bandit("td3-bandit", cfg);
}

#[test]
fn ppo_walks_the_corridor_optimally() {
    assert_learns_corridor("ppo-corridor", small_ppo());
}

#[test]
fn td3_walks_the_corridor_optimally() {
    let mut cfg = small_td3();
    cfg.td3.gamma = 0.9;
    assert_learns_corridor("td3-corridor", cfg);
}

#[test]
fn table_4_1_methods_1_and_2_train_with_both_learners() {
    use pherl_learn::PheromoneIntegration::{Exploration, LogitNoise};
    for (base, name) in [(small_ppo(), "ppo"), (small_td3(), "td3")] {
        for method in [LogitNoise, Exploration] {
            let mut cfg = base.clone();
            cfg.pheromone_integration = method;
            cfg.pheromone_scale = 0.5;
            cfg.total_steps = 800;
            cfg.eval_every = 800;
            let dir = tmp_dir(&format!("method-{name}-{method:?}"));
            let s = train(corridor, &cfg, &dir, "corridor", quiet()).unwrap();
            assert!(
                s.evaluations[0].mean_reward.is_finite(),
                "{name} {method:?}"
            );
            let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
            assert!(
                csv.lines().count() >= 2
                    && std::fs::read_to_string(dir.join("metrics.jsonl"))
                        .unwrap()
                        .lines()
                        .count()
                        >= 1
            );
        }
    }
}

#[test]
fn stochastic_evaluation_samples_reproducibly() {
    // One short PPO iteration: the policy is still stochastic, so sampled evaluation
    // differs from greedy evaluation, and two runs with the same seed agree exactly.
    let run = |stochastic: bool, tag: &str| {
        let mut cfg = small_ppo();
        cfg.total_steps = 256;
        cfg.eval_every = 256;
        cfg.eval_episodes = 4;
        cfg.eval_stochastic = stochastic;
        let dir = tmp_dir(&format!("eval-stoch-{tag}"));
        train(corridor, &cfg, &dir, "corridor", quiet())
            .unwrap()
            .evaluations[0]
            .mean_reward
    };
    let (a, b, g) = (run(true, "a"), run(true, "b"), run(false, "g"));
    assert_eq!(a, b, "same seed, same sampled evaluation");
    assert_ne!(a, g, "sampled {a} vs greedy {g}");
}

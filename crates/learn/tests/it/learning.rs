//! Learners reach the known optimum of tiny toy envs within a few thousand agent-steps.

use crate::common;
use common::*;
use pherl_env_api::{MultiAgentEnv, StepOut};
use pherl_learn::toy::{Bandit, Corridor, Crossing};
use pherl_learn::{LearnConfig, Policy, evaluate_episode, load_policy, train};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Greedy reward of the untrained policy `train` starts from (same seed, same init), to
/// show that reaching the optimum took learning.
fn untrained_reward<E: MultiAgentEnv>(env: &mut E, cfg: &LearnConfig) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut policy: Policy = pherl_learn::new_learner::<E>(env.spec(), cfg, &mut rng).policy();
    evaluate_episode(env, &mut policy, pherl_learn::eval_seed(cfg.seed, 0)).reward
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

/// Trains `cfg` on the 4-agent bandit for 2000 agent-steps on each of the seeds 0–4: the
/// best evaluation is above 95 % of the optimum and the greedy policy pulls arm 1 on every
/// seed, and the untrained policy is below 90 % of it on at least three of them (a seed
/// whose initial network already pulls arm 1 shows nothing about learning).
fn assert_learns_bandit(name: &str, mut cfg: LearnConfig) {
    cfg.total_steps = 2000;
    cfg.eval_every = 1000;
    let make = |_| Bandit::new(4, 8, true, 0.2);
    let opt = make(0).optimal_return() as f64;
    let mut started_below = 0;
    for seed in 0..5 {
        cfg.seed = seed;
        let dir = tmp_dir(&format!("{name}-{seed}"));
        if untrained_reward(&mut make(0), &cfg) < 0.9 * opt {
            started_below += 1;
        }
        let s = train(make, &cfg, &dir, "bandit", quiet()).unwrap();
        let best = s.best_eval_reward.unwrap();
        assert!(best > 0.95 * opt, "seed {seed}: best eval {best}");
        assert_bandit_solved(&dir, &mut make(0));
    }
    assert!(
        started_below >= 3,
        "only {started_below} of 5 seeds started below 90 % of the optimum"
    );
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
    assert_learns_bandit("td3-bandit", small_td3());
}

#[test]
fn dqn_solves_the_bandit() {
    assert_learns_bandit("dqn-bandit", small_dqn());
}

#[test]
fn dqn_walks_the_corridor_optimally() {
    let mut cfg = small_dqn();
    cfg.dqn.gamma = 0.9;
    assert_learns_corridor("dqn-corridor", cfg);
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

/// The greedy action of slot 0 of the policy in `dir` on the corridor's first step (cell 0:
/// `stay` and `right` legal, `left` masked) with its `action_pheromone` row set to `row`.
fn greedy_action_with_pheromone(dir: &std::path::Path, row: [f32; 3]) -> u32 {
    let mut env = corridor(0);
    let mut policy = load_policy(dir, "corridor", env.spec()).unwrap();
    let mut out = StepOut::new(env.spec());
    env.reset(7, &mut out);
    assert!(out.active[0] && !out.action_mask[2]);
    out.action_pheromone[..3].copy_from_slice(&row);
    let mut actions = vec![0; env.spec().num_slots];
    policy.act(&out, &mut actions);
    actions[0]
}

/// Table 4.1's learner-side methods train with both learners, and act as specified: under
/// method 1 (`logit_noise`) with a large `c` the greedy action is the legal action of the
/// highest pheromone, whatever the network says (for PPO the highest legal one); under method 2 (`exploration`) the
/// pheromone only scales exploration, so the greedy action does not depend on it.
#[test]
fn table_4_1_methods_1_and_2_train_with_both_learners() {
    use pherl_learn::PheromoneIntegration::{Exploration, LogitNoise};
    let (stay, right, left) = ([1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]);
    for (base, name) in [(small_ppo(), "ppo"), (small_td3(), "td3")] {
        for method in [LogitNoise, Exploration] {
            let mut cfg = base.clone();
            cfg.pheromone_integration = method;
            cfg.pheromone_scale = 20.0;
            cfg.total_steps = 800;
            cfg.eval_every = 800;
            let dir = tmp_dir(&format!("method-{name}-{method:?}"));
            let s = train(corridor, &cfg, &dir, "corridor", quiet()).unwrap();
            assert!(
                s.evaluations[0].mean_reward.is_finite(),
                "{name} {method:?}"
            );
            let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
            let jsonl = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
            assert!(csv.lines().count() >= 2 && jsonl.lines().count() >= 1);
            let a = |row| greedy_action_with_pheromone(&dir, row);
            if name == "ppo" {
                assert_ne!(a(left), 2, "ppo {method:?}: a masked action");
            }
            if method == LogitNoise {
                // TD3's argmax does not apply the mask (the env executes an illegal
                // action as neutral; `td3`'s module doc), so its pheromone wins there too.
                let l = if name == "td3" { 2 } else { a(left) };
                assert_eq!(
                    (a(stay), a(right), a(left)),
                    (0, 1, l),
                    "{name}: greedy follows c·pheromone"
                );
            } else {
                assert_eq!(a(stay), a(right), "{name}: greedy ignores the pheromone");
            }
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

/// The greedy actions of the policy in `dir` in each of [`Crossing`]'s four situations
/// (free, foe, committed, held).
fn crossing_actions(dir: &std::path::Path) -> Vec<u32> {
    let env = Crossing::new(1, 20);
    let mut policy = pherl_learn::load_policy_file(
        &dir.join(pherl_learn::checkpoint::CHECKPOINT_FILE),
        "crossing",
        env.spec(),
    )
    .unwrap();
    let mut out = StepOut::new(env.spec());
    out.active[0] = true;
    (0..4)
        .map(|sit| {
            out.obs.fill(0.0);
            out.obs[sit] = 1.0;
            // `yield` is legal when free or at a foe, masked when committed or held.
            out.action_mask[..2].copy_from_slice(&[sit < 2, true]);
            let mut a = [1u32];
            policy.act(&out, &mut a);
            a[0]
        })
        .collect()
}

/// TD3 learns the non-constant optimum of [`Crossing`] (yield exactly at a foe) on every
/// one of five seeds, with the default discrete TD3 (see `td3`'s module doc: TD3 as
/// published ends on the constant always-`go` on 3 of the seeds 0–5). The metrics log
/// each action's share per iteration.
#[test]
fn td3_learns_the_non_constant_crossing_optimum_on_every_seed() {
    for seed in 0..5 {
        let mut cfg = small_td3();
        cfg.seed = seed;
        cfg.total_steps = 4000;
        cfg.eval_every = 1000;
        cfg.early_stop_patience = 0;
        cfg.td3.epsilon_decay_steps = 2000;
        let dir = tmp_dir(&format!("td3-crossing-{seed}"));
        let make = |_| Crossing::new(4, 20);
        let s = train(make, &cfg, &dir, "crossing", quiet()).unwrap();
        assert_eq!(
            crossing_actions(&dir),
            vec![1, 0, 1, 1],
            "seed {seed}: greedy actions (free, foe, committed, held); {:?}",
            s.evaluations
        );
        // Its evaluation beats what the best constant policy can expect by far.
        let konst = Crossing::BEST_CONSTANT_PER_STEP as f64 * 4.0 * 20.0;
        let best = s.best_eval_reward.unwrap();
        assert!(
            best > konst + 20.0,
            "seed {seed}: {best} vs constant {konst}"
        );
        if seed == 0 {
            let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
            let mut lines = csv.lines();
            let header: Vec<&str> = lines.next().unwrap().split(',').collect();
            let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
            let (d, y, g, e) = (
                col("decisions"),
                col("share_yield"),
                col("share_go"),
                col("epsilon"),
            );
            for line in lines {
                let v: Vec<f64> = line
                    .split(',')
                    .map(|c| c.parse().unwrap_or(f64::NAN))
                    .collect();
                assert!(v[d] > 0.0 && (v[y] + v[g] - 1.0).abs() < 1e-9, "{line}");
                assert!((0.0..=1.0).contains(&v[e]));
            }
        }
    }
}

/// DQN learns the non-constant optimum of [`Crossing`] (yield exactly at a foe) on every
/// one of five seeds, and its greedy policy never takes a masked action.
#[test]
fn dqn_learns_the_non_constant_crossing_optimum_on_every_seed() {
    for seed in 0..5 {
        let mut cfg = small_dqn();
        cfg.seed = seed;
        cfg.total_steps = 4000;
        cfg.eval_every = 1000;
        cfg.early_stop_patience = 0;
        cfg.dqn.epsilon_decay_steps = 2000;
        let dir = tmp_dir(&format!("dqn-crossing-{seed}"));
        let make = |_| Crossing::new(4, 20);
        let s = train(make, &cfg, &dir, "crossing", quiet()).unwrap();
        assert_eq!(
            crossing_actions(&dir),
            vec![1, 0, 1, 1],
            "seed {seed}: greedy actions (free, foe, committed, held); {:?}",
            s.evaluations
        );
        let konst = Crossing::BEST_CONSTANT_PER_STEP as f64 * 4.0 * 20.0;
        let best = s.best_eval_reward.unwrap();
        assert!(
            best > konst + 20.0,
            "seed {seed}: {best} vs constant {konst}"
        );
    }
}

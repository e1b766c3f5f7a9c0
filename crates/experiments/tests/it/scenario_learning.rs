//! Learning evidence on the thesis's scenarios (short budgets, fixed seeds): the policy
//! `train()` saves is evaluated greedily on held-out episode seeds and compared with a
//! policy choosing uniformly among the legal actions on the same seeds, on the summed
//! episode reward and on the mean travel time from the simulator's trip records.
//!
//! What each scenario can show is limited by its reward and physics (measured with
//! `pherl-bench`'s `examples/learning_diag`; numbers in the doc of each test):
//! - **single intersection, TD3**: with eq. 6.7's weights a slower policy earns *more*
//!   reward (every step pays `exp(−βMAD) − 0.1 ≈ +0.8`), so "higher reward" and "lower
//!   travel time" contradict each other; the test raises the step penalty to −2 (config
//!   only) so that reward favours finishing. TD3 with Table 6.10's values then learns to
//!   take right of way and beats random on both by wide margins.
//! - **small highway, PPO**: uniform random lane changing is already as fast as any
//!   policy here (lane changes cost nothing in the simulator and random agents never stay
//!   stuck behind the blockage), so the only thing to learn is to leave the blocked lane
//!   in time. The test uses the IRL variant (no pheromone in observation or reward: eq.
//!   6.6's −1 per step, the time signal the learner can act on) and masks unsafe lane
//!   changes (`mask_unsafe_lane_changes: true`, the default). With eq. 6.6's MAD term the
//!   reward comparison with random is not a learning test on 2 lanes: see the test's doc.

use pherl_env::config::{HighwayConfig, IntersectionConfig, ScenarioConfig};
use pherl_env::{MultiAgentEnv, ScenarioEnv, StepOut, make_env};
use pherl_learn::{Algorithm, LearnConfig, NoProgress, Policy, TrainOptions, load_policy, train};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mean over episodes of the summed reward and of the mean travel time per vehicle; a
/// vehicle that did not arrive counts with the time it spent until the episode ended.
#[derive(Debug, Clone, Copy)]
struct Score {
    reward: f64,
    travel: f64,
}

/// Runs one episode per seed with `act` choosing the actions.
fn score(env: &mut ScenarioEnv, seeds: &[u64], mut act: impl FnMut(&StepOut, &mut [u32])) -> Score {
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    let (mut reward, mut travel) = (0.0, 0.0);
    for &seed in seeds {
        env.reset(seed, &mut out);
        while !out.episode_done {
            act(&out, &mut actions);
            env.step(&actions, &mut out);
            reward += out.reward.iter().map(|&r| r as f64).sum::<f64>();
        }
        let end = env.sim_time();
        let t: Vec<f64> = env
            .trip_records()
            .map(|r| match (r.travel_time(), r.depart) {
                (Some(t), _) => t,
                (None, Some(d)) => end - d,
                (None, None) => end - r.scheduled_depart,
            })
            .collect();
        travel += t.iter().sum::<f64>() / t.len().max(1) as f64;
    }
    let k = seeds.len() as f64;
    Score {
        reward: reward / k,
        travel: travel / k,
    }
}

/// Uniform choice among each agent's legal actions.
fn random_policy(seed: u64) -> impl FnMut(&StepOut, &mut [u32]) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    move |out, actions| {
        let a = out.action_mask.len() / actions.len();
        for (s, act) in actions.iter_mut().enumerate() {
            let m = &out.action_mask[s * a..(s + 1) * a];
            let legal = m.iter().filter(|&&x| x).count();
            if out.active[s] && legal > 0 {
                let pick = rng.random_range(0..legal);
                *act = (0..a).filter(|&k| m[k]).nth(pick).unwrap() as u32;
            }
        }
    }
}

fn greedy(policy: &mut Policy) -> impl FnMut(&StepOut, &mut [u32]) + '_ {
    move |out, actions| policy.act(out, actions)
}

/// Held-out evaluation seeds (disjoint from training's and `train`'s evaluation seeds,
/// which are hashed).
fn held_out(n: u64) -> Vec<u64> {
    (0..n).map(|e| 7_000_001 + 104_729 * e).collect()
}

fn quiet() -> TrainOptions<'static> {
    TrainOptions {
        progress: &NoProgress,
        ..TrainOptions::default()
    }
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pherl-scen-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The single intersection (§6.4.2) with 20 vehicles per flow and the step penalty of
/// eq. 6.7 raised from −0.1 to −2 (see the module doc).
fn intersection() -> ScenarioConfig {
    let mut c = IntersectionConfig {
        max_agents_per_flow: 20,
        ..IntersectionConfig::default()
    };
    c.demand.vehicles_per_flow = 20;
    c.reward.step_penalty = -2.0;
    ScenarioConfig::Intersection(c)
}

/// Table 6.10's TD3 (buffer 1e6, learning starts 18000, lr 1e-3, minibatch 512,
/// γ 0.99) for 30000 agent-steps.
fn td3_config(lr: f32) -> LearnConfig {
    let mut cfg = LearnConfig::new(Algorithm::Td3);
    cfg.seed = 3;
    cfg.threads = 1;
    cfg.num_envs = 2;
    cfg.total_steps = 30_000;
    cfg.eval_every = 6_000;
    cfg.eval_episodes = 2;
    cfg.early_stop_patience = 0;
    cfg.td3.lr = lr;
    cfg
}

/// Measured (seed 3, 8 held-out episodes): random reward −719, travel 22.8 s; trained
/// −445 and 15.4 s (the built-in right-of-way model's travel time). With lr ≈ 0 (1e-12)
/// the greedy untrained actor scores −7682 and 120.9 s and the test fails.
#[test]
fn td3_learns_the_single_intersection() {
    let scen = intersection();
    let dir = out_dir("td3-ix");
    let cfg = td3_config(1e-3);
    train(|_| make_env(&scen).unwrap(), &cfg, &dir, "ix", quiet()).unwrap();
    let mut env = make_env(&scen).unwrap();
    let mut policy = load_policy(&dir, "ix", env.spec()).unwrap();
    let seeds = held_out(8);
    let random = score(&mut env, &seeds, random_policy(1));
    let trained = score(&mut env, &seeds, greedy(&mut policy));
    eprintln!("intersection TD3: random {random:?} trained {trained:?}");
    assert!(
        trained.reward > random.reward + 0.2 * random.reward.abs(),
        "reward: trained {trained:?} vs random {random:?}"
    );
    assert!(
        trained.travel < 0.8 * random.travel,
        "travel time: trained {trained:?} vs random {random:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The highway (§6.4.1) with 2 lanes and 20 agents (Table 6.2's smallest), one blockage
/// (Table 6.4) that starts at 10 s, before the first vehicles reach it; IRL variant (no
/// pheromone in observation or reward).
fn small_highway() -> ScenarioConfig {
    let mut h = HighwayConfig {
        lanes: 2,
        max_agents: 20,
        ..HighwayConfig::default()
    };
    h.demand.vehicles = 20;
    h.blockage.start_time_max = 10.0;
    h.mask_unsafe_lane_changes = true;
    h.pheromone.in_observation = false;
    h.pheromone.in_reward = false;
    ScenarioConfig::Highway(h)
}

/// Table 6.6's PPO (minibatch 128, train batch 4000, clip 0.3, γ 0.99) with a short
/// budget: lr 1e-3 instead of 5e-5 and 10 SGD passes instead of 30, so that 100k
/// agent-steps suffice. Seed 1: its initial greedy policy stays stuck behind the
/// blockage.
fn ppo_config(lr: f32) -> LearnConfig {
    let mut cfg = LearnConfig::new(Algorithm::Ppo);
    cfg.seed = 1;
    cfg.threads = 1;
    cfg.num_envs = 4;
    cfg.total_steps = 100_000;
    cfg.eval_every = 25_000;
    cfg.eval_episodes = 4;
    cfg.early_stop_patience = 0;
    cfg.ppo.lr = lr;
    cfg.ppo.sgd_iters = 10;
    cfg
}

/// Measured (8 held-out episodes, `checkpoint.safetensors` after 100k agent-steps, 4 s
/// release): uniform-legal random with RNG seeds 1–4 scores −1229.0 … −1235.0 and
/// 63.45 … 63.75 s; the trained greedy policy −1223.9 and 63.19 s for every training
/// seed 1–6 tried (the same time-optimal policy each time). With lr ≈ 0 (1e-12) the
/// greedy policy stays stuck behind the blockage (−8361 / 420 s, seed 1) and the test
/// fails. Random is at the optimum up to 0.3–0.6 s here, so the margin is necessarily
/// small; the test asks the trained policy to beat the *best* of four random runs on both
/// reward and travel time.
///
/// Why not PERL's reward (eq. 6.6 with the MAD term): measured at this commit, PPO then
/// also reaches 63.19–63.30 s (better than random's 63.45 s) in 8 of 8 runs (seeds 1–4,
/// 200k and 400k steps), but its reward stays below random's (−106 … −131 vs −103):
/// the MAD term (≈ +0.92 per agent-step) is higher when every agent zigzags, a collective
/// effect of the field (an earlier session's finding: on 2 lanes with `pad: own` an
/// agent's own lane choice cannot change its MAD). Before the secure-gap lane changes of commit 9d3c8e3 (traffic) the
/// PERL-reward version of this test passed for training seed 1 only (−88.4 vs random
/// −97.7) and failed for seeds 2–4 (−121.7, −105.2, −111.4 greedy), so it had passed by
/// luck; 9d3c8e3 (lane changes need SUMO's secure gap on both sides, so the mask refuses
/// more of them: random changes lanes 3.0 instead of 5.1 times per vehicle) changed the
/// trajectory of seed 1 to −133.4.
#[test]
fn ppo_learns_the_small_highway() {
    let scen = small_highway();
    let dir = out_dir("ppo-hw");
    let cfg = ppo_config(1e-3);
    train(|_| make_env(&scen).unwrap(), &cfg, &dir, "hw", quiet()).unwrap();
    let mut env = make_env(&scen).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let mut policy = pherl_learn::load_policy_file(&path, "hw", env.spec()).unwrap();
    let seeds = held_out(8);
    let random: Vec<Score> = (1..=4)
        .map(|r| score(&mut env, &seeds, random_policy(r)))
        .collect();
    let trained = score(&mut env, &seeds, greedy(&mut policy));
    eprintln!("small highway PPO (IRL): random {random:?} trained greedy {trained:?}");
    let _ = std::fs::remove_dir_all(&dir);
    let best_reward = random.iter().map(|r| r.reward).fold(f64::MIN, f64::max);
    let best_travel = random.iter().map(|r| r.travel).fold(f64::MAX, f64::min);
    assert!(
        trained.reward > best_reward,
        "reward: trained {trained:?} vs random {random:?}"
    );
    assert!(
        trained.travel < best_travel,
        "travel time: trained {trained:?} vs random {random:?}"
    );
}

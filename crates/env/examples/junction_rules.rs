//! Is a constant junction policy optimal? Local search over deterministic rules of the IRL
//! observation (Table 6.8's five booleans, no pheromone): a rule maps each of the 32
//! boolean patterns to `yield` or `go` (applied where `yield` is legal; elsewhere `go`,
//! the neutral action). Starting from always-`go`, single-pattern flips are kept while the
//! summed episode reward rises. Prints always-`go`, always-`yield` and the best rule found
//! with their reward, simulation time and the share of `yield` among decisions.
//!
//! `cargo run --release -p pherl-env --example junction_rules -- intersection|grid
//! as_printed|aligned` (the quick profile's scenarios and trials, episode seeds 0–3).
//!
//! Measured 2026-12-16 (reward summed over agents and episodes; simulation time):
//!
//! | scenario, profile | always `go` | best rule found | its `yield` share |
//! |---|---:|---:|---:|
//! | intersection, as_printed | 3.8, 76.2 s | 547.2, 95.9 s | 48.5 % |
//! | intersection, aligned | −6167.5, 76.2 s | −5582.5, 74.8 s | 32.7 % |
//! | grid, as_printed | −1426.0, 81.8 s | 288.3, 87.9 s | 44.8 % |
//! | grid, aligned | −17149.0, 81.8 s | −12670.5, 70.1 s | 33.1 % |
//!
//! So a constant `go` is not the optimum of the IRL reward *summed over agents* at the
//! quick profile's junctions (under `aligned` the best rule found — yield when a foe is
//! near and the agent is stopped — is also faster). Always `yield` deadlocks (600 s).
//!
//! But IRL's agents are independent learners, each paid its own reward. Where do they
//! settle? The example also measures unilateral deviations: one agent's own return when
//! it alone switches, against its return when it does what everyone does (mean over the
//! agents of every trial and seed; measured 2026-12-16):
//!
//! | scenario, profile | one always-`go` among best-rule agents | one best-rule agent among always-`go` agents |
//! |---|---:|---:|
//! | intersection, as_printed | pays for 37.2 %, +0.04 | pays for 3.6 %, −32.46 |
//! | intersection, aligned | pays for 0.3 %, +0.03 | pays for 1.7 %, −0.00 |
//! | grid, as_printed | pays for 40.5 %, +0.14 | pays for 7.9 %, −39.28 |
//! | grid, aligned | pays for 13.2 %, +1.68 | pays for 8.0 %, −33.40 |
//!
//! Always-`go` is stable against one agent's deviation (yielding alone costs the yielder
//! up to 39 of its own reward, and pays for under 8 % of agents), while the better rule is
//! not (going alone pays on average). A shared policy trained on individual rewards
//! follows each agent's own gradient, so a TD3-IRL that ends at always-`go` has found the
//! selfish equilibrium, not failed to explore; only a reward that carries the others'
//! state (PERL's MAD term) makes the better rule each agent's own interest.

use pherl_env::config::{GridConfig, IntersectionConfig, RewardProfile, ScenarioConfig};
use pherl_env::obs::{GO, YIELD};
use pherl_env::{EnvSpec, MultiAgentEnv, StepOut, make_env};

#[derive(Debug, Clone, Copy, Default)]
struct Score {
    reward: f64,
    sim_time: f64,
    yields: f64,
    decisions: f64,
}

fn scenarios(kind: &str, profile: RewardProfile) -> Vec<ScenarioConfig> {
    let trials: &[(u32, f64)] = if kind == "grid" {
        &[(8, 10.0), (12, 15.0), (15, 20.0)]
    } else {
        &[(10, 10.0), (15, 15.0), (20, 20.0)]
    };
    trials
        .iter()
        .map(|&(v, s)| {
            let mut c = if kind == "grid" {
                let mut g = GridConfig {
                    rows: 2,
                    cols: 2,
                    max_agents_per_flow: 15,
                    max_steps: 600,
                    ..GridConfig::default()
                };
                g.demand.vehicles_per_flow = v;
                g.demand.depart_speed = s;
                g.pheromone.in_observation = false;
                g.pheromone.in_reward = false;
                ScenarioConfig::Grid(g)
            } else {
                let mut i = IntersectionConfig {
                    max_agents_per_flow: 20,
                    max_steps: 600,
                    ..IntersectionConfig::default()
                };
                i.demand.vehicles_per_flow = v;
                i.demand.depart_speed = s;
                i.pheromone.in_observation = false;
                i.pheromone.in_reward = false;
                ScenarioConfig::Intersection(i)
            };
            c.apply_reward_profile(profile);
            c
        })
        .collect()
}

/// Writes each slot's action for this step: `yield` where it is legal and the slot's rule
/// (`rule_of(slot)`) says so for the slot's boolean pattern, else `go`. Returns the
/// decisions (slots where `yield` was legal) and the yields among them.
fn choose(
    out: &StepOut,
    spec: &EnvSpec,
    rule_of: impl Fn(usize) -> u32,
    actions: &mut [u32],
) -> (f64, f64) {
    let (d, a) = (spec.observation.dim(), spec.action_count);
    let (mut decisions, mut yields) = (0.0, 0.0);
    for (s, act) in actions.iter_mut().enumerate() {
        *act = GO;
        if !out.active[s] || !out.action_mask[s * a + YIELD as usize] {
            continue;
        }
        let key = out.obs[s * d..s * d + 5]
            .iter()
            .enumerate()
            .map(|(i, &x)| ((x > 0.5) as u32) << i)
            .sum::<u32>();
        decisions += 1.0;
        if rule_of(s) >> key & 1 == 1 {
            *act = YIELD;
            yields += 1.0;
        }
    }
    (decisions, yields)
}

fn evaluate(cfgs: &[ScenarioConfig], rule: u32) -> Score {
    let mut sc = Score::default();
    for cfg in cfgs {
        let mut env = make_env(cfg).unwrap();
        let spec = env.spec().clone();
        let mut out = StepOut::new(&spec);
        let mut actions = vec![spec.neutral_action; spec.num_slots];
        for seed in 0..4 {
            env.reset(seed, &mut out);
            while !out.episode_done {
                let (decisions, yields) = choose(&out, &spec, |_| rule, &mut actions);
                sc.decisions += decisions;
                sc.yields += yields;
                env.step(&actions, &mut out);
                sc.reward += out.reward.iter().map(|&r| r as f64).sum::<f64>();
            }
            sc.sim_time += env.sim_time();
        }
    }
    sc.sim_time /= cfgs.len() as f64 * 4.0;
    sc
}

/// Per-slot returns of one episode where every agent follows `rule`, except `deviator`
/// (if any), which follows `deviation`.
fn slot_returns(
    cfg: &ScenarioConfig,
    seed: u64,
    rule: u32,
    deviator: Option<(usize, u32)>,
) -> Vec<f64> {
    let mut env = make_env(cfg).unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    let mut ret = vec![0.0; spec.num_slots];
    let rule_of = |s: usize| match deviator {
        Some((k, dev)) if k == s => dev,
        _ => rule,
    };
    env.reset(seed, &mut out);
    while !out.episode_done {
        choose(&out, &spec, rule_of, &mut actions);
        env.step(&actions, &mut out);
        for (r, &x) in ret.iter_mut().zip(&out.reward) {
            *r += f64::from(x);
        }
    }
    ret
}

/// What one agent gains by following `deviation` while every other follows `rule`, its own
/// return against its return when it follows `rule` too: (share of agents for which the
/// deviation pays, mean gain per agent). Independent learners each maximise their own
/// return, so a rule from which deviating pays is not where they settle.
fn unilateral_gain(cfgs: &[ScenarioConfig], rule: u32, deviation: u32) -> (f64, f64) {
    let (mut pays, mut gain, mut agents) = (0.0f64, 0.0f64, 0.0f64);
    for cfg in cfgs {
        for seed in 0..4 {
            let base = slot_returns(cfg, seed, rule, None);
            for (k, &b) in base.iter().enumerate() {
                if b == 0.0 {
                    continue; // a slot never used in this episode
                }
                let dev = slot_returns(cfg, seed, rule, Some((k, deviation)))[k];
                agents += 1.0;
                gain += dev - b;
                if dev > b + 1e-9 {
                    pays += 1.0;
                }
            }
        }
    }
    (pays / agents.max(1.0), gain / agents.max(1.0))
}

fn show(name: &str, s: Score) {
    println!(
        "{name:>14}: reward {:10.1}  sim time {:6.1} s  yield {:5.1} % of {} decisions",
        s.reward,
        s.sim_time,
        100.0 * s.yields / s.decisions.max(1.0),
        s.decisions
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let kind = args.next().unwrap_or_else(|| "intersection".into());
    let profile = match args.next().as_deref() {
        Some("aligned") => RewardProfile::Aligned,
        _ => RewardProfile::AsPrinted,
    };
    let cfgs = scenarios(&kind, profile);
    let go = evaluate(&cfgs, 0);
    show("always go", go);
    show("always yield", evaluate(&cfgs, u32::MAX));
    let (mut best, mut best_rule) = (go, 0u32);
    loop {
        let mut improved = false;
        for key in 0..32 {
            let r = best_rule ^ (1 << key);
            let s = evaluate(&cfgs, r);
            if s.reward > best.reward + 1e-6 {
                (best, best_rule) = (s, r);
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    show("best rule", best);
    // Independent learners with individual rewards (IRL) settle where no agent gains by
    // deviating alone: is always-`go` such a point, and is the best rule?
    let (p, g) = unilateral_gain(&cfgs, best_rule, 0);
    println!(
        "  one agent always-go among best-rule agents: pays for {:.1} % of agents, own return {:+.2}",
        100.0 * p,
        g
    );
    let (p, g) = unilateral_gain(&cfgs, 0, best_rule);
    println!(
        "  one agent on the best rule among always-go agents: pays for {:.1} % of agents, own return {:+.2}",
        100.0 * p,
        g
    );
    let names = [
        "at_intersection",
        "decided_to_yield",
        "has_foes",
        "is_stopped",
        "foe_yielded",
    ];
    for key in 0..32u32 {
        if best_rule >> key & 1 == 1 {
            let on: Vec<&str> = (0..5)
                .filter(|i| key >> i & 1 == 1)
                .map(|i| names[i])
                .collect();
            println!("  yield when exactly {{{}}}", on.join(", "));
        }
    }
}

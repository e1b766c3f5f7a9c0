//! Is a constant junction policy optimal? Local search over deterministic rules of the IRL
//! observation (Table 6.8's five booleans, no pheromone): a rule maps each of the 32
//! boolean patterns to `yield` or `go` (applied where `yield` is legal; elsewhere `go`,
//! the neutral action). Starting from always-`go`, single-pattern flips are kept while the
//! summed episode reward rises. Prints always-`go`, always-`yield` and the best rule found
//! with their reward, simulation time and the share of `yield` among decisions.
//!
//! `cargo run --release -p pherl-experiments --example junction_rules -- intersection|grid
//! as_printed|aligned` (the quick profile's scenarios and trials, episode seeds 0–3).
//!
//! The search itself is `pherl_experiments::rules` (the `best_rule` method of the
//! protocol runs it on each scenario's training demand); this example runs it on the
//! quick profile's three trials at once and adds the unilateral-deviation test.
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
use pherl_env::obs::YIELD;
use pherl_env::{MultiAgentEnv, make_env};
use pherl_experiments::rules::{Rule, Score, episode, score, search};

const SEEDS: [u64; 4] = [0, 1, 2, 3];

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

/// What one agent gains by following `deviation` while every other follows `rule`, its own
/// return against its return when it follows `rule` too: (share of agents for which the
/// deviation pays, mean gain per agent). Independent learners each maximise their own
/// return, so a rule from which deviating pays is not where they settle.
fn unilateral_gain(cfgs: &[ScenarioConfig], rule: &Rule, deviation: &Rule) -> (f64, f64) {
    let (mut pays, mut gain, mut agents) = (0.0f64, 0.0f64, 0.0f64);
    let mut visited = vec![false; rule.actions.len()];
    for cfg in cfgs {
        for seed in SEEDS {
            let (base, _) = episode(cfg, seed, |_| rule, &mut visited, "example").unwrap();
            for (k, &b) in base.iter().enumerate() {
                if b == 0.0 {
                    continue; // a slot never used in this episode
                }
                let of = |s: usize| if s == k { deviation } else { rule };
                let (dev, _) = episode(cfg, seed, of, &mut visited, "example").unwrap();
                agents += 1.0;
                gain += dev[k] - b;
                if dev[k] > b + 1e-9 {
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
        100.0 * s.non_neutral / s.decisions.max(1.0),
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
    let spec = make_env(&cfgs[0]).unwrap().spec().clone();
    let go = Rule::constant(&spec, spec.neutral_action, "example").unwrap();
    let always_yield = Rule::constant(&spec, YIELD, "example").unwrap();
    let found = search(&cfgs, &SEEDS, "example").unwrap();
    show("always go", found.neutral);
    show(
        "always yield",
        score(&cfgs, &SEEDS, &always_yield, "example").unwrap().0,
    );
    show("best rule", found.score);
    // Independent learners with individual rewards (IRL) settle where no agent gains by
    // deviating alone: is always-`go` such a point, and is the best rule?
    let (p, g) = unilateral_gain(&cfgs, &found.rule, &go);
    println!(
        "  one agent always-go among best-rule agents: pays for {:.1} % of agents, own return {:+.2}",
        100.0 * p,
        g
    );
    let (p, g) = unilateral_gain(&cfgs, &go, &found.rule);
    println!(
        "  one agent on the best rule among always-go agents: pays for {:.1} % of agents, own return {:+.2}",
        100.0 * p,
        g
    );
    for (key, _) in found.rule.non_neutral() {
        let on: Vec<&str> = (0..spec.observation.dim())
            .filter(|i| key >> i & 1 == 1)
            .map(|i| spec.observation.names[i].as_str())
            .collect();
        println!("  yield when exactly {{{}}}", on.join(", "));
    }
}

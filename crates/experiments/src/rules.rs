//! The rule-search baseline `best_rule` (issue 30, item 1): deterministic rules over an
//! observation of booleans, found by local search on the training objective, so that a
//! learner can be compared with what a simple search reaches.
//!
//! A [`Rule`] maps each boolean pattern of the observation (its entries read as bits,
//! `x > 0.5`, entry 0 the lowest bit) to an action; an action the mask forbids is
//! replaced by the env's neutral action. The observation is IRL's (§6.2.3: no pheromone
//! columns), whose entries are all booleans in both env types:
//! - at junctions Table 6.8's five booleans (`at_intersection`, `decided_to_yield`,
//!   `has_foes`, `is_stopped`, `foe_yielded`): 32 patterns, each `yield` or `go`;
//! - on the highway Table 6.3's lane one-hot: one pattern per lane, each `stay`, `left`
//!   or `right`. The highway's IRL observation holds nothing else (no neighbour, no
//!   blockage), so its best rule is a per-lane lane-change rule; PERL's lane-change
//!   features are the continuous pheromone levels, which a rule over booleans cannot
//!   use without a threshold the thesis does not give.
//!
//! The search ([`search`]), as `examples/junction_rules.rs` has done since 2026-12-16:
//! start from the constant neutral rule; for each pattern in increasing order that the
//! current best rule's episodes visit, try each other action; keep a change when the
//! summed episode reward (over agents, episodes and scenario configs) rises by more than
//! 1e-6; repeat until a full pass keeps nothing. Patterns the best rule never visits
//! cannot change its score, so skipping them finds the same rule as trying all.
//!
//! In the protocol ([`crate::protocol`]) the search runs on the scenario as given (its
//! own training demand, as the learners train), scored on IRL's reward under the plan's
//! reward profile — the objective IRL is trained on, and the one whose optimum a
//! learner should at least reach — over [`SEARCH_EPISODES`] episodes on seeds of their
//! own ([`search_seed`], distinct from training and evaluation seeds); the winning rule
//! is then evaluated like every method.
//!
//! Measured on the quick profile (`configs/reproduce-quick.yaml`, 2026-12-25; both
//! reward profiles find the same rules): on the highway the search leaves always-`stay`
//! (379.5 s simulation, the blocked lane's vehicles never leave it) for "from `lane_1`
//! go left" (92.0 s); at the intersection no single change beats always-`go` at the
//! training demand (20 per flow, 20 m/s), so `best_rule` is always-`go` there; on the
//! grid it finds "yield when no boolean is set" (summed reward −5995.5 → −4929.0 under
//! `aligned`), which is *slower* (92.2 → 103.5 s in the search, and 182.3 s against
//! always-`go`'s 167.0 s over the evaluation trials): holding back approaching
//! vehicles delays insertions, and a vehicle not yet inserted pays no step penalty. The
//! search optimises the training objective, as it should for a baseline of what the
//! learners optimise; where that objective and travel time disagree the report shows it.

use crate::error::{ExperimentError, Result};
use crate::policies::EvalPolicy;
use pherl_env::{EnvSpec, MultiAgentEnv, ScenarioConfig, StepOut, make_env};
use serde::{Deserialize, Serialize};

/// Episodes the protocol's search scores each rule on (the example's 4 seeds).
pub const SEARCH_EPISODES: usize = 4;

/// Most boolean entries a rule's observation may have (2^10 patterns).
pub const MAX_BITS: usize = 10;

/// The episode seed of search episode `e` for base seed `seed` (the plan's
/// `learn.seed`): its own stream, disjoint from training's, the learners' evaluation's
/// and the protocol's evaluation seeds.
pub fn search_seed(seed: u64, e: usize) -> u64 {
    pherl_env::episode_seed(seed ^ 0x5255_4C45_5345_4152, usize::MAX - 7, e as u64)
}

/// A deterministic rule: one action per boolean pattern of the observation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rule {
    /// The action of each pattern (index = the pattern's bits).
    pub actions: Vec<u32>,
    /// The env's neutral action (taken where the rule's action is illegal).
    pub neutral: u32,
}

impl Rule {
    /// The constant rule `action` for observations of `spec` (an error naming `scenario`
    /// if they are not booleans, see [`check_spec`]).
    pub fn constant(spec: &EnvSpec, action: u32, scenario: &str) -> Result<Rule> {
        check_spec(spec, scenario)?;
        Ok(Rule {
            actions: vec![action; 1 << spec.observation.dim()],
            neutral: spec.neutral_action,
        })
    }

    /// The pattern of one observation row.
    pub fn key(row: &[f32]) -> usize {
        row.iter()
            .enumerate()
            .map(|(i, &x)| usize::from(x > 0.5) << i)
            .sum()
    }

    /// A short id of the rule (its actions as digits), for fingerprints and the report.
    pub fn id(&self) -> String {
        self.actions.iter().map(|a| a.to_string()).collect()
    }

    /// The patterns whose action is not neutral, each with its action.
    pub fn non_neutral(&self) -> Vec<(usize, u32)> {
        (0..self.actions.len())
            .filter(|&k| self.actions[k] != self.neutral)
            .map(|k| (k, self.actions[k]))
            .collect()
    }
}

/// Refuses an observation a rule cannot read: every entry must be a boolean (bounds
/// `[0, 1]`) and there may be at most [`MAX_BITS`] of them.
pub fn check_spec(spec: &EnvSpec, scenario: &str) -> Result<()> {
    let o = &spec.observation;
    let boolean = o.low.iter().all(|&l| l == 0.0) && o.high.iter().all(|&h| h == 1.0);
    if !boolean || o.dim() > MAX_BITS || o.dim() == 0 {
        return Err(ExperimentError::Env {
            scenario: scenario.to_string(),
            message: format!(
                "best_rule: needs an observation of 1..={MAX_BITS} booleans (IRL's junction \
                 or highway observation), got {} entries ({})",
                o.dim(),
                o.names.join(", ")
            ),
        });
    }
    Ok(())
}

/// Writes each slot's action for this step: `rule_of(slot)`'s action for the slot's
/// pattern where it is legal, else the neutral action. Returns the decisions (active
/// slots with more than one legal action) and the non-neutral actions among them.
pub fn choose<'r>(
    out: &StepOut,
    spec: &EnvSpec,
    rule_of: impl Fn(usize) -> &'r Rule,
    actions: &mut [u32],
    mut visit: impl FnMut(usize),
) -> (f64, f64) {
    let (d, a) = (spec.observation.dim(), spec.action_count);
    let (mut decisions, mut moves) = (0.0, 0.0);
    for (s, act) in actions.iter_mut().enumerate() {
        *act = spec.neutral_action;
        if !out.active[s] {
            continue;
        }
        let mask = &out.action_mask[s * a..(s + 1) * a];
        let key = Rule::key(&out.obs[s * d..(s + 1) * d]);
        visit(key);
        let want = rule_of(s).actions[key];
        if mask.get(want as usize).copied().unwrap_or(false) {
            *act = want;
        }
        if mask.iter().filter(|&&m| m).count() > 1 {
            decisions += 1.0;
            if *act != spec.neutral_action {
                moves += 1.0;
            }
        }
    }
    (decisions, moves)
}

/// What a rule scores: the summed reward, the mean simulation time of its episodes, and
/// its decisions (with more than one legal action) and non-neutral actions among them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// Reward summed over agents, episodes and configs (the search's objective).
    pub reward: f64,
    /// Mean simulation time of an episode (s).
    pub sim_time: f64,
    /// Decisions with a choice.
    pub decisions: f64,
    /// Non-neutral actions among them.
    pub non_neutral: f64,
}

/// One episode of `cfg` from `seed` where slot `s` follows `rule_of(s)`: per-slot
/// returns, and the episode's [`Score`] (its `sim_time` the episode's).
pub fn episode<'r>(
    cfg: &ScenarioConfig,
    seed: u64,
    rule_of: impl Fn(usize) -> &'r Rule,
    visited: &mut [bool],
    scenario: &str,
) -> Result<(Vec<f64>, Score)> {
    let mut env = make_env(cfg).map_err(|e| crate::protocol::env_error(scenario, e))?;
    let spec = env.spec().clone();
    check_spec(&spec, scenario)?;
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    let mut ret = vec![0.0; spec.num_slots];
    let mut sc = Score::default();
    env.reset(seed, &mut out);
    while !out.episode_done {
        let (d, m) = choose(&out, &spec, &rule_of, &mut actions, |k| {
            if let Some(v) = visited.get_mut(k) {
                *v = true;
            }
        });
        sc.decisions += d;
        sc.non_neutral += m;
        env.step(&actions, &mut out);
        for (r, &x) in ret.iter_mut().zip(&out.reward) {
            *r += f64::from(x);
        }
        sc.reward += out.reward.iter().map(|&r| f64::from(r)).sum::<f64>();
    }
    sc.sim_time = env.sim_time();
    Ok((ret, sc))
}

/// `rule`'s [`Score`] over every config of `cfgs` and episode seed of `seeds` (the mean
/// simulation time over all of them), and the patterns its episodes visit. The episodes
/// run in parallel; their scores are summed in (config, seed) order, so the result does
/// not depend on the thread count.
pub fn score(
    cfgs: &[ScenarioConfig],
    seeds: &[u64],
    rule: &Rule,
    scenario: &str,
) -> Result<(Score, Vec<bool>)> {
    use rayon::prelude::*;
    let jobs: Vec<(&ScenarioConfig, u64)> = cfgs
        .iter()
        .flat_map(|c| seeds.iter().map(move |&s| (c, s)))
        .collect();
    let done: Vec<Result<(Score, Vec<bool>)>> = jobs
        .par_iter()
        .map(|&(cfg, seed)| {
            let mut visited = vec![false; rule.actions.len()];
            let (_, e) = episode(cfg, seed, |_| rule, &mut visited, scenario)?;
            Ok((e, visited))
        })
        .collect();
    let mut visited = vec![false; rule.actions.len()];
    let mut sc = Score::default();
    for r in done {
        let (e, v) = r?;
        sc.reward += e.reward;
        sc.sim_time += e.sim_time;
        sc.decisions += e.decisions;
        sc.non_neutral += e.non_neutral;
        for (a, b) in visited.iter_mut().zip(v) {
            *a |= b;
        }
    }
    sc.sim_time /= (cfgs.len() * seeds.len()).max(1) as f64;
    Ok((sc, visited))
}

/// What [`search`] found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Searched {
    /// The best rule found.
    pub rule: Rule,
    /// Its score.
    pub score: Score,
    /// The constant neutral rule's score (where the search starts).
    pub neutral: Score,
    /// Rules scored.
    pub evaluations: usize,
}

/// The local search of the module doc on `cfgs` × `seeds` (all of one spec).
pub fn search(cfgs: &[ScenarioConfig], seeds: &[u64], scenario: &str) -> Result<Searched> {
    let first = cfgs.first().ok_or_else(|| {
        ExperimentError::invalid("best_rule", "no scenario config", "at least one")
    })?;
    let spec = make_env(first)
        .map_err(|e| crate::protocol::env_error(scenario, e))?
        .spec()
        .clone();
    let mut best_rule = Rule::constant(&spec, spec.neutral_action, scenario)?;
    let (mut best, mut visited) = score(cfgs, seeds, &best_rule, scenario)?;
    let neutral = best;
    let mut evaluations = 1;
    loop {
        let mut improved = false;
        for key in 0..best_rule.actions.len() {
            for action in 0..spec.action_count as u32 {
                if !visited[key] || action == best_rule.actions[key] {
                    continue;
                }
                let mut r = best_rule.clone();
                r.actions[key] = action;
                let (s, v) = score(cfgs, seeds, &r, scenario)?;
                evaluations += 1;
                if s.reward > best.reward + 1e-6 {
                    (best, best_rule, visited) = (s, r, v);
                    improved = true;
                }
            }
        }
        if !improved {
            break;
        }
    }
    Ok(Searched {
        rule: best_rule,
        score: best,
        neutral,
        evaluations,
    })
}

/// The file beside a plan's checkpoints holding its search result (`rule.json`).
pub const RULE_FILE: &str = "rule.json";

/// `rule.json`: the search's result and the fingerprint of what it was run on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct RuleFile {
    fingerprint: String,
    searched: Searched,
}

/// The protocol's `best_rule` of `plan`: the search on its scenario as given (IRL's
/// view, the plan's reward profile) over [`SEARCH_EPISODES`] seeds from `learn.seed`.
/// With `dir`, a `rule.json` there from the same inputs is reused and, when `write`,
/// a fresh result is written there (atomically).
pub fn plan_rule(
    plan: &crate::config::ScenarioPlan,
    dir: Option<&std::path::Path>,
    write: bool,
) -> Result<Searched> {
    let cfg = crate::protocol::run_scenario(plan, crate::config::PolicyKind::BestRule, None);
    let seeds: Vec<u64> = (0..SEARCH_EPISODES)
        .map(|e| search_seed(plan.learn.seed, e))
        .collect();
    let fingerprint = crate::cache::fnv(
        serde_json::json!({"format": 1, "scenario": cfg, "seeds": seeds}).to_string(),
    );
    let file = dir.map(|d| d.join(RULE_FILE));
    if let Some(f) = file.as_ref().filter(|f| f.exists()) {
        if let Ok(r) = crate::output::read_json::<RuleFile>(f) {
            if r.fingerprint == fingerprint {
                return Ok(r.searched);
            }
        }
    }
    let searched = search(std::slice::from_ref(&cfg), &seeds, &plan.name)?;
    if let (Some(f), true) = (&file, write) {
        crate::output::write_json(
            f,
            &RuleFile {
                fingerprint,
                searched: searched.clone(),
            },
        )?;
    }
    Ok(searched)
}

/// A rule as an evaluated method (`best_rule`).
#[derive(Debug, Clone)]
pub struct RulePolicy(pub Rule);

impl EvalPolicy for RulePolicy {
    fn act(&mut self, spec: &EnvSpec, out: &StepOut, actions: &mut [u32]) {
        let rule = &self.0;
        if rule.actions.len() != 1 << spec.observation.dim() {
            // Not the spec it was searched on: do nothing clever rather than panic.
            actions.fill(spec.neutral_action);
            return;
        }
        choose(out, spec, |_| rule, actions, |_| {});
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pherl_env::config::{IntersectionConfig, RewardProfile};

    fn small_intersection(profile: RewardProfile) -> ScenarioConfig {
        let mut i = IntersectionConfig {
            max_agents_per_flow: 6,
            max_steps: 300,
            ..IntersectionConfig::default()
        };
        i.demand.vehicles_per_flow = 6;
        i.demand.depart_speed = 15.0;
        i.pheromone.in_observation = false;
        i.pheromone.in_reward = false;
        let mut c = ScenarioConfig::Intersection(i);
        c.apply_reward_profile(profile);
        c
    }

    #[test]
    fn keys_read_the_booleans_as_bits() {
        assert_eq!(Rule::key(&[1.0, 0.0, 1.0, 0.0, 0.0]), 0b101);
        assert_eq!(Rule::key(&[0.0; 5]), 0);
        assert_eq!(Rule::key(&[0.0, 0.0, 0.0, 0.0, 1.0]), 16);
    }

    #[test]
    fn the_search_never_ends_below_where_it_starts_and_is_deterministic() {
        let cfgs = [small_intersection(RewardProfile::Aligned)];
        let seeds = [search_seed(1, 0), search_seed(1, 1)];
        let a = search(&cfgs, &seeds, "x").unwrap();
        assert!(a.score.reward >= a.neutral.reward, "{a:?}");
        assert!(a.evaluations >= 2);
        // The winner's score is what scoring it again gives.
        let (again, _) = score(&cfgs, &seeds, &a.rule, "x").unwrap();
        assert_eq!(again, a.score);
        assert_eq!(search(&cfgs, &seeds, "x").unwrap(), a);
        // The rule is a local optimum: no single visited change improves it.
        let (_, visited) = score(&cfgs, &seeds, &a.rule, "x").unwrap();
        for k in (0..32).filter(|&k| visited[k]) {
            let mut r = a.rule.clone();
            r.actions[k] = 1 - r.actions[k];
            let (s, _) = score(&cfgs, &seeds, &r, "x").unwrap();
            assert!(s.reward <= a.score.reward + 1e-6, "pattern {k}");
        }
    }

    #[test]
    fn a_rule_never_takes_an_illegal_action() {
        let cfg = small_intersection(RewardProfile::AsPrinted);
        let mut env = make_env(&cfg).unwrap();
        let spec = env.spec().clone();
        // Always `yield` (action 0), wherever the mask allows it.
        let rule = Rule::constant(&spec, pherl_env::obs::YIELD, "x").unwrap();
        let mut p = RulePolicy(rule);
        let mut out = StepOut::new(&spec);
        let mut actions = vec![0; spec.num_slots];
        env.reset(3, &mut out);
        let (mut yields, mut forced) = (0, 0);
        for _ in 0..200 {
            p.act(&spec, &out, &mut actions);
            for s in (0..spec.num_slots).filter(|&s| out.active[s]) {
                let a = actions[s] as usize;
                assert!(out.action_mask[s * spec.action_count + a], "slot {s}");
                if a == 0 {
                    yields += 1;
                } else {
                    forced += 1;
                }
            }
            env.step(&actions, &mut out);
            if out.episode_done {
                break;
            }
        }
        assert!(
            yields > 0 && forced > 0,
            "{yields} yields, {forced} forced go"
        );
    }

    #[test]
    fn an_observation_of_non_booleans_is_refused() {
        let mut cfg = small_intersection(RewardProfile::AsPrinted);
        cfg.pheromone_mut().in_observation = true;
        let spec = make_env(&cfg).unwrap().spec().clone();
        let e = Rule::constant(&spec, 1, "x").unwrap_err().to_string();
        assert!(e.contains("best_rule") && e.contains("booleans"), "{e}");
    }
}

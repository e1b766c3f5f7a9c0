//! Runs one evaluation episode of a scenario under a policy and records it
//! ([`EpisodeRecord`]): per-step Gini and entropy of the field and of the agents per zone
//! (§6.3.1, §6.3.2), the simulator's trip records, blockage onsets and field snapshots.
//! Deterministic per `(seed, trial)`: the episode seed is derived from both only.
//!
//! The record grows with every step, so its size is bounded up front: an evaluation whose
//! episodes could run more than [`max_recorded_steps`] is refused before it starts
//! (`pherl_experiments::eval` and `reproduce` check every scenario).

use crate::policies::EvalPolicy;
use crate::record::{AgentMark, EpisodeRecord, Series, Snapshot, Trip};
use pherl_env::{Control, MultiAgentEnv, ScenarioEnv, StepOut, World, episode_seed};
use pherl_pheromone::{field_entropy, field_gini, gini, shannon_entropy};
use pherl_traffic::Simulation;

/// Episode seed of evaluation run `(seed, trial)`: the same for every method, so methods
/// meet the same blockages, dawdling draws and initial fields (paired comparison).
pub fn run_seed(seed: u64, trial: usize) -> u64 {
    episode_seed(seed ^ 0x5045_524C_4556_414C, trial, 0)
}

/// The most values one evaluation run may record: 2^26, a few hundred MB with what the
/// metrics derive from them.
pub const MAX_RECORD_VALUES: u64 = 1 << 26;

/// Values an evaluation run keeps per step besides the field's one per zone: the
/// [`Series`], and the per-step series, curves and cumulative means the metrics derive.
pub const RECORD_VALUES_PER_STEP: u64 = 16;

/// The most steps an evaluation episode of a scenario with `zones` zones may run: its
/// record of every step stays within [`MAX_RECORD_VALUES`] (3 million steps for the
/// highway's 12 zones; the thesis's episodes end at 3600).
pub fn max_recorded_steps(zones: usize) -> u64 {
    MAX_RECORD_VALUES / (zones as u64 + RECORD_VALUES_PER_STEP)
}

fn push_sample<W: World>(env: &ScenarioEnv<W>, s: &mut Series, field: &mut Vec<Vec<f32>>) {
    let values = env.field().values();
    field.push(values.to_vec());
    // The field stays in [-1, 1] and finite (pherl-pheromone's invariant), so these
    // cannot fail; a failure would be a bug upstream, recorded as NaN and caught by the
    // report's finiteness check rather than a panic here.
    s.pheromone_gini
        .push(field_gini(values).unwrap_or(f64::NAN));
    s.pheromone_entropy
        .push(field_entropy(values).unwrap_or(f64::NAN));
    let counts = env.zone_agent_counts();
    s.agent_gini.push(gini(counts).unwrap_or(f64::NAN));
    s.agent_entropy
        .push(shannon_entropy(counts).unwrap_or(f64::NAN));
    s.agents.push(counts.iter().sum());
}

/// Where each active agent is, with its chosen action (Figures 6.11–6.13, 6.16–6.18).
fn snapshot<W: World>(env: &ScenarioEnv<W>, out: &StepOut, actions: &[u32]) -> Snapshot {
    let agents = (0..out.active.len())
        .filter(|&s| out.active[s])
        .filter_map(|s| {
            let (zone, along) = env.slot_zone_along(s)?;
            Some(AgentMark {
                zone,
                along,
                action: actions[s],
            })
        })
        .collect();
    Snapshot {
        step: out.step,
        field: env.field().values().to_vec(),
        agents,
    }
}

/// Sees every recorded step of an episode as [`record_episode_observed`] runs it (the replay
/// recorder of [`crate::replay`] is one), over pherl's simulator or another [`World`].
pub trait StepObserver<W: World = Simulation> {
    /// Called once per recorded step, `out.step` = 0 right after reset: after the policy
    /// chose `actions` for that step, or with `None` at the last step (the episode is
    /// over; nothing is chosen). `series` holds the samples up to and including this step.
    fn observe(
        &mut self,
        env: &ScenarioEnv<W>,
        out: &StepOut,
        actions: Option<&[u32]>,
        series: &Series,
    );
}

/// Observes nothing.
struct NoObserver;

impl<W: World> StepObserver<W> for NoObserver {
    fn observe(&mut self, _: &ScenarioEnv<W>, _: &StepOut, _: Option<&[u32]>, _: &Series) {}
}

/// Runs one episode of `env` from `seed` under `policy`, recording every step; stores a
/// snapshot at each step in `snapshot_steps` (the field after that many steps and the
/// actions chosen then). The world is pherl's simulator or another (SUMO over TraCI):
/// the record is computed alike from what the env reads.
pub fn record_episode<W: World>(
    env: &mut ScenarioEnv<W>,
    policy: &mut dyn EvalPolicy,
    seed: u64,
    snapshot_steps: &[u32],
) -> EpisodeRecord {
    record_episode_observed(env, policy, seed, snapshot_steps, &mut NoObserver)
}

/// [`record_episode`], showing every step to `observer` as well (same episode, same
/// record).
pub fn record_episode_observed<W: World>(
    env: &mut ScenarioEnv<W>,
    policy: &mut dyn EvalPolicy,
    seed: u64,
    snapshot_steps: &[u32],
    observer: &mut dyn StepObserver<W>,
) -> EpisodeRecord {
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    env.reset(seed, &mut out);
    let mut series = Series::default();
    let mut field = Vec::new();
    push_sample(env, &mut series, &mut field);
    let mut snapshots = Vec::new();
    let counting = env.control() == Control::Agents;
    let (mut decisions, mut choices) = (0u64, vec![0u64; spec.action_count]);
    loop {
        if out.episode_done || out.step >= spec.max_steps {
            observer.observe(env, &out, None, &series);
            break;
        }
        policy.act(&spec, &out, &mut actions);
        if counting {
            count_choices(
                &out,
                &actions,
                spec.action_count,
                &mut decisions,
                &mut choices,
            );
        }
        observer.observe(env, &out, Some(&actions), &series);
        if snapshot_steps.contains(&out.step) {
            snapshots.push(snapshot(env, &out, &actions));
        }
        env.step(&actions, &mut out);
        push_sample(env, &mut series, &mut field);
    }
    let dt = env.step_length();
    let disturbance_steps = env
        .blockages()
        .iter()
        .map(|b| (b.from / dt).ceil().max(0.0) as u32)
        .filter(|&t| (t as usize) < series.len())
        .collect();
    let trips = env
        .trip_records()
        .map(|t| Trip {
            scheduled_depart: t.scheduled_depart,
            depart: t.depart,
            arrival: t.arrival,
            waiting_time: t.waiting_time,
            stops: t.stops,
            lane_changes: t.lane_changes,
            emergency_brakes: t.emergency_brakes,
        })
        .collect();
    EpisodeRecord {
        step_length: dt,
        steps: out.step,
        all_arrived: env.all_arrived(),
        series,
        trips,
        disturbance_steps,
        snapshots,
        zone_labels: env.zones().iter().map(|z| z.label.clone()).collect(),
        action_names: spec.action_names.clone(),
        decisions,
        choices,
        field,
    }
}

/// Counts the actions chosen at the decisions of `out` with more than one legal action
/// (the policy diagnostics: a policy that always picks the same one is a constant).
pub fn count_choices(
    out: &StepOut,
    actions: &[u32],
    action_count: usize,
    decisions: &mut u64,
    choices: &mut [u64],
) {
    let a = action_count;
    for (s, &act) in actions.iter().enumerate() {
        if !out.active[s] || act as usize >= a {
            continue;
        }
        let legal = out.action_mask[s * a..(s + 1) * a]
            .iter()
            .filter(|&&m| m)
            .count();
        if legal > 1 {
            *decisions += 1;
            choices[act as usize] += 1;
        }
    }
}

//! The single-agent "ego" form (`ScenarioEnv::set_ego`): one slot drives, every other
//! vehicle drives with the built-in models, whatever its slot's actions say.

use crate::common;

use common::*;
use pherl_env::obs::{LEFT, STAY};
use pherl_env::{MultiAgentEnv, ScenarioEnv, ScenarioKind, StepOut, make_env};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Runs one episode of `env` (seed 3): the ego's actions from `ego_rng`, every other
/// slot's uniformly random from `others_rng`; returns the trip records and step count.
fn episode(
    env: &mut ScenarioEnv,
    ego: usize,
    ego_seed: u64,
    others_seed: u64,
) -> (Vec<pherl_traffic::TripRecord>, u32) {
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(3, &mut out);
    let mut ego_rng = ChaCha8Rng::seed_from_u64(ego_seed);
    let mut others_rng = ChaCha8Rng::seed_from_u64(others_seed);
    let mut actions = vec![0; spec.num_slots];
    let mut ego_actions = vec![0; spec.num_slots];
    while !out.episode_done {
        random_actions(&mut others_rng, &spec, &mut actions);
        random_actions(&mut ego_rng, &spec, &mut ego_actions);
        actions[ego] = ego_actions[ego];
        env.step(&actions, &mut out);
    }
    (env.trip_records().collect(), env.stats().steps)
}

#[test]
fn the_others_actions_are_ignored_and_the_egos_are_not() {
    for &kind in ScenarioKind::ALL {
        let mut env = make_env(&small_demand(kind, 12)).unwrap();
        env.set_ego(Some(1)).unwrap();
        assert_eq!(env.ego(), Some(1));
        let a = episode(&mut env, 1, 5, 10);
        let b = episode(&mut env, 1, 5, 11);
        assert_eq!(a, b, "{kind}: the other slots' actions changed the episode");
        // The same other actions under every slot an agent do change it.
        env.set_ego(None).unwrap();
        let c = episode(&mut env, 1, 5, 10);
        let d = episode(&mut env, 1, 5, 11);
        assert_ne!(c, d, "{kind}: random actions of all agents left no trace");
        assert_ne!(a, c, "{kind}: the ego form ran the multi-agent episode");
    }
}

#[test]
fn the_others_change_lanes_by_themselves_on_the_highway() {
    // A blockage on a 2-lane road: vehicles behind it only pass by changing lanes. The
    // ego, the last vehicle, departs alone (two depart side by side before it).
    let yaml = "kind: highway\nlanes: 2\ndemand: {vehicles: 21}\nblockage: {start_time_max: 10}\n";
    let mut env = make_env(&cfg(yaml)).unwrap();
    const EGO: usize = 20;
    env.set_ego(Some(EGO)).unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(0, &mut out);
    let actions = vec![STAY; spec.num_slots];
    while !out.episode_done {
        env.step(&actions, &mut out);
    }
    let trips: Vec<_> = env.trip_records().collect();
    assert_eq!(trips[EGO].lane_changes, 0, "the ego stayed in its lane");
    let others: u32 = trips[..EGO].iter().map(|t| t.lane_changes).sum();
    assert!(others > 0, "no built-in lane change among the others");
    assert_eq!(env.stats().illegal_actions, 0);
    // The ego's own commands drive it: `left` whenever legal, `stay` otherwise.
    env.reset(0, &mut out);
    let mut actions = actions;
    while !out.episode_done {
        let a = spec.action_count;
        actions[EGO] = if out.action_mask[EGO * a + LEFT as usize] {
            LEFT
        } else {
            STAY
        };
        env.step(&actions, &mut out);
    }
    let ego = env.trip_records().nth(EGO).unwrap();
    assert!(ego.lane_changes > 0, "the ego never changed lanes: {ego:?}");
}

#[test]
fn an_ego_outside_the_demand_is_refused_naming_ego() {
    let mut env = make_env(&small_demand(ScenarioKind::ALL[0], 5)).unwrap();
    let e = env.set_ego(Some(5)).unwrap_err().to_string();
    assert!(
        e.starts_with("ego: ") && e.contains("0..5") && e.contains("got 5"),
        "{e}"
    );
    assert_eq!(env.ego(), None);
}

//! The junction scenarios: hand-derived observations and rewards, the §5.4.4 joint
//! illegal-action rules, exit-leg masks, the pheromone-free variant, random episodes.

use crate::common;

use common::*;
use pherl_env::obs::{GO, YIELD};
use pherl_env::{MultiAgentEnv, StepOut, make_env};

/// One vehicle per flow, no dawdling, field constant at known values (j = k = 0):
/// zones are the edges in the builder's order west_in, east_out, south_in, north_out.
const TWO_CARS: &str = "kind: intersection
vehicle: {sigma: 0}
demand: {vehicles_per_flow: 1, depart_speed: 20}
junction: {foe_range: 100}
pheromone: {evaporation: 0, diffusion: 0, init: {values: [0.4, -0.2, 0.0, 0.8]}}
";

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-6
}

#[test]
fn hand_built_state_gives_hand_derived_observation_and_reward() {
    let mut env = make_env(&cfg(TWO_CARS)).unwrap();
    let spec = env.spec().clone();
    assert_eq!(spec.action_names, ["yield", "go"]);
    assert_eq!(spec.num_slots, 200);
    assert_eq!(spec.observation.dim(), 9);
    let mut out = StepOut::new(&spec);
    env.reset(5, &mut out);
    let mut actions = vec![GO; spec.num_slots];
    env.step(&actions, &mut out);
    // Slot 0 = west_in flow, slot 1 = south_in flow; both inserted at 25 m.
    assert!(out.active[0] && out.active[1]);
    // West: [own west_in .4, other in south_in 0, own out east_out -.2, other out north_out .8];
    // flags: not inside, no command yet, foe 75 m from its line (<= 100): has foes,
    // moving, foe not yielding.
    let w = &out.obs[..9];
    assert_eq!(w, &[0.4, 0.0, -0.2, 0.8, 0.0, 0.0, 1.0, 0.0, 0.0]);
    let s = &out.obs[9..18];
    assert_eq!(s, &[0.0, 0.4, 0.8, -0.2, 0.0, 0.0, 1.0, 0.0, 0.0]);
    // eq. 6.2 through the argmax: south (0.0) has less pheromone than west (0.4), so the
    // heuristic lets south go and west yield.
    assert_eq!(&out.action_pheromone[..2], &[-0.0, -0.4]);
    assert_eq!(&out.action_pheromone[2..4], &[-0.4, -0.0]);
    assert_eq!(
        pherl_env::masked_argmax(&out.action_pheromone[..2], &out.action_mask[..2]),
        Some(YIELD as usize)
    );
    assert_eq!(
        pherl_env::masked_argmax(&out.action_pheromone[2..4], &out.action_mask[2..4]),
        Some(GO as usize)
    );
    // West yields, south goes: legal (no joint conflict), moving: reward eq. 6.7 =
    // e^-MAD - 0.1. West perceives [.4, 0, -.2, .8]: mean .25, MAD (.15+.25+.45+.55)/4 = .35.
    actions[0] = YIELD;
    actions[1] = GO;
    env.step(&actions, &mut out);
    assert!(
        close(out.reward[0], (-0.35f32).exp() - 0.1),
        "{}",
        out.reward[0]
    );
    // South perceives [0, .4, .8, -.2]: the same values, the same MAD.
    assert!(close(out.reward[1], (-0.35f32).exp() - 0.1));
    assert_eq!(env.stats().illegal_actions, 0);
    // West now has decided to yield; south sees a foe that yielded.
    assert_eq!(out.obs[5], 1.0, "west decided_to_yield");
    assert_eq!(out.obs[9 + 8], 1.0, "south foe_yielded");
    // Keep going until west is stopped at its line and south has crossed.
    let mut saw_inside = false;
    let mut saw_stopped = false;
    let mut checked_exit = false;
    for _ in 0..30 {
        env.step(&actions, &mut out);
        if out.active[1] && out.obs[9 + 4] == 1.0 {
            saw_inside = true;
            // Inside the junction, yielding is illegal ("in the middle of crossing").
            assert_eq!(&out.action_mask[2..4], &[false, true]);
        }
        if out.obs[7] == 1.0 {
            saw_stopped = true;
            // At rest: e^-MAD - 0.1 - 0.5.
            let want = (-0.35f32).exp() - 0.6;
            assert!(close(out.reward[0], want), "{} vs {want}", out.reward[0]);
        }
        let on_exit = env
            .sim()
            .vehicle(pherl_traffic::VehicleId(1))
            .is_some_and(|v| {
                !v.in_junction && env.sim().network().edge(v.edge).name == "north_out"
            });
        if on_exit && !checked_exit {
            checked_exit = true;
            // South is on its exit leg: only `go` is legal; it perceives only its own leg.
            assert_eq!(&out.action_mask[2..4], &[false, true]);
            assert_eq!(
                &out.obs[9..13],
                &[0.8, 0.8, 0.8, 0.8],
                "own leg, padded with own"
            );
            assert_eq!(&out.obs[13..18], &[0.0; 5]);
            // A yield there is illegal: not executed, penalised (MAD term is 1).
            actions[1] = YIELD;
            env.step(&actions, &mut out);
            assert!(close(out.reward[1], 1.0 - 0.1 - 0.5), "{}", out.reward[1]);
            actions[1] = GO;
        }
    }
    assert!(saw_inside, "south crossed the junction");
    assert!(saw_stopped, "west stopped at its line");
    assert!(checked_exit, "south reached its exit leg");
    assert!(
        env.sim().vehicle(pherl_traffic::VehicleId(0)).is_some(),
        "west still waits: it always yields"
    );
}

#[test]
fn both_go_and_both_yield_at_an_empty_junction_are_illegal() {
    for (a0, a1, illegal) in [
        (GO, GO, true),
        (YIELD, YIELD, true),
        (YIELD, GO, false),
        (GO, YIELD, false),
    ] {
        let mut env = make_env(&cfg(TWO_CARS)).unwrap();
        let spec = env.spec().clone();
        let mut out = StepOut::new(&spec);
        env.reset(9, &mut out);
        let mut actions = vec![GO; spec.num_slots];
        env.step(&actions, &mut out);
        // Mutual foes (75 m each, range 100), both may still yield, nobody committed.
        assert_eq!(out.obs[6], 1.0);
        assert_eq!(out.obs[9 + 6], 1.0);
        assert!(out.action_mask[0] && out.action_mask[2]);
        actions[0] = a0;
        actions[1] = a1;
        env.step(&actions, &mut out);
        let pen = if illegal { 0.5 } else { 0.0 };
        let want = (-0.35f32).exp() - 0.1 - pen;
        for s in 0..2 {
            assert!(
                close(out.reward[s], want),
                "{a0} {a1}: slot {s} reward {} vs {want}",
                out.reward[s]
            );
        }
        assert_eq!(
            env.stats().joint_illegal_actions,
            if illegal { 2 } else { 0 }
        );
        if illegal {
            // Not executed: neither holds a command (the built-in rule decides), so
            // nobody has decided to yield.
            assert_eq!(out.obs[5] + out.obs[9 + 5], 0.0);
            for v in 0..2 {
                let a = env
                    .sim()
                    .junction_approach(pherl_traffic::VehicleId(v))
                    .unwrap();
                assert_eq!(a.command, None, "{a0} {a1}: vehicle {v}");
            }
        }
    }
}

#[test]
fn pheromone_free_junction_has_five_booleans_and_no_mad_term() {
    let yaml = TWO_CARS.replace(
        "pheromone: {evaporation: 0, diffusion: 0, init: {values: [0.4, -0.2, 0.0, 0.8]}}",
        "pheromone: {in_observation: false, in_reward: false}",
    );
    let mut env = make_env(&cfg(&yaml)).unwrap();
    let spec = env.spec().clone();
    assert_eq!(
        spec.observation.names,
        [
            "at_intersection",
            "decided_to_yield",
            "has_foes",
            "is_stopped",
            "foe_yielded"
        ]
    );
    let mut out = StepOut::new(&spec);
    env.reset(0, &mut out);
    let mut actions = vec![GO; spec.num_slots];
    env.step(&actions, &mut out);
    actions[0] = YIELD;
    env.step(&actions, &mut out);
    assert!(close(out.reward[0], -0.1), "{}", out.reward[0]);
}

#[test]
fn arrival_gives_the_bonus_and_ends_the_agent() {
    let mut env = make_env(&cfg(
        "kind: intersection\nvehicle: {sigma: 0}\ndemand: {vehicles_per_flow: 1}\n",
    ))
    .unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(2, &mut out);
    let actions = vec![GO; spec.num_slots];
    let mut arrived = 0;
    while !out.episode_done {
        env.step(&actions, &mut out);
        for s in 0..2 {
            if out.terminated[s] {
                arrived += 1;
                assert!(!out.active[s]);
                // + 5, no step / rest penalty; MAD term in (0, 1].
                assert!(
                    out.reward[s] > 5.0 && out.reward[s] <= 6.0,
                    "{}",
                    out.reward[s]
                );
            }
        }
    }
    assert_eq!(arrived, 2);
    assert!(env.all_arrived());
}

#[test]
fn random_policy_episodes_run_to_completion_with_invariants() {
    for (yaml, seed) in [
        ("kind: intersection\n", 1u64),
        (
            "kind: intersection\ndemand: {vehicles_per_flow: 30, headway: 1}\ncontrol: builtin\n",
            2,
        ),
        ("kind: grid\ndemand: {vehicles_per_flow: 40}\n", 3),
        (
            "kind: grid\nrows: 1\ncols: 3\nmax_agents_per_flow: 20\ndemand: {vehicles_per_flow: 20}\n",
            4,
        ),
    ] {
        let mut env = make_env(&cfg(yaml)).unwrap();
        let (steps, total) = run_random_episode(&mut env, seed, true);
        assert!(total.is_finite());
        assert!(
            env.all_arrived() || steps == 3600,
            "{yaml}: ended at {steps}"
        );
        assert!(
            env.all_arrived(),
            "{yaml}: random policy deadlocked ({steps} steps)"
        );
    }
}

#[test]
fn a_foe_holding_right_of_way_is_still_a_foe() {
    let mut env = make_env(&cfg(TWO_CARS)).unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(4, &mut out);
    let mut actions = vec![GO; spec.num_slots];
    env.step(&actions, &mut out);
    actions[1] = YIELD;
    env.step(&actions, &mut out);
    // West asked for right of way within its decision distance and got it; south yields.
    let a = env
        .sim()
        .junction_approach(pherl_traffic::VehicleId(0))
        .unwrap();
    assert!(a.has_right_of_way && !a.inside);
    assert_eq!(
        out.obs[9 + 6],
        1.0,
        "south sees west (committed, approaching) as a foe"
    );
    assert_eq!(out.obs[6], 1.0, "west sees south");
    assert_eq!(out.obs[8], 1.0, "west's foe yielded");
    assert_eq!(out.obs[9 + 5], 1.0, "south decided to yield");
}

//! The highway scenario: hand-derived observations and rewards, masking, arrival,
//! the pheromone-free variant, built-in control, random episodes.

use crate::common;

use common::*;
use pherl_env::obs::{LEFT, RIGHT, STAY};
use pherl_env::{Control, MultiAgentEnv, StepOut, make_env};

/// 2 lanes, 2 zones per lane (500 m each), one vehicle on lane 0 at 20 m/s, no
/// dawdling, no blockage, field initialised to known values.
const ONE_CAR: &str = "kind: highway
lanes: 2
zones_per_lane: 2
vehicle: {sigma: 0}
demand: {vehicles: 1, depart_speed: 20}
blockage: {count: 0}
pheromone: {init: {values: [0.2, -0.4, 0.6, 0.0]}}
";

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-6
}

#[test]
fn hand_built_state_gives_hand_derived_observation_and_reward() {
    let mut env = make_env(&cfg(ONE_CAR)).unwrap();
    assert_eq!(
        env.spec().observation.names,
        [
            "pheromone_left",
            "pheromone_own",
            "pheromone_right",
            "lane_0",
            "lane_1"
        ]
    );
    let mut out = StepOut::new(env.spec());
    env.reset(1, &mut out);
    assert_eq!(
        out.active_count(),
        0,
        "nothing inserted before the first step"
    );
    let mut actions = vec![STAY; env.spec().num_slots];
    env.step(&actions, &mut out);
    // Inserted in step 1 with its back at 0: front 5 m + 20 m = 25 m, speed 20, accel 0,
    // zone l0_s0 (id 0). Contribution: speed 20 on [0,20] -> +1, accel 0 on [-4,4] -> 0,
    // mean 0.5. Zones: l0_s0=0, l0_s1=1, l1_s0=2, l1_s1=3.
    // eq. 4.4 (j=0.5): z0 = .1+.25 = .35, z1 = -.2, z2 = .3, z3 = 0.
    // eq. 4.5 (k=0.5, ahead->behind): z0 = .175-.1 = .075, z2 = .15; z1, z3 kept.
    let v = env.sim().vehicle(pherl_traffic::VehicleId(0)).unwrap();
    assert_eq!((v.position, v.speed, v.acceleration), (25.0, 20.0, 0.0));
    let f = env.field().values();
    for (got, want) in f.iter().zip([0.075, -0.2, 0.15, 0.0]) {
        assert!(close(*got, want), "{f:?}");
    }
    assert!(out.active[0]);
    assert_eq!(out.reward[0], 0.0, "no reward before its first action");
    // [left = l1_s0, own = l0_s0, right = padded with own], lane one-hot [1, 0].
    let row = &out.obs[..5];
    for (got, want) in row.iter().zip([0.15, 0.075, 0.075, 1.0, 0.0]) {
        assert!(close(*got, want), "{row:?}");
    }
    // Masks: a lane change into the wall (right of lane 0) is illegal.
    assert_eq!(&out.action_mask[..3], &[true, true, false]);
    // Action pheromones [stay, left, right] = [own, left, right].
    for (got, want) in out.action_pheromone[..3].iter().zip([0.075, 0.15, 0.075]) {
        assert!(close(*got, want));
    }
    // Step 2: the agent tries to go right (illegal): executed as stay, penalised.
    actions[0] = RIGHT;
    env.step(&actions, &mut out);
    let v = env.sim().vehicle(pherl_traffic::VehicleId(0)).unwrap();
    assert_eq!((v.lane_index, v.position), (0, 45.0));
    // eq. 4.4: z0 = .0375+.25 = .2875, z1 = -.1, z2 = .075, z3 = 0; eq. 4.5: z0 =
    // .14375-.05 = .09375, z2 = .0375. Perceived [.0375, .09375, .09375]: mean .075,
    // MAD .025. Reward eq. 6.6: e^-0.025 - 1 (not arrived) - 0.1 (illegal).
    let want = (-0.025f32).exp() - 1.1;
    assert!(close(out.reward[0], want), "{} vs {want}", out.reward[0]);
    assert_eq!(env.stats().illegal_actions, 1);
    // Step 3: left is legal and executed.
    actions[0] = LEFT;
    env.step(&actions, &mut out);
    assert_eq!(
        env.sim()
            .vehicle(pherl_traffic::VehicleId(0))
            .unwrap()
            .lane_index,
        1
    );
    assert_eq!(&out.obs[3..5], &[0.0, 1.0]);
    assert_eq!(
        &out.action_mask[..3],
        &[true, false, true],
        "left of the leftmost lane is a wall"
    );
    assert!(
        out.reward[0] < 0.0 && out.reward[0] > -1.0,
        "legal: e^-MAD - 1"
    );
}

#[test]
fn arriving_vehicle_leaves_the_agent_list_with_its_last_reward() {
    let yaml = "kind: highway
lanes: 2
length: 100
zones_per_lane: 1
vehicle: {sigma: 0}
demand: {vehicles: 2, depart_speed: 20}
blockage: {count: 0}
";
    let mut env = make_env(&cfg(yaml)).unwrap();
    let mut out = StepOut::new(env.spec());
    env.reset(3, &mut out);
    let actions = vec![STAY; env.spec().num_slots];
    let mut last_step = None;
    for _ in 0..20 {
        env.step(&actions, &mut out);
        if out.terminated[0] {
            last_step = Some(out.step);
            break;
        }
        assert!(out.active[0] || out.step == 0);
    }
    let t = last_step.expect("vehicle 0 arrives within 20 s on a 100 m road");
    assert!(!out.active[0], "an arrived agent is not active");
    assert!(!out.truncated[0]);
    // Last reward: the MAD term of its last zone, no step penalty (it reached the end).
    let r = out.reward[0];
    assert!(r > 0.0 && r <= 1.0, "last reward {r}");
    assert!(env.sim().has_arrived(pherl_traffic::VehicleId(0)));
    // Both vehicles depart at t=0 (one per lane) and arrive together: the episode ends.
    assert!(out.episode_done && env.all_arrived());
    assert!(out.terminated[1]);
    assert_eq!(t, out.step);
    let trip = env.trip_records().next().unwrap();
    assert!(trip.travel_time().unwrap() > 0.0);
}

#[test]
fn pheromone_free_variant_has_no_pheromone_columns_and_no_mad_term() {
    let yaml = ONE_CAR.replace(
        "pheromone: {init: {values: [0.2, -0.4, 0.6, 0.0]}}",
        "pheromone: {in_observation: false, in_reward: false}",
    );
    let c = cfg(&yaml);
    assert!(c.scenario_id().ends_with("-irl"));
    let mut env = make_env(&c).unwrap();
    let spec = env.spec().clone();
    assert_eq!(spec.observation.names, ["lane_0", "lane_1"]);
    assert!(
        spec.observation
            .names
            .iter()
            .all(|n| !n.contains("pheromone"))
    );
    let mut out = StepOut::new(&spec);
    env.reset(0, &mut out);
    let actions = vec![STAY; spec.num_slots];
    env.step(&actions, &mut out);
    assert_eq!(&out.obs[..2], &[1.0, 0.0]);
    env.step(&actions, &mut out);
    assert_eq!(out.reward[0], -1.0, "only the step penalty");
    // The field still runs (for the metrics), and action pheromones are still reported.
    assert!(env.field().updates() == 2);
}

#[test]
fn builtin_control_ignores_actions_and_changes_lanes_around_the_blockage() {
    let mut c = cfg("kind: highway\ndemand: {vehicles: 60}\n");
    c.set_control(Control::Builtin);
    let mut env = make_env(&c).unwrap();
    let (steps, _) = run_random_episode(&mut env, 11, true);
    assert!(
        env.all_arrived(),
        "built-in episode ends with all arrived ({steps} steps)"
    );
    assert_eq!(
        env.stats().illegal_actions,
        0,
        "actions are ignored, never penalised"
    );
    let lc: u32 = env.trip_records().map(|t| t.lane_changes).sum();
    assert!(lc > 0, "the built-in model changes lanes");
    assert!(env.blockage_start_time().is_some());
}

#[test]
fn random_policy_episodes_run_to_completion_with_invariants() {
    for (yaml, seed) in [
        ("kind: highway\n", 1u64),
        ("kind: highway\nlanes: 5\nlength: 1500\n", 2),
        (
            "kind: highway\nlanes: 2\nmax_agents: 20\ndemand: {vehicles: 20, depart_lanes: random}\n",
            3,
        ),
        (
            "kind: highway\nmask_unsafe_lane_changes: false\ndemand: {vehicles: 40}\n",
            4,
        ),
    ] {
        let mut env = make_env(&cfg(yaml)).unwrap();
        let (steps, total) = run_random_episode(&mut env, seed, true);
        assert!(total.is_finite());
        assert!(steps > 0 && steps <= 3600);
        assert!(
            env.all_arrived() || steps == 3600,
            "{yaml}: ended at {steps} without all arrived"
        );
        assert!(
            env.stats().illegal_actions > 0,
            "a uniform random policy hits walls"
        );
        if yaml.contains("mask_unsafe_lane_changes: false") {
            assert!(
                env.stats().refused_lane_changes > 0,
                "unmasked unsafe changes reach the simulator and are refused"
            );
        }
    }
}

#[test]
fn blockage_follows_table_6_4() {
    let c = cfg("kind: highway\n");
    let pherl_env::ScenarioConfig::Highway(h) = &c else {
        unreachable!()
    };
    let net = pherl_traffic::Network::straight_road(3, 1000.0, 20.0).unwrap();
    for seed in 0..50 {
        let b = pherl_env::highway::draw_blockages(h, &net, seed);
        assert_eq!(b.len(), 1);
        let b = b[0];
        // Anchor = downstream end: end in [750, 1000), size in [200, 300).
        assert!((750.0..1000.0).contains(&b.end()), "{b:?}");
        assert!((200.0..300.0).contains(&b.length), "{b:?}");
        assert!((10.0..60.0).contains(&b.from));
        let until = b.until.unwrap();
        assert!(until - b.from >= 10.0 && until <= 3600.0);
    }
}

#[test]
fn step_limit_truncates_active_agents_with_their_final_observation() {
    let mut env = make_env(&cfg(
        "kind: highway\nmax_steps: 5\nblockage: {count: 0}\ndemand: {vehicles: 30, headway: 1}\n",
    ))
    .unwrap();
    let spec = env.spec().clone();
    assert_eq!(spec.max_steps, 5);
    let mut out = StepOut::new(&spec);
    env.reset(0, &mut out);
    let actions = vec![STAY; spec.num_slots];
    let mut active_before = vec![false; spec.num_slots];
    for _ in 0..5 {
        active_before.copy_from_slice(&out.active);
        env.step(&actions, &mut out);
    }
    assert!(out.episode_done && !env.all_arrived());
    assert_eq!(out.active_count(), 0);
    let d = spec.observation.dim();
    for (s, &acted) in active_before.iter().enumerate() {
        // Exactly the agents that acted in the last step are truncated (bootstrap rows);
        // vehicles inserted in that very step never acted and are not reported.
        assert_eq!(out.truncated[s], acted, "slot {s}");
        if out.truncated[s] {
            assert!(!out.terminated[s]);
            assert_eq!(
                out.obs[s * d + 3..s * d + 6].iter().sum::<f32>(),
                1.0,
                "lane one-hot present"
            );
            assert!(out.reward[s] < 0.0);
        }
    }
    assert!(out.truncated.iter().any(|&t| t));
    // Stepping a finished episode changes nothing and reports it done.
    env.step(&actions, &mut out);
    assert!(out.episode_done && out.active_count() == 0);
}

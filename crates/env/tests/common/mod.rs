//! Helpers shared by the integration tests.
#![allow(dead_code)]

use pherl_env::{EnvSpec, MultiAgentEnv, ScenarioConfig, ScenarioEnv, StepOut};
use pherl_traffic::{LaneId, VehicleId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn cfg(yaml: &str) -> ScenarioConfig {
    ScenarioConfig::from_yaml_str(yaml).unwrap_or_else(|e| panic!("{e}\n{yaml}"))
}

/// Uniform over all actions (legal or not) for every slot.
pub fn random_actions(rng: &mut ChaCha8Rng, spec: &EnvSpec, actions: &mut [u32]) {
    for a in actions.iter_mut() {
        *a = rng.random_range(0..spec.action_count as u32);
    }
}

/// Checks the StepOut contract of `api.rs` and the simulator's invariants.
pub fn check_step(env: &ScenarioEnv, out: &StepOut) {
    let spec = env.spec();
    let (d, a) = (spec.observation.dim(), spec.action_count);
    let sim = env.sim();
    for s in 0..spec.num_slots {
        let row = &out.obs[s * d..(s + 1) * d];
        let reported = out.active[s] || out.terminated[s] || out.truncated[s];
        if !reported {
            assert!(
                row.iter().all(|&x| x == 0.0),
                "slot {s}: unreported row not zero"
            );
            assert_eq!(out.reward[s], 0.0);
        }
        assert!(out.reward[s].is_finite());
        assert!(
            !(out.active[s] && (out.terminated[s] || out.truncated[s])),
            "slot {s} active and finished"
        );
        if out.active[s] {
            let m = &out.action_mask[s * a..(s + 1) * a];
            assert!(
                m[spec.neutral_action as usize],
                "slot {s}: neutral action masked"
            );
            assert_eq!(
                sim.status(VehicleId(s as u32)),
                Some(pherl_traffic::VehicleStatus::Running)
            );
        }
        if reported {
            for (i, &x) in row.iter().enumerate() {
                assert!(
                    x >= spec.observation.low[i] && x <= spec.observation.high[i],
                    "slot {s}: {} = {x} out of bounds",
                    spec.observation.names[i]
                );
            }
        }
        if out.terminated[s] {
            assert!(sim.has_arrived(VehicleId(s as u32)));
        }
    }
    // Vehicles are conserved and every running vehicle is an agent (before truncation).
    assert_eq!(sim.inserted(), sim.running() + sim.arrived());
    if !out.episode_done {
        assert_eq!(
            out.active_count(),
            sim.running(),
            "every running vehicle acts"
        );
    }
    // No overlap on any lane: front first, each back at or ahead of the next front.
    let vlen = 5.0;
    for l in 0..sim.network().lane_count_total() {
        let mut prev: Option<f64> = None;
        for v in sim.lane_vehicles(LaneId(l as u32)) {
            let p = sim.vehicle(v).unwrap().position;
            if let Some(front) = prev {
                assert!(
                    front - vlen >= p - 1e-6,
                    "overlap on lane {l}: {front} then {p}"
                );
            }
            prev = Some(p);
        }
    }
    // Field within bounds, counts match running vehicles.
    assert!(
        env.field()
            .values()
            .iter()
            .all(|v| (-1.0..=1.0).contains(v))
    );
    let counted: u32 = env.zone_agent_counts().iter().sum();
    assert_eq!(counted as usize, sim.running());
}

/// Runs a random-policy episode to its end; returns (steps, sum of rewards).
pub fn run_random_episode(env: &mut ScenarioEnv, seed: u64, check: bool) -> (u32, f64) {
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(seed, &mut out);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xABCD);
    let mut actions = vec![0u32; spec.num_slots];
    let mut total = 0.0f64;
    while !out.episode_done {
        random_actions(&mut rng, &spec, &mut actions);
        env.step(&actions, &mut out);
        total += out.reward.iter().map(|&r| f64::from(r)).sum::<f64>();
        if check {
            check_step(env, &out);
        }
    }
    (out.step, total)
}

//! Helpers shared by the integration tests.
#![allow(dead_code)]

use pherl_env::{EnvSpec, MultiAgentEnv, ScenarioConfig, ScenarioEnv, ScenarioKind, StepOut};
use pherl_env_api::{ContractMonitor, ContractViolation};
use pherl_traffic::{LaneId, VehicleId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn cfg(yaml: &str) -> ScenarioConfig {
    ScenarioConfig::from_yaml_str(yaml).unwrap_or_else(|e| panic!("{e}\n{yaml}"))
}

/// `kind`'s defaults with the demand cut to at most `vehicles` (counted as the kind's
/// `demand_unit` says) at the default insertion speed, so that its episodes are short.
pub fn small_demand(kind: ScenarioKind, vehicles: u32) -> ScenarioConfig {
    let mut c = kind.default_config();
    let (default, depart_speed) = c.scenario().demand();
    c.set_demand(default.min(vehicles), depart_speed);
    c.validate()
        .unwrap_or_else(|e| panic!("{kind} with {vehicles} vehicles: {e}"));
    c
}

/// Uniform over all actions (legal or not) for every slot.
pub fn random_actions(rng: &mut ChaCha8Rng, spec: &EnvSpec, actions: &mut [u32]) {
    for a in actions.iter_mut() {
        *a = rng.random_range(0..spec.action_count as u32);
    }
}

/// Checks what the env contract (`pherl_env_api::ContractMonitor`, run beside this by
/// [`run_random_episode`]) cannot: the scenario against its simulator's invariants.
pub fn check_scenario(env: &ScenarioEnv, out: &StepOut) {
    let spec = env.spec();
    let sim = env.sim();
    for s in 0..spec.num_slots {
        if out.active[s] {
            assert_eq!(
                sim.status(VehicleId(s as u32)),
                Some(pherl_traffic::VehicleStatus::Running)
            );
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
    let mut contract = ContractMonitor::for_env(env);
    let mut state = vec![0.0; env.state_dim()];
    // The contract's verdict on the latest output, its state, then the simulator.
    let check_all = |env: &ScenarioEnv,
                     out: &StepOut,
                     contract: &ContractMonitor,
                     state: &mut [f32],
                     r: Result<(), ContractViolation>| {
        r.unwrap_or_else(|e| panic!("{e}"));
        env.state(state);
        contract
            .check_state(state)
            .unwrap_or_else(|e| panic!("{e}"));
        check_scenario(env, out);
    };
    env.reset(seed, &mut out);
    if check {
        let r = contract.after_reset(seed, &out);
        check_all(env, &out, &contract, &mut state, r);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xABCD);
    let mut actions = vec![0u32; spec.num_slots];
    let mut total = 0.0f64;
    while !out.episode_done {
        random_actions(&mut rng, &spec, &mut actions);
        env.step(&actions, &mut out);
        total += out.reward.iter().map(|&r| f64::from(r)).sum::<f64>();
        if check {
            let r = contract.after_step(&out);
            check_all(env, &out, &contract, &mut state, r);
        }
    }
    (out.step, total)
}

//! Every scenario keeps the env API's contract (`pherl_env_api::check_contract`: spec,
//! shapes, masks, active / terminated / truncated semantics, determinism under a seed),
//! at the thesis's defaults and in the variants that change what an episode looks like.

mod common;

use common::*;
use pherl_env::make_env;
use pherl_env_api::{ContractConfig, check_contract};

fn check(name: &str, yaml: &str) {
    let mut env = make_env(&cfg(yaml)).unwrap();
    let r = check_contract(&mut env, &ContractConfig::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(r.episodes, 2, "{name}");
    assert!(
        r.agent_steps > 0 && r.terminated + r.truncated > 0,
        "{name}: {r:?}"
    );
}

#[test]
fn the_three_scenarios_at_the_thesis_defaults() {
    check("highway", "kind: highway\n");
    check("intersection", "kind: intersection\n");
    check("grid", "kind: grid\n");
}

#[test]
fn variants_keep_the_contract() {
    for (name, yaml) in [
        // Truncation: the step limit cuts vehicles off mid-road.
        (
            "highway, truncated",
            "kind: highway\nmax_steps: 40\nblockage: {count: 0}\ndemand: {vehicles: 30}\n",
        ),
        (
            "grid, truncated",
            "kind: grid\nmax_steps: 60\ndemand: {vehicles_per_flow: 10}\n",
        ),
        // The simulator drives: actions ignored, never penalised.
        (
            "intersection, builtin",
            "kind: intersection\ncontrol: builtin\ndemand: {vehicles_per_flow: 10}\n",
        ),
        // No pheromones in the observation (IRL's observation space).
        (
            "highway, no pheromone observation",
            "kind: highway\nlanes: 2\npheromone: {in_observation: false}\ndemand: {vehicles: 20}\n",
        ),
    ] {
        check(name, yaml);
    }
}

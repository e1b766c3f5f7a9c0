//! Every scenario keeps the env API's contract (`pherl_env_api::check_contract`: spec,
//! shapes, masks, active / terminated / truncated semantics, determinism under a seed):
//! every registered kind (`ScenarioKind::ALL`) at its defaults and under built-in
//! control, and the variants that change what an episode looks like.

use crate::common;

use common::*;
use pherl_env::{Control, ScenarioConfig, ScenarioKind, make_env};
use pherl_env_api::{ContractConfig, check_contract};

fn check(name: &str, cfg: &ScenarioConfig) {
    let mut env = make_env(cfg).unwrap();
    let r = check_contract(&mut env, &ContractConfig::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(r.episodes, 2, "{name}");
    assert!(
        r.agent_steps > 0 && r.terminated + r.truncated > 0,
        "{name}: {r:?}"
    );
}

#[test]
fn every_kind_at_its_defaults() {
    for &kind in ScenarioKind::ALL {
        check(kind.name(), &kind.default_config());
    }
}

#[test]
fn every_kind_under_builtin_control() {
    // The simulator drives: actions ignored, never penalised.
    for &kind in ScenarioKind::ALL {
        let mut c = small_demand(kind, 10);
        c.set_control(Control::Builtin);
        check(&format!("{kind}, builtin"), &c);
    }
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
        // No pheromones in the observation (IRL's observation space).
        (
            "highway, no pheromone observation",
            "kind: highway\nlanes: 2\npheromone: {in_observation: false}\ndemand: {vehicles: 20}\n",
        ),
    ] {
        check(name, &cfg(yaml));
    }
}

#[test]
fn the_global_state_is_the_field_one_value_per_zone() {
    use pherl_env::{MultiAgentEnv, StepOut, make_vec_env};
    for &kind in ScenarioKind::ALL {
        let c = kind.default_config();
        let mut env = make_env(&c).unwrap();
        let zones = env.field().values().len();
        let space = env
            .state_space()
            .expect("every scenario has a state")
            .clone();
        assert_eq!((space.dim(), env.state_dim()), (zones, zones), "{kind}");
        assert!(
            space.names.iter().all(|n| n.starts_with("pheromone_")),
            "{kind}"
        );
        let mut out = StepOut::new(env.spec());
        let mut state = vec![f32::NAN; zones];
        env.reset(3, &mut out);
        let actions = vec![env.spec().neutral_action; env.spec().num_slots];
        for _ in 0..20 {
            env.step(&actions, &mut out);
            env.state(&mut state);
            assert_eq!(state, env.field().values(), "{kind}");
        }

        let mut v = make_vec_env(&c, 3, 5, 1).unwrap();
        v.reset();
        let mut batch = vec![f32::NAN; 3 * v.state_dim()];
        v.batched_state(&mut batch);
        for (i, e) in v.envs().iter().enumerate() {
            assert_eq!(
                &batch[i * zones..(i + 1) * zones],
                e.field().values(),
                "{kind}"
            );
        }
    }
    // 3 lanes × 4 zones at the highway's defaults (§4.2.8).
    let hw = make_env(&cfg("kind: highway\n")).unwrap();
    assert_eq!(hw.state_dim(), 12);
}

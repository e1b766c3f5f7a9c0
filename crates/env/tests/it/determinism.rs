//! Same seed, same episode, bit for bit — single env, and vectorised with 1 and 2
//! threads, for every registered kind (`ScenarioKind::ALL`); next-step auto-reset.

use crate::common;

use common::*;
use pherl_env::{MultiAgentEnv, ScenarioConfig, ScenarioKind, StepOut, make_env, make_vec_env};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Every registered kind at its defaults but 20 vehicles (per flow where the kind counts
/// flows), for short episodes.
fn scenarios() -> impl Iterator<Item = (ScenarioKind, ScenarioConfig)> {
    ScenarioKind::ALL.iter().map(|&k| (k, small_demand(k, 20)))
}

fn trace(cfg: &ScenarioConfig, seed: u64) -> Vec<u8> {
    let mut env = make_env(cfg).unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(seed, &mut out);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut actions = vec![0; spec.num_slots];
    let mut bytes = Vec::new();
    while !out.episode_done {
        random_actions(&mut rng, &spec, &mut actions);
        env.step(&actions, &mut out);
        bytes.extend(out.obs.iter().flat_map(|x| x.to_bits().to_le_bytes()));
        bytes.extend(out.reward.iter().flat_map(|x| x.to_bits().to_le_bytes()));
        bytes.extend(out.active.iter().map(|&b| b as u8));
        bytes.extend(
            env.field()
                .values()
                .iter()
                .flat_map(|x| x.to_bits().to_le_bytes()),
        );
    }
    bytes
}

#[test]
fn same_seed_same_episode_bit_for_bit() {
    for (kind, cfg) in scenarios() {
        let a = trace(&cfg, 42);
        assert_eq!(a, trace(&cfg, 42), "{kind}");
        assert_ne!(a, trace(&cfg, 43), "{kind}: different seeds should differ");
    }
}

fn vec_trace(cfg: &ScenarioConfig, threads: usize) -> Vec<u32> {
    let mut v = make_vec_env(cfg, 3, 7, threads).unwrap();
    let spec = v.spec().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut actions = vec![0; spec.num_slots * v.len()];
    let mut bits = Vec::new();
    v.reset();
    for _ in 0..400 {
        random_actions(&mut rng, &spec, &mut actions);
        v.step(&actions);
        for (i, o) in v.outs().iter().enumerate() {
            bits.extend(o.obs.iter().map(|x| x.to_bits()));
            bits.extend(o.reward.iter().map(|x| x.to_bits()));
            bits.push(o.episode_done as u32);
            bits.push(v.just_reset(i) as u32);
        }
    }
    bits
}

#[test]
fn vectorised_results_do_not_depend_on_the_thread_count() {
    for (kind, cfg) in scenarios() {
        let one = vec_trace(&cfg, 1);
        let two = vec_trace(&cfg, 2);
        assert!(one == two, "{kind}: 1 and 2 threads differ");
    }
}

#[test]
fn vec_env_auto_resets_after_an_episode() {
    let mut v = make_vec_env(
        &cfg("kind: highway\nlength: 100\nblockage: {count: 0}\ndemand: {vehicles: 3}\n"),
        2,
        0,
        2,
    )
    .unwrap();
    let spec = v.spec().clone();
    let actions = vec![0; spec.num_slots * 2];
    v.reset();
    let mut resets = 0;
    for _ in 0..60 {
        v.step(&actions);
        if v.just_reset(0) {
            resets += 1;
            assert!(!v.outs()[0].episode_done);
            assert_eq!(v.outs()[0].step, 0);
        }
    }
    assert!(resets >= 2, "short episodes restart ({resets})");
    assert!(v.episodes_started(0) >= 3);
    let mut batch = vec![0.0; v.len() * spec.num_slots * spec.observation.dim()];
    v.batched_obs(&mut batch);
    assert_eq!(
        &batch[..spec.observation.dim()],
        &v.outs()[0].obs[..spec.observation.dim()]
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Random small highways: random episodes keep every invariant.
    #[test]
    fn random_highways_keep_invariants(lanes in 1u32..5, vehicles in 1u32..40, seed in 0u64..1000, speed in 0.0f64..20.0) {
        let yaml = format!("kind: highway\nlanes: {lanes}\nlength: 600\ndemand: {{vehicles: {vehicles}, depart_speed: {speed}}}\nblockage: {{position_min: 300, position_max: 600}}\n");
        let mut env = make_env(&cfg(&yaml)).unwrap();
        let (steps, _) = run_random_episode(&mut env, seed, true);
        prop_assert!(steps <= 3600);
    }
}

#[test]
fn too_many_slots_over_all_copies_are_refused_before_any_copy_is_built() {
    // 4096 copies of 100000 slots each (each value valid alone): 4.1e8 slots, far past
    // vec_env::MAX_SLOTS; refused with a message naming the sizes, not an aborted
    // allocation.
    let big = cfg("kind: highway\nmax_agents: 100000\ndemand: {vehicles: 1}\n");
    use pherl_env::vec_env::{MAX_SLOTS, check_size};
    let e = make_vec_env(&big, 4096, 0, 1).err().expect("refused");
    let m = e.to_string();
    let says = format!("4096 copies × 100000 agent slots each exceed the {MAX_SLOTS}");
    assert!(m.contains(&says), "{m}");
    // At the bound itself, accepted (the check is `>`).
    assert!(check_size(MAX_SLOTS / 4096, 4096).is_ok());
    assert!(check_size(MAX_SLOTS / 4096 + 1, 4096).is_err());
    assert!(check_size(usize::MAX, 2).is_err());
}

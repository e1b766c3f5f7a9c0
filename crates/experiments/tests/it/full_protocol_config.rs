//! `configs/reproduce.yaml` is the thesis's protocol: both reward profiles, every method
//! (the thesis's four and `neutral`), 5 seeds × the 10-trial grid, and the training
//! budgets of Tables 6.6 (PPO, highway, 1e6 agent-steps), 6.10 (TD3, intersection, 1e6)
//! and 6.14 (TD3, grid, 5e6 with a 5e6 replay and 180000 warm-up steps).

use pherl_env::RewardProfile;
use pherl_experiments::ReproduceConfig;
use pherl_experiments::config::{PolicyKind, Trial};
use pherl_learn::Algorithm;
use std::path::Path;

#[test]
fn full_protocol_runs_both_profiles_at_thesis_budgets() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/reproduce.yaml");
    let cfg = ReproduceConfig::from_file(&path).expect("configs/reproduce.yaml validates");
    assert_eq!(cfg.reward_profiles, RewardProfile::ALL.to_vec());
    for m in PolicyKind::THESIS.iter().chain([&PolicyKind::Neutral]) {
        assert!(cfg.methods.contains(m), "{m:?} not run");
    }
    assert_eq!(cfg.seeds.len(), 5);
    let plan = |name: &str| {
        cfg.scenarios
            .iter()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("no scenario {name}"))
    };
    for p in &cfg.scenarios {
        assert_eq!(p.trials, Trial::thesis_grid(), "{}", p.name);
        assert_eq!(p.learn.early_stop_patience, 5, "{}", p.name);
    }
    let hw = &plan("highway").learn;
    assert_eq!((hw.algorithm, hw.total_steps), (Algorithm::Ppo, 1_000_000));
    // Table 6.6's PPO values (the defaults).
    assert_eq!(
        (
            hw.ppo.lr,
            hw.ppo.train_batch_size,
            hw.ppo.minibatch_size,
            hw.ppo.sgd_iters
        ),
        (5e-5, 4000, 128, 30)
    );
    let ix = &plan("intersection").learn;
    assert_eq!((ix.algorithm, ix.total_steps), (Algorithm::Td3, 1_000_000));
    assert_eq!(
        (
            ix.td3.buffer_size,
            ix.td3.learning_starts,
            ix.td3.batch_size
        ),
        (1_000_000, 18_000, 512)
    );
    let grid = &plan("grid").learn;
    assert_eq!(
        (grid.algorithm, grid.total_steps),
        (Algorithm::Td3, 5_000_000)
    );
    assert_eq!(
        (grid.td3.buffer_size, grid.td3.learning_starts),
        (5_000_000, 180_000)
    );
}

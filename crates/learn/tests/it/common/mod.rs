//! Shared helpers of the integration tests.
#![allow(dead_code)]

use pherl_learn::{Algorithm, LearnConfig, NoProgress, TrainOptions};
use std::path::PathBuf;

/// A fresh, empty directory under the system temp dir.
pub fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pherl-learn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Quiet options.
pub fn quiet() -> TrainOptions<'static> {
    TrainOptions {
        progress: &NoProgress,
        accept_config_changes: false,
    }
}

/// A small, fast PPO config for toy envs.
pub fn small_ppo() -> LearnConfig {
    let mut c = LearnConfig::new(Algorithm::Ppo);
    c.num_envs = 2;
    c.threads = 1;
    c.eval_episodes = 2;
    c.ppo.hidden = vec![32, 32];
    c.ppo.train_batch_size = 256;
    c.ppo.minibatch_size = 64;
    c.ppo.sgd_iters = 8;
    c.ppo.lr = 3e-3;
    c.ppo.gae_lambda = 0.95;
    c.ppo.kl_coef = 0.0;
    c.ppo.ent_coef = 0.01;
    c
}

/// A small, fast TD3 config for toy envs.
pub fn small_td3() -> LearnConfig {
    let mut c = LearnConfig::new(Algorithm::Td3);
    c.num_envs = 2;
    c.threads = 1;
    c.eval_episodes = 2;
    c.td3.hidden = vec![32, 32];
    c.td3.batch_size = 64;
    c.td3.buffer_size = 20_000;
    c.td3.learning_starts = 300;
    c.td3.train_every = 1;
    c.td3.steps_per_iteration = 250;
    c
}

/// A small, fast DQN config for toy envs.
pub fn small_dqn() -> LearnConfig {
    let mut c = LearnConfig::new(Algorithm::Dqn);
    c.num_envs = 2;
    c.threads = 1;
    c.eval_episodes = 2;
    c.dqn.hidden = vec![32, 32];
    c.dqn.batch_size = 64;
    c.dqn.buffer_size = 20_000;
    c.dqn.learning_starts = 300;
    c.dqn.train_every = 1;
    c.dqn.target_update_every = 100;
    c.dqn.epsilon_decay_steps = 1000;
    c.dqn.steps_per_iteration = 250;
    c
}

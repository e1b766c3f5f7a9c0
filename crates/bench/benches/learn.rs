//! SGD hot paths at the thesis's shapes (64×64 hidden layers; Tables 6.6, 6.10):
//! - PPO minibatch update (forward, loss, backward, Adam) for the highway: obs 6
//!   (3 pheromones + 3-lane one-hot), 3 actions, minibatch 128.
//! - PPO batched acting forward for 80 agents (4 envs × 20 vehicles).
//! - TD3 update for the intersection: obs 9 (4 pheromones + 5 booleans), 2 actions,
//!   minibatch 512 (one critic step of both critics; actor + targets every 2nd).
//!
//! Full-run SGD cost: PPO 1M agent-steps = 250 iterations × 30 epochs × 31 minibatches
//! = 232,500 minibatch updates; TD3 1M agent-steps = (1M − 18k) / `train_every` updates.

use criterion::{Criterion, criterion_group, criterion_main};
use pherl_learn::bench_support::{PpoBench, Td3Bench, highway_ppo, intersection_td3};
use std::hint::black_box;
use std::time::Duration;

fn ppo(c: &mut Criterion) {
    let mut b = PpoBench::new(&highway_ppo(), 6, 3, 20);
    c.bench_function("ppo_minibatch_update_highway_mb128", |bch| {
        bch.iter(|| black_box(b.minibatch_update()))
    });
    c.bench_function("ppo_act_forward_80_agents", |bch| {
        bch.iter(|| black_box(b.act_forward(80)))
    });
}

fn td3(c: &mut Criterion) {
    let mut b = Td3Bench::new(&intersection_td3(), 9, 2, 20_000);
    c.bench_function("td3_update_intersection_mb512", |bch| {
        bch.iter(|| b.update())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3)).sample_size(20);
    targets = ppo, td3
}
criterion_main!(benches);

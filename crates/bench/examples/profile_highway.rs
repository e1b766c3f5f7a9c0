//! Runs the highway benchmark case for a fixed number of episodes (for `perf stat` /
//! `perf record`): `profile_highway [EPISODES]`.
use pherl_bench::env::{FastRng, highway_case_config, run_episode};
use pherl_env::{MultiAgentEnv, StepOut, make_env};

fn main() {
    let eps: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let mut env = make_env(&highway_case_config()).unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![0; spec.num_slots];
    let mut rng = FastRng::new(1);
    let t = std::time::Instant::now();
    let mut n = 0u64;
    for seed in 0..eps {
        n += run_episode(&mut env, &mut out, &mut actions, &mut rng, seed);
    }
    println!(
        "{n} agent-steps, {:.0} agent-steps/s wall",
        n as f64 / t.elapsed().as_secs_f64()
    );
}

//! One random-policy episode per iteration of each scenario (thesis defaults), reset
//! included; throughput in agent-steps. Shares its cases with `pherl bench env`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pherl_bench::env::{FastRng, cases, run_episode};
use pherl_env::{MultiAgentEnv, StepOut, make_env};

fn bench_episodes(c: &mut Criterion) {
    let mut group = c.benchmark_group("env_episode");
    group.sample_size(10);
    for case in cases().into_iter().filter(|c| c.copies == 1) {
        let mut env = make_env(&case.config).unwrap();
        let spec = env.spec().clone();
        let mut out = StepOut::new(&spec);
        let mut actions = vec![0u32; spec.num_slots];
        // Agent-steps of the (deterministic) episode measured below.
        let n = run_episode(&mut env, &mut out, &mut actions, &mut FastRng::new(1), 7);
        group.throughput(Throughput::Elements(n));
        group.bench_function(&case.name, |b| {
            b.iter(|| {
                black_box(run_episode(
                    &mut env,
                    &mut out,
                    &mut actions,
                    &mut FastRng::new(1),
                    7,
                ))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_episodes);
criterion_main!(benches);

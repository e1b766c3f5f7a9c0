//! Criterion bench of the simulator step on the two cases of `pherl_bench::sim`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pherl_bench::sim::{GRID_STEPS, grid_case, highway_case};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_step");
    g.sample_size(10);
    let hw = highway_case().expect("highway case");
    let mut probe = hw.clone();
    let mut updates = 0u64;
    while !probe.all_arrived() && probe.steps() < 3600 {
        probe.step();
        updates += probe.last_step_stats().vehicle_updates as u64;
    }
    g.throughput(Throughput::Elements(updates));
    g.bench_function("highway_3x1000_100veh_blockage_episode", |b| {
        b.iter_batched(
            || hw.clone(),
            |mut s| {
                while !s.all_arrived() && s.steps() < 3600 {
                    s.step();
                }
                s
            },
            criterion::BatchSize::LargeInput,
        )
    });
    let grid = grid_case().expect("grid case");
    let mut probe = grid.clone();
    let mut updates = 0u64;
    for _ in 0..GRID_STEPS {
        probe.step();
        updates += probe.last_step_stats().vehicle_updates as u64;
    }
    g.throughput(Throughput::Elements(updates));
    g.bench_function("grid_10x10_10000veh_100steps", |b| {
        b.iter_batched(
            || grid.clone(),
            |mut s| {
                for _ in 0..GRID_STEPS {
                    s.step();
                }
                s
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

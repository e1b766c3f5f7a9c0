//! One full field update (deposit + evaporate + diffuse), small and large.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pherl_pheromone::{Deposits, Field, FieldConfig};

#[path = "../tests/common/mod.rs"]
mod common;

fn bench_update(c: &mut Criterion) {
    let features = common::speed_accel();
    let mut group = c.benchmark_group("field_update");
    // 12 zones (3 lanes × 4, the thesis highway) with 100 agents; 10,000 zones with 100,000.
    for (name, rows, cols, n_agents) in [
        ("12z_100a", 3, 4, 100),
        ("10000z_100000a", 100, 100, 100_000),
    ] {
        let graph = common::grid_graph(rows, cols);
        let n = graph.n_zones();
        let mut field = Field::new(graph, FieldConfig::default(), 1).unwrap();
        let (zones, feats) = common::agents(n, n_agents, 2);
        group.bench_function(name, |b| {
            b.iter(|| {
                field
                    .update(black_box(Deposits::features(&features, &zones, &feats)))
                    .unwrap();
                black_box(field.values()[0])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_update);
criterion_main!(benches);

//! Shared fixtures for integration tests and benches: a grid-like zone graph and seeded
//! agent deposits.
#![allow(dead_code)]

use pherl_pheromone::{Feature, FeatureSet, ZoneGraph};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `rows × cols` zones; zone `(r, c)` is influenced by `(r, c+1)` (the zone "ahead"), and
/// by one or two lateral neighbours on a fixed pattern: 1–3 influencers per zone.
pub fn grid_graph(rows: usize, cols: usize) -> ZoneGraph {
    let mut b = ZoneGraph::builder();
    b.add_zones(rows * cols);
    let id = |r: usize, c: usize| (r * cols + c) as u32;
    for r in 0..rows {
        for c in 0..cols {
            let me = id(r, c);
            if c + 1 < cols {
                b.edge(id(r, c + 1), me);
            }
            if r + 1 < rows && (r + c) % 2 == 0 {
                b.edge(id(r + 1, c), me);
            }
            // The last column has no zone ahead: give it a lateral influencer instead.
            if r > 0 && ((r + 2 * c) % 3 == 0 || (c + 1 == cols && (r + c) % 2 == 1)) {
                b.edge(id(r - 1, c), me);
            }
        }
    }
    b.build().expect("grid graph is valid")
}

/// Speed on [0, 20] and acceleration on [-4, 4], both positive (the highway features).
pub fn speed_accel() -> FeatureSet {
    FeatureSet::new(vec![
        Feature::positive("speed", 0.0, 20.0),
        Feature::positive("accel", -4.0, 4.0),
    ])
    .expect("valid features")
}

/// `agents` agents in random zones with random in-bound speed/acceleration rows.
pub fn agents(n_zones: usize, agents: usize, seed: u64) -> (Vec<u32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let zones = (0..agents)
        .map(|_| rng.random_range(0..n_zones as u32))
        .collect();
    let feats = (0..agents)
        .flat_map(|_| {
            [
                rng.random_range(0.0..20.0f32),
                rng.random_range(-4.0..4.0f32),
            ]
        })
        .collect::<Vec<f32>>();
    (zones, feats)
}

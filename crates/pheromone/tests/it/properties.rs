//! Property tests of the field's invariants: bounded and finite values for any inputs,
//! order-independent diffusion, and the ranges of the distribution metrics.

use pherl_pheromone::{
    Deposits, EmptyZone, Feature, FeatureSet, Field, FieldConfig, Init, MultiInfluencer, ZoneGraph,
    field_entropy, field_gini, gini, mad_reward, shannon_entropy,
};
use proptest::prelude::*;

/// A random graph description: zone count, edges (deduplicated, no self-loops).
fn graph_parts() -> impl Strategy<Value = (usize, Vec<(u32, u32)>)> {
    (1usize..24).prop_flat_map(|n| {
        let edges = prop::collection::vec((0..n as u32, 0..n as u32), 0..(3 * n));
        (Just(n), edges).prop_map(|(n, raw)| {
            let mut edges: Vec<(u32, u32)> = Vec::new();
            for (a, b) in raw {
                if a != b && !edges.contains(&(a, b)) {
                    edges.push((a, b));
                }
            }
            (n, edges)
        })
    })
}

fn build(n: usize, edges: &[(u32, u32)]) -> ZoneGraph {
    let mut b = ZoneGraph::builder();
    b.add_zones(n);
    for &(a, c) in edges {
        b.edge(a, c);
    }
    b.build().unwrap()
}

fn empty_rule() -> impl Strategy<Value = EmptyZone> {
    prop_oneof![
        Just(EmptyZone::Evaporate),
        Just(EmptyZone::Hold),
        (-1.0f32..=1.0).prop_map(EmptyZone::Deposit),
    ]
}

fn multi_rule() -> impl Strategy<Value = MultiInfluencer> {
    prop_oneof![
        Just(MultiInfluencer::MeanOfInfluencers),
        Just(MultiInfluencer::Sequential)
    ]
}

/// Any non-NaN f32, including huge and infinite values (clamped by the field).
fn wild_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        -30.0f32..50.0,
        prop::num::f32::NORMAL | prop::num::f32::INFINITE | prop::num::f32::ZERO,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn values_stay_finite_and_in_range(
        (n, edges) in graph_parts(),
        j in 0.0f32..=1.0,
        k in 0.0f32..=1.0,
        empty in empty_rule(),
        multi in multi_rule(),
        seed in any::<u64>(),
        agents in prop::collection::vec((any::<u32>(), wild_f32(), wild_f32()), 0..60),
        steps in 1usize..6,
    ) {
        let config = FieldConfig { evaporation: j, diffusion: k, empty_zone: empty, multi_influencer: multi, ..Default::default() };
        let mut field = Field::new(build(n, &edges), config, seed).unwrap();
        let features = FeatureSet::new(vec![
            Feature::positive("speed", 0.0, 20.0),
            Feature::negative("wait", 0.0, 100.0),
        ]).unwrap();
        let zones: Vec<u32> = agents.iter().map(|a| a.0 % n as u32).collect();
        let rows: Vec<f32> = agents.iter().flat_map(|a| [a.1, a.2]).collect();
        let contribs: Vec<f32> = agents.iter().map(|a| a.1).collect();
        for s in 0..steps {
            if s % 2 == 0 {
                field.update(Deposits::features(&features, &zones, &rows)).unwrap();
            } else {
                field.update(Deposits::contributions(&zones, &contribs)).unwrap();
            }
            for &v in field.values() {
                prop_assert!(v.is_finite() && (-1.0..=1.0).contains(&v), "value {v}");
            }
        }
        let g = field_gini(field.values()).unwrap();
        prop_assert!((0.0..=1.0).contains(&g));
        let r = mad_reward(field.values(), 1.0);
        prop_assert!(r > 0.0 && r <= 1.0);
    }

    #[test]
    fn update_is_independent_of_zone_numbering(
        (n, edges) in graph_parts(),
        j in 0.0f32..=1.0,
        k in 0.0f32..=1.0,
        multi in multi_rule(),
        empty in empty_rule(),
        init in prop::collection::vec(-1.0f32..=1.0, 24),
        agents in prop::collection::vec((any::<u32>(), -1.0f32..=1.0), 0..60),
        perm_seed in prop::collection::vec(any::<u32>(), 24),
    ) {
        let init = init[..n].to_vec();
        // A permutation pi of 0..n from random keys.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&z| (perm_seed[z], z));
        let mut pi = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            pi[old] = new as u32;
        }
        let zones: Vec<u32> = agents.iter().map(|a| a.0 % n as u32).collect();
        let contribs: Vec<f32> = agents.iter().map(|a| a.1).collect();

        let config = |init: Vec<f32>| FieldConfig {
            evaporation: j, diffusion: k, multi_influencer: multi, empty_zone: empty,
            init: Init::Values(init), ..Default::default()
        };
        let mut a = Field::new(build(n, &edges), config(init.clone()), 0).unwrap();
        a.update(Deposits::contributions(&zones, &contribs)).unwrap();

        // Relabel every zone z as pi[z]: edges (same declaration order), values, deposits.
        let p_edges: Vec<(u32, u32)> = edges.iter().map(|&(x, y)| (pi[x as usize], pi[y as usize])).collect();
        let mut p_init = vec![0.0; n];
        for (z, &v) in init.iter().enumerate() {
            p_init[pi[z] as usize] = v;
        }
        let p_zones: Vec<u32> = zones.iter().map(|&z| pi[z as usize]).collect();
        let mut b = Field::new(build(n, &p_edges), config(p_init), 0).unwrap();
        b.update(Deposits::contributions(&p_zones, &contribs)).unwrap();

        for (z, &p) in pi.iter().enumerate() {
            prop_assert_eq!(a.values()[z].to_bits(), b.values()[p as usize].to_bits(), "zone {}", z);
        }
    }

    #[test]
    fn metrics_stay_in_their_ranges(xs in prop::collection::vec(0.0f64..1e6, 0..64)) {
        let n = xs.len();
        let g = gini(&xs).unwrap();
        prop_assert!((0.0..=1.0).contains(&g));
        if n > 0 {
            prop_assert!(g <= (n as f64 - 1.0) / n as f64 + 1e-12);
            // eq. 6.4 literally (O(n²)) agrees with the sorted formula.
            let total: f64 = xs.iter().sum();
            if total > 0.0 {
                let pair: f64 = xs.iter().flat_map(|a| xs.iter().map(move |b| (a - b).abs())).sum();
                let reference = pair / (2.0 * (n * n) as f64 * (total / n as f64));
                prop_assert!((g - reference).abs() < 1e-9, "{g} vs {reference}");
            }
        }
        let h = shannon_entropy(&xs).unwrap();
        let max = if n > 0 { (n as f64).log2() } else { 0.0 };
        prop_assert!(h >= 0.0 && h <= max + 1e-12, "H = {h}, log2 n = {max}");
    }

    #[test]
    fn field_metrics_stay_in_their_ranges(vs in prop::collection::vec(-1.0f32..=1.0, 1..64)) {
        let g = field_gini(&vs).unwrap();
        prop_assert!((0.0..=1.0).contains(&g));
        let h = field_entropy(&vs).unwrap();
        prop_assert!(h >= 0.0 && h <= (vs.len() as f64).log2() + 1e-12);
    }
}

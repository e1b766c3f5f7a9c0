//! Proves that a full field update (and a perception read, and the MAD reward) allocate
//! nothing after warm-up, with a counting global allocator. One test only, so no other
//! test thread allocates while it counts (the counter is per thread anyway).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use pherl_pheromone::{
    Deposits, Field, FieldConfig, MultiInfluencer, PadRule, Perception, ZoneId, mad_reward,
};

mod common;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(|c| c.get())
}

#[test]
fn field_update_allocates_nothing_after_warm_up() {
    let features = common::speed_accel();
    let graph = common::grid_graph(100, 100);
    let n = graph.n_zones();
    let perception = Perception::from_fn(&graph, 3, PadRule::Own, |z| {
        let i = z.0;
        [
            i.checked_sub(1).map(ZoneId),
            Some(z),
            (i + 1 < n as u32).then_some(ZoneId(i + 1)),
        ]
    })
    .unwrap();
    let (zones, feats) = common::agents(n, 100_000, 3);
    let contribs: Vec<f32> = (0..zones.len())
        .map(|a| (a % 21) as f32 / 10.0 - 1.0)
        .collect();
    let mut seen = [0.0f32; 3];

    for rule in [
        MultiInfluencer::MeanOfInfluencers,
        MultiInfluencer::Sequential,
    ] {
        let config = FieldConfig {
            multi_influencer: rule,
            update_every: 2,
            ..Default::default()
        };
        let mut field = Field::new(graph.clone(), config, 9).unwrap();
        // Warm-up.
        field
            .update(Deposits::features(&features, &zones, &feats))
            .unwrap();

        let before = allocations();
        let mut reward = 0.0;
        for step in 0..10 {
            field
                .update(Deposits::features(&features, &zones, &feats))
                .unwrap();
            field
                .update(Deposits::contributions(&zones, &contribs))
                .unwrap();
            field.update(Deposits::none()).unwrap();
            field
                .tick(Deposits::features(&features, &zones, &feats))
                .unwrap();
            perception
                .read(field.values(), ZoneId(step * 7), &mut seen)
                .unwrap();
            reward += mad_reward(&seen, 1.0);
        }
        let after = allocations();
        assert_eq!(
            after - before,
            0,
            "{rule:?}: {} allocations in 10 steps",
            after - before
        );
        assert!(reward.is_finite());
        assert!(field.values().iter().all(|v| (-1.0..=1.0).contains(v)));
    }

    // The counter works: a Vec allocates.
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before, "counting allocator not active");
    drop(v);
}

//! The step allocates nothing after warm-up (counting global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

mod common;

use pherl_traffic::*;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Counting is on for the measuring thread only (the simulator steps on the caller's
    /// thread): the test harness's own threads allocate whenever they like, which made a
    /// process-wide count fail now and then (4 allocations in 200 grid steps, once in a CI
    /// run; the same binary passes otherwise), as `crates/env/tests/no_alloc.rs` found.
    static ON: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    ON.try_with(Cell::get).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// Allocations made by this thread while `f` runs.
fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCS.load(Ordering::SeqCst);
    ON.set(true);
    f();
    ON.set(false);
    ALLOCS.load(Ordering::SeqCst) - before
}

// One test function, counting its own thread only (see `ON`).
#[test]
fn step_does_not_allocate_after_warm_up() {
    assert!(
        count(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(16)))) >= 1,
        "allocator not counting"
    );
    // Highway with blockage and built-in lane changes, including commanded queries.
    let mut hw = common::highway_with_blockage();
    for _ in 0..5 {
        hw.step();
    }
    let n = count(|| {
        for _ in 0..120 {
            for i in 0..hw.vehicle_count() as u32 {
                let _ = hw.can_change_lane(VehicleId(i), LaneChange::Left);
                let _ = hw.junction_approach(VehicleId(i));
            }
            hw.step();
        }
    });
    assert_eq!(n, 0, "highway: {n} allocations in 120 steps");

    // Grid with 4,000 vehicles and junction conflicts.
    let mut grid = common::filled_grid(5, 5, 400.0, 4000);
    for _ in 0..5 {
        grid.step();
    }
    let n = count(|| {
        for _ in 0..200 {
            grid.step();
        }
    });
    assert_eq!(n, 0, "grid: {n} allocations in 200 steps");
    assert!(grid.arrived() > 0);

    // Commanded junction control with Go/Yield commands.
    let net = Network::intersection(100.0, 20.0).unwrap();
    let routes = net.builtin_routes().to_vec();
    let mut d = Demand::new();
    for r in routes {
        let r = d.add_route(r);
        d.add_flow(
            Departure {
                speed: 10.0,
                ..Departure::new(0.0, r)
            },
            50,
            1.5,
        );
    }
    let cfg = SimConfig {
        junction_control: JunctionControl::Commanded {
            fallback: RightOfWay::Priority,
        },
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    for _ in 0..5 {
        sim.step();
    }
    let n = count(|| {
        for k in 0..150u32 {
            for i in 0..sim.vehicle_count() as u32 {
                let cmd = if (i + k) % 3 == 0 {
                    JunctionCommand::Yield
                } else {
                    JunctionCommand::Go
                };
                let _ = sim.command_junction(VehicleId(i), cmd);
            }
            sim.step();
        }
    });
    assert_eq!(n, 0, "intersection: {n} allocations in 150 steps");
}

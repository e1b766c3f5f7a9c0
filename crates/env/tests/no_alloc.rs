//! Stepping allocates nothing (resets may): counted with a global allocator, for every
//! registered kind (`ScenarioKind::ALL`) at its defaults, under the agents' and under
//! built-in control, and for the `signals` env.

#[path = "support/signal_grid.rs"]
mod signal_grid;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use pherl_env::{Control, MultiAgentEnv, ScenarioKind, StepOut, make_env};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Counting is on for this thread only: the test harness's own threads allocate
    /// whenever they like (a process-wide switch made this test flaky).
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

#[test]
fn steps_allocate_nothing() {
    ON.set(true);
    drop(std::hint::black_box(Vec::<u8>::with_capacity(16)));
    ON.set(false);
    assert!(
        ALLOCS.load(Ordering::Relaxed) >= 1,
        "allocator not counting"
    );
    let cases = ScenarioKind::ALL
        .iter()
        .flat_map(|&k| [(k, Control::Agents), (k, Control::Builtin)]);
    for (kind, control) in cases {
        let mut cfg = kind.default_config();
        cfg.set_control(control);
        let mut env = make_env(&cfg).unwrap();
        let spec = env.spec().clone();
        let mut out = StepOut::new(&spec);
        let mut actions = vec![0u32; spec.num_slots];
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for seed in 0..2 {
            env.reset(seed, &mut out);
            ALLOCS.store(0, Ordering::Relaxed);
            while !out.episode_done {
                // Any action, legal or not, for the active agents (drawn outside the count).
                for (a, &active) in actions.iter_mut().zip(&out.active) {
                    if active {
                        *a = rng.random_range(0..spec.action_count as u32);
                    }
                }
                ON.set(true);
                env.step(&actions, &mut out);
                ON.set(false);
            }
            assert_eq!(
                ALLOCS.load(Ordering::Relaxed),
                0,
                "{kind} ({control:?}): episode {seed} allocated while stepping"
            );
        }
    }
}

#[test]
fn signals_steps_allocate_nothing() {
    use pherl_env::signals::{SignalReward, SignalsConfig, SignalsEnv};
    use pherl_traffic::*;
    let net = signal_grid::signalized_grid(
        2,
        2,
        &[("Gr", 20.0), ("yr", 3.0), ("rG", 20.0), ("ry", 3.0)],
    );
    let mut d = Demand::new();
    for road in ["r0", "r1", "c0", "c1"] {
        let edges = (0..3)
            .map(|k| net.edge_by_name(&format!("{road}_{k}")).unwrap())
            .collect();
        let r = d.add_route(edges);
        d.add_flow(Departure::new(0.0, r), 40, 5.0);
    }
    let sim = SimConfig {
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    for reward in [SignalReward::DiffWaitingTime, SignalReward::AverageSpeed] {
        let mut cfg = SignalsConfig::new("grid");
        cfg.reward = reward;
        let mut env = SignalsEnv::new(&cfg, net.clone(), d.clone(), sim.clone(), 400.0).unwrap();
        let spec = env.spec().clone();
        let mut out = StepOut::new(&spec);
        let mut actions = vec![0u32; spec.num_slots];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        env.reset(1, &mut out);
        ALLOCS.store(0, Ordering::Relaxed);
        while !out.episode_done {
            for a in actions.iter_mut() {
                *a = rng.random_range(0..spec.action_count as u32);
            }
            ON.set(true);
            env.step(&actions, &mut out);
            ON.set(false);
        }
        assert_eq!(ALLOCS.load(Ordering::Relaxed), 0, "{reward:?}");
        assert!(env.stats().phase_changes > 0);
    }
}

//! Stepping allocates nothing (resets may): counted with a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use pherl_env::{MultiAgentEnv, ScenarioConfig, StepOut, make_env};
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
    for yaml in [
        "kind: highway\n",
        "kind: intersection\n",
        "kind: grid\n",
        "kind: highway\ncontrol: builtin\n",
    ] {
        let mut env = make_env(&ScenarioConfig::from_yaml_str(yaml).unwrap()).unwrap();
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
                "{yaml}: episode {seed} allocated while stepping"
            );
        }
    }
}

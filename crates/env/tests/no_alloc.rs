//! Stepping allocates nothing (resets may): counted with a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use pherl_env::bench::{FastRng, random_policy};
use pherl_env::{MultiAgentEnv, ScenarioConfig, StepOut, make_env};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
static ON: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn steps_allocate_nothing() {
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
        let mut rng = FastRng::new(9);
        for seed in 0..2 {
            env.reset(seed, &mut out);
            ALLOCS.store(0, Ordering::Relaxed);
            while !out.episode_done {
                random_policy(&mut rng, &out, spec.action_count, &mut actions);
                ON.store(true, Ordering::Relaxed);
                env.step(&actions, &mut out);
                ON.store(false, Ordering::Relaxed);
            }
            assert_eq!(
                ALLOCS.load(Ordering::Relaxed),
                0,
                "{yaml}: episode {seed} allocated while stepping"
            );
        }
    }
}

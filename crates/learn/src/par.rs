//! Two-way fork-join for one learner's SGD on a pool of its own.
//!
//! The learners split each update into **independent** halves (PPO: actor ‖ critic;
//! TD3: critic 1 ‖ critic 2, and the target critics' forward passes likewise) and run
//! them with [`Par::join`]. Nothing is reduced across the halves: each network's
//! forward, backward and Adam step are the same floating-point operations in the same
//! order whichever thread runs them, so results are **bit-identical for every thread
//! count** (1 runs both halves on the calling thread, one after the other).
//!
//! The pool has at most two threads (there are only two halves). [`Par::install`] runs a
//! whole update loop inside the pool, so that each `join` is a cheap work-stealing fork,
//! not a cross-thread injection; the caller's thread sleeps meanwhile (it does not spin).

use std::sync::Arc;

/// The SGD thread pool of one learner (`None`: one thread).
#[derive(Debug, Clone)]
pub(crate) struct Par {
    pool: Option<Arc<rayon::ThreadPool>>,
}

impl Par {
    /// A pool of `min(threads, 2)` threads; `threads == 0` means the machine's available
    /// parallelism; 1 (or a pool that cannot be built) runs everything on the caller.
    pub(crate) fn new(threads: usize) -> Self {
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        let pool = (threads > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(2)
                    .thread_name(|i| format!("pherl-sgd-{i}"))
                    .build()
                    .ok()
            })
            .flatten()
            .map(Arc::new);
        Par { pool }
    }

    /// Threads the halves run on (1 or 2).
    pub(crate) fn threads(&self) -> usize {
        if self.pool.is_some() { 2 } else { 1 }
    }

    /// Runs `f` inside the pool (so that the `join`s within it are cheap forks).
    pub(crate) fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) if p.current_thread_index().is_none() => p.install(f),
            _ => f(),
        }
    }

    /// `(a(), b())`, in parallel when the pool has two threads.
    pub(crate) fn join<RA: Send, RB: Send>(
        &self,
        a: impl FnOnce() -> RA + Send,
        b: impl FnOnce() -> RB + Send,
    ) -> (RA, RB) {
        match &self.pool {
            Some(p) if p.current_thread_index().is_some() => rayon::join(a, b),
            Some(p) => p.install(|| rayon::join(a, b)),
            None => (a(), b()),
        }
    }
}

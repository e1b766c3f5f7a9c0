//! K independent copies of an environment stepped together, in parallel across threads.
//!
//! With `threads > 1` the copies are split into contiguous blocks, one per thread: the
//! calling thread steps the first block and persistent helper threads the others. The
//! helpers block on a condition variable between steps (they never spin), so an idle
//! `VecEnv` costs no CPU while the learner's SGD runs on the same cores.
//!
//! Waking a parked helper costs tens of microseconds, more than a whole step of small
//! copies takes (8 intersections: ~25 µs). So the copies are stepped on the calling thread
//! alone when that is faster: every [`PROBE_EVERY`] steps `VecEnv` times one step inline
//! and the next one on the threads, and keeps the faster way until the next probe. Which
//! way a step runs never changes its results (each copy is stepped by one thread, from
//! its own state and seeds).
//!
//! The helpers belong to the process that started them. In a child of `fork()` (Python's
//! `multiprocessing` on Linux forks by default) they do not exist: the first step there
//! starts new helpers (or steps inline where it cannot), and dropping the parent's
//! leaves them alone instead of waiting on threads that are gone.
//!
//! Each copy keeps its own [`StepOut`]; actions for all copies are one flat array
//! (`K × num_slots`, copy-major). Episode seeds are derived from the base seed, the copy's
//! index and its episode counter only, so results are identical whatever the number of
//! threads.
//!
//! Auto-reset follows Gymnasium's "next-step" mode: the step that ends an episode reports
//! it (`episode_done`, final rewards and terminal flags); the *next* `step` call resets
//! that copy instead of stepping it (its actions are ignored) and reports the new
//! episode's first observations with `just_reset(i) == true`.

use crate::api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
pub use crate::seed::episode_seed;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Steps between two timings of inline against threaded stepping (see the module doc).
pub const PROBE_EVERY: u32 = 256;

/// The most agent slots a [`VecEnv`] holds over all its copies (2^24: about 2 GB of
/// buffers at the thesis's observation sizes). Past it an allocation would fail and abort
/// the process, so [`check_size`] refuses it first.
pub const MAX_SLOTS: usize = 1 << 24;

/// Refuses `copies` copies of `slots` agent slots each when they exceed [`MAX_SLOTS`]; to be
/// called before the copies are built ([`VecEnv::new`] checks it again).
pub fn check_size(copies: usize, slots: usize) -> Result<(), VecEnvError> {
    if copies.saturating_mul(slots) > MAX_SLOTS {
        return Err(VecEnvError::TooManySlots { copies, slots });
    }
    Ok(())
}

/// Errors building a [`VecEnv`].
#[derive(Debug, thiserror::Error)]
pub enum VecEnvError {
    /// More agent slots over all copies than [`MAX_SLOTS`].
    #[error(
        "{copies} copies × {slots} agent slots each exceed the {} (2^24) allowed over all \
         copies: fewer copies, or fewer slots per copy (the scenario's max_agents, \
         max_agents_per_flow at junctions)",
        MAX_SLOTS
    )]
    TooManySlots {
        /// Copies asked for.
        copies: usize,
        /// Agent slots of one copy.
        slots: usize,
    },
    /// No environment was given.
    #[error("a vectorised environment needs at least one copy")]
    Empty,
    /// The copies disagree on their spaces (observation, actions or global state).
    #[error("copy {index} has a different spec from copy 0; all copies must share spaces")]
    SpecMismatch {
        /// Index of the offending copy.
        index: usize,
    },
    /// The helper threads could not be started.
    #[error("could not start {threads} stepping threads: {message}")]
    ThreadPool {
        /// Requested threads.
        threads: usize,
        /// The pool builder's message.
        message: String,
    },
}

/// K copies of an environment with auto-reset.
pub struct VecEnv<E: MultiAgentEnv> {
    envs: Vec<E>,
    outs: Vec<StepOut>,
    episodes: Vec<u64>,
    just_reset: Vec<bool>,
    base_seed: u64,
    workers: Option<Workers>,
    /// With helpers: step inline (true) or on the threads until the next probe.
    inline: bool,
    /// Steps left before the next probe; at 1 and 0 the two probe steps run.
    until_probe: u32,
    /// The inline probe's time.
    inline_probe: Duration,
    spec: EnvSpec,
}

impl<E: MultiAgentEnv> VecEnv<E> {
    /// Wraps `envs`, stepping them on `threads` threads (1 = on the caller's thread).
    pub fn new(envs: Vec<E>, base_seed: u64, threads: usize) -> Result<Self, VecEnvError> {
        let first = envs.first().ok_or(VecEnvError::Empty)?;
        let spec = first.spec().clone();
        if let Some(index) = envs
            .iter()
            .position(|e| *e.spec() != spec || e.state_space() != first.state_space())
        {
            return Err(VecEnvError::SpecMismatch { index });
        }
        let k = envs.len();
        check_size(k, spec.num_slots)?;
        let workers = if threads > 1 && k > 1 {
            Some(
                Workers::new(threads.min(k) - 1).map_err(|e| VecEnvError::ThreadPool {
                    threads,
                    message: e.to_string(),
                })?,
            )
        } else {
            None
        };
        Ok(VecEnv {
            outs: (0..k).map(|_| StepOut::new(&spec)).collect(),
            episodes: vec![0; k],
            just_reset: vec![false; k],
            envs,
            base_seed,
            workers,
            inline: false,
            until_probe: 1,
            inline_probe: Duration::ZERO,
            spec,
        })
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a `VecEnv` holds at least one copy.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The shared spec.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// The latest outputs, one per copy.
    pub fn outs(&self) -> &[StepOut] {
        &self.outs
    }

    /// The copies themselves (for scenario-specific inspection).
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// Whether copy `i`'s latest output is the first of a new episode.
    pub fn just_reset(&self, i: usize) -> bool {
        self.just_reset[i]
    }

    /// Episodes started so far by copy `i` (1 after the first reset).
    pub fn episodes_started(&self, i: usize) -> u64 {
        self.episodes[i]
    }

    /// Copies every copy's observations into one contiguous batch, copy-major:
    /// `buf[(i · num_slots + s) · obs_dim ..]` is slot `s` of copy `i`.
    ///
    /// # Panics
    /// If `buf.len() != len() × num_slots × obs_dim`.
    pub fn batched_obs(&self, buf: &mut [f32]) {
        let n = self.spec.num_slots * self.spec.observation.dim();
        assert_eq!(
            buf.len(),
            n * self.envs.len(),
            "batched_obs needs len() × num_slots × obs_dim"
        );
        for (chunk, out) in buf.chunks_exact_mut(n.max(1)).zip(&self.outs) {
            chunk.copy_from_slice(&out.obs);
        }
    }

    /// Copies every copy's action masks into one batch (`len() × num_slots × action_count`).
    ///
    /// # Panics
    /// If `buf.len() != len() × num_slots × action_count`.
    pub fn batched_mask(&self, buf: &mut [bool]) {
        let n = self.spec.num_slots * self.spec.action_count;
        assert_eq!(
            buf.len(),
            n * self.envs.len(),
            "batched_mask needs len() × num_slots × action_count"
        );
        for (chunk, out) in buf.chunks_exact_mut(n.max(1)).zip(&self.outs) {
            chunk.copy_from_slice(&out.action_mask);
        }
    }

    /// The global state's space of the copies (all alike), if they have one; see
    /// [`MultiAgentEnv::state_space`].
    pub fn state_space(&self) -> Option<&BoxSpace> {
        self.envs[0].state_space()
    }

    /// Size of one copy's global state (0 without one).
    pub fn state_dim(&self) -> usize {
        self.envs[0].state_dim()
    }

    /// Writes every copy's global state, copy-major: `buf[i · state_dim ..]` is copy `i`'s
    /// state after its latest output (for a copy whose episode just ended: its final
    /// state; the reset comes with the next `step`).
    ///
    /// # Panics
    /// If `buf.len() != len() × state_dim`.
    pub fn batched_state(&self, buf: &mut [f32]) {
        let n = self.state_dim();
        assert_eq!(
            buf.len(),
            n * self.envs.len(),
            "batched_state needs len() × state_dim"
        );
        for (chunk, env) in buf.chunks_exact_mut(n.max(1)).zip(&self.envs) {
            env.state(chunk);
        }
    }

    /// Mutable access to the copies (e.g. to switch a scenario's control before a reset).
    pub fn envs_mut(&mut self) -> &mut [E] {
        &mut self.envs
    }

    /// Ends the helper threads (joining them); later steps run on the caller's thread, with
    /// the same results. For bindings whose users release resources explicitly.
    pub fn stop_threads(&mut self) {
        self.workers = None;
    }

    /// Resets every copy to a fresh episode.
    pub fn reset(&mut self) {
        self.advance(None);
    }

    /// Steps every copy with its slice of `actions` (`len() × num_slots`, copy-major);
    /// copies whose episode ended in the previous step are reset instead.
    ///
    /// # Panics
    /// If `actions.len() != len() × num_slots` (a programming error of the caller).
    pub fn step(&mut self, actions: &[u32]) {
        assert_eq!(
            actions.len(),
            self.envs.len() * self.spec.num_slots,
            "VecEnv::step needs one action per slot of every copy"
        );
        self.advance(Some(actions));
    }

    /// Resets (all copies when `actions` is `None`, else those whose episode ended) or
    /// steps each copy, in parallel when helper threads exist.
    fn advance(&mut self, actions: Option<&[u32]>) {
        if let Some(w) = &self.workers
            && w.pid != std::process::id()
        {
            // A forked child: the helpers stayed in the parent (see the module doc); the
            // old ones are dropped without being joined (`Workers::drop`).
            let helpers = w.helpers();
            self.workers = None;
            self.workers = Workers::new(helpers).ok();
        }
        let n = self.spec.num_slots;
        let base = self.base_seed;
        let work =
            |i: usize, env: &mut E, out: &mut StepOut, ep: &mut u64, jr: &mut bool| match actions {
                Some(a) if !out.episode_done => {
                    env.step(&a[i * n..(i + 1) * n], out);
                    *jr = false;
                }
                _ => {
                    env.reset(episode_seed(base, i, *ep), out);
                    *ep += 1;
                    *jr = true;
                }
            };
        let k = self.envs.len();
        // With helpers: the two probe steps (inline, then threaded), else the faster way.
        let (inline, probe) = match (&self.workers, self.until_probe) {
            (None, _) => (true, false),
            (Some(_), 1) => (true, true),
            (Some(_), 0) => (false, true),
            (Some(_), _) => (self.inline, false),
        };
        let t0 = Instant::now();
        match self.workers.as_ref().filter(|_| !inline) {
            None => {
                for i in 0..k {
                    work(
                        i,
                        &mut self.envs[i],
                        &mut self.outs[i],
                        &mut self.episodes[i],
                        &mut self.just_reset[i],
                    );
                }
            }
            Some(w) => {
                let parts = w.helpers() + 1;
                let ptrs = (
                    SyncPtr(self.envs.as_mut_ptr()),
                    SyncPtr(self.outs.as_mut_ptr()),
                    SyncPtr(self.episodes.as_mut_ptr()),
                    SyncPtr(self.just_reset.as_mut_ptr()),
                );
                let block = |t: usize| {
                    let p = &ptrs;
                    for i in t * k / parts..(t + 1) * k / parts {
                        // SAFETY: the blocks `t·k/parts .. (t+1)·k/parts` are disjoint, so
                        // each copy is touched by one thread only, and `Workers::run`
                        // returns only after every block is done, while `self` is
                        // mutably borrowed here.
                        unsafe {
                            work(
                                i,
                                &mut *p.0.0.add(i),
                                &mut *p.1.0.add(i),
                                &mut *p.2.0.add(i),
                                &mut *p.3.0.add(i),
                            );
                        }
                    }
                };
                w.run(&block);
            }
        }
        if self.workers.is_some() {
            match (probe, inline) {
                (true, true) => {
                    self.inline_probe = t0.elapsed();
                    self.until_probe = 0;
                }
                (true, false) => {
                    self.inline = self.inline_probe <= t0.elapsed();
                    self.until_probe = PROBE_EVERY;
                }
                _ => self.until_probe -= 1,
            }
        }
    }
}

/// A raw pointer that may cross threads (each thread uses disjoint elements).
struct SyncPtr<T>(*mut T);
// SAFETY: only used by `VecEnv::advance`, whose threads touch disjoint elements of `T:
// Send` values while the owner is mutably borrowed.
unsafe impl<T: Send> Sync for SyncPtr<T> {}
unsafe impl<T: Send> Send for SyncPtr<T> {}

/// The job of one step: `f(t)` for block `t`. The lifetime is erased; [`Workers::run`]
/// waits for every helper before its borrow ends.
#[derive(Clone, Copy)]
struct Job(*const (dyn Fn(usize) + Sync + 'static));
// SAFETY: the closure is `Sync` and outlives every use (see `Workers::run`).
unsafe impl Send for Job {}

struct State {
    /// Bumped for every job; a helper runs each generation once.
    generation: u64,
    job: Option<Job>,
    /// Helpers still running the current job.
    pending: usize,
    /// The first panic of a helper in the current job.
    panic: Option<Box<dyn std::any::Any + Send>>,
    stop: bool,
}

struct Shared {
    state: Mutex<State>,
    work: Condvar,
    done: Condvar,
}

/// Persistent helper threads, parked on a condition variable between jobs.
struct Workers {
    shared: Arc<Shared>,
    handles: Vec<std::thread::JoinHandle<()>>,
    /// The process that started the helpers (a forked child has none of them).
    pid: u32,
}

impl Workers {
    fn new(helpers: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                generation: 0,
                job: None,
                pending: 0,
                panic: None,
                stop: false,
            }),
            work: Condvar::new(),
            done: Condvar::new(),
        });
        let mut w = Workers {
            shared,
            handles: Vec::with_capacity(helpers),
            pid: std::process::id(),
        };
        for t in 1..=helpers {
            let sh = Arc::clone(&w.shared);
            let h = std::thread::Builder::new()
                .name(format!("pherl-vecenv-{t}"))
                .spawn(move || helper(&sh, t))?;
            w.handles.push(h);
        }
        Ok(w)
    }

    fn helpers(&self) -> usize {
        self.handles.len()
    }

    /// Runs `f(0)` on the calling thread and `f(t)` on helper `t`, and returns when all
    /// are done (re-raising the first panic).
    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        // SAFETY: the `'static` is a lie that holds: this function does not return (nor
        // unwind) before every helper has finished with the job and it is cleared.
        let job = Job(unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(f)
        });
        {
            let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
            st.job = Some(job);
            st.pending = self.handles.len();
            st.generation += 1;
        }
        self.shared.work.notify_all();
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(0)));
        let theirs = {
            let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
            while st.pending > 0 {
                st = self.shared.done.wait(st).unwrap_or_else(|e| e.into_inner());
            }
            st.job = None;
            st.panic.take()
        };
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if let Some(p) = theirs {
            std::panic::resume_unwind(p);
        }
    }
}

fn helper(sh: &Shared, t: usize) {
    let mut seen = 0;
    loop {
        let job = {
            let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
            while st.generation == seen && !st.stop {
                st = sh.work.wait(st).unwrap_or_else(|e| e.into_inner());
            }
            if st.stop {
                return;
            }
            seen = st.generation;
            st.job.expect("a job comes with its generation")
        };
        // SAFETY: `Workers::run` keeps the closure alive until `pending` reaches 0.
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { (*job.0)(t) }));
        let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
        if let Err(p) = r {
            st.panic.get_or_insert(p);
        }
        st.pending -= 1;
        if st.pending == 0 {
            sh.done.notify_one();
        }
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        if self.pid != std::process::id() {
            // A forked child's copy of the parent's helpers: their lock is not taken (a
            // helper may have held it at the fork) nor their threads joined (they are
            // gone here); their join handles are forgotten, not detached.
            std::mem::forget(std::mem::take(&mut self.handles));
            return;
        }
        self.shared
            .state
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .stop = true;
        self.shared.work.notify_all();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

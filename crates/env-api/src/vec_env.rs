//! K independent copies of an environment stepped together, in parallel across threads.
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
use rayon::prelude::*;

/// Errors building a [`VecEnv`].
#[derive(Debug, thiserror::Error)]
pub enum VecEnvError {
    /// No environment was given.
    #[error("a vectorised environment needs at least one copy")]
    Empty,
    /// The copies disagree on their spaces (observation, actions or global state).
    #[error("copy {index} has a different spec from copy 0; all copies must share spaces")]
    SpecMismatch {
        /// Index of the offending copy.
        index: usize,
    },
    /// The thread pool could not be built.
    #[error("could not build a thread pool of {threads} threads: {message}")]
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
    pool: Option<rayon::ThreadPool>,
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
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| VecEnvError::ThreadPool {
                        threads,
                        message: e.to_string(),
                    })?,
            )
        } else {
            None
        };
        let k = envs.len();
        Ok(VecEnv {
            outs: (0..k).map(|_| StepOut::new(&spec)).collect(),
            episodes: vec![0; k],
            just_reset: vec![false; k],
            envs,
            base_seed,
            pool,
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
    /// steps each copy, in parallel when a pool exists.
    #[allow(clippy::type_complexity)]
    fn advance(&mut self, actions: Option<&[u32]>) {
        let n = self.spec.num_slots;
        let base = self.base_seed;
        let work = |(i, ((env, out), (ep, jr))): (
            usize,
            ((&mut E, &mut StepOut), (&mut u64, &mut bool)),
        )| match actions {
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
        match &self.pool {
            None => self
                .envs
                .iter_mut()
                .zip(self.outs.iter_mut())
                .zip(self.episodes.iter_mut().zip(self.just_reset.iter_mut()))
                .enumerate()
                .for_each(work),
            Some(pool) => pool.install(|| {
                self.envs
                    .par_iter_mut()
                    .zip(self.outs.par_iter_mut())
                    .zip(
                        self.episodes
                            .par_iter_mut()
                            .zip(self.just_reset.par_iter_mut()),
                    )
                    .enumerate()
                    .for_each(work)
            }),
        }
    }
}

//! Experience storage: the PPO rollout (per-agent trajectories, interleaved) and the TD3
//! replay ring. Both reserve their memory up front, so collection does not allocate.

use crate::gae::NO_NEXT;
use rand::Rng;

/// One PPO train batch: a row per agent-step, trajectories linked by `next` (see
/// [`crate::gae`]).
#[derive(Debug, Clone, Default)]
pub struct RolloutBuffer {
    /// Observation width.
    pub obs_dim: usize,
    /// Number of actions.
    pub action_count: usize,
    /// Observations, `len × obs_dim`.
    pub obs: Vec<f32>,
    /// Legal-action masks, `len × action_count`.
    pub mask: Vec<bool>,
    /// Per-action pheromone (Table 4.1 method 1), `len × action_count`.
    pub pheromone: Vec<f32>,
    /// Sampling temperature (Table 4.1 method 2; 1 otherwise).
    pub temperature: Vec<f32>,
    /// Actions taken.
    pub actions: Vec<u32>,
    /// Log-probability of the action under the policy that collected it.
    pub logp: Vec<f32>,
    /// Log-probabilities of every action under that policy (for the KL penalty;
    /// `-inf` for illegal actions), `len × action_count`.
    pub logp_all: Vec<f32>,
    /// Value estimates at collection time.
    pub values: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Row of the same agent's next step, or [`NO_NEXT`].
    pub next: Vec<u32>,
    /// The agent terminated after this step (no bootstrap).
    pub terminal: Vec<bool>,
    /// Value of the final observation when the trajectory was cut off here.
    pub bootstrap: Vec<f32>,
    /// GAE advantages (after `finish`).
    pub advantages: Vec<f32>,
    /// λ-returns (after `finish`).
    pub returns: Vec<f32>,
}

impl RolloutBuffer {
    /// An empty buffer with room for `capacity` rows.
    pub fn new(obs_dim: usize, action_count: usize, capacity: usize) -> Self {
        let a = action_count;
        RolloutBuffer {
            obs_dim,
            action_count,
            obs: Vec::with_capacity(capacity * obs_dim),
            mask: Vec::with_capacity(capacity * a),
            pheromone: Vec::with_capacity(capacity * a),
            temperature: Vec::with_capacity(capacity),
            actions: Vec::with_capacity(capacity),
            logp: Vec::with_capacity(capacity),
            logp_all: Vec::with_capacity(capacity * a),
            values: Vec::with_capacity(capacity),
            rewards: Vec::with_capacity(capacity),
            next: Vec::with_capacity(capacity),
            terminal: Vec::with_capacity(capacity),
            bootstrap: Vec::with_capacity(capacity),
            advantages: Vec::with_capacity(capacity),
            returns: Vec::with_capacity(capacity),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Removes every row, keeping the allocations.
    pub fn clear(&mut self) {
        self.obs.clear();
        self.mask.clear();
        self.pheromone.clear();
        self.temperature.clear();
        self.actions.clear();
        self.logp.clear();
        self.logp_all.clear();
        self.values.clear();
        self.rewards.clear();
        self.next.clear();
        self.terminal.clear();
        self.bootstrap.clear();
        self.advantages.clear();
        self.returns.clear();
    }

    /// Appends one decision (reward and successor filled in later); returns its row.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f32],
        mask: &[bool],
        pheromone: &[f32],
        temperature: f32,
        action: u32,
        logp: f32,
        logp_all: &[f32],
        value: f32,
    ) -> usize {
        let row = self.len();
        self.obs.extend_from_slice(obs);
        self.mask.extend_from_slice(mask);
        self.pheromone.extend_from_slice(pheromone);
        self.temperature.push(temperature);
        self.actions.push(action);
        self.logp.push(logp);
        self.logp_all.extend_from_slice(logp_all);
        self.values.push(value);
        self.rewards.push(0.0);
        self.next.push(NO_NEXT);
        self.terminal.push(false);
        self.bootstrap.push(0.0);
        row
    }

    /// Computes advantages and returns (GAE), then normalises advantages if asked.
    pub fn finish(&mut self, gamma: f32, lambda: f32, normalize: bool) {
        let n = self.len();
        self.advantages.clear();
        self.advantages.resize(n, 0.0);
        self.returns.clear();
        self.returns.resize(n, 0.0);
        crate::gae::gae(
            &self.rewards,
            &self.values,
            &self.next,
            &self.terminal,
            &self.bootstrap,
            gamma,
            lambda,
            &mut self.advantages,
            &mut self.returns,
        );
        if normalize && n > 1 {
            let mean = self.advantages.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
            let var = self
                .advantages
                .iter()
                .map(|&a| (a as f64 - mean).powi(2))
                .sum::<f64>()
                / (n - 1) as f64;
            let inv = 1.0 / (var.sqrt() + 1e-8);
            for a in &mut self.advantages {
                *a = ((*a as f64 - mean) * inv) as f32;
            }
        }
    }
}

/// Advises the kernel to back `v`'s allocation with transparent huge pages (Linux; a
/// hint: nothing changes but the page size, and nothing happens where it is refused).
fn advise_huge_pages(v: &Vec<f32>) {
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let start = (v.as_ptr() as usize).next_multiple_of(PAGE);
        let end = (v.as_ptr() as usize + v.capacity() * 4) / PAGE * PAGE;
        if end > start {
            // SAFETY: [start, end) lies within `v`'s allocation, page-aligned; the advice
            // changes no contents and its failure (EINVAL where THP is off) is ignored.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}

/// TD3 replay ring of `(obs, action vector, reward, next obs, terminated)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    /// Most transitions kept.
    pub capacity: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action-vector width.
    pub act_dim: usize,
    /// Next row to overwrite once full.
    pub pos: usize,
    /// Observations, `len × obs_dim`.
    pub obs: Vec<f32>,
    /// Action vectors, `len × act_dim`.
    pub actions: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Next observations (the final one on truncation; zeros on termination).
    pub next_obs: Vec<f32>,
    /// 1 if the agent terminated (no bootstrap), else 0.
    pub terminated: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty ring; memory grows with the fill up to `capacity` ([`Self::reserve_ring`]).
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            pos: 0,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
        }
    }

    /// Reserves the whole ring at once and, on Linux, asks for transparent huge pages
    /// for it (`madvise(MADV_HUGEPAGE)`: minibatch rows are drawn uniformly from up to
    /// 5e6 rows, 500 MB, where 4 KiB pages make nearly every row read a TLB miss).
    /// Measured (`td3_updates 3000 5000000` against `… 20000`, three alternating rounds
    /// at load 2): a full 5e6-row buffer made an update 13–20 % slower than a small one
    /// with 4 KiB pages, 7–8 % with huge pages. The address space is reserved at the
    /// first push (or on resume); resident memory still grows with the fill. Where the
    /// reservation fails (a ring of 1e9 rows is tens of GB), the vectors grow as the
    /// ring fills, as they did before.
    pub(crate) fn reserve_ring(&mut self) {
        let (n, d, a) = (self.capacity, self.obs_dim, self.act_dim);
        for (v, w) in [
            (&mut self.obs, d),
            (&mut self.actions, a),
            (&mut self.rewards, 1),
            (&mut self.next_obs, d),
            (&mut self.terminated, 1),
        ] {
            // Address space only; a ring too large to reserve (up to 2^30 rows are
            // allowed) grows with its fill instead, without the advice.
            if v.try_reserve_exact((n * w).saturating_sub(v.len())).is_ok() {
                advise_huge_pages(v);
            }
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Nothing stored.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Stores one transition, overwriting the oldest when full.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
    ) {
        let t = if terminated { 1.0 } else { 0.0 };
        if self.len() < self.capacity {
            // At the first push, and where a reservation failed, at each growth.
            if self.rewards.len() == self.rewards.capacity() {
                self.reserve_ring();
            }
            self.obs.extend_from_slice(obs);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.next_obs.extend_from_slice(next_obs);
            self.terminated.push(t);
        } else {
            let (o, a, p) = (self.obs_dim, self.act_dim, self.pos);
            self.obs[p * o..(p + 1) * o].copy_from_slice(obs);
            self.actions[p * a..(p + 1) * a].copy_from_slice(action);
            self.rewards[p] = reward;
            self.next_obs[p * o..(p + 1) * o].copy_from_slice(next_obs);
            self.terminated[p] = t;
            self.pos = (p + 1) % self.capacity;
        }
    }

    /// Asks the CPU to start loading rows `idx` (observation, action, reward, termination,
    /// next observation) into cache, so that the gather that follows finds them there.
    /// A grid training's buffer holds up to 5e6 rows (about 400 MB), so a minibatch's
    /// 512 rows are nearly all cache and TLB misses; issued together they overlap, where
    /// the gather's own loads overlap only a few rows at a time. Changes no value.
    pub fn prefetch(&self, idx: &[usize]) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            // The first and last element of a row (it may straddle two cache lines).
            let touch = |v: &[f32], at: usize, len: usize| {
                if len > 0 && at + len <= v.len() {
                    for p in [at, at + len - 1] {
                        // SAFETY: `p < v.len()`, so the pointer is within `v`; a prefetch
                        // reads nothing into the program and cannot fault.
                        unsafe { _mm_prefetch::<_MM_HINT_T0>(v.as_ptr().add(p).cast::<i8>()) };
                    }
                }
            };
            let (d, a) = (self.obs_dim, self.act_dim);
            for &t in idx {
                touch(&self.obs, t * d, d);
                touch(&self.next_obs, t * d, d);
                touch(&self.actions, t * a, a);
                touch(&self.rewards, t, 1);
                touch(&self.terminated, t, 1);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = idx;
    }

    /// Draws `idx.len()` rows uniformly with replacement into `idx`.
    pub fn sample_indices<R: Rng>(&self, rng: &mut R, idx: &mut [usize]) {
        let n = self.len();
        idx.iter_mut().for_each(|i| *i = rng.random_range(0..n));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ring_too_large_to_reserve_still_fills() {
        // 2^30 rows (the most `td3.buffer_size` allows) of 64 + 64 floats: 512 GB of
        // address space, more than this machine will reserve; pushes must still work
        // (the vectors grow with the fill), never abort on the failed reservation.
        let mut r = ReplayBuffer::new(1 << 30, 64, 4);
        for i in 0..3 {
            let o = vec![i as f32; 64];
            r.push(&o, &[1.0, 0.0, 0.0, 0.0], i as f32, &o, i == 2);
        }
        assert_eq!(r.len(), 3);
        assert_eq!((r.rewards[2], r.terminated[2], r.obs[64]), (2.0, 1.0, 1.0));
        // A ring that fits is reserved whole at its first push.
        let mut small = ReplayBuffer::new(1000, 3, 2);
        small.push(&[0.0; 3], &[0.0; 2], 0.0, &[0.0; 3], false);
        assert!(small.obs.capacity() >= 3000 && small.rewards.capacity() >= 1000);
    }

    #[test]
    fn replay_ring_overwrites_oldest() {
        let mut r = ReplayBuffer::new(2, 1, 1);
        for k in 0..3 {
            r.push(&[k as f32], &[0.0], k as f32, &[0.0], false);
        }
        assert_eq!(r.len(), 2);
        assert_eq!(r.rewards, vec![2.0, 1.0]);
        assert_eq!(r.pos, 1);
    }

    #[test]
    fn normalised_advantages_have_zero_mean_unit_std() {
        let mut b = RolloutBuffer::new(1, 2, 4);
        for k in 0..4 {
            b.push(
                &[0.0],
                &[true, true],
                &[0.0, 0.0],
                1.0,
                0,
                0.0,
                &[0.0, 0.0],
                0.0,
            );
            b.rewards[k] = k as f32;
            b.terminal[k] = true;
        }
        b.finish(0.99, 1.0, true);
        let mean: f32 = b.advantages.iter().sum::<f32>() / 4.0;
        let var: f32 = b.advantages.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / 3.0;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-4,
            "{mean} {var}"
        );
    }
}

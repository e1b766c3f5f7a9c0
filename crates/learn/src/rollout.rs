//! What every learner uses to collect experience: [`EpisodeTracker::step`] steps the
//! vectorised envs, accounting episode rewards and the actions chosen; [`Metrics`] is
//! what a learner reports per iteration. Learners and the training loop both import it;
//! it imports neither.

use pherl_env_api::{MultiAgentEnv, VecEnv};

/// Named values a learner reports for one iteration (`agent_steps` is required: the
/// agent-steps the iteration collected).
pub type Metrics = Vec<(&'static str, f64)>;

/// Per-copy running episode rewards; the finished episodes of the current iteration;
/// the actions chosen in it at decisions with more than one legal action.
pub struct EpisodeTracker {
    running: Vec<f64>,
    finished: Vec<f64>,
    reward_sum: f64,
    /// Per action: how often it was chosen at a decision with a choice.
    choices: Vec<u64>,
}

impl EpisodeTracker {
    /// For `num_envs` copies.
    pub fn new(num_envs: usize) -> Self {
        EpisodeTracker {
            running: vec![0.0; num_envs],
            finished: Vec::new(),
            reward_sum: 0.0,
            choices: Vec::new(),
        }
    }

    /// Counts `actions` (one per slot of every copy) at the decisions of `venv`'s current
    /// outputs with more than one legal action, steps `venv` with them and accounts the
    /// rewards. The one way learners step their envs.
    pub fn step<E: MultiAgentEnv>(&mut self, venv: &mut VecEnv<E>, actions: &[u32]) {
        for (i, out) in venv.outs().iter().enumerate() {
            let n = out.active.len();
            if out.episode_done || n == 0 {
                continue;
            }
            let a = out.action_mask.len() / n;
            if self.choices.len() < a {
                self.choices.resize(a, 0);
            }
            for s in (0..n).filter(|&s| out.active[s]) {
                let legal = out.action_mask[s * a..(s + 1) * a].iter().filter(|&&m| m);
                let act = actions[i * n + s] as usize;
                if legal.count() > 1 && act < a {
                    self.choices[act] += 1;
                }
            }
        }
        venv.step(actions);
        self.observe(venv);
    }

    /// Decisions with a choice since the last call, and each action's share of them
    /// (NaN without decisions), for `action_count` actions.
    pub fn take_choices(&mut self, action_count: usize) -> (u64, Vec<f64>) {
        self.choices.resize(self.choices.len().max(action_count), 0);
        let total: u64 = self.choices.iter().sum();
        let shares = self.choices[..action_count]
            .iter()
            .map(|&c| {
                if total > 0 {
                    c as f64 / total as f64
                } else {
                    f64::NAN
                }
            })
            .collect();
        self.choices.fill(0);
        (total, shares)
    }

    /// Forgets episodes in progress (a new segment starts fresh envs).
    pub(crate) fn begin_segment(&mut self) {
        self.running.fill(0.0);
    }

    /// Accounts the rewards of the step `venv` just made.
    fn observe<E: MultiAgentEnv>(&mut self, venv: &VecEnv<E>) {
        for (i, out) in venv.outs().iter().enumerate() {
            if venv.just_reset(i) {
                self.running[i] = 0.0;
                continue;
            }
            let r: f64 = out.reward.iter().map(|&r| r as f64).sum();
            self.running[i] += r;
            self.reward_sum += r;
            if out.episode_done {
                self.finished.push(self.running[i]);
                self.running[i] = 0.0;
            }
        }
    }

    /// (mean finished-episode reward or NaN, finished episodes, reward sum) since the
    /// last call.
    pub fn take(&mut self) -> (f64, usize, f64) {
        let n = self.finished.len();
        let mean = if n > 0 {
            self.finished.iter().sum::<f64>() / n as f64
        } else {
            f64::NAN
        };
        let out = (mean, n, self.reward_sum);
        self.finished.clear();
        self.reward_sum = 0.0;
        out
    }
}

//! Tiny multi-agent environments with known optima, for tests of learners (here and in
//! other crates): a multi-agent two-armed bandit, a 1-D corridor whose agents appear
//! and vanish mid-episode, and a junction-like toy ([`Crossing`]) whose optimal action
//! depends on the observation and beats every constant policy, all with action masks and the §5.4.3
//! illegal-action rule (executed as the neutral action, penalised).

use pherl_env_api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Penalty added to the reward of an intended illegal action (as eq. 6.6's −0.1).
pub const ILLEGAL_PENALTY: f32 = -0.5;

/// `n` agents, all present for `len` steps, each pulling arm 0 (reward 0, neutral) or
/// arm 1 (reward 1), plus optionally a masked arm 2 that, if chosen anyway, is executed
/// as arm 0 and penalised by [`ILLEGAL_PENALTY`]. Rewards carry uniform noise of width
/// `noise` drawn from the episode seed. Episodes end by truncation at `len` steps.
/// Optimum: every agent pulls arm 1, episode reward `n · len`.
#[derive(Debug, Clone)]
pub struct Bandit {
    spec: EnvSpec,
    noise: f32,
    rng: ChaCha8Rng,
}

impl Bandit {
    /// `agents` agents, `len` steps, a masked third arm when `forbidden_arm`.
    pub fn new(agents: usize, len: u32, forbidden_arm: bool, noise: f32) -> Self {
        let a = if forbidden_arm { 3 } else { 2 };
        Bandit {
            spec: EnvSpec {
                observation: BoxSpace {
                    low: vec![0.0],
                    high: vec![1.0],
                    names: vec!["bias".into()],
                },
                action_count: a,
                action_names: ["arm0", "arm1", "forbidden"][..a]
                    .iter()
                    .map(|s| s.to_string())
                    .collect(),
                neutral_action: 0,
                num_slots: agents,
                max_steps: len,
            },
            noise,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    /// Best possible episode reward (sum over agents).
    pub fn optimal_return(&self) -> f32 {
        (self.spec.num_slots as u32 * self.spec.max_steps) as f32
    }

    fn observe(&self, out: &mut StepOut) {
        let a = self.spec.action_count;
        for s in 0..self.spec.num_slots {
            out.active[s] = true;
            out.obs[s] = 1.0;
            out.action_mask[s * a] = true;
            out.action_mask[s * a + 1] = true;
            out.action_pheromone[s * a] = -0.5;
            out.action_pheromone[s * a + 1] = 0.5;
            if a == 3 {
                out.action_mask[s * a + 2] = false;
                out.action_pheromone[s * a + 2] = 1.0;
            }
        }
    }
}

impl MultiAgentEnv for Bandit {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, out: &mut StepOut) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        out.clear();
        self.observe(out);
    }

    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        let a = self.spec.action_count;
        out.step += 1;
        let last = out.step >= self.spec.max_steps;
        for (s, &act) in actions.iter().enumerate().take(self.spec.num_slots) {
            let legal = (act as usize) < a && out.action_mask[s * a + act as usize];
            let (act, penalty) = if legal {
                (act, 0.0)
            } else {
                (0, ILLEGAL_PENALTY)
            };
            let noise = if self.noise > 0.0 {
                self.rng.random_range(-0.5..0.5) * self.noise
            } else {
                0.0
            };
            out.reward[s] = act as f32 + penalty + noise;
            out.terminated[s] = false;
            out.truncated[s] = last;
        }
        if last {
            out.active.fill(false);
            out.action_mask.fill(false);
            out.episode_done = true;
        } else {
            self.observe(out);
        }
    }
}

/// A 1-D corridor of `length` cells. Agent `k` appears at cell 0 at step
/// `k · spawn_every`; actions are stay (neutral), right, left (left is masked at cell 0;
/// choosing it anyway is executed as stay and penalised by [`ILLEGAL_PENALTY`]). Each
/// step costs −0.1 except the one reaching the last cell, which pays +1 and terminates
/// the agent. The episode ends when every agent has arrived, or at `max_steps`
/// (truncating those still walking; an agent due in that last step never appears).
/// Observation: one-hot of the agent's cell.
/// Optimum: walk right, per agent `1 − 0.1·(length − 2)`.
#[derive(Debug, Clone)]
pub struct Corridor {
    spec: EnvSpec,
    spawn_every: u32,
    pos: Vec<usize>,
    state: Vec<u8>,
}

const WAITING: u8 = 0;
const WALKING: u8 = 1;
const DONE: u8 = 2;

impl Corridor {
    /// `agents` agents in a corridor of `length ≥ 2` cells, spawning every `spawn_every`
    /// steps, episodes cut at `max_steps`.
    pub fn new(agents: usize, length: usize, spawn_every: u32, max_steps: u32) -> Self {
        assert!(length >= 2, "a corridor needs at least two cells");
        Corridor {
            spec: EnvSpec {
                observation: BoxSpace {
                    low: vec![0.0; length],
                    high: vec![1.0; length],
                    names: (0..length).map(|c| format!("cell_{c}")).collect(),
                },
                action_count: 3,
                action_names: vec!["stay".into(), "right".into(), "left".into()],
                neutral_action: 0,
                num_slots: agents,
                max_steps,
            },
            spawn_every,
            pos: vec![0; agents],
            state: vec![WAITING; agents],
        }
    }

    /// Best possible episode reward (sum over agents), if `max_steps` allows it.
    pub fn optimal_return(&self) -> f32 {
        let l = self.spec.observation.dim() as f32;
        self.spec.num_slots as f32 * (1.0 - 0.1 * (l - 2.0))
    }

    fn spawn_and_observe(&mut self, step: u32, out: &mut StepOut) {
        let (l, a) = (self.spec.observation.dim(), 3);
        for s in 0..self.spec.num_slots {
            // No agent appears in the step that ends the episode (it could not act).
            if self.state[s] == WAITING
                && step >= s as u32 * self.spawn_every
                && step < self.spec.max_steps
            {
                self.state[s] = WALKING;
                self.pos[s] = 0;
            }
            if self.state[s] == WALKING {
                let p = self.pos[s];
                out.active[s] = true;
                out.obs[s * l..(s + 1) * l].fill(0.0);
                out.obs[s * l + p] = 1.0;
                out.action_mask[s * a..(s + 1) * a].copy_from_slice(&[true, true, p > 0]);
                let ph = |c: usize| 2.0 * c as f32 / (l - 1) as f32 - 1.0;
                out.action_pheromone[s * a] = ph(p);
                out.action_pheromone[s * a + 1] = ph((p + 1).min(l - 1));
                out.action_pheromone[s * a + 2] = ph(p.saturating_sub(1));
            }
        }
    }
}

impl MultiAgentEnv for Corridor {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, _seed: u64, out: &mut StepOut) {
        out.clear();
        self.state.fill(WAITING);
        self.spawn_and_observe(0, out);
    }

    #[allow(clippy::needless_range_loop)]
    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        let (l, a) = (self.spec.observation.dim(), 3);
        out.step += 1;
        out.reward.fill(0.0);
        out.terminated.fill(false);
        out.truncated.fill(false);
        for s in 0..self.spec.num_slots {
            if self.state[s] != WALKING {
                out.obs[s * l..(s + 1) * l].fill(0.0);
                continue;
            }
            let act = actions[s] as usize;
            let legal = act < a && out.action_mask[s * a + act];
            let (act, penalty) = if legal {
                (act, 0.0)
            } else {
                (0, ILLEGAL_PENALTY)
            };
            let p = self.pos[s];
            self.pos[s] = match act {
                1 => p + 1,
                2 => p - 1,
                _ => p,
            };
            out.obs[s * l..(s + 1) * l].fill(0.0);
            out.obs[s * l + self.pos[s]] = 1.0;
            if self.pos[s] == l - 1 {
                out.reward[s] = 1.0 + penalty;
                out.terminated[s] = true;
                self.state[s] = DONE;
            } else {
                out.reward[s] = -0.1 + penalty;
            }
        }
        out.active.fill(false);
        out.action_mask.fill(false);
        let step = out.step;
        self.spawn_and_observe(step, out);
        let all_done = self.state.iter().all(|&x| x == DONE);
        if all_done {
            out.episode_done = true;
        } else if step >= self.spec.max_steps {
            for s in 0..self.spec.num_slots {
                if self.state[s] == WALKING {
                    out.truncated[s] = true;
                    out.active[s] = false;
                    self.state[s] = DONE;
                }
            }
            out.action_mask.fill(false);
            out.episode_done = true;
        }
    }
}

/// A junction-like toy: `n` agents, each alive for `len` steps (then terminated), each
/// step in one of four situations (one-hot observation). Three are drawn afresh each
/// step from the episode seed, the fourth follows a bad decision:
///
/// | situation | probability | `yield` | `go` |
/// |---|---|---|---|
/// | `free` (no foe) | 0.5 | 0 | +1 |
/// | `foe` (a conflicting vehicle) | 0.3 | 0 | +1, then [`Crossing::HELD`] steps `held` |
/// | `committed` (too close to stop) | 0.2 | illegal: executed as `go`, +1 + [`ILLEGAL_PENALTY`] | +1 |
/// | `held` (after going into a foe) | — | illegal: executed as `go`, −1 + [`ILLEGAL_PENALTY`] | −1 |
///
/// Actions are `yield` (0) and `go` (1, neutral), as at the thesis's junctions (Table
/// 5.1); `yield` is masked in `committed` and `held`. Going into a foe pays at once as
/// much as going when free, and costs later: the learner must propagate the `held`
/// steps back to the decision (as a junction agent learns that asserting right of way
/// against a foe costs waiting later). The optimal policy yields exactly when there is a
/// foe; every constant policy is clearly worse (see [`Crossing::OPTIMAL_PER_STEP`]).
#[derive(Debug, Clone)]
pub struct Crossing {
    spec: EnvSpec,
    rng: ChaCha8Rng,
    situation: Vec<u8>,
    /// Per agent: `held` steps still to come.
    held_left: Vec<u32>,
}

/// [`Crossing`]'s situations.
const FREE: u8 = 0;
const FOE: u8 = 1;
const COMMITTED: u8 = 2;
const HELD: u8 = 3;

impl Crossing {
    /// Steps an agent is held after going into a foe.
    pub const HELD: u32 = 3;
    /// Long-run reward per agent-step of the optimal policy (yield exactly at a foe):
    /// `0.5·1 + 0.3·0 + 0.2·1`.
    pub const OPTIMAL_PER_STEP: f32 = 0.7;
    /// Long-run reward per agent-step of always `go`, the best constant policy: a cycle
    /// of one drawn step (+1 on average) and, with probability 0.3, three held steps
    /// (−1 each): `(1 − 0.3·3) / (1 + 0.3·3) ≈ 0.053`. Always `yield` earns
    /// `0.2·(1 + ILLEGAL_PENALTY) = 0.1`.
    pub const BEST_CONSTANT_PER_STEP: f32 = 0.1;

    /// `agents` agents living `len ≥ 1` steps each.
    pub fn new(agents: usize, len: u32) -> Self {
        assert!(len >= 1, "agents must live at least one step");
        Crossing {
            spec: EnvSpec {
                observation: BoxSpace {
                    low: vec![0.0; 4],
                    high: vec![1.0; 4],
                    names: ["free", "foe", "committed", "held"]
                        .map(String::from)
                        .to_vec(),
                },
                action_count: 2,
                action_names: vec!["yield".into(), "go".into()],
                neutral_action: 1,
                num_slots: agents,
                max_steps: len,
            },
            rng: ChaCha8Rng::seed_from_u64(0),
            situation: vec![FREE; agents],
            held_left: vec![0; agents],
        }
    }

    /// Immediate reward of `action` (0 yield, 1 go) in `situation` (0 free, 1 foe,
    /// 2 committed, 3 held), penalty included.
    pub fn reward(situation: u8, action: u32) -> f32 {
        match (situation, action) {
            (FREE | FOE, 0) => 0.0,
            (COMMITTED, 0) => 1.0 + ILLEGAL_PENALTY,
            (HELD, 0) => -1.0 + ILLEGAL_PENALTY,
            (HELD, _) => -1.0,
            _ => 1.0,
        }
    }

    fn observe(&mut self, out: &mut StepOut) {
        for s in 0..self.spec.num_slots {
            let sit = if self.held_left[s] > 0 {
                self.held_left[s] -= 1;
                HELD
            } else {
                let u: f32 = self.rng.random();
                if u < 0.5 {
                    FREE
                } else if u < 0.8 {
                    FOE
                } else {
                    COMMITTED
                }
            };
            self.situation[s] = sit;
            out.active[s] = true;
            out.obs[s * 4..s * 4 + 4].fill(0.0);
            out.obs[s * 4 + sit as usize] = 1.0;
            out.action_mask[s * 2] = sit == FREE || sit == FOE;
            out.action_mask[s * 2 + 1] = true;
            out.action_pheromone[s * 2..s * 2 + 2].fill(0.0);
        }
    }
}

impl MultiAgentEnv for Crossing {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, out: &mut StepOut) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.held_left.fill(0);
        out.clear();
        self.observe(out);
    }

    #[allow(clippy::needless_range_loop)]
    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        out.step += 1;
        let last = out.step >= self.spec.max_steps;
        for s in 0..self.spec.num_slots {
            let act = actions[s].min(1);
            out.reward[s] = Self::reward(self.situation[s], act);
            if self.situation[s] == FOE && act == 1 {
                self.held_left[s] = Self::HELD;
            }
            out.terminated[s] = last;
            out.truncated[s] = false;
        }
        if last {
            out.active.fill(false);
            out.action_mask.fill(false);
            out.obs.fill(0.0);
            out.episode_done = true;
        } else {
            self.observe(out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pherl_env_api::{ContractConfig, check_contract};

    #[test]
    fn toy_envs_keep_the_env_contract() {
        let cfg = ContractConfig {
            episodes: 3,
            ..ContractConfig::default()
        };
        // (name, env, whether its masks forbid anything)
        for (name, mut env, masked) in [
            (
                "bandit",
                Box::new(Bandit::new(3, 5, false, 0.0)) as Box<dyn MultiAgentEnv>,
                false,
            ),
            (
                "bandit, forbidden arm, noise",
                Box::new(Bandit::new(2, 4, true, 0.3)),
                true,
            ),
            ("corridor", Box::new(Corridor::new(3, 4, 2, 50)), true),
            // Agents still walking at the step limit, and one due at the very last step.
            (
                "corridor, truncated",
                Box::new(Corridor::new(4, 6, 2, 6)),
                true,
            ),
        ] {
            let r = check_contract(env.as_mut(), &cfg).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(r.agent_steps > 0, "{name}: {r:?}");
            assert_eq!(r.illegal_actions > 0, masked, "{name}: {r:?}");
            assert!(r.terminated + r.truncated > 0, "{name}: {r:?}");
        }
    }

    #[test]
    fn corridor_optimal_walk_earns_the_optimum() {
        let mut env = Corridor::new(3, 4, 2, 50);
        let mut out = StepOut::new(env.spec());
        env.reset(1, &mut out);
        let mut total = 0.0;
        let mut seen_active = [false; 3];
        while !out.episode_done {
            out.active
                .iter()
                .enumerate()
                .for_each(|(s, &a)| seen_active[s] |= a);
            env.step(&[1, 1, 1], &mut out);
            total += out.reward.iter().sum::<f32>();
        }
        assert!(seen_active.iter().all(|&x| x));
        assert!((total - env.optimal_return()).abs() < 1e-5, "{total}");
    }

    #[test]
    fn corridor_masks_left_at_start_and_penalises_it() {
        let mut env = Corridor::new(1, 3, 1, 10);
        let mut out = StepOut::new(env.spec());
        env.reset(0, &mut out);
        assert_eq!(&out.action_mask[..3], &[true, true, false]);
        env.step(&[2], &mut out);
        assert!((out.reward[0] - (-0.1 + ILLEGAL_PENALTY)).abs() < 1e-6);
        assert_eq!(out.obs[0], 1.0, "stayed in cell 0");
    }

    #[test]
    fn corridor_truncates_at_the_step_limit() {
        let mut env = Corridor::new(2, 5, 1, 3);
        let mut out = StepOut::new(env.spec());
        env.reset(0, &mut out);
        for _ in 0..3 {
            env.step(&[0, 0], &mut out);
        }
        assert!(out.episode_done);
        assert_eq!(out.truncated, vec![true, true]);
        assert_eq!(out.active, vec![false, false]);
    }

    #[test]
    fn crossing_rewards_and_the_constant_trap() {
        // By hand: the table of the doc.
        let r = Crossing::reward;
        assert_eq!((r(0, 0), r(0, 1), r(1, 0), r(1, 1)), (0.0, 1.0, 0.0, 1.0));
        assert_eq!((r(2, 0), r(2, 1)), (1.0 + ILLEGAL_PENALTY, 1.0));
        assert_eq!((r(3, 0), r(3, 1)), (-1.0 + ILLEGAL_PENALTY, -1.0));
        let go = (1.0 - 0.3 * 3.0) / (1.0 + 0.3 * 3.0);
        assert!(go < Crossing::BEST_CONSTANT_PER_STEP);
        // Simulated long episodes: the optimal policy, always go and always yield earn
        // their long-run rates.
        let mut env = Crossing::new(4, 400);
        let mut out = StepOut::new(env.spec());
        let rate = |env: &mut Crossing, out: &mut StepOut, policy: u8| {
            let mut total = 0.0f64;
            for seed in 0..10 {
                env.reset(seed, out);
                while !out.episode_done {
                    let acts: Vec<u32> = (0..4)
                        .map(|s| match policy {
                            0 => u32::from(out.obs[s * 4 + 1] != 1.0),
                            1 => 1,
                            _ => 0,
                        })
                        .collect();
                    assert!(
                        out.action_mask[1] && out.action_mask[3],
                        "go is always legal"
                    );
                    env.step(&acts, out);
                    total += out.reward.iter().sum::<f32>() as f64;
                }
            }
            total / (10.0 * 4.0 * 400.0)
        };
        let (opt, go, yld) = (
            rate(&mut env, &mut out, 0),
            rate(&mut env, &mut out, 1),
            rate(&mut env, &mut out, 2),
        );
        assert!((opt - 0.7).abs() < 0.03, "{opt}");
        assert!((go - 0.053).abs() < 0.03, "{go}");
        assert!((yld - 0.1).abs() < 0.03, "{yld}");
        assert!(out.terminated.iter().all(|&t| t));
    }

    #[test]
    fn bandit_optimum_and_forbidden_arm() {
        let mut env = Bandit::new(2, 3, true, 0.0);
        let mut out = StepOut::new(env.spec());
        env.reset(0, &mut out);
        env.step(&[1, 2], &mut out);
        assert_eq!(out.reward, vec![1.0, ILLEGAL_PENALTY]);
        env.step(&[1, 1], &mut out);
        env.step(&[1, 1], &mut out);
        assert!(out.episode_done && out.truncated.iter().all(|&t| t));
    }
}

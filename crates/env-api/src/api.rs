//! The multi-agent environment API that every learner and policy steps.
//!
//! Modelled on PettingZoo's `ParallelEnv` (`reset(seed)`, `step(actions)`, agents that
//! come and go), but laid out for speed: every per-agent quantity is a flat array indexed
//! by a *slot*. A scenario has a fixed number of slots (`num_slots`, the most agents an
//! episode can hold); each agent of an episode owns one slot from the step it appears
//! until the episode ends, and **a slot is never reused within an episode**. So
//! `(episode, slot)` identifies an agent, and learners can keep one trajectory per slot.
//!
//! Semantics of one [`StepOut`] after `reset` or `step`:
//! - `active[s]`: slot `s` holds an agent that must act in the next `step`; its
//!   observation row and action mask row are valid.
//! - `reward[s]`: the reward of the action the agent in slot `s` took in the step just
//!   executed (0 for a slot that did not act, and always 0 after `reset`).
//! - `terminated[s]` / `truncated[s]`: the agent in slot `s` finished in this step
//!   (terminated: it arrived — do not bootstrap; truncated: the episode hit its step
//!   limit — bootstrap from its observation row, which holds its final observation).
//!   Such a slot is not active afterwards.
//! - `episode_done`: the episode is over (every vehicle arrived, or the step limit); the
//!   caller must `reset` before stepping again ([`VecEnv`](crate::vec_env::VecEnv) does it
//!   automatically).
//!
//! Global state (optional, PettingZoo's `state()` / `state_space`): an env may describe
//! the whole world in one flat `f32` vector for centralised critics (MAPPO-style
//! training: each agent acts on its own observation, the critic sees the state).
//! [`MultiAgentEnv::state_space`] gives its bounds and names (`None` by default: no
//! state), [`MultiAgentEnv::state`] writes it after the latest `reset` or `step`, and
//! [`VecEnv::batched_state`](crate::vec_env::VecEnv::batched_state) gathers it over copies.
//! It is not part of [`StepOut`], so envs without one and learners that do not use it
//! pay nothing. The traffic scenarios' state is the pheromone field, one value per zone.
//!
//! Actions are discrete (`action_count` choices). For an agent that is not active the
//! action is ignored (the "null action" of thesis §5.4.3). An illegal action (mask
//! `false`) is executed as the scenario's neutral action and penalised by the scenario's
//! reward (§5.4.3); learners may also use the mask to never choose it.

/// Bounds of a flat `f32` observation vector (a Gymnasium `Box`).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSpace {
    /// Lower bound per component.
    pub low: Vec<f32>,
    /// Upper bound per component.
    pub high: Vec<f32>,
    /// Human-readable name per component (e.g. `pheromone_left`, `lane_0`).
    pub names: Vec<String>,
}

impl BoxSpace {
    /// Number of components.
    pub fn dim(&self) -> usize {
        self.low.len()
    }
}

/// The spaces and sizes of one environment, fixed for its lifetime.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpec {
    /// Observation space of every agent (parameter sharing: all agents alike).
    pub observation: BoxSpace,
    /// Number of discrete actions of every agent.
    pub action_count: usize,
    /// Names of the actions, `action_count` of them (e.g. `stay`, `left`, `right`).
    pub action_names: Vec<String>,
    /// The action executed in place of an illegal or absent one.
    pub neutral_action: u32,
    /// Number of agent slots (the most agents one episode can hold).
    pub num_slots: usize,
    /// Step limit of an episode (truncation).
    pub max_steps: u32,
}

/// Everything an environment reports after `reset` or `step`, one row per slot.
///
/// Buffers are owned by the caller and reused across steps, so stepping allocates
/// nothing after the first call. `StepOut::new(&spec)` sizes them.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOut {
    /// `num_slots × obs_dim` observations, row-major. Rows of slots that are neither
    /// active nor just finished are zero.
    pub obs: Vec<f32>,
    /// `num_slots × action_count` legal-action mask, row-major.
    pub action_mask: Vec<bool>,
    /// `num_slots × action_count` pheromone level associated with each action, from the
    /// agent's perception (e.g. the zone a lane change would lead to). Used by the
    /// pheromone heuristic (eq. 6.1 / 6.2) and by Table 4.1's methods 1 and 2.
    pub action_pheromone: Vec<f32>,
    /// Slot holds an agent that acts in the next step.
    pub active: Vec<bool>,
    /// Reward for the action taken by the slot's agent in the step just executed.
    pub reward: Vec<f32>,
    /// The slot's agent arrived in this step (no bootstrap).
    pub terminated: Vec<bool>,
    /// The slot's agent was cut off by the step limit in this step (bootstrap).
    pub truncated: Vec<bool>,
    /// The episode is over; `reset` before the next `step`.
    pub episode_done: bool,
    /// Steps executed since the last reset.
    pub step: u32,
}

impl StepOut {
    /// Buffers sized for `spec`, all zero / false.
    pub fn new(spec: &EnvSpec) -> Self {
        let n = spec.num_slots;
        let a = spec.action_count;
        StepOut {
            obs: vec![0.0; n * spec.observation.dim()],
            action_mask: vec![false; n * a],
            action_pheromone: vec![0.0; n * a],
            active: vec![false; n],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            episode_done: false,
            step: 0,
        }
    }

    /// Clears every buffer to zero / false, keeping the allocations.
    pub fn clear(&mut self) {
        self.obs.fill(0.0);
        self.action_mask.fill(false);
        self.action_pheromone.fill(0.0);
        self.active.fill(false);
        self.reward.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.episode_done = false;
        self.step = 0;
    }

    /// Number of active slots.
    pub fn active_count(&self) -> usize {
        self.active.iter().filter(|&&a| a).count()
    }
}

/// A multi-agent environment with parallel steps and parameter-shared agents.
///
/// Implementations must be deterministic: the same `seed` and the same action sequence
/// give bit-identical outputs. [`check_contract`](crate::contract::check_contract) checks
/// this and every rule of the module docs; run it in the implementation's tests.
pub trait MultiAgentEnv: Send {
    /// Spaces and sizes, fixed for the environment's lifetime.
    fn spec(&self) -> &EnvSpec;

    /// Starts a new episode from `seed` and writes the first observations into `out`.
    fn reset(&mut self, seed: u64, out: &mut StepOut);

    /// Executes one action per slot (`actions.len() == num_slots`; entries of inactive
    /// slots are ignored) and writes the outcome into `out`.
    fn step(&mut self, actions: &[u32], out: &mut StepOut);

    /// The space of the global state, for centralised critics (PettingZoo's
    /// `state_space`); `None`, the default, when the env offers no global state.
    fn state_space(&self) -> Option<&BoxSpace> {
        None
    }

    /// Size of the global state: the dimension of [`state_space`](Self::state_space),
    /// 0 without one.
    fn state_dim(&self) -> usize {
        self.state_space().map_or(0, BoxSpace::dim)
    }

    /// Whether the spec's `neutral_action` is legal for every active agent (the default,
    /// and what [`check_contract`](crate::contract::check_contract) then checks). An env
    /// whose neutral action depends on the agent's state — a traffic light's "keep the
    /// current green", whose index differs from light to light — returns `false`; its
    /// masks must still allow at least one action of every active agent, and it executes
    /// an illegal action as that agent's own neutral action.
    fn neutral_always_legal(&self) -> bool {
        true
    }

    /// Writes the global state after the latest `reset` or `step` into `out`
    /// (`out.len() == state_dim()`; PettingZoo's `state()`). It describes the world, not
    /// one agent, and follows the same determinism rule as the outputs. The default
    /// writes nothing (there is no state).
    fn state(&self, out: &mut [f32]) {
        let _ = out;
    }
}

/// Index of the largest entry among the legal ones (`mask[i]`), ties to the lowest index;
/// `None` when nothing is legal. Shared by greedy policies.
pub fn masked_argmax(values: &[f32], mask: &[bool]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, (&v, &ok)) in values.iter().zip(mask).enumerate() {
        if ok && best.is_none_or(|b| v > values[b]) {
            best = Some(i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_argmax_skips_illegal_and_breaks_ties_low() {
        assert_eq!(
            masked_argmax(&[3.0, 1.0, 3.0], &[false, true, true]),
            Some(2)
        );
        assert_eq!(masked_argmax(&[2.0, 2.0], &[true, true]), Some(0));
        assert_eq!(masked_argmax(&[1.0, 2.0], &[false, false]), None);
    }
}

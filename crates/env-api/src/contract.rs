//! A public contract checker for any [`MultiAgentEnv`], as PettingZoo ships
//! `parallel_api_test`: run it in the tests of every implementation.
//!
//! [`check_contract`] drives an environment through whole episodes with a seeded
//! pseudo-random policy (legal and illegal actions alike, garbage for inactive slots) and
//! checks, after every `reset` and `step`:
//!
//! - **the spec**: consistent sizes (bounds, names, action names), `low ≤ high`, a
//!   neutral action in range, at least one slot, and a spec that never changes;
//! - **shapes**: the env writes into the caller's [`StepOut`] without resizing it;
//! - **reset**: step 0, no rewards, no finished agents, episode not over;
//! - **slots** (see [`crate::api`]): active and finished are exclusive, terminated and
//!   truncated are exclusive; an unreported slot has a zero observation row and reward
//!   0; reported rows are finite and within the observation bounds; rewards are finite;
//!   an active slot's mask allows the neutral action (or, for an env whose
//!   [`MultiAgentEnv::neutral_always_legal`] is false, at least one action); a slot finishes only after it
//!   acted, never vanishes without a flag, and is never reused within an episode;
//! - **episodes**: `step` counts up by one; the episode ends at the latest at
//!   `max_steps`; truncation only when the episode ends; no active slot once it is over;
//! - **global state** (when [`MultiAgentEnv::state_dim`] is not 0): a state space of that
//!   size, finite values within its bounds;
//! - **determinism**: each episode is run twice from the same seed with the same actions
//!   (the second time after a partial episode of another seed, into a buffer first
//!   filled with garbage) and must give bit-identical outputs and states.
//!
//! [`ContractMonitor`] is the per-output half on its own, for tests that drive an
//! environment with their own policy.

use crate::api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
use crate::seed::{episode_seed, splitmix64};

/// What [`check_contract`] runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ContractConfig {
    /// Episodes to run (each twice, for determinism).
    pub episodes: u32,
    /// Base seed; episode `k` starts from [`episode_seed`]`(seed, 0, k)`.
    pub seed: u64,
    /// Stop each episode after this many steps even if it is not over (`None`: run it
    /// to its end, which must come by the spec's `max_steps`).
    pub step_limit: Option<u32>,
}

impl Default for ContractConfig {
    fn default() -> Self {
        ContractConfig {
            episodes: 2,
            seed: 0,
            step_limit: None,
        }
    }
}

/// What a successful [`check_contract`] saw (to assert that it exercised something).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ContractReport {
    /// Episodes run (each of them twice).
    pub episodes: u32,
    /// Steps executed in the first run of each episode.
    pub steps: u64,
    /// Actions of active agents in those steps.
    pub agent_steps: u64,
    /// Of those, actions the mask forbade (sent on purpose).
    pub illegal_actions: u64,
    /// Agents that terminated.
    pub terminated: u64,
    /// Agents that were truncated.
    pub truncated: u64,
}

/// A broken rule of the contract, with where it happened.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("env contract violated{}: {message}", at.map_or(String::new(), |(s, t)| format!(" (episode seed {s}, step {t})")))]
pub struct ContractViolation {
    /// Episode seed and step of the output that broke it (`None` for the spec).
    pub at: Option<(u64, u32)>,
    /// What is wrong.
    pub message: String,
}

/// The spec's rules alone (sizes, bounds, neutral action).
pub fn check_spec(spec: &EnvSpec) -> Result<(), ContractViolation> {
    let fail = |message: String| Err(ContractViolation { at: None, message });
    if let Err(m) = check_box("observation", &spec.observation) {
        return fail(m);
    }
    if spec.action_count == 0 {
        return fail("action_count is 0".into());
    }
    if spec.action_names.len() != spec.action_count {
        return fail(format!(
            "{} action names for {} actions",
            spec.action_names.len(),
            spec.action_count
        ));
    }
    if spec.neutral_action as usize >= spec.action_count {
        return fail(format!(
            "neutral action {} out of range 0..{}",
            spec.neutral_action, spec.action_count
        ));
    }
    if spec.num_slots == 0 {
        return fail("num_slots is 0".into());
    }
    if spec.max_steps == 0 {
        return fail("max_steps is 0".into());
    }
    Ok(())
}

fn check_box(what: &str, b: &BoxSpace) -> Result<(), String> {
    let d = b.low.len();
    if b.high.len() != d || b.names.len() != d {
        return Err(format!(
            "{what} space: {} low, {} high and {} names",
            d,
            b.high.len(),
            b.names.len()
        ));
    }
    for i in 0..d {
        let (lo, hi) = (b.low[i], b.high[i]);
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return Err(format!(
                "{what} space: {} has low {} above high {}",
                b.names[i], b.low[i], b.high[i]
            ));
        }
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Unseen,
    Active,
    Finished,
}

/// The per-output half of the contract: feed it every output of an episode, in order.
///
/// Checks everything [`check_contract`] checks except determinism and the spec's
/// constancy (which need control over the env).
#[derive(Debug, Clone)]
pub struct ContractMonitor {
    spec: EnvSpec,
    state_space: Option<BoxSpace>,
    phase: Vec<Phase>,
    step: u32,
    done: bool,
    seed: u64,
    neutral_always_legal: bool,
}

impl ContractMonitor {
    /// A monitor for outputs of an env with `spec` and (optional) global state space.
    pub fn new(spec: &EnvSpec, state_space: Option<&BoxSpace>) -> Self {
        ContractMonitor {
            spec: spec.clone(),
            state_space: state_space.cloned(),
            phase: vec![Phase::Unseen; spec.num_slots],
            step: 0,
            done: true,
            seed: 0,
            neutral_always_legal: true,
        }
    }

    /// Checks only that an active slot's mask allows some action, not the spec's neutral
    /// one (for an env whose [`MultiAgentEnv::neutral_always_legal`] is false).
    pub fn neutral_per_agent(mut self) -> Self {
        self.neutral_always_legal = false;
        self
    }

    /// A monitor for `env`'s outputs.
    pub fn for_env<E: MultiAgentEnv + ?Sized>(env: &E) -> Self {
        Self::new(env.spec(), env.state_space())
    }

    fn fail(&self, step: u32, message: String) -> ContractViolation {
        ContractViolation {
            at: Some((self.seed, step)),
            message,
        }
    }

    /// Checks the output of `reset(seed)`.
    pub fn after_reset(&mut self, seed: u64, out: &StepOut) -> Result<(), ContractViolation> {
        self.seed = seed;
        self.phase.fill(Phase::Unseen);
        self.step = 0;
        self.done = false;
        if out.step != 0 {
            return Err(self.fail(out.step, format!("reset reports step {}", out.step)));
        }
        if out.episode_done {
            return Err(self.fail(0, "reset reports the episode over".into()));
        }
        if let Some(s) = (0..self.spec.num_slots).find(|&s| out.reward[s] != 0.0) {
            return Err(self.fail(0, format!("reset gives slot {s} a reward")));
        }
        if let Some(s) = (0..self.spec.num_slots).find(|&s| out.terminated[s] || out.truncated[s]) {
            return Err(self.fail(0, format!("reset reports slot {s} finished")));
        }
        self.check_out(out)
    }

    /// Checks the output of a `step` that followed the previous output.
    pub fn after_step(&mut self, out: &StepOut) -> Result<(), ContractViolation> {
        if self.done {
            return Err(self.fail(
                out.step,
                "stepped after the episode ended (reset first)".into(),
            ));
        }
        if out.step != self.step + 1 {
            return Err(self.fail(
                out.step,
                format!("step counter went from {} to {}", self.step, out.step),
            ));
        }
        self.step = out.step;
        if out.step > self.spec.max_steps {
            return Err(self.fail(
                out.step,
                format!("episode ran past max_steps = {}", self.spec.max_steps),
            ));
        }
        if out.step == self.spec.max_steps && !out.episode_done {
            return Err(self.fail(out.step, "episode not over at max_steps".into()));
        }
        self.check_out(out)
    }

    /// Checks a global state written after the latest output (`state.len()` must be the
    /// state space's dimension).
    pub fn check_state(&self, state: &[f32]) -> Result<(), ContractViolation> {
        let Some(space) = &self.state_space else {
            return Ok(());
        };
        if state.len() != space.dim() {
            return Err(self.fail(
                self.step,
                format!(
                    "state of {} values for a space of {}",
                    state.len(),
                    space.dim()
                ),
            ));
        }
        for (i, &x) in state.iter().enumerate() {
            if !(x >= space.low[i] && x <= space.high[i]) {
                return Err(self.fail(
                    self.step,
                    format!(
                        "state {} = {x} outside [{}, {}]",
                        space.names[i], space.low[i], space.high[i]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether the latest output ended the episode.
    pub fn episode_done(&self) -> bool {
        self.done
    }

    fn check_out(&mut self, out: &StepOut) -> Result<(), ContractViolation> {
        let spec = &self.spec;
        let (n, d, a) = (spec.num_slots, spec.observation.dim(), spec.action_count);
        let t = out.step;
        let sizes = [
            ("obs", out.obs.len(), n * d),
            ("action_mask", out.action_mask.len(), n * a),
            ("action_pheromone", out.action_pheromone.len(), n * a),
            ("active", out.active.len(), n),
            ("reward", out.reward.len(), n),
            ("terminated", out.terminated.len(), n),
            ("truncated", out.truncated.len(), n),
        ];
        for (name, got, want) in sizes {
            if got != want {
                return Err(self.fail(t, format!("{name} resized to {got} (spec: {want})")));
            }
        }
        for s in 0..n {
            let (act, term, trunc) = (out.active[s], out.terminated[s], out.truncated[s]);
            let reported = act || term || trunc;
            let row = &out.obs[s * d..(s + 1) * d];
            if act && (term || trunc) {
                return Err(self.fail(t, format!("slot {s} is active and finished")));
            }
            if term && trunc {
                return Err(self.fail(t, format!("slot {s} is terminated and truncated")));
            }
            if !out.reward[s].is_finite() {
                return Err(self.fail(t, format!("slot {s} reward {}", out.reward[s])));
            }
            if !reported {
                if out.reward[s] != 0.0 {
                    return Err(self.fail(t, format!("unreported slot {s} has a reward")));
                }
                if row.iter().any(|&x| x != 0.0) {
                    return Err(self.fail(t, format!("unreported slot {s}: observation not zero")));
                }
            } else {
                for (i, &x) in row.iter().enumerate() {
                    let (lo, hi) = (spec.observation.low[i], spec.observation.high[i]);
                    if !(x >= lo && x <= hi) {
                        return Err(self.fail(
                            t,
                            format!(
                                "slot {s}: {} = {x} outside [{lo}, {hi}]",
                                spec.observation.names[i]
                            ),
                        ));
                    }
                }
            }
            if act {
                if self.neutral_always_legal {
                    if !out.action_mask[s * a + spec.neutral_action as usize] {
                        return Err(self.fail(t, format!("slot {s}: the neutral action is masked")));
                    }
                } else if !out.action_mask[s * a..(s + 1) * a].iter().any(|&m| m) {
                    return Err(self.fail(t, format!("slot {s}: every action is masked")));
                }
                if let Some(x) = out.action_pheromone[s * a..(s + 1) * a]
                    .iter()
                    .find(|x| !x.is_finite())
                {
                    return Err(self.fail(t, format!("slot {s}: action pheromone {x}")));
                }
            }
            if trunc && !out.episode_done {
                return Err(self.fail(t, format!("slot {s} truncated but the episode goes on")));
            }
            let phase = self.phase[s];
            self.phase[s] = match (phase, reported) {
                (Phase::Finished, true) => {
                    return Err(self.fail(t, format!("slot {s} reused within an episode")));
                }
                (Phase::Finished, false) => Phase::Finished,
                (Phase::Unseen, _) if term || trunc => {
                    return Err(self.fail(t, format!("slot {s} finished without having acted")));
                }
                (Phase::Active, false) => {
                    return Err(self.fail(
                        t,
                        format!("slot {s} vanished without terminated or truncated"),
                    ));
                }
                (_, _) if term || trunc => Phase::Finished,
                (_, true) => Phase::Active,
                (Phase::Unseen, false) => Phase::Unseen,
            };
        }
        if out.episode_done {
            if let Some(s) = out.active.iter().position(|&x| x) {
                return Err(self.fail(t, format!("slot {s} active after the episode ended")));
            }
            self.done = true;
        }
        Ok(())
    }
}

/// The pseudo-random action of slot `s` at step `t` of the episode from `seed`: any of
/// the actions (legal or not) for an active slot, an out-of-range value for others (the
/// env must ignore it).
fn action(seed: u64, t: u32, s: usize, active: bool, action_count: usize) -> u32 {
    let r =
        splitmix64(seed ^ (u64::from(t) << 32) ^ (s as u64).wrapping_mul(0xA24B_AED4_963E_E407));
    if active {
        (r % action_count as u64) as u32
    } else {
        u32::MAX - (r % 7) as u32
    }
}

/// Hashes of one output and state, field by field (FNV-1a over the bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Fingerprint([u64; 9]);

const FIELDS: [&str; 9] = [
    "obs",
    "action_mask",
    "action_pheromone",
    "active",
    "reward",
    "terminated",
    "truncated",
    "episode_done/step",
    "state",
];

fn fnv(bytes: impl Iterator<Item = u8>) -> u64 {
    bytes.fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

fn fingerprint(out: &StepOut, state: &[f32]) -> Fingerprint {
    let f32s = |v: &[f32]| fnv(v.iter().flat_map(|x| x.to_bits().to_le_bytes()));
    let bools = |v: &[bool]| fnv(v.iter().map(|&b| u8::from(b)));
    Fingerprint([
        f32s(&out.obs),
        bools(&out.action_mask),
        f32s(&out.action_pheromone),
        bools(&out.active),
        f32s(&out.reward),
        bools(&out.terminated),
        bools(&out.truncated),
        fnv(u8::from(out.episode_done)
            .to_le_bytes()
            .into_iter()
            .chain(out.step.to_le_bytes())),
        f32s(state),
    ])
}

fn dirty(out: &mut StepOut) {
    out.obs.fill(f32::NAN);
    out.action_mask.fill(true);
    out.action_pheromone.fill(f32::NAN);
    out.active.fill(true);
    out.reward.fill(f32::NAN);
    out.terminated.fill(true);
    out.truncated.fill(true);
    out.episode_done = true;
    out.step = 12_345;
}

/// Runs `cfg.episodes` episodes of `env` (each twice) and checks every rule of the
/// module docs; the first broken one is the error.
///
/// ```
/// # use pherl_env_api::*;
/// # struct Coin { spec: EnvSpec }
/// # impl MultiAgentEnv for Coin {
/// #     fn spec(&self) -> &EnvSpec { &self.spec }
/// #     fn reset(&mut self, _seed: u64, out: &mut StepOut) {
/// #         out.clear(); out.active[0] = true; out.action_mask.fill(true);
/// #     }
/// #     fn step(&mut self, actions: &[u32], out: &mut StepOut) {
/// #         out.step += 1;
/// #         out.reward[0] = actions[0] as f32;
/// #         if out.step == self.spec.max_steps {
/// #             out.active[0] = false; out.truncated[0] = true; out.episode_done = true;
/// #         }
/// #     }
/// # }
/// # let spec = EnvSpec {
/// #     observation: BoxSpace { low: vec![0.0], high: vec![1.0], names: vec!["x".into()] },
/// #     action_count: 2, action_names: vec!["zero".into(), "one".into()],
/// #     neutral_action: 0, num_slots: 1, max_steps: 3,
/// # };
/// let mut env = Coin { spec };
/// let report = check_contract(&mut env, &ContractConfig::default())?;
/// assert_eq!(report.steps, 6); // two episodes of three steps
/// # Ok::<(), ContractViolation>(())
/// ```
pub fn check_contract<E: MultiAgentEnv + ?Sized>(
    env: &mut E,
    cfg: &ContractConfig,
) -> Result<ContractReport, ContractViolation> {
    let spec = env.spec().clone();
    check_spec(&spec)?;
    let state_dim = env.state_dim();
    match env.state_space() {
        None if state_dim != 0 => {
            return Err(ContractViolation {
                at: None,
                message: format!("state_dim is {state_dim} but there is no state space"),
            });
        }
        Some(space) => {
            check_box("state", space).map_err(|message| ContractViolation { at: None, message })?;
            if space.dim() != state_dim {
                return Err(ContractViolation {
                    at: None,
                    message: format!(
                        "state_dim is {state_dim} but the state space has {}",
                        space.dim()
                    ),
                });
            }
        }
        None => {}
    }
    let mut report = ContractReport::default();
    let mut out = StepOut::new(&spec);
    let mut state = vec![0.0f32; state_dim];
    let mut actions = vec![0u32; spec.num_slots];
    let limit = cfg.step_limit.unwrap_or(u32::MAX);
    for k in 0..cfg.episodes {
        let seed = episode_seed(cfg.seed, 0, u64::from(k));
        let mut prints = Vec::new();
        for run in 0..2 {
            let mut monitor = ContractMonitor::new(&spec, env.state_space());
            if !env.neutral_always_legal() {
                monitor = monitor.neutral_per_agent();
            }
            if run == 1 {
                // Disturb the env with part of another episode, and hand it garbage.
                env.reset(seed ^ 0x5555_5555, &mut out);
                for t in 0..3 {
                    if out.episode_done {
                        break;
                    }
                    for (s, a) in actions.iter_mut().enumerate() {
                        *a = action(!seed, t, s, out.active[s], spec.action_count);
                    }
                    env.step(&actions, &mut out);
                }
                dirty(&mut out);
            }
            env.reset(seed, &mut out);
            monitor.after_reset(seed, &out)?;
            let mut t = 0usize;
            loop {
                if *env.spec() != spec {
                    return Err(monitor.fail(out.step, "the spec changed".into()));
                }
                env.state(&mut state);
                monitor.check_state(&state)?;
                let print = fingerprint(&out, &state);
                if run == 0 {
                    prints.push(print);
                } else if let Some(i) = (0..FIELDS.len()).find(|&i| print.0[i] != prints[t].0[i]) {
                    return Err(monitor.fail(
                        out.step,
                        format!(
                            "not deterministic: {} differs between two runs from the same seed",
                            FIELDS[i]
                        ),
                    ));
                }
                if out.episode_done || out.step >= limit {
                    break;
                }
                for (s, a) in actions.iter_mut().enumerate() {
                    let active = out.active[s];
                    *a = action(seed, out.step, s, active, spec.action_count);
                    if run == 0 && active {
                        report.agent_steps += 1;
                        if !out.action_mask[s * spec.action_count + *a as usize] {
                            report.illegal_actions += 1;
                        }
                    }
                }
                env.step(&actions, &mut out);
                monitor.after_step(&out)?;
                t += 1;
                if run == 0 {
                    report.steps += 1;
                    report.terminated += out.terminated.iter().filter(|&&x| x).count() as u64;
                    report.truncated += out.truncated.iter().filter(|&&x| x).count() as u64;
                }
            }
            if run == 1 && t + 1 != prints.len() {
                return Err(monitor.fail(
                    out.step,
                    format!(
                        "not deterministic: {} outputs, then {} from the same seed",
                        prints.len(),
                        t + 1
                    ),
                ));
            }
        }
        report.episodes += 1;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two slots; slot 1 appears at step 1; both leave by truncation at `len`.
    #[derive(Clone)]
    struct Pair {
        spec: EnvSpec,
        bug: Bug,
        calls: u64,
    }

    #[derive(Clone, Copy, PartialEq)]
    enum Bug {
        None,
        Vanish,
        OutOfBounds,
        NotDeterministic,
        LateStepCounter,
        ResetReward,
        Reuse,
    }

    impl Pair {
        fn new(bug: Bug) -> Self {
            Pair {
                spec: EnvSpec {
                    observation: BoxSpace {
                        low: vec![0.0],
                        high: vec![1.0],
                        names: vec!["x".into()],
                    },
                    action_count: 2,
                    action_names: vec!["a".into(), "b".into()],
                    neutral_action: 0,
                    num_slots: 2,
                    max_steps: 4,
                },
                bug,
                calls: 0,
            }
        }
    }

    impl MultiAgentEnv for Pair {
        fn spec(&self) -> &EnvSpec {
            &self.spec
        }
        fn reset(&mut self, _seed: u64, out: &mut StepOut) {
            out.clear();
            out.active[0] = true;
            out.action_mask[0] = true;
            out.obs[0] = 0.5;
            if self.bug == Bug::ResetReward {
                out.reward[0] = 1.0;
            }
        }
        fn step(&mut self, actions: &[u32], out: &mut StepOut) {
            self.calls += 1;
            out.step += if self.bug == Bug::LateStepCounter && out.step == 2 {
                2
            } else {
                1
            };
            let last = out.step >= self.spec.max_steps;
            out.reward[0] = actions[0].min(1) as f32;
            if self.bug == Bug::NotDeterministic {
                out.reward[0] += (self.calls % 2) as f32;
            }
            out.reward[1] = if out.active[1] { 1.0 } else { 0.0 };
            out.active[1] = true;
            out.action_mask[2] = true;
            out.obs[1] = if self.bug == Bug::OutOfBounds {
                2.0
            } else {
                0.25
            };
            if self.bug == Bug::Vanish && out.step == 2 {
                out.active[1] = false;
                out.obs[1] = 0.0;
                out.reward[1] = 0.0;
            }
            if self.bug == Bug::Reuse && out.step == 2 {
                out.active[1] = false;
                out.terminated[1] = true;
            }
            if self.bug == Bug::Reuse && out.step == 3 {
                out.terminated[1] = false;
            }
            if last {
                out.active.fill(false);
                out.truncated.fill(true);
                out.episode_done = true;
            }
        }
    }

    fn violation(bug: Bug) -> String {
        check_contract(&mut Pair::new(bug), &ContractConfig::default())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_correct_env_passes_and_is_exercised() {
        let r = check_contract(&mut Pair::new(Bug::None), &ContractConfig::default()).unwrap();
        assert_eq!(r.episodes, 2);
        assert_eq!(r.steps, 8);
        assert_eq!(r.agent_steps, 2 * (4 + 3));
        assert_eq!(r.truncated, 2 * 2);
        assert!(r.illegal_actions > 0, "{r:?}");
    }

    #[test]
    fn each_broken_rule_is_named() {
        for (bug, words) in [
            (Bug::Vanish, "slot 1 vanished"),
            (Bug::OutOfBounds, "x = 2 outside [0, 1]"),
            (Bug::NotDeterministic, "not deterministic: reward"),
            (Bug::LateStepCounter, "step counter went from 2 to 4"),
            (Bug::ResetReward, "reset gives slot 0 a reward"),
            (Bug::Reuse, "slot 1 reused"),
        ] {
            let v = violation(bug);
            assert!(v.contains(words), "{v}");
        }
    }

    #[test]
    fn a_broken_spec_is_named() {
        let mut env = Pair::new(Bug::None);
        env.spec.neutral_action = 2;
        let v = check_contract(&mut env, &ContractConfig::default()).unwrap_err();
        assert_eq!(v.at, None);
        assert!(v.message.contains("neutral action 2"), "{v}");
        let mut env = Pair::new(Bug::None);
        env.spec.observation.names.clear();
        assert!(check_contract(&mut env, &ContractConfig::default()).is_err());
    }
}

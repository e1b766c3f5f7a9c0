//! The evaluated policies behind one [`EvalPolicy`] trait: the four of §6.2 (the
//! simulator's built-in models, the pheromone heuristic, eq. 6.1, eq. 6.2, and learned
//! PPO / TD3 policies, IRL and PERL, loaded from pherl-learn checkpoints) and the constant
//! `neutral` baseline, and the searched rule `best_rule` ([`crate::rules`]).

use crate::config::PolicyKind;
use crate::error::{ExperimentError, Result};
use pherl_env::{EnvSpec, StepOut, masked_argmax};
use std::path::Path;

/// Chooses one action per slot of a [`StepOut`] (an evaluated method; not to be confused
/// with `pherl_learn::Policy`, the trained network one of them wraps).
pub trait EvalPolicy: Send {
    /// Writes one action per slot into `actions` (`num_slots` long) for an env of `spec`;
    /// entries of inactive slots are ignored by the env.
    fn act(&mut self, spec: &EnvSpec, out: &StepOut, actions: &mut [u32]);
}

/// The simulator drives (§6.2.1): the env runs under `control: builtin` and ignores
/// actions, so this writes the neutral action everywhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct BuiltinPolicy;

impl EvalPolicy for BuiltinPolicy {
    fn act(&mut self, spec: &EnvSpec, _out: &StepOut, actions: &mut [u32]) {
        actions.fill(spec.neutral_action);
    }
}

/// The constant baseline: every agent always takes the env's neutral action (`stay` on
/// the highway, `go` at junctions) under agent control.
#[derive(Debug, Clone, Copy, Default)]
pub struct NeutralPolicy;

impl EvalPolicy for NeutralPolicy {
    fn act(&mut self, spec: &EnvSpec, _out: &StepOut, actions: &mut [u32]) {
        actions.fill(spec.neutral_action);
    }
}

/// The pheromone heuristic (§6.2.2): per agent, the argmax over legal actions of the
/// pheromone level the action leads to (`StepOut::action_pheromone`). On the highway this
/// is eq. 6.1 (softmax is monotone, so its argmax is the argmax of the levels); at
/// junctions the env negates the levels so that the same argmax is eq. 6.2 (go exactly
/// when the own leg has the least pheromone). Ties go to the lower action index.
#[derive(Debug, Clone, Copy, Default)]
pub struct HeuristicPolicy;

impl EvalPolicy for HeuristicPolicy {
    fn act(&mut self, spec: &EnvSpec, out: &StepOut, actions: &mut [u32]) {
        let a = spec.action_count;
        let neutral = spec.neutral_action;
        for (s, act) in actions.iter_mut().enumerate() {
            *act = if out.active[s] {
                let row = s * a..(s + 1) * a;
                masked_argmax(&out.action_pheromone[row.clone()], &out.action_mask[row])
                    .map_or(neutral, |i| i as u32)
            } else {
                neutral
            };
        }
    }
}

/// A trained PPO / TD3 policy acting greedily (IRL or PERL, §6.2.3).
#[derive(Debug, Clone)]
pub struct LearnedPolicy(pub pherl_learn::Policy);

impl EvalPolicy for LearnedPolicy {
    fn act(&mut self, _spec: &EnvSpec, out: &StepOut, actions: &mut [u32]) {
        self.0.act(out, actions);
    }
}

/// Loads the learned policy of `dir` (its `best.safetensors`, else the latest
/// checkpoint) for an env of `spec`, checking that it was trained on the same scenario layout and
/// pheromone switches.
pub fn load_learned(
    dir: &Path,
    spec: &EnvSpec,
    scenario_id: &str,
    scenario: &str,
    method: PolicyKind,
) -> Result<LearnedPolicy> {
    pherl_learn::load_policy(dir, scenario_id, spec)
        .map(LearnedPolicy)
        .map_err(|source| ExperimentError::Learn {
            scenario: scenario.to_string(),
            method: method.name().to_string(),
            source: Box::new(source),
        })
}

/// A policy of any kind, cloned into each evaluation run.
#[derive(Debug, Clone)]
pub enum AnyPolicy {
    /// Built-in models.
    Builtin(BuiltinPolicy),
    /// Pheromone heuristic.
    Heuristic(HeuristicPolicy),
    /// Learned (IRL / PERL).
    Learned(Box<LearnedPolicy>),
    /// Always the neutral action.
    Neutral(NeutralPolicy),
    /// The searched rule (`best_rule`, [`crate::rules`]).
    Rule(crate::rules::RulePolicy),
}

impl EvalPolicy for AnyPolicy {
    fn act(&mut self, spec: &EnvSpec, out: &StepOut, actions: &mut [u32]) {
        match self {
            AnyPolicy::Builtin(p) => p.act(spec, out, actions),
            AnyPolicy::Heuristic(p) => p.act(spec, out, actions),
            AnyPolicy::Learned(p) => p.act(spec, out, actions),
            AnyPolicy::Neutral(p) => p.act(spec, out, actions),
            AnyPolicy::Rule(p) => p.act(spec, out, actions),
        }
    }
}

//! What a checkpoint holds besides the tensors ([`RunState`]: counters, evaluations, the
//! RNG, the learner's scalars), the bounds a restored one must satisfy, and the config
//! comparison that decides whether a resume may go on.

use super::{Evaluation, STRUCTURAL_KEYS, TrainSummary};
use crate::checkpoint::{MAX_STEPS, PolicyHeader};
use crate::config::LearnConfig;
use crate::error::LearnError;
use crate::tensors::Scalars;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// RNG state as stored in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct RngState {
    seed: String,
    stream: u64,
    word_pos: String,
}

impl RngState {
    pub(super) fn of(rng: &ChaCha8Rng) -> Self {
        RngState {
            seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub(super) fn restore(&self, path: &Path) -> Result<ChaCha8Rng, LearnError> {
        let bad = || LearnError::corrupt(path, "RNG state unreadable");
        let mut seed = [0u8; 32];
        if self.seed.len() != 64 {
            return Err(bad());
        }
        for (k, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed[2 * k..2 * k + 2], 16).map_err(|_| bad())?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().map_err(|_| bad())?);
        Ok(rng)
    }
}

/// Everything of a run but its tensors, as stored in `checkpoint.safetensors`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RunState {
    pub(super) policy: PolicyHeader,
    pub(super) config: LearnConfig,
    pub(super) steps: u64,
    pub(super) iterations: u64,
    pub(super) segments: u64,
    pub(super) rng: RngState,
    pub(super) evaluations: Vec<Evaluation>,
    pub(super) best_eval_bits: Option<u64>,
    pub(super) evals_since_best: u32,
    pub(super) stopped_early: bool,
    pub(super) learner: Scalars,
}

impl RunState {
    /// What a training call reports of this state (`resumed_from`, its wall time since
    /// `start`).
    pub(super) fn summary(&self, resumed_from: Option<u64>, start: Instant) -> TrainSummary {
        TrainSummary {
            steps: self.steps,
            iterations: self.iterations,
            evaluations: self.evaluations.clone(),
            best_eval_reward: self.best_eval_bits.map(f64::from_bits),
            stopped_early: self.stopped_early,
            resumed_from,
            wall_s: start.elapsed().as_secs_f64(),
        }
    }

    /// Refuses counters no run can have reached, however valid the file's checksum (a
    /// crafted `steps = 2^64 - 1` would end the run at once as "done", or overflow):
    /// steps and iterations within `total_steps`' bound, a segment has at least one
    /// iteration and at most one evaluation, and the policy header agrees.
    pub(super) fn check_bounds(&self, path: &Path) -> Result<(), LearnError> {
        let evaluations = self.evaluations.len() as u64;
        for (field, value, max) in [
            ("steps", self.steps, MAX_STEPS),
            ("iterations", self.iterations, MAX_STEPS),
            ("segments", self.segments, self.iterations),
            ("evaluations", evaluations, self.segments),
            (
                "evals_since_best",
                u64::from(self.evals_since_best),
                evaluations,
            ),
        ] {
            if value > max {
                return Err(LearnError::corrupt(
                    path,
                    format!("state field `{field}` is {value}, at most {max} is possible"),
                ));
            }
        }
        if self.policy.steps != self.steps {
            return Err(LearnError::corrupt(
                path,
                format!(
                    "state field `policy.steps` is {}, but `steps` is {}",
                    self.policy.steps, self.steps
                ),
            ));
        }
        Ok(())
    }
}

/// First field (dotted path) where two configs differ, ignoring `total_steps` and
/// `threads` (which may change on resume), with both values as JSON; with `structural_only`,
/// only a difference in one of the [`STRUCTURAL_KEYS`] counts.
pub(super) fn config_difference(
    given: &LearnConfig,
    recorded: &LearnConfig,
    structural_only: bool,
) -> Option<(String, String, String)> {
    fn diff(
        path: &str,
        a: &serde_json::Value,
        b: &serde_json::Value,
        structural_only: bool,
    ) -> Option<(String, String, String)> {
        if structural_only && !path.is_empty() && STRUCTURAL_KEYS.contains(&path) {
            return (a != b).then(|| (path.to_string(), a.to_string(), b.to_string()));
        }
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                for (k, va) in x {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    if matches!(p.as_str(), "total_steps" | "threads") {
                        continue;
                    }
                    match y.get(k) {
                        Some(vb) => {
                            if let Some(d) = diff(&p, va, vb, structural_only) {
                                return Some(d);
                            }
                        }
                        None if !structural_only => {
                            return Some((p, va.to_string(), "(absent)".into()));
                        }
                        None => {}
                    }
                }
                None
            }
            _ if a != b && !structural_only => {
                Some((path.to_string(), a.to_string(), b.to_string()))
            }
            _ => None,
        }
    }
    let a = serde_json::to_value(given).ok()?;
    let b = serde_json::to_value(recorded).ok()?;
    diff("", &a, &b, structural_only)
}

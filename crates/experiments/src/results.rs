//! What an evaluation produces: each run's metrics and curves ([`RunResult`]), their
//! summaries per method and scenario, and the summaries `pherl reproduce` and `pherl
//! eval` return. The report, the plots and the replay read these types; the protocol
//! (`protocol.rs`) and the driver (`reproduce.rs`) fill them.

use crate::config::{PolicyKind, ScenarioKind, Trial};
use crate::metrics::{Metric, RunMetrics, Stat};
use crate::record::Snapshot;
use pherl_env::RewardProfile;
use pherl_learn::Algorithm;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Version of the per-run result files; a different version is recomputed.
pub(crate) const RUN_FORMAT: u32 = 3;

/// Cumulative-mean curves of one run or averaged over runs (Figures 6.5, 6.6, 6.9, 6.14).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Curves {
    /// Cumulative-mean pheromone Gini per step.
    pub pheromone_gini: Vec<f64>,
    /// Cumulative-mean pheromone entropy (bits) per step.
    pub pheromone_entropy: Vec<f64>,
    /// Cumulative-mean agent Gini per step (over steps with agents on the road).
    pub agent_gini: Vec<f64>,
    /// Cumulative-mean agent entropy (bits) per step.
    pub agent_entropy: Vec<f64>,
}

impl Curves {
    pub(crate) fn all(&self) -> [&Vec<f64>; 4] {
        [
            &self.pheromone_gini,
            &self.pheromone_entropy,
            &self.agent_gini,
            &self.agent_entropy,
        ]
    }

    /// Mean over runs, step by step; a run that ended early holds its final value.
    pub fn mean_of(curves: &[&Curves]) -> Curves {
        let len = curves
            .iter()
            .map(|c| c.pheromone_gini.len())
            .max()
            .unwrap_or(0);
        let avg = |pick: fn(&Curves) -> &Vec<f64>| -> Vec<f64> {
            (0..len)
                .map(|t| {
                    let vals: Vec<f64> = curves
                        .iter()
                        .filter_map(|c| {
                            let v = pick(c);
                            v.get(t).or(v.last()).copied()
                        })
                        .collect();
                    vals.iter().sum::<f64>() / vals.len().max(1) as f64
                })
                .collect()
        };
        Curves {
            pheromone_gini: avg(|c| &c.pheromone_gini),
            pheromone_entropy: avg(|c| &c.pheromone_entropy),
            agent_gini: avg(|c| &c.agent_gini),
            agent_entropy: avg(|c| &c.agent_entropy),
        }
    }
}

/// Replaces leading NaNs (no agent yet) by the first defined value (0 if none).
pub(crate) fn backfill(mut v: Vec<f64>) -> Vec<f64> {
    let first = v.iter().copied().find(|x| !x.is_nan()).unwrap_or(0.0);
    for x in v.iter_mut().take_while(|x| x.is_nan()) {
        *x = first;
    }
    v
}

/// One finished evaluation run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// File format version.
    pub format: u32,
    /// Scenario plan name.
    pub scenario: String,
    /// Scenario kind.
    pub kind: ScenarioKind,
    /// Method.
    pub method: PolicyKind,
    /// Evaluation seed.
    pub seed: u64,
    /// Trial index in the plan's grid.
    pub trial: usize,
    /// The trial's parameters.
    pub params: Trial,
    /// The episode seed the env was reset with.
    pub episode_seed: u64,
    /// Hash of everything the result depends on (for resume).
    pub fingerprint: String,
    /// Table 6.1's metrics.
    pub metrics: RunMetrics,
    /// Cumulative-mean curves.
    pub curves: Curves,
    /// Per-step pheromone Gini (for the recovery measurement, §6.3.4).
    pub pheromone_gini: Vec<f64>,
    /// Series index of each blockage onset.
    pub disturbance_steps: Vec<u32>,
    /// Field snapshots (first seed, first trial only).
    pub snapshots: Vec<Snapshot>,
    /// Zone labels (for the snapshot plots).
    pub zone_labels: Vec<String>,
    /// Action names (for the snapshot plots).
    pub action_names: Vec<String>,
}

/// All results of one method on one scenario.
#[derive(Debug, Clone)]
pub struct MethodResults {
    /// The method.
    pub method: PolicyKind,
    /// Its column label (`builtin`, `HP`, `PPO-IRL`, …).
    pub label: String,
    /// Every run, ordered by (seed, trial).
    pub runs: Vec<RunResult>,
    /// Mean ± std of each metric over the runs.
    pub summary: BTreeMap<Metric, Stat>,
    /// Mean cumulative-mean curves over the runs.
    pub curves: Curves,
}

/// All results of one scenario.
#[derive(Debug, Clone)]
pub struct ScenarioResults {
    /// Plan name.
    pub name: String,
    /// Kind.
    pub kind: ScenarioKind,
    /// The learner used by IRL / PERL.
    pub algorithm: Algorithm,
    /// Per method, in config order.
    pub methods: Vec<MethodResults>,
    /// Training summaries of the learned methods.
    pub training: Vec<TrainingInfo>,
    /// The reward profile it ran under.
    pub profile: RewardProfile,
    /// The scenario's action names, in index order.
    pub action_names: Vec<String>,
    /// Index of its neutral action (what `neutral` always takes).
    pub neutral_action: usize,
}

impl ScenarioResults {
    /// The plan name, suffixed `-{profile}` for a profile other than `as_printed` (plot
    /// file names).
    pub fn tag(&self) -> String {
        match self.profile {
            RewardProfile::AsPrinted => self.name.clone(),
            p => format!("{}-{}", self.name, p.name()),
        }
    }

    /// The results of `method`, if evaluated.
    pub fn method(&self, method: PolicyKind) -> Option<&MethodResults> {
        self.methods.iter().find(|m| m.method == method)
    }
}

/// What training did for one learned method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    /// Method.
    pub method: PolicyKind,
    /// Agent-steps trained in total.
    pub steps: u64,
    /// Stopped by the early-stopping rule (§6.4.1).
    pub stopped_early: bool,
    /// Best mean evaluation reward during training.
    pub best_eval_reward: Option<f64>,
    /// Seconds this call spent training (0 when the checkpoint was complete).
    pub wall_s: f64,
    /// Checkpoint folder.
    pub dir: PathBuf,
}

/// What `reproduce` did.
#[derive(Debug, Clone)]
pub struct ReproduceSummary {
    /// The output folder.
    pub out_dir: PathBuf,
    /// `report.md`'s path.
    pub report: PathBuf,
    /// Evaluation runs in total.
    pub runs_total: usize,
    /// Runs computed by this call (the rest were reused).
    pub runs_computed: usize,
    /// Per scenario.
    pub scenarios: Vec<ScenarioResults>,
    /// Wall-clock seconds of this call.
    pub wall_s: f64,
    /// The recordings of the config's `record:` runs (`replays/`), each with its
    /// self-contained viewer page beside it (`.html`).
    pub replays: Vec<crate::replay::RecordSummary>,
}

/// The result of `pherl eval`: one method on one scenario, mean ± std per metric.
/// Serialises to `{"<metric>": {"mean": .., "std": .., "n": .., "seed_std": ..}, ...}`.
#[derive(Debug, Clone, Serialize)]
pub struct EvalSummary {
    /// Scenario plan name.
    #[serde(skip)]
    pub scenario: String,
    /// Method.
    #[serde(skip)]
    pub method: PolicyKind,
    /// Runs evaluated (seeds × trials).
    #[serde(skip)]
    pub runs: usize,
    /// Mean ± std per metric (metrics undefined in every run are absent).
    #[serde(flatten)]
    pub metrics: BTreeMap<Metric, Stat>,
}

impl std::fmt::Display for EvalSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} on `{}`: {} runs (seeds × trials), mean ± std",
            self.method.name(),
            self.scenario,
            self.runs
        )?;
        for (m, s) in &self.metrics {
            writeln!(
                f,
                "  {:<44} {:>10.3} ± {:<8.3} (n = {})",
                m.label(),
                s.mean,
                s.std,
                s.n
            )?;
        }
        Ok(())
    }
}

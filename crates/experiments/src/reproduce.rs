//! `pherl reproduce` and `pherl eval`: train what needs training (or reuse its
//! checkpoint), evaluate every method on every scenario over seeds × trials (§6.4), and
//! write raw results, summaries, plots and `report.md`.
//!
//! Output folder layout:
//! - `checkpoints/{scenario}/{irl,perl}/`: pherl-learn training output (resumable).
//! - `runs/{scenario}/{method}/s{seed}-t{trial}.json`: one finished evaluation run each,
//!   written atomically when it finishes. A run whose file exists with the same
//!   fingerprint (scenario, trial, method, seed, metric options, policy) is not redone:
//!   an interrupted `reproduce` resumes where it stopped.
//! - `results.csv`, `results.json`: every run's metrics; `summary.csv`: mean ± std;
//!   `curves.csv`: mean cumulative-mean curves; `plots/`; `report.md`.

use crate::config::{
    EvalBackend, PolicyKind, ReproduceConfig, ScenarioKind, ScenarioPlan, Trial, profile_root,
};
use crate::error::{ExperimentError, Result};
use crate::metrics::{
    Metric, RunMetrics, Stat, cumulative_mean, cumulative_mean_where, pheromone_series,
    run_metrics, summarize,
};
use crate::output::{Csv, num, read_json, write_json};
use crate::policies::{AnyPolicy, BuiltinPolicy, HeuristicPolicy, NeutralPolicy, load_learned};
use crate::record::{EpisodeRecord, Snapshot};
use crate::runner::{record_episode, run_seed};
use pherl_env::RewardProfile;
use pherl_env::{MultiAgentEnv, ScenarioEnv, make_env};
use pherl_learn::{Algorithm, LearnConfig, RunControl, TrainOptions};
use pherl_util::Progress;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Version of the per-run result files; a different version is recomputed.
const RUN_FORMAT: u32 = 3;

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
    fn all(&self) -> [&Vec<f64>; 4] {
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
fn backfill(mut v: Vec<f64>) -> Vec<f64> {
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

/// FNV-1a 64 of bytes, as hex.
pub(crate) fn fnv(s: impl AsRef<[u8]>) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in s.as_ref() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A policy ready to evaluate, with the tag that identifies it in fingerprints.
pub(crate) struct Prepared {
    pub(crate) policy: AnyPolicy,
    pub(crate) tag: String,
}

fn env_error(scenario: &str, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Env {
        scenario: scenario.to_string(),
        message: e.to_string(),
    }
}

/// The scenario config `method` runs on `plan` (under `trial`'s parameters).
fn run_scenario(
    plan: &ScenarioPlan,
    method: PolicyKind,
    trial: Option<&Trial>,
) -> pherl_env::ScenarioConfig {
    let base = method.scenario_config(&plan.scenario);
    match trial {
        Some(t) => t.apply(&base),
        None => base,
    }
}

pub(crate) fn build_env(
    plan: &ScenarioPlan,
    method: PolicyKind,
    trial: Option<&Trial>,
) -> Result<ScenarioEnv> {
    make_env(&run_scenario(plan, method, trial)).map_err(|e| env_error(&plan.name, e))
}

/// Runs one episode of `method` on `plan` under `trial` in `backend`: in pherl's
/// simulator, or in SUMO over TraCI (one SUMO process per run, so parallel runs use one
/// each; a SUMO that is missing or fails mid-run is an error, not a short episode).
#[allow(clippy::too_many_arguments)]
fn run_episode(
    plan: &ScenarioPlan,
    method: PolicyKind,
    trial: &Trial,
    backend: EvalBackend,
    policy: &mut AnyPolicy,
    ep_seed: u64,
    steps: &[u32],
) -> Result<EpisodeRecord> {
    match backend {
        EvalBackend::Native => {
            let mut env = build_env(plan, method, Some(trial))?;
            Ok(record_episode(&mut env, policy, ep_seed, steps))
        }
        EvalBackend::Sumo => {
            let cfg = run_scenario(plan, method, Some(trial));
            let opts = pherl_traci::WorldOptions::default();
            let mut env =
                pherl_traci::sumo_env(&cfg, &opts).map_err(|e| env_error(&plan.name, e))?;
            let rec = record_episode(&mut env, policy, ep_seed, steps);
            if let Some(why) = env.world_failure() {
                return Err(env_error(&plan.name, format!("SUMO backend: {why}")));
            }
            Ok(rec)
        }
    }
}

/// Refuses `plan` if its episodes could run longer than an evaluation records
/// ([`crate::runner::max_recorded_steps`]): checked before anything is trained or run, so
/// a `max_steps: 1e7` on a blocked road is one error, not gigabytes of record.
fn check_record_size(plan: &ScenarioPlan) -> Result<()> {
    let zones = build_env(plan, PolicyKind::Neutral, None)?.zones().len();
    let most = crate::runner::max_recorded_steps(zones);
    let max_steps = plan.scenario.max_steps();
    if u64::from(max_steps) > most {
        return Err(env_error(
            &plan.name,
            format!(
                "max_steps = {max_steps} is too long to evaluate: an evaluation records every \
                 step (the field's {zones} zones and {} series), at most {} values per run, \
                 so max_steps must be at most {most}",
                crate::runner::RECORD_VALUES_PER_STEP,
                crate::runner::MAX_RECORD_VALUES,
            ),
        ));
    }
    Ok(())
}

/// Trains (or resumes, or reuses when complete) the learned `method` on `plan` in `dir`,
/// on `ctl.threads` threads (0: the plan's `learn.threads`).
fn train_method(
    plan: &ScenarioPlan,
    method: PolicyKind,
    learn: &LearnConfig,
    dir: &Path,
    progress: &dyn Progress,
    ctl: RunControl<'_>,
) -> Result<TrainingInfo> {
    let proto = build_env(plan, method, None)?;
    let scenario_id = method.scenario_config(&plan.scenario).scenario_id();
    progress.message(&format!(
        "train {} on `{}`: {} agent-steps → {}",
        method.name(),
        plan.name,
        learn.total_steps,
        dir.display()
    ));
    let opts = TrainOptions {
        progress,
        ..TrainOptions::default()
    };
    let s = pherl_learn::train_with(|_| proto.clone(), learn, dir, &scenario_id, opts, ctl)
        .map_err(|source| ExperimentError::Learn {
            scenario: plan.name.clone(),
            method: method.name().to_string(),
            source: Box::new(source),
        })?;
    Ok(TrainingInfo {
        method,
        steps: s.steps,
        stopped_early: s.stopped_early,
        best_eval_reward: s.best_eval_reward,
        wall_s: if s.resumed_from == Some(s.steps) {
            0.0
        } else {
            s.wall_s
        },
        dir: dir.to_path_buf(),
    })
}

/// One training of the protocol: a learned method on a scenario under a reward profile.
struct TrainJob {
    profile: RewardProfile,
    /// The plan under `profile`.
    plan: ScenarioPlan,
    method: PolicyKind,
    /// Its checkpoint folder (each job has its own).
    dir: PathBuf,
}

/// How progress lines and errors name a reward profile after a scenario: `@{profile}`
/// (`grid@aligned`), nothing for the first one, `as_printed`.
fn profile_suffix(profile: RewardProfile) -> String {
    match profile {
        RewardProfile::AsPrinted => String::new(),
        p => format!("@{}", p.name()),
    }
}

impl TrainJob {
    /// `{scenario}/{method}`, with [`profile_suffix`].
    fn label(&self) -> String {
        let suffix = profile_suffix(self.profile);
        format!("{}/{}{suffix}", self.plan.name, self.method.name())
    }

    /// `e` naming the job's reward profile too ([`profile_suffix`]).
    fn name_error(&self, e: ExperimentError) -> ExperimentError {
        match e {
            ExperimentError::Learn {
                scenario,
                method,
                source,
            } => ExperimentError::Learn {
                scenario: format!("{scenario}{}", profile_suffix(self.profile)),
                method,
                source,
            },
            e => e,
        }
    }

    /// Relative expected cost, to start the longest first: the step budget weighted by
    /// the learner's cost per agent-step (`LearnConfig::cost_per_agent_step`).
    fn expected_cost(&self) -> u64 {
        let learn = &self.plan.learn;
        learn
            .total_steps
            .saturating_mul(learn.cost_per_agent_step())
    }
}

/// Every training of the protocol, in config order (profile, scenario, method).
fn plan_trainings(cfg: &ReproduceConfig, out_dir: &Path) -> Vec<TrainJob> {
    let mut jobs = Vec::new();
    for &profile in &cfg.reward_profiles {
        let root = profile_root(out_dir, profile);
        for plan in &cfg.scenarios {
            for &method in cfg.methods.iter().filter(|m| m.is_learned()) {
                jobs.push(TrainJob {
                    profile,
                    plan: plan.under(profile),
                    method,
                    dir: root
                        .join("checkpoints")
                        .join(&plan.name)
                        .join(method.name()),
                });
            }
        }
    }
    jobs
}

/// The order trainings start in: the longest expected first, config order among equals.
fn start_order(jobs: &[TrainJob]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(jobs[i].expected_cost()));
    order
}

/// Sets the flag when the thread it lives on unwinds (a panicking training stops the
/// others at their next iteration instead of leaving them to run on).
struct CancelOnPanic<'a>(&'a AtomicBool);

impl Drop for CancelOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

/// Runs every training of `jobs` (resuming or reusing checkpoints) on the schedule of
/// [`ReproduceConfig::training_schedule`]: `workers` at once, each on `threads` threads,
/// the longest expected first; results in `jobs`' order. Training is bit-identical on
/// any thread count, so the schedule changes timings only. The first failure cancels
/// the others at their next iteration (their last checkpoints stay) and is returned,
/// naming its scenario and method.
fn run_trainings(
    cfg: &ReproduceConfig,
    jobs: &[TrainJob],
    progress: &dyn Progress,
) -> Result<Vec<TrainingInfo>> {
    let (workers, threads) = cfg.training_schedule(jobs.len());
    let order = start_order(jobs);
    if workers > 1 {
        progress.message(&format!(
            "{} trainings, {workers} at a time on {threads} thread{} each, longest first",
            jobs.len(),
            if threads == 1 { "" } else { "s" }
        ));
    }
    let next = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let slots: Vec<Mutex<Option<Result<TrainingInfo>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let work = || {
        let _guard = CancelOnPanic(&cancel);
        while !cancel.load(Ordering::Relaxed) {
            let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                break;
            };
            let job = &jobs[i];
            let ctl = RunControl {
                threads,
                cancel: Some(&cancel),
            };
            let r = if workers > 1 {
                let p = progress.concurrent(&job.label());
                train_method(&job.plan, job.method, &job.plan.learn, &job.dir, &*p, ctl)
            } else {
                train_method(
                    &job.plan,
                    job.method,
                    &job.plan.learn,
                    &job.dir,
                    progress,
                    ctl,
                )
            };
            if r.is_err() {
                cancel.store(true, Ordering::Relaxed);
            }
            *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        }
    };
    if workers > 1 {
        std::thread::scope(|s| {
            for w in 0..workers {
                std::thread::Builder::new()
                    .name(format!("pherl-train-{w}"))
                    .spawn_scoped(s, work)
                    .map_err(|e| {
                        cancel.store(true, Ordering::Relaxed);
                        ExperimentError::invalid(
                            "parallel_trainings",
                            workers,
                            format!("a number of threads the system can start ({e})"),
                        )
                    })?;
            }
            Ok::<(), ExperimentError>(())
        })?;
    } else {
        work();
    }
    let results: Vec<Option<Result<TrainingInfo>>> = slots
        .into_iter()
        .map(|m| m.into_inner().unwrap_or_else(|e| e.into_inner()))
        .collect();
    // The failures that cancelled the rest (not the cancellations they caused), in job
    // order; the first is returned, any other is shown.
    let mut done = Vec::with_capacity(jobs.len());
    let mut failures = Vec::new();
    for (job, r) in jobs.iter().zip(results) {
        match r {
            Some(Ok(info)) => done.push(info),
            Some(Err(e)) if !is_cancellation(&e) => failures.push(job.name_error(e)),
            _ => {}
        }
    }
    if failures.is_empty() && done.len() < jobs.len() {
        // Cancelled without a failure: only a panic does that, and it propagates above.
        unreachable!("trainings cancelled without a failure");
    }
    let mut failures = failures.into_iter();
    match failures.next() {
        Some(first) => {
            for other in failures {
                progress.message(&format!("also failed: {other}"));
            }
            Err(first)
        }
        None => Ok(done),
    }
}

/// A training stopped because another failed.
fn is_cancellation(e: &ExperimentError) -> bool {
    matches!(e, ExperimentError::Learn { source, .. }
        if matches!(**source, pherl_learn::LearnError::Cancelled { .. }))
}

pub(crate) fn prepare(
    plan: &ScenarioPlan,
    method: PolicyKind,
    checkpoint: Option<&Path>,
) -> Result<Prepared> {
    Ok(match method {
        PolicyKind::Builtin => Prepared {
            policy: AnyPolicy::Builtin(BuiltinPolicy),
            tag: "builtin".into(),
        },
        PolicyKind::Neutral => Prepared {
            policy: AnyPolicy::Neutral(NeutralPolicy),
            tag: "neutral".into(),
        },
        PolicyKind::Heuristic => Prepared {
            policy: AnyPolicy::Heuristic(HeuristicPolicy),
            tag: "heuristic".into(),
        },
        PolicyKind::Irl | PolicyKind::Perl => {
            let dir = checkpoint.ok_or_else(|| {
                ExperimentError::invalid("checkpoint", "(none)", "a training output folder")
            })?;
            let env = build_env(plan, method, None)?;
            let scenario_id = method.scenario_config(&plan.scenario).scenario_id();
            let p = load_learned(dir, env.spec(), &scenario_id, &plan.name, method)?;
            // The policy file's bytes identify it: a retrained policy redoes its runs.
            let file = [
                pherl_learn::checkpoint::BEST_POLICY_FILE,
                pherl_learn::checkpoint::CHECKPOINT_FILE,
            ]
            .iter()
            .map(|f| dir.join(f))
            .find(|p| p.exists());
            let tag = match file {
                Some(f) => {
                    let bytes = std::fs::read(&f).map_err(|e| ExperimentError::io(&f, e))?;
                    format!("{}:{}", method.name(), fnv(&bytes))
                }
                None => method.name().to_string(),
            };
            Prepared {
                policy: AnyPolicy::Learned(Box::new(p)),
                tag,
            }
        }
    })
}

/// Runs one (method, seed, trial) evaluation and derives its metrics.
#[allow(clippy::too_many_arguments)]
fn evaluate_one(
    plan: &ScenarioPlan,
    method: PolicyKind,
    policy: &AnyPolicy,
    seed: u64,
    trial: usize,
    snapshots: bool,
    metric_cfg: &crate::config::MetricConfig,
    backend: EvalBackend,
    fingerprint: String,
) -> Result<RunResult> {
    let t = plan.trials[trial];
    let mut policy = policy.clone();
    let ep_seed = run_seed(seed, trial);
    let steps: &[u32] = if snapshots { &plan.snapshot_steps } else { &[] };
    let rec = run_episode(plan, method, &t, backend, &mut policy, ep_seed, steps)?;
    let metrics = run_metrics(&rec, &metric_cfg.options());
    let s = &rec.series;
    // The pheromone measures under the configured reading (`metrics.pheromone_scale`).
    let ph = pheromone_series(&rec, metric_cfg.pheromone_scale);
    let occupied = |i: usize| s.agents.get(i).is_some_and(|&a| a > 0);
    let curves = Curves {
        pheromone_gini: cumulative_mean(&ph.gini),
        pheromone_entropy: cumulative_mean(&ph.entropy),
        agent_gini: backfill(cumulative_mean_where(&s.agent_gini, occupied)),
        agent_entropy: backfill(cumulative_mean_where(&s.agent_entropy, occupied)),
    };
    Ok(RunResult {
        format: RUN_FORMAT,
        scenario: plan.name.clone(),
        kind: plan.kind(),
        method,
        seed,
        trial,
        params: t,
        episode_seed: ep_seed,
        fingerprint,
        metrics,
        curves,
        pheromone_gini: ph.gini,
        disturbance_steps: rec.disturbance_steps,
        snapshots: rec.snapshots,
        zone_labels: rec.zone_labels,
        action_names: rec.action_names,
    })
}

fn fingerprint(
    plan: &ScenarioPlan,
    method: PolicyKind,
    tag: &str,
    seed: u64,
    trial: usize,
    cfg: &ReproduceConfig,
    snapshots: bool,
) -> String {
    let scen = plan.trials[trial].apply(&method.scenario_config(&plan.scenario));
    let mut text = serde_json::json!({
        "format": RUN_FORMAT,
        "scenario": scen,
        "method": method,
        "policy": tag,
        "seed": seed,
        "trial": trial,
        "metrics": cfg.metrics,
        "snapshots": if snapshots { plan.snapshot_steps.clone() } else { Vec::new() },
    });
    // Native runs keep the fingerprints they had before backends existed.
    if !cfg.eval_backend.is_native() {
        text["backend"] = serde_json::json!(cfg.eval_backend);
    }
    fnv(text.to_string())
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if threads > 0 {
        b = b.num_threads(threads);
    }
    b.build().map_err(|e| {
        ExperimentError::invalid("threads", threads, format!("a usable thread count ({e})"))
    })
}

/// Evaluates `method` on every (seed, trial) of `plan`; with `runs_dir`, reuses and
/// writes per-run files. Returns the runs ordered by (seed, trial) and how many were
/// computed.
#[allow(clippy::too_many_arguments)]
fn evaluate_method(
    cfg: &ReproduceConfig,
    plan: &ScenarioPlan,
    method: PolicyKind,
    prepared: &Prepared,
    runs_dir: Option<&Path>,
    pool: &rayon::ThreadPool,
    progress: &dyn Progress,
) -> Result<(Vec<RunResult>, usize)> {
    let jobs: Vec<(u64, usize)> = cfg
        .seeds
        .iter()
        .flat_map(|&s| (0..plan.trials.len()).map(move |t| (s, t)))
        .collect();
    let first_seed = cfg.seeds[0];
    let computed = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<RunResult>> = pool.install(|| {
        jobs.par_iter()
            .map(|&(seed, trial)| {
                let snaps = seed == first_seed && trial == 0;
                let fp = fingerprint(plan, method, &prepared.tag, seed, trial, cfg, snaps);
                let file = runs_dir.map(|d| d.join(format!("s{seed}-t{trial}.json")));
                if let Some(f) = file.as_ref().filter(|f| f.exists()) {
                    if let Ok(r) = read_json::<RunResult>(f) {
                        if r.fingerprint == fp && r.format == RUN_FORMAT {
                            progress.advance(1);
                            return Ok(r);
                        }
                    }
                }
                let r = evaluate_one(
                    plan,
                    method,
                    &prepared.policy,
                    seed,
                    trial,
                    snaps,
                    &cfg.metrics,
                    cfg.eval_backend,
                    fp,
                )?;
                if let Some(f) = &file {
                    write_json(f, &r)?;
                }
                computed.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                progress.advance(1);
                Ok(r)
            })
            .collect()
    });
    let runs = results.into_iter().collect::<Result<Vec<_>>>()?;
    Ok((runs, computed.into_inner()))
}

fn method_results(plan: &ScenarioPlan, method: PolicyKind, runs: Vec<RunResult>) -> MethodResults {
    let summary = summarize(runs.iter().map(|r| (r.seed, &r.metrics)));
    let curves = Curves::mean_of(&runs.iter().map(|r| &r.curves).collect::<Vec<_>>());
    MethodResults {
        method,
        label: method.label(plan.learn.algorithm),
        runs,
        summary,
        curves,
    }
}

/// Evaluates one method on one scenario under the protocol (seeds × trials, §6.4) and
/// returns mean ± std per metric. Learned methods load from `checkpoint` (default
/// `{output}/checkpoints/{scenario}/{method}`); nothing is written. Progress (one
/// `runs` job) goes to `progress` (`&pherl_learn::NoProgress` for none).
pub fn eval(
    cfg: &ReproduceConfig,
    scenario: Option<&str>,
    policy: PolicyKind,
    checkpoint: Option<&Path>,
    progress: &dyn Progress,
) -> Result<EvalSummary> {
    cfg.validate()?;
    // The first reward profile of the protocol (its checkpoints, its reward weights).
    let profile = cfg.reward_profiles[0];
    let plan = &cfg.plan(scenario)?.under(profile);
    check_record_size(plan)?;
    let default_dir = profile_root(&cfg.output, profile)
        .join("checkpoints")
        .join(&plan.name)
        .join(policy.name());
    let dir = checkpoint.unwrap_or(&default_dir);
    cfg.eval_backend.check(plan, policy)?;
    let prepared = prepare(plan, policy, Some(dir))?;
    let pool = thread_pool(cfg.threads)?;
    let total = cfg.seeds.len() * plan.trials.len();
    let what = format!("eval {} on {}", policy.name(), plan.name);
    progress.start(&what, "runs", total as u64, 0);
    let (runs, _) = evaluate_method(cfg, plan, policy, &prepared, None, &pool, progress)?;
    progress.finish();
    let r = method_results(plan, policy, runs);
    Ok(EvalSummary {
        scenario: plan.name.clone(),
        method: policy,
        runs: r.runs.len(),
        metrics: r.summary,
    })
}

/// Reproduces chapter 6 into `out_dir`: trains the learned methods (resuming or reusing
/// checkpoints), evaluates every method on every scenario (reusing finished runs), and
/// writes `results.csv`, `results.json`, `summary.csv`, `curves.csv`, `plots/` and
/// `report.md`. All trainings run first, `parallel_trainings` at a time (see
/// [`ReproduceConfig::parallel_trainings`]; the results are the same bits for any
/// value), then the evaluations. Progress goes to `progress`: a `train` job per learned
/// method (on a [`Progress::concurrent`] handle of its own when several run at once)
/// and a `runs` job per evaluation.
pub fn reproduce(
    cfg: &ReproduceConfig,
    out_dir: &Path,
    progress: &dyn Progress,
) -> Result<ReproduceSummary> {
    let t0 = Instant::now();
    cfg.validate()?;
    // Before any training: every evaluation must be one the backend can run, and one
    // whose record fits.
    for plan in &cfg.scenarios {
        check_record_size(plan)?;
        for &method in &cfg.methods {
            cfg.eval_backend.check(plan, method)?;
        }
    }
    std::fs::create_dir_all(out_dir).map_err(|e| ExperimentError::io(out_dir, e))?;
    let pool = thread_pool(cfg.threads)?;
    // Every training first (concurrently, see `run_trainings`), then every evaluation.
    let jobs = plan_trainings(cfg, out_dir);
    let mut trained = run_trainings(cfg, &jobs, progress)?.into_iter();
    let mut scenarios = Vec::new();
    let (mut total, mut computed) = (0, 0);
    for &profile in &cfg.reward_profiles {
        let root = profile_root(out_dir, profile);
        for plan in &cfg.scenarios {
            let plan = &plan.under(profile);
            let mut training = Vec::new();
            let mut methods = Vec::new();
            for &method in &cfg.methods {
                let ckpt = root
                    .join("checkpoints")
                    .join(&plan.name)
                    .join(method.name());
                if method.is_learned() {
                    // `plan_trainings`' order is this loop's.
                    let info = trained.next().expect("one training per learned method");
                    debug_assert!(info.method == method && info.dir == ckpt);
                    training.push(info);
                }
                let prepared = prepare(plan, method, Some(&ckpt))?;
                let n = cfg.seeds.len() * plan.trials.len();
                let what = format!(
                    "eval {} on {}{}",
                    method.name(),
                    plan.name,
                    profile_suffix(profile)
                );
                progress.start(&what, "runs", n as u64, 0);
                let runs_dir = root.join("runs").join(&plan.name).join(method.name());
                let (runs, c) = evaluate_method(
                    cfg,
                    plan,
                    method,
                    &prepared,
                    Some(&runs_dir),
                    &pool,
                    progress,
                )?;
                progress.finish();
                total += runs.len();
                computed += c;
                methods.push(method_results(plan, method, runs));
            }
            let spec = build_env(plan, PolicyKind::Neutral, None)?.spec().clone();
            scenarios.push(ScenarioResults {
                name: plan.name.clone(),
                kind: plan.kind(),
                algorithm: plan.learn.algorithm,
                methods,
                training,
                profile,
                action_names: spec.action_names,
                neutral_action: spec.neutral_action as usize,
            });
        }
    }
    write_tables(out_dir, &scenarios)?;
    crate::plots::write_all(&out_dir.join("plots"), &scenarios)?;
    let replays = record_runs(cfg, out_dir)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let report = out_dir.join("report.md");
    let mut text = crate::report::render(
        cfg,
        &scenarios,
        &crate::report::RunInfo {
            wall_s,
            runs_total: total,
            runs_computed: computed,
        },
    );
    if !replays.is_empty() {
        text.push_str("\n## Replays\n\nRuns recorded step by step (`record:` in the config); open the `.html` page in a browser.\n\n");
        for r in &replays {
            let rel = r.path.strip_prefix(out_dir).unwrap_or(&r.path);
            text.push_str(&format!(
                "- `{}` ({} steps): `{}`\n",
                rel.display(),
                r.steps,
                rel.with_extension("html").display()
            ));
        }
    }
    crate::output::atomic_write(&report, text.as_bytes())?;
    Ok(ReproduceSummary {
        out_dir: out_dir.to_path_buf(),
        report,
        runs_total: total,
        runs_computed: computed,
        scenarios,
        wall_s,
        replays,
    })
}

/// Records the config's `record:` runs into `{out_dir}/replays/{scenario}/`, with the
/// viewer page beside each; a complete recording of the same run is kept (resume).
fn record_runs(cfg: &ReproduceConfig, out_dir: &Path) -> Result<Vec<crate::replay::RecordSummary>> {
    let mut done = Vec::with_capacity(cfg.record.len());
    for spec in &cfg.record {
        let ckpt = out_dir
            .join("checkpoints")
            .join(&spec.scenario)
            .join(spec.method.name());
        let path = out_dir
            .join("replays")
            .join(&spec.scenario)
            .join(format!("{}.ndjson", spec.file_stem(cfg)));
        let req = crate::replay::RecordRequest {
            scenario: Some(&spec.scenario),
            method: spec.method,
            checkpoint: Some(&ckpt),
            seed: spec.seed_in(cfg),
            trial: crate::replay::TrialChoice::Index(spec.trial),
            reuse: true,
        };
        let s = crate::replay::record(cfg, &req, &path)?;
        let html = path.with_extension("html");
        if !s.reused || !html.exists() {
            let text = std::fs::read_to_string(&path).map_err(|e| ExperimentError::io(&path, e))?;
            crate::output::atomic_write(&html, crate::replay::inline_html(&text).as_bytes())?;
        }
        done.push(s);
    }
    Ok(done)
}

/// Columns of `results.csv` after the run's identity.
pub const RUN_COLUMNS: [&str; 8] = [
    "scenario",
    "profile",
    "method",
    "seed",
    "trial",
    "vehicles",
    "depart_speed",
    "episode_seed",
];

/// Writes `results.csv`, `results.json`, `summary.csv` and `curves.csv`.
fn write_tables(out_dir: &Path, scenarios: &[ScenarioResults]) -> Result<()> {
    let mut header: Vec<String> = RUN_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.extend(Metric::ALL.iter().map(|m| m.name().to_string()));
    header.extend(
        [
            "recoveries_censored",
            "recoveries_never_left",
            "vehicles_inserted",
            "vehicles_arrived",
            "all_arrived",
        ]
        .map(String::from),
    );
    // Policy diagnostics: decisions with a choice, then one share column per action name
    // of any scenario (empty where the scenario has no such action or no decisions).
    header.push("decisions".into());
    let mut actions: Vec<String> = Vec::new();
    for s in scenarios {
        for a in &s.action_names {
            if !actions.contains(a) {
                actions.push(a.clone());
            }
        }
    }
    header.extend(actions.iter().map(|a| format!("share_{a}")));
    let mut runs_csv = Csv::new(&header);
    let mut summary_csv = Csv::new(&[
        "scenario", "profile", "method", "metric", "mean", "std", "n", "seed_std",
    ]);
    let mut curves_csv = Csv::new(&[
        "scenario",
        "profile",
        "method",
        "step",
        "pheromone_gini",
        "pheromone_entropy",
        "agent_gini",
        "agent_entropy",
    ]);
    let mut json_runs = Vec::new();
    let mut json_summary = serde_json::Map::new();
    for s in scenarios {
        let mut per_method = serde_json::Map::new();
        for m in &s.methods {
            for r in &m.runs {
                let mut row = vec![
                    r.scenario.clone(),
                    s.profile.name().to_string(),
                    r.method.name().to_string(),
                    r.seed.to_string(),
                    r.trial.to_string(),
                    r.params.vehicles.to_string(),
                    r.params.depart_speed.to_string(),
                    r.episode_seed.to_string(),
                ];
                row.extend(Metric::ALL.iter().map(|x| num(x.of(&r.metrics))));
                row.push(r.metrics.recoveries_censored.to_string());
                row.push(r.metrics.recoveries_never_left.to_string());
                row.push(r.metrics.vehicles_inserted.to_string());
                row.push(r.metrics.vehicles_arrived.to_string());
                row.push(r.metrics.all_arrived.to_string());
                row.push(r.metrics.decisions.to_string());
                row.extend(actions.iter().map(|a| num(r.metrics.share(a))));
                runs_csv.row(&row);
                json_runs.push(serde_json::json!({
                    "scenario": r.scenario, "profile": s.profile, "method": r.method, "seed": r.seed,
                    "trial": r.trial, "vehicles": r.params.vehicles,
                    "depart_speed": r.params.depart_speed, "episode_seed": r.episode_seed,
                    "metrics": r.metrics,
                }));
            }
            for (metric, st) in &m.summary {
                summary_csv.row(&[
                    s.name.clone(),
                    s.profile.name().to_string(),
                    m.method.name().to_string(),
                    metric.name().to_string(),
                    st.mean.to_string(),
                    st.std.to_string(),
                    st.n.to_string(),
                    st.seed_std.to_string(),
                ]);
            }
            per_method.insert(
                m.method.name().to_string(),
                serde_json::to_value(&m.summary).unwrap_or_default(),
            );
            let c = &m.curves;
            for t in 0..c.pheromone_gini.len() {
                let mut row = vec![
                    s.name.clone(),
                    s.profile.name().to_string(),
                    m.method.name().to_string(),
                    t.to_string(),
                ];
                row.extend(c.all().iter().map(|v| num(v.get(t).copied())));
                curves_csv.row(&row);
            }
        }
        json_summary.insert(s.tag(), serde_json::Value::Object(per_method));
    }
    runs_csv.write(&out_dir.join("results.csv"))?;
    summary_csv.write(&out_dir.join("summary.csv"))?;
    curves_csv.write(&out_dir.join("curves.csv"))?;
    write_json(
        &out_dir.join("results.json"),
        &serde_json::json!({"runs": json_runs, "summary": json_summary}),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use pherl_util::NoProgress;

    /// Two scenarios (PPO and TD3) × two profiles × IRL and PERL: 8 short trainings.
    const TINY: &str = "
seeds: [0]
methods: [builtin, irl, perl]
reward_profiles: [as_printed, aligned]
threads: 2
scenarios:
  - name: hw
    scenario: {kind: highway, lanes: 2, max_agents: 10, max_steps: 200, demand: {vehicles: 10}}
    trials: [{vehicles: 6, depart_speed: 10}]
    learn:
      algorithm: ppo
      total_steps: 1200
      num_envs: 2
      eval_every: 400
      eval_episodes: 2
      seed: 1
      ppo: {train_batch_size: 400, minibatch_size: 64, sgd_iters: 2}
  - name: ix
    scenario: {kind: intersection, max_agents_per_flow: 8, max_steps: 200, demand: {vehicles_per_flow: 8}}
    trials: [{vehicles: 6, depart_speed: 10}]
    learn:
      algorithm: td3
      total_steps: 1200
      num_envs: 2
      eval_every: 400
      eval_episodes: 2
      seed: 1
      td3: {buffer_size: 2000, learning_starts: 200, batch_size: 64, epsilon_decay_steps: 600}
";

    fn tiny(parallel: usize) -> ReproduceConfig {
        let mut c = ReproduceConfig::from_yaml_str(TINY, "tiny").unwrap();
        c.parallel_trainings = parallel;
        c
    }

    fn out(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pherl-partrain-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// Every file whose bytes must not depend on the schedule: the tables and each
    /// checkpoint folder's files but the timing logs (`metrics.*` hold wall times).
    fn deterministic_files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
        let mut files = BTreeMap::new();
        for f in ["results.csv", "results.json", "summary.csv", "curves.csv"] {
            files.insert(PathBuf::from(f), std::fs::read(dir.join(f)).unwrap());
        }
        let jobs = plan_trainings(&tiny(1), dir);
        assert_eq!(jobs.len(), 8);
        for job in jobs {
            for f in [
                "checkpoint.safetensors",
                "best.safetensors",
                "config.resolved.yaml",
            ] {
                let p = job.dir.join(f);
                let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                files.insert(p.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
        files
    }

    fn assert_same(a: &Path, b: &Path) {
        let (fa, fb) = (deterministic_files(a), deterministic_files(b));
        assert_eq!(fa.len(), fb.len());
        for ((pa, xa), (pb, xb)) in fa.iter().zip(&fb) {
            assert_eq!(pa, pb);
            assert!(xa == xb, "{} differs", pa.display());
        }
    }

    #[test]
    fn concurrent_trainings_give_the_sequential_bytes_and_resume_after_a_failure() {
        let (seq, par) = (out("seq"), out("par"));
        let s1 = reproduce(&tiny(1), &seq, &NoProgress).unwrap();
        let s2 = reproduce(&tiny(2), &par, &NoProgress).unwrap();
        assert_eq!(s1.runs_total, s2.runs_total);
        for (a, b) in s1.scenarios.iter().zip(&s2.scenarios) {
            let steps = |s: &ScenarioResults| {
                s.training
                    .iter()
                    .map(|t| (t.method, t.steps, t.stopped_early, t.best_eval_reward))
                    .collect::<Vec<_>>()
            };
            assert_eq!(steps(a), steps(b), "{}", a.tag());
        }
        assert_same(&seq, &par);

        // A failing training (a corrupt checkpoint of the aligned profile's `ix/perl`)
        // names its scenario, profile and method, and cancels the other running one;
        // once repaired, the run resumes to the same bytes.
        let broken = out("broken");
        let jobs = plan_trainings(&tiny(2), &broken);
        let bad = jobs
            .iter()
            .find(|j| j.label() == "ix/perl@aligned")
            .expect("the job exists");
        std::fs::create_dir_all(&bad.dir).unwrap();
        let ckpt = bad.dir.join(pherl_learn::checkpoint::CHECKPOINT_FILE);
        std::fs::write(&ckpt, b"not a checkpoint").unwrap();
        let e = reproduce(&tiny(2), &broken, &NoProgress)
            .unwrap_err()
            .to_string();
        assert!(e.contains("perl on `ix@aligned`"), "{e}");
        assert!(e.contains("not a valid pherl checkpoint"), "{e}");
        std::fs::remove_file(&ckpt).unwrap();
        reproduce(&tiny(2), &broken, &NoProgress).unwrap();
        assert_same(&seq, &broken);
        for d in [seq, par, broken] {
            let _ = std::fs::remove_dir_all(d);
        }
    }

    #[test]
    fn the_longest_expected_training_starts_first() {
        let mut cfg = tiny(2);
        cfg.scenarios[1].learn.total_steps = 5000;
        let jobs = plan_trainings(&cfg, Path::new("o"));
        let labels: Vec<String> = jobs.iter().map(TrainJob::label).collect();
        assert_eq!(
            labels,
            [
                "hw/irl",
                "hw/perl",
                "ix/irl",
                "ix/perl",
                "hw/irl@aligned",
                "hw/perl@aligned",
                "ix/irl@aligned",
                "ix/perl@aligned"
            ]
        );
        assert_eq!(start_order(&jobs), [2, 3, 6, 7, 0, 1, 4, 5]);
    }
}

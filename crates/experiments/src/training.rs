//! The trainings a reproduction needs: which learned methods to train on which scenario,
//! in which order, several at once on the machine's threads, each resumable and
//! cancelled with the others when one fails.

use crate::config::{PolicyKind, ReproduceConfig, ScenarioPlan, profile_root};
use crate::error::{ExperimentError, Result};
use crate::protocol::build_env;
use crate::results::TrainingInfo;
use pherl_env::RewardProfile;
use pherl_learn::{LearnConfig, RunControl, TrainOptions};
use pherl_util::Progress;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Trains (or resumes, or reuses when complete) the learned `method` on `plan` in `dir`,
/// on `ctl.threads` threads (0: the plan's `learn.threads`).
pub(crate) fn train_method(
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
pub(crate) struct TrainJob {
    profile: RewardProfile,
    /// The plan under `profile`.
    plan: ScenarioPlan,
    method: PolicyKind,
    /// Its checkpoint folder (each job has its own).
    pub(crate) dir: PathBuf,
}

/// How progress lines and errors name a reward profile after a scenario: `@{profile}`
/// (`grid@aligned`), nothing for the first one, `as_printed`.
pub(crate) fn profile_suffix(profile: RewardProfile) -> String {
    match profile {
        RewardProfile::AsPrinted => String::new(),
        p => format!("@{}", p.name()),
    }
}

impl TrainJob {
    /// `{scenario}/{method}`, with [`profile_suffix`].
    pub(crate) fn label(&self) -> String {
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
pub(crate) fn plan_trainings(cfg: &ReproduceConfig, out_dir: &Path) -> Vec<TrainJob> {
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
pub(crate) fn start_order(jobs: &[TrainJob]) -> Vec<usize> {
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
pub(crate) fn run_trainings(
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
pub(crate) fn is_cancellation(e: &ExperimentError) -> bool {
    matches!(e, ExperimentError::Learn { source, .. }
        if matches!(**source, pherl_learn::LearnError::Cancelled { .. }))
}

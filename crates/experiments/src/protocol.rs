//! The evaluation protocol (§6.4): the environment a method runs on, the policy it
//! runs with ([`prepare`]), one (method, seed, trial) run and its metrics, and every run
//! of a method over seeds × trials in parallel.

use crate::cache::{fingerprint, fnv};
use crate::config::{EvalBackend, PolicyKind, ReproduceConfig, ScenarioPlan, Trial};
use crate::error::{ExperimentError, Result};
use crate::metrics::{
    cumulative_mean, cumulative_mean_where, pheromone_series, run_metrics, summarize,
};
use crate::output::{read_json, write_json};
use crate::policies::{AnyPolicy, BuiltinPolicy, HeuristicPolicy, NeutralPolicy, load_learned};
use crate::record::EpisodeRecord;
use crate::results::{Curves, MethodResults, RUN_FORMAT, RunResult, backfill};
use crate::runner::{record_episode, run_seed};
use pherl_env::{MultiAgentEnv, ScenarioEnv, make_env};
use pherl_util::Progress;
use rayon::prelude::*;
use std::path::Path;

/// A policy ready to evaluate, with the tag that identifies it in fingerprints.
pub(crate) struct Prepared {
    pub(crate) policy: AnyPolicy,
    pub(crate) tag: String,
}

pub(crate) fn env_error(scenario: &str, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Env {
        scenario: scenario.to_string(),
        message: e.to_string(),
    }
}

/// The scenario config `method` runs on `plan` (under `trial`'s parameters).
pub(crate) fn run_scenario(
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
pub(crate) fn run_episode(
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
pub(crate) fn check_record_size(plan: &ScenarioPlan) -> Result<()> {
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
        PolicyKind::BestRule => {
            // Found once per plan by `reproduce` (and kept in `rule.json` beside the
            // checkpoints); searched here if not.
            let found = crate::rules::plan_rule(plan, checkpoint, false)?;
            Prepared {
                tag: format!("best_rule:{}", found.rule.id()),
                policy: AnyPolicy::Rule(crate::rules::RulePolicy(found.rule)),
            }
        }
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
pub(crate) fn evaluate_one(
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

pub(crate) fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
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
pub(crate) fn evaluate_method(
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

pub(crate) fn method_results(
    plan: &ScenarioPlan,
    method: PolicyKind,
    runs: Vec<RunResult>,
) -> MethodResults {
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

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

use crate::config::{PolicyKind, ReproduceConfig, profile_root};
use crate::error::{ExperimentError, Result};
use crate::metrics::Metric;
use crate::output::{Csv, num, write_json};
use crate::protocol::{
    build_env, check_record_size, evaluate_method, method_results, prepare, thread_pool,
};
use crate::results::{EvalSummary, ReproduceSummary, ScenarioResults};
use crate::training::{plan_trainings, profile_suffix, run_trainings};
use pherl_env::MultiAgentEnv;
use pherl_util::Progress;
use std::path::Path;
use std::time::Instant;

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
                if method == PolicyKind::BestRule {
                    progress.message(&format!(
                        "search best_rule on `{}`{}",
                        plan.name,
                        profile_suffix(profile)
                    ));
                    crate::rules::plan_rule(plan, Some(&ckpt), true)?;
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
    use crate::training::{TrainJob, start_order};
    use pherl_util::NoProgress;
    use std::collections::BTreeMap;
    use std::path::PathBuf;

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

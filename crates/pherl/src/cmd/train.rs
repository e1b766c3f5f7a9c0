//! `pherl train CONFIG.yaml --out DIR`: trains the shared policy of a scenario with the
//! config's learner, resuming from `DIR`'s checkpoint when there is one.
//!
//! Resuming compares the whole resolved config with the run's `run.yaml`, key by key
//! (except `learn.total_steps` and `learn.threads`, which may change: more steps extend
//! the run, threads never change results). A difference is refused, naming every key,
//! unless `--force` is given; then scenario and eval changes are accepted and recorded in
//! `DIR/config-changes.log` (the agent-step they took effect at, old and new values) and
//! the new `run.yaml`. With `--force` learner hyperparameters may change too (a learning
//! rate, an entropy coefficient, the exploration schedule), but not the
//! [`pherl_learn::STRUCTURAL_KEYS`] (algorithm, method, network shapes, replay buffer),
//! which the checkpoint's tensors depend on: for those, start a new `--out`. Before resuming, both `checkpoint.safetensors` and `best.safetensors` are
//! verified, so a damaged best policy is reported now rather than by a later `eval`.

use crate::progress::TermProgress;
use crate::run_config::RunConfig;
use anyhow::{Context, Result, bail};
use pherl_env::make_env;
use pherl_experiments::PolicyKind;
use pherl_learn::{TrainOptions, train};
use std::path::{Path, PathBuf};

/// The arguments of `pherl train`: the config and the overrides of its `learn:`.
#[derive(clap::Args)]
pub struct Args {
    /// Run config with a `scenario:` and an optional `learn:` section.
    pub config: PathBuf,
    /// Output folder: checkpoints, best policy, metrics.
    #[arg(long)]
    pub out: PathBuf,
    /// Agent-steps to train (overrides learn.total_steps). An agent-step is one
    /// action of one agent; training stops at the end of the iteration (one rollout
    /// of all envs, or one TD3 segment) that reaches this count, so it may overshoot
    /// by less than one iteration (the output says by how much).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seed (overrides learn.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// perl (pheromones in observation and reward) or irl (neither, §6.2.3);
    /// default: as the config's `scenario.pheromone` says.
    #[arg(long)]
    pub method: Option<String>,
    /// Resume even though scenario or eval settings differ from the run's run.yaml
    /// (the change is recorded in config-changes.log).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<()> {
    let mut run = RunConfig::read(&args.config)?;
    if let Some(name) = args.method.as_deref() {
        // PERL / IRL as the evaluation protocol defines them (§6.2.3): pheromones in the
        // observation and the reward, or neither.
        let method = match PolicyKind::from_name(name) {
            Some(m) if m.is_learned() => m,
            _ => bail!("--method must be perl or irl, got `{name}`"),
        };
        run.scenario = method.scenario_config(&run.scenario);
    }
    let mut learn = run.learn_resolved();
    if let Some(steps) = args.steps {
        if steps == 0 {
            bail!("--steps must be at least 1");
        }
        learn.total_steps = steps;
    }
    if let Some(seed) = args.seed {
        learn.seed = seed;
    }
    learn
        .validate()
        .context("learn (after command-line overrides)")?;
    let proto = make_env(&run.scenario).context("building the scenario")?;
    let scenario_id = run.scenario.scenario_id();
    let _lock = crate::out_lock::lock_out_dir(&args.out, "train")?;
    let resolved = RunConfig {
        scenario: run.scenario.clone(),
        learn: Some(learn.clone()),
        eval: run.eval.clone(),
    };
    // The run's resolved config sits beside its checkpoint; a folder that already holds a
    // checkpoint keeps its own unless the resume check below accepts a change.
    let run_yaml = args.out.join("run.yaml");
    let ckpt = args.out.join("checkpoint.safetensors");
    if ckpt.exists() {
        check_resume(args, &resolved, &run_yaml, &ckpt)?;
    } else {
        crate::config_file::write_yaml_atomic(&run_yaml, &resolved)?;
    }
    // What a step is and where training stops (issue 13): the learner's stop rule.
    let granularity = learn.stop_rule();
    println!(
        "training {} ({:?}) for {} agent-steps (an agent-step is one action of one agent; {}), \
         seed {}, into {}",
        scenario_id,
        learn.algorithm,
        learn.total_steps,
        granularity,
        learn.seed,
        args.out.display()
    );
    let summary = train(
        |_| proto.clone(),
        &learn,
        &args.out,
        &scenario_id,
        TrainOptions {
            progress: &TermProgress::new(true),
            accept_config_changes: args.force,
        },
    )?;
    crate::config_file::write_yaml_atomic(&run_yaml, &resolved)?;
    if let Some(from) = summary.resumed_from {
        println!("resumed from the checkpoint at {from} agent-steps");
    }
    println!(
        "done: {} agent-steps{}, {} iterations, {} evaluations, best mean evaluation reward {}{}, {:.1} s",
        summary.steps,
        if summary.steps > learn.total_steps
            && summary.resumed_from.is_none_or(|f| f < learn.total_steps)
        {
            format!(
                " ({} asked; the last iteration ran {} past it)",
                learn.total_steps,
                summary.steps - learn.total_steps
            )
        } else {
            String::new()
        },
        summary.iterations,
        summary.evaluations.len(),
        summary
            .best_eval_reward
            .map_or("-".to_string(), |r| format!("{r:.2}")),
        if summary.stopped_early {
            format!(
                " (stopped early: no improvement in {} evaluations)",
                learn.early_stop_patience
            )
        } else {
            String::new()
        },
        summary.wall_s
    );
    println!(
        "checkpoint, best policy and metrics (CSV, JSON lines) are in {}",
        args.out.display()
    );
    Ok(())
}

/// Keys that may differ on resume without `--force`.
const RESUMABLE_CHANGES: [&str; 2] = ["learn.total_steps", "learn.threads"];

/// Verifies the run folder's files and compares `resolved` with the recorded `run.yaml`
/// (see the module doc); with `--force`, records an accepted change.
fn check_resume(args: &Args, resolved: &RunConfig, run_yaml: &Path, ckpt: &Path) -> Result<()> {
    let state = pherl_learn::read_contents(ckpt)
        .with_context(|| format!("cannot resume from {}", ckpt.display()))?;
    let best = args.out.join("best.safetensors");
    if best.exists() {
        pherl_learn::read_contents(&best).with_context(|| {
            format!(
                "cannot resume: the run's best policy {} is damaged (delete it to resume; the \
                 next evaluation that improves writes a new one)",
                best.display()
            )
        })?;
    }
    if !run_yaml.exists() {
        return Ok(()); // a folder from before run.yaml: the learner's own check applies
    }
    let recorded = RunConfig::read(run_yaml).with_context(|| {
        format!(
            "cannot resume: the run's recorded config {}",
            run_yaml.display()
        )
    })?;
    if recorded.scenario.scenario_id() != resolved.scenario.scenario_id() {
        bail!(
            "{}: the run was written for scenario `{}`, not `{}`; start a new --out \
             (not even --force changes the scenario's kind or method mid-run)",
            args.out.display(),
            recorded.scenario.scenario_id(),
            resolved.scenario.scenario_id()
        );
    }
    let differences: Vec<Difference> = config_differences(&recorded, resolved)?
        .into_iter()
        .filter(|d| !RESUMABLE_CHANGES.contains(&d.key.as_str()))
        .collect();
    if differences.is_empty() {
        return Ok(());
    }
    let listing = differences
        .iter()
        .map(|d| format!("  {}: {} in run.yaml, {} now", d.key, d.recorded, d.given))
        .collect::<Vec<_>>()
        .join("\n");
    if !args.force {
        bail!(
            "{} holds a run with other settings; refusing to resume with {} changed key(s):\n{listing}\n\
             (use --force to continue the run with the new settings, recorded in \
             config-changes.log, or choose another --out)",
            args.out.display(),
            differences.len()
        );
    }
    let structural: Vec<&str> = differences
        .iter()
        .map(|d| d.key.as_str())
        .filter(|k| {
            k.strip_prefix("learn.")
                .is_some_and(|k| pherl_learn::STRUCTURAL_KEYS.contains(&k))
        })
        .collect();
    if !structural.is_empty() {
        bail!(
            "{}: {} cannot change mid-run, even with --force (they fix the algorithm, the \
             method, the networks' shapes and the replay buffer of the checkpoint); start a \
             new --out",
            args.out.display(),
            structural.join(", ")
        );
    }
    let run_state = serde_json::from_str::<serde_json::Value>(&state.state_json).ok();
    let done_steps = run_state.as_ref().and_then(|v| v["steps"].as_u64());
    let stopped_early = run_state
        .as_ref()
        .is_some_and(|v| v["stopped_early"].as_bool() == Some(true));
    let budget = resolved.learn.as_ref().map_or(0, |l| l.total_steps);
    // A finished run trains no further iteration: accepting the change would record it in
    // run.yaml while the checkpoint keeps the old settings, and both later resumes (with
    // the old config or the new) would then be refused.
    if stopped_early || done_steps.is_some_and(|s| s >= budget) {
        let (why, remedy) = if stopped_early {
            ("it stopped early".to_string(), "")
        } else {
            (
                format!("{} of {budget} agent-steps", done_steps.unwrap_or(0)),
                "raise --steps to continue it with them, or ",
            )
        };
        bail!(
            "{}: the run is finished ({why}); nothing more would train, so the {} changed \
             key(s) are not applied:\n{listing}\n({remedy}start a new --out for the new \
             settings)",
            args.out.display(),
            differences.len(),
        );
    }
    let steps = done_steps.map_or("?".to_string(), |s| s.to_string());
    let record = format!(
        "resumed with --force at agent-step {steps} (checkpoint), {} changed key(s):\n{listing}\n",
        differences.len()
    );
    let log = args.out.join("config-changes.log");
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .with_context(|| format!("cannot write {}", log.display()))?;
    std::io::Write::write_all(&mut f, record.as_bytes())
        .and_then(|()| f.sync_all())
        .with_context(|| format!("cannot write {}", log.display()))?;
    crate::config_file::write_yaml_atomic(run_yaml, resolved)?;
    eprintln!("warning: {record}");
    Ok(())
}

/// One key whose value differs between two configs.
#[derive(Debug, PartialEq)]
struct Difference {
    key: String,
    recorded: String,
    given: String,
}

/// A config value as the user wrote it: an f32 field (most are) shows as `0.9`, not as
/// the f64 it widens to (`0.8999999761581421`).
fn show(v: &serde_json::Value) -> String {
    match v.as_f64() {
        Some(x) if v.is_f64() && f64::from(x as f32) == x => (x as f32).to_string(),
        _ => v.to_string(),
    }
}

/// Every leaf key (dotted path) whose value differs between `recorded` and `given`.
fn config_differences(recorded: &RunConfig, given: &RunConfig) -> Result<Vec<Difference>> {
    fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<Difference>) {
        use serde_json::Value::Object;
        match (a, b) {
            (Object(x), Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    let null = serde_json::Value::Null;
                    walk(
                        &p,
                        x.get(k).unwrap_or(&null),
                        y.get(k).unwrap_or(&null),
                        out,
                    );
                }
            }
            _ if a != b => out.push(Difference {
                key: path.to_string(),
                recorded: show(a),
                given: show(b),
            }),
            _ => {}
        }
    }
    let (a, b) = (
        serde_json::to_value(recorded)?,
        serde_json::to_value(given)?,
    );
    let mut out = Vec::new();
    walk("", &a, &b, &mut out);
    Ok(out)
}

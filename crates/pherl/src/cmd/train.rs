//! `pherl train CONFIG.yaml --out DIR`: trains the shared policy of a scenario with the
//! config's learner, resuming from `DIR`'s checkpoint when there is one.

use crate::progress::TermProgress;
use crate::run_config::RunConfig;
use anyhow::{Context, Result, bail};
use pherl_env::make_env;
use pherl_experiments::PolicyKind;
use pherl_learn::{TrainOptions, train};
use std::path::Path;

/// Overrides from the command line.
pub struct TrainArgs<'a> {
    pub config: &'a Path,
    pub out: &'a Path,
    pub steps: Option<u64>,
    pub seed: Option<u64>,
    pub method: Option<&'a str>,
}

pub fn run(args: TrainArgs<'_>) -> Result<()> {
    let mut run = RunConfig::read(args.config)?;
    if let Some(name) = args.method {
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
    std::fs::create_dir_all(args.out)
        .with_context(|| format!("cannot create output folder {}", args.out.display()))?;
    let resolved = RunConfig {
        scenario: run.scenario.clone(),
        learn: Some(learn.clone()),
        eval: run.eval.clone(),
    };
    // The run's resolved config sits beside its checkpoint; a folder that already holds a
    // checkpoint keeps its own until training (and its scenario check) succeeds.
    let run_yaml = args.out.join("run.yaml");
    if !args.out.join("checkpoint.safetensors").exists() {
        crate::config_file::write_yaml_atomic(&run_yaml, &resolved)?;
    }
    println!(
        "training {} ({:?}) for {} agent-steps, seed {}, into {}",
        scenario_id,
        learn.algorithm,
        learn.total_steps,
        learn.seed,
        args.out.display()
    );
    let summary = train(
        |_| proto.clone(),
        &learn,
        args.out,
        &scenario_id,
        TrainOptions {
            progress: &TermProgress::new(true),
        },
    )?;
    crate::config_file::write_yaml_atomic(&run_yaml, &resolved)?;
    if let Some(from) = summary.resumed_from {
        println!("resumed from the checkpoint at {from} agent-steps");
    }
    println!(
        "done: {} agent-steps, {} iterations, {} evaluations, best mean evaluation reward {}{}, {:.1} s",
        summary.steps,
        summary.iterations,
        summary.evaluations.len(),
        summary
            .best_eval_reward
            .map_or("-".to_string(), |r| format!("{r:.2}")),
        if summary.stopped_early {
            " (stopped early: no improvement in 5 evaluations)"
        } else {
            ""
        },
        summary.wall_s
    );
    println!(
        "checkpoint, best policy and metrics (CSV, JSON lines) are in {}",
        args.out.display()
    );
    Ok(())
}

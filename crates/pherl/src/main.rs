//! `pherl`: the command line of Pheromone-Enhanced Reinforcement Learning.
//!
//! Owns argument parsing and reporting only; every subcommand calls into a library crate
//! (`pherl-pheromone`, `pherl-traffic`, `pherl-env`, `pherl-learn`, `pherl-experiments`)
//! and turns its typed errors into one clear message.

mod cmd;
mod config_file;
mod progress;
mod run_config;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Pheromone-Enhanced Reinforcement Learning: a native traffic simulator, the pheromone
/// field, PPO and TD3, and the thesis's scenarios, from one YAML file.
#[derive(Parser)]
#[command(name = "pherl", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the pheromone field on its own from a YAML description (thesis §4.2) and print
    /// the field and its distribution metrics as it evolves.
    Demo {
        /// The demo description (see configs/field-demo.yaml).
        #[arg(default_value = "configs/field-demo.yaml")]
        config: PathBuf,
    },
    /// Train the shared policy of a scenario (PPO on the highway, TD3 at junctions by
    /// default); resumes from the checkpoint in --out if there is one.
    Train {
        /// Run config with a `scenario:` and an optional `learn:` section.
        config: PathBuf,
        /// Output folder: checkpoints, best policy, metrics.
        #[arg(long)]
        out: PathBuf,
        /// Agent-steps to train (overrides learn.total_steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Seed (overrides learn.seed).
        #[arg(long)]
        seed: Option<u64>,
        /// perl (pheromones in observation and reward) or irl (neither, §6.2.3);
        /// default: as the config's `scenario.pheromone` says.
        #[arg(long)]
        method: Option<String>,
    },
    /// Evaluate one method on one scenario under the protocol (seeds × trials, §6.4).
    Eval {
        /// A run config (`scenario:` ...) or a reproduce config (`scenarios:` ...).
        config: PathBuf,
        /// builtin | heuristic | irl | perl.
        #[arg(long)]
        policy: String,
        /// Folder written by `pherl train` (needed for irl / perl with a run config).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Scenario name, when a reproduce config holds several.
        #[arg(long)]
        scenario: Option<String>,
        /// One JSON object: `{metric: {mean, std, n, seed_std}}`.
        #[arg(long)]
        json: bool,
    },
    /// Reproduce the thesis's evaluation (chapter 6): train, evaluate the four methods on
    /// every scenario, write report.md, raw results and plots.
    Reproduce {
        /// A reproduce config (see configs/reproduce-quick.yaml).
        #[arg(default_value = "configs/reproduce-quick.yaml")]
        config: PathBuf,
        /// Output folder (default: the config's `output`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Measure throughput of the hot paths.
    Bench {
        #[command(subcommand)]
        what: cmd::bench::BenchWhat,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo { config } => cmd::demo::run(&config),
        Command::Train {
            config,
            out,
            steps,
            seed,
            method,
        } => cmd::train::run(cmd::train::TrainArgs {
            config: &config,
            out: &out,
            steps,
            seed,
            method: method.as_deref(),
        }),
        Command::Eval {
            config,
            policy,
            checkpoint,
            scenario,
            json,
        } => cmd::eval::run(cmd::eval::EvalArgs {
            config: &config,
            policy: &policy,
            checkpoint: checkpoint.as_deref(),
            scenario: scenario.as_deref(),
            json,
        }),
        Command::Reproduce { config, out } => cmd::reproduce::run(&config, out.as_deref()),
        Command::Bench { what } => cmd::bench::run(what),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, `a: b: c`, skipping a cause whose text the
/// message already holds (library errors often embed their source's text).
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

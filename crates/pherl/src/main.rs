//! `pherl`: the command line of Pheromone-Enhanced Reinforcement Learning.
//!
//! Owns argument parsing and reporting only; every subcommand calls into a library crate
//! (`pherl-pheromone`, `pherl-traffic`, `pherl-env`, `pherl-learn`, `pherl-experiments`)
//! and turns its typed errors into one clear message.

mod cmd;
mod config_file;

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
        Command::Bench { what } => cmd::bench::run(what),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

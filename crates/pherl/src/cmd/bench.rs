//! `pherl bench`: throughput of the hot paths, as a table or as JSON lines.
//!
//! The measurements live in `pherl-bench` (`pherl_bench::sim`, `pherl_bench::env`,
//! `pherl_bench::learn`), beside the criterion benches, so that both time the same cases.

use anyhow::{Result, bail};
use clap::Subcommand;
use serde_json::json;

/// What to measure.
#[derive(Subcommand)]
pub enum BenchWhat {
    /// Simulator vehicle-updates per second: a 3-lane 1000 m highway with 100 vehicles and a
    /// blockage, and a 10×10 grid with 10,000 vehicles (one thread).
    Sim {
        /// One JSON object per line per case (keys `case`, `vehicle_updates_per_sec`, ...).
        #[arg(long)]
        json: bool,
        /// Minimum seconds spent timing each case (the median of the repetitions is kept).
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
    },
    /// Environment agent-steps per second for a random policy on each scenario, single
    /// env and vectorised over 2 threads (observations and field update included).
    Env {
        /// One JSON object per line per case (keys `case`, `agent_steps_per_sec`, ...).
        #[arg(long)]
        json: bool,
        /// Minimum seconds spent timing each case.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
    },
    /// Each learner's SGD updates per second (per core, on 1 and 2 threads) at the
    /// thesis's shapes, next to its scenario's env agent-steps per second (single env),
    /// with the seconds each takes in a run of 1M agent-steps.
    Learn {
        /// One JSON object per line per case (keys `case`, `threads`, `updates_per_sec`,
        /// `updates_per_sec_per_core`, `env_agent_steps_per_sec`, ...).
        #[arg(long)]
        json: bool,
        /// Minimum seconds spent timing each case.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
    },
    /// The signals scenario's agent-steps per second (one decision of one traffic light)
    /// under random legal actions: whole episodes of a `kind: signals` run config, the
    /// median of `--runs` after one untimed warm-up episode.
    Signals {
        /// A run config whose scenario is `kind: signals`.
        config: std::path::PathBuf,
        /// Episodes to time (seeds 0..runs).
        #[arg(long, default_value_t = 5)]
        runs: u32,
        /// One JSON object (keys `agent_steps_per_sec`, `median_agent_steps_per_sec`, ...).
        #[arg(long)]
        json: bool,
    },
}

pub fn run(what: BenchWhat) -> Result<()> {
    match what {
        BenchWhat::Signals { config, runs, json } => {
            crate::cmd::signals::bench(&config, runs, json)
        }
        BenchWhat::Sim { json, seconds } => {
            check_seconds(seconds)?;
            let results = pherl_bench::sim::run_sim_benchmarks(seconds)?;
            if !json {
                println!(
                    "{:<36} {:>24} {:>10}  share of step time per phase",
                    "case", "vehicle-updates/s", "steps"
                );
            }
            for r in results {
                let phases = r.phase_seconds.as_array();
                if json {
                    let shares: serde_json::Map<String, serde_json::Value> =
                        pherl_traffic::PhaseTimes::NAMES
                            .iter()
                            .zip(phases)
                            .map(|(n, s)| (n.to_string(), json!(s)))
                            .collect();
                    println!(
                        "{}",
                        json!({
                            "case": r.case,
                            "vehicle_updates_per_sec": r.vehicle_updates_per_sec,
                            "steps": r.steps,
                            "vehicle_updates": r.vehicle_updates,
                            "seconds": r.seconds,
                            "phase_seconds": shares,
                        })
                    );
                } else {
                    let total = r.phase_seconds.total().max(1e-12);
                    let shares: Vec<String> = pherl_traffic::PhaseTimes::NAMES
                        .iter()
                        .zip(phases)
                        .filter(|(_, s)| *s / total >= 0.005)
                        .map(|(n, s)| format!("{n} {:.0}%", 100.0 * s / total))
                        .collect();
                    println!(
                        "{:<36} {:>24.0} {:>10}  {}",
                        r.case,
                        r.vehicle_updates_per_sec,
                        r.steps,
                        shares.join(", ")
                    );
                }
            }
            Ok(())
        }
        BenchWhat::Env { json, seconds } => {
            check_seconds(seconds)?;
            let results = pherl_bench::env::run_env_benchmarks(seconds)?;
            if !json {
                println!(
                    "{:<36} {:>8} {:>18} {:>22}",
                    "case", "threads", "agent-steps/s", "agent-steps/cpu-s"
                );
            }
            for r in results {
                if json {
                    println!("{}", r.to_json_line());
                } else {
                    println!(
                        "{:<36} {:>8} {:>18.0} {:>22}",
                        r.case,
                        r.threads,
                        r.agent_steps_per_sec,
                        r.agent_steps_per_cpu_sec
                            .map_or("-".to_string(), |x| format!("{x:.0}"))
                    );
                }
            }
            Ok(())
        }
        BenchWhat::Learn { json, seconds } => {
            check_seconds(seconds)?;
            let results = pherl_bench::learn::run_learn_benchmarks(seconds);
            let mut env_rates = std::collections::BTreeMap::new();
            for case in pherl_bench::env::cases() {
                if results.iter().any(|r| r.env_case == case.name) {
                    let r = pherl_bench::env::run_case(&case, seconds)?;
                    env_rates.insert(case.name.clone(), r.agent_steps_per_sec);
                }
            }
            if !json {
                println!(
                    "{:<24} {:>7} {:>12} {:>16} {:>14} {:>16} {:>14}",
                    "case",
                    "threads",
                    "updates/s",
                    "updates/s/core",
                    "SGD s per 1M",
                    "env steps/s",
                    "env s per 1M"
                );
            }
            for r in results {
                let env = env_rates.get(r.env_case).copied().unwrap_or(f64::NAN);
                if json {
                    println!(
                        "{}",
                        json!({
                            "case": r.case,
                            "threads": r.threads,
                            "updates_per_sec": r.updates_per_sec,
                            "updates_per_sec_per_core": r.updates_per_sec_per_core,
                            "updates_per_cpu_sec": r.updates_per_cpu_sec,
                            "updates_per_million_agent_steps": r.updates_per_million_agent_steps,
                            "sgd_seconds_per_million": r.sgd_seconds_per_million,
                            "env_case": r.env_case,
                            "env_agent_steps_per_sec": env,
                            "env_seconds_per_million": 1e6 / env,
                        })
                    );
                } else {
                    println!(
                        "{:<24} {:>7} {:>12.0} {:>16.0} {:>14.1} {:>16.0} {:>14.2}",
                        r.case,
                        r.threads,
                        r.updates_per_sec,
                        r.updates_per_sec_per_core,
                        r.sgd_seconds_per_million,
                        env,
                        1e6 / env
                    );
                }
            }
            Ok(())
        }
    }
}

fn check_seconds(seconds: f64) -> Result<()> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 600.0) {
        bail!("--seconds must be in (0, 600], got {seconds}");
    }
    Ok(())
}

//! The `signals` scenario from the command line (traffic lights as agents,
//! `pherl_env::signals`): a run config whose `scenario:` is `kind: signals`
//!
//! ```yaml
//! scenario: {kind: signals, net: grid4x4/grid4x4.sumocfg}
//! eval: {seeds: [0, 1, 2, 3, 4]}     # default 0..5
//! ```
//!
//! - `pherl eval CONFIG --policy fixed_time|max_pressure|random [--json]`: one episode per
//!   seed, the trip statistics' mean ± std (`pherl_experiments::signals`);
//! - `pherl bench signals CONFIG [--runs N] [--json]`: agent-steps per second of random
//!   legal actions, the median of N whole episodes after one untimed warm-up episode.
//!
//! This file owns the run config and the loading of the network: the `net` (and
//! `routes`) paths, relative to the config file, are read as `pherl sim` reads them
//! (`cmd::sim::episode`; with the episode's seed, so a random flow is drawn as `pherl
//! sim --seed S` draws it), the episode length defaults to the sumocfg's `end - begin`.

use anyhow::{Context, Result, bail};
use pherl_env::SignalsEnv;
use pherl_env::signals::SignalsConfig;
use pherl_experiments::signals::{SignalsPolicy, SignalsSummary, run_episode};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A run config of the signals scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalsRunConfig {
    /// The scenario.
    pub scenario: SignalsConfig,
    /// Evaluation seeds.
    #[serde(default)]
    pub eval: Option<SignalsEval>,
}

/// `eval:` of a signals run config.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalsEval {
    /// Episode seeds (default 0..5).
    pub seeds: Vec<u64>,
}

/// Whether `text` is a run config whose scenario is `kind: signals` (a tolerant probe;
/// the real parser reports what is wrong).
pub fn is_signals_config(text: &str) -> bool {
    #[derive(Deserialize)]
    struct Top {
        scenario: Option<Kind>,
    }
    #[derive(Deserialize)]
    struct Kind {
        kind: Option<String>,
    }
    let mut tolerant = serde_saphyr::Options::default();
    tolerant.non_finite_float_policy = serde_saphyr::NonFiniteFloatPolicy::PassThrough;
    tolerant.duplicate_keys = serde_saphyr::DuplicateKeyPolicy::LastWins;
    serde_saphyr::from_str_with_options::<Top>(text, tolerant)
        .ok()
        .and_then(|t| t.scenario?.kind)
        .is_some_and(|k| k == "signals")
}

impl SignalsRunConfig {
    /// Parses and validates `text` (read from `path`).
    pub fn from_text(text: &str, path: &Path) -> Result<Self> {
        let c: SignalsRunConfig = crate::config_file::parse_yaml(text, path)?;
        c.scenario
            .validate()
            .with_context(|| path.display().to_string())?;
        if let Some(e) = &c.eval
            && e.seeds.is_empty()
        {
            bail!(
                "{}: eval.seeds: must be a non-empty list of seeds, got []",
                path.display()
            );
        }
        Ok(c)
    }

    /// The seeds of the evaluation.
    pub fn seeds(&self) -> Vec<u64> {
        self.eval
            .as_ref()
            .map_or_else(|| (0..5).collect(), |e| e.seeds.clone())
    }
}

/// `p` relative to the folder of the config file `config` (absolute paths as they are).
fn beside(config: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        config.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// The env of `cfg` (from the config file `config`), its demand drawn with `seed`.
pub fn build_env(cfg: &SignalsConfig, config: &Path, seed: u64) -> Result<SignalsEnv> {
    let args = crate::cmd::sim::Args {
        network: beside(config, &cfg.net),
        routes: cfg.routes.as_deref().map(|r| beside(config, r)),
        tripinfo: None,
        fcd: None,
        seed,
        sigma: None,
        end: None,
        step_length: None,
    };
    let (ep, _names, warnings) = crate::cmd::sim::episode(&args).context("signals.net")?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let seconds = ep.max_steps as f64 * ep.config.step_length;
    Ok(SignalsEnv::new(
        cfg, ep.network, ep.demand, ep.config, seconds,
    )?)
}

fn policy_of(name: &str) -> Result<SignalsPolicy> {
    SignalsPolicy::from_name(name).ok_or_else(|| {
        anyhow::anyhow!(
            "--policy of a signals scenario must be one of fixed_time, max_pressure, random; got `{name}`"
        )
    })
}

/// `pherl eval` of a signals run config.
pub fn eval(text: &str, args: &crate::cmd::eval::Args) -> Result<()> {
    let policy = policy_of(&args.policy)?;
    for (flag, given) in [
        ("--checkpoint", args.checkpoint.is_some()),
        ("--scenario", args.scenario.is_some()),
        ("--fcd", args.fcd.is_some()),
        ("--backend", args.backend.is_some()),
    ] {
        if given {
            bail!("{flag} is not available for a signals scenario (yet)");
        }
    }
    let run = SignalsRunConfig::from_text(text, &args.config)?;
    let mut episodes = Vec::new();
    let mut last = None;
    for seed in run.seeds() {
        let mut env = build_env(&run.scenario, &args.config, seed)?;
        let ep = run_episode(&mut env, policy, seed);
        if !args.json {
            eprintln!(
                "seed {seed}: {} of {} arrived, mean duration {:.1} s, {:.0} agent-steps/s",
                ep.arrived,
                ep.vehicles,
                ep.mean_trip_duration,
                ep.agent_steps as f64 / ep.wall_seconds.max(1e-9)
            );
        }
        episodes.push(ep);
        last = Some(env);
    }
    let Some(env) = last else {
        bail!("no seeds to evaluate");
    };
    let summary = SignalsSummary::new(&env, policy, episodes);
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{summary}");
    }
    Ok(())
}

/// `pherl bench signals CONFIG`: random legal actions, `runs` whole episodes (seeds
/// 0..runs), agent-steps per second of each and their median.
pub fn bench(config: &Path, runs: u32, json: bool) -> Result<()> {
    if runs == 0 || runs > 1000 {
        bail!("--runs must be in [1, 1000], got {runs}");
    }
    let text = crate::config_file::read_config_text(config)?;
    if !is_signals_config(&text) {
        bail!(
            "{}: pherl bench signals takes a run config whose scenario is `kind: signals`",
            config.display()
        );
    }
    let run = SignalsRunConfig::from_text(&text, config)?;
    let mut env = build_env(&run.scenario, config, 0)?;
    // One untimed episode first: caches, the allocator and the page tables warm.
    run_episode(&mut env, SignalsPolicy::Random, 0);
    let mut rates = Vec::new();
    let mut agent_steps = 0;
    for seed in 0..u64::from(runs) {
        let ep = run_episode(&mut env, SignalsPolicy::Random, seed);
        let rate = ep.agent_steps as f64 / ep.wall_seconds.max(1e-9);
        agent_steps = ep.agent_steps;
        if !json {
            println!(
                "run {seed}: {} agent-steps in {:.3} s: {rate:.0} agent-steps/s",
                ep.agent_steps, ep.wall_seconds
            );
        }
        rates.push(rate);
    }
    rates.sort_by(f64::total_cmp);
    let median = if rates.len() % 2 == 1 {
        rates[rates.len() / 2]
    } else {
        (rates[rates.len() / 2 - 1] + rates[rates.len() / 2]) / 2.0
    };
    if json {
        println!(
            "{}",
            serde_json::json!({
                "case": "signals",
                "config": config.display().to_string(),
                "agents": pherl_env::MultiAgentEnv::spec(&env).num_slots,
                "agent_steps_per_episode": agent_steps,
                "runs": runs,
                "agent_steps_per_sec": rates,
                "median_agent_steps_per_sec": median,
            })
        );
    } else {
        println!(
            "median of {runs}: {median:.0} agent-steps/s ({} lights)",
            pherl_env::MultiAgentEnv::spec(&env).num_slots
        );
    }
    Ok(())
}

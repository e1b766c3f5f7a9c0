//! `pherl record CONFIG --policy P [--seed S] [--trial T] --out RUN.ndjson`: one
//! evaluation episode, step by step, for the replay viewer (`pherl-replay` NDJSON; see
//! `pherl_experiments::replay`). The episode is the one `pherl eval` runs for that seed
//! and trial.
//!
//! CONFIG is a run config or a reproduce config, as for `pherl eval`. `--trial K` picks
//! trial K of the protocol's grid (the very run eval measures for `(seed, K)`);
//! `--trial vehicles=N,depart_speed=V` sets the demand; without `--trial` the scenario
//! runs its own demand.

use crate::cmd::eval::read_protocol;
use crate::paths::{Files, opt};
use crate::run_config::{EvalSection, RunConfig};
use anyhow::{Context, Result, bail};
use pherl_experiments::replay::{RecordRequest, TrialChoice, inline_html, record};
use pherl_experiments::{PolicyKind, ReproduceConfig, Trial};
use std::path::PathBuf;

/// The arguments of `pherl record`.
#[derive(clap::Args)]
pub struct Args {
    /// A run config (`scenario:` ...) or a reproduce config (`scenarios:` ...).
    pub config: PathBuf,
    /// The method, as for `pherl eval` (builtin | heuristic | irl | perl | neutral).
    #[arg(long)]
    pub policy: String,
    /// Folder written by `pherl train` (needed for irl / perl with a run config).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Scenario name, when a reproduce config holds several.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Evaluation seed (the episode seed derives from it and the trial, as in eval).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A trial index of the protocol's grid, or `vehicles=N,depart_speed=V`
    /// (default: the scenario's own demand).
    #[arg(long)]
    pub trial: Option<String>,
    /// The recording (NDJSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the self-contained viewer page (as `pherl replay --html`).
    #[arg(long)]
    pub html: Option<PathBuf>,
}

impl Args {
    /// `(what it is, path)` of the files it reads and of those it writes.
    pub fn files(&self) -> (Files<'_>, Files<'_>) {
        (
            vec![("the config", self.config.as_path())],
            std::iter::once(("--out", self.out.as_path()))
                .chain(opt("--html", &self.html))
                .collect(),
        )
    }
}

/// Parses `--policy` against every method `pherl eval` accepts.
pub fn parse_policy(name: &str) -> Result<PolicyKind> {
    PolicyKind::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = PolicyKind::ALL.iter().map(|p| p.name()).collect();
        anyhow::anyhow!("--policy must be one of {}; got `{name}`", names.join(", "))
    })
}

/// The `KEY=VALUE` parts of a `--trial` (a trailing comma allowed), each key at most once:
/// `vehicles=5,vehicles=6` is an error, not the last one winning.
pub fn trial_parts(text: &str) -> Result<Vec<&str>> {
    let parts: Vec<&str> = text
        .trim()
        .trim_end_matches(',')
        .split(',')
        .map(str::trim)
        .collect();
    let mut seen = Vec::new();
    for part in &parts {
        if part.is_empty() {
            bail!("--trial: an empty part in `{text}` (write KEY=VALUE,KEY=VALUE)");
        }
        let key = part.split_once('=').map_or(*part, |(k, _)| k.trim());
        if seen.contains(&key) {
            bail!("--trial: `{key}` is given twice in `{text}`");
        }
        seen.push(key);
    }
    Ok(parts)
}

/// Parses `--trial`: an index into the protocol's grid, or `vehicles=N,depart_speed=V`.
pub fn parse_trial(text: &str) -> Result<TrialChoice> {
    if let Ok(k) = text.trim().parse::<usize>() {
        return Ok(TrialChoice::Index(k));
    }
    let (mut vehicles, mut speed) = (None, None);
    for part in trial_parts(text)? {
        let Some((key, value)) = part.split_once('=') else {
            bail!("--trial: expected KEY=VALUE in `{part}` (or a trial index)");
        };
        match key.trim() {
            "vehicles" => {
                vehicles = Some(value.trim().parse::<u32>().with_context(|| {
                    format!("--trial vehicles: `{value}` is not a vehicle count")
                })?)
            }
            "depart_speed" => {
                let v = value.trim().parse::<f64>().with_context(|| {
                    format!("--trial depart_speed: `{value}` is not a speed in m/s")
                })?;
                if !v.is_finite() {
                    bail!("--trial depart_speed: `{value}` is not a finite speed");
                }
                speed = Some(v)
            }
            other => bail!("--trial: unknown key `{other}` (vehicles, depart_speed)"),
        }
    }
    match (vehicles, speed) {
        (Some(vehicles), Some(depart_speed)) => Ok(TrialChoice::Params(Trial {
            vehicles,
            depart_speed,
        })),
        _ => bail!(
            "--trial needs both vehicles=N and depart_speed=V (e.g. vehicles=100,depart_speed=20), or a trial index"
        ),
    }
}

/// The protocol of a run config, as for `pherl eval`; a config without `eval:` whose
/// scenario cannot take the default trial grid (e.g. fewer agent slots than its largest
/// demand) gets one trial, its own demand, since a recording needs no grid.
fn run_protocol(run: &RunConfig) -> Result<ReproduceConfig> {
    match run.to_protocol() {
        Ok(p) => Ok(p),
        Err(e) if run.eval.is_some() => Err(e),
        Err(_) => {
            let mut own = run.clone();
            let trial = run.scenario.scenario().demand();
            own.eval = Some(EvalSection {
                trials: vec![Trial {
                    vehicles: trial.0,
                    depart_speed: trial.1,
                }],
                ..EvalSection::default()
            });
            own.to_protocol()
        }
    }
}

pub fn run(args: &Args) -> Result<()> {
    let policy = parse_policy(&args.policy)?;
    let trial = match args.trial.as_deref() {
        Some(t) => parse_trial(t)?,
        None => TrialChoice::AsConfigured,
    };
    let protocol = read_protocol(
        &args.config,
        policy,
        args.checkpoint.as_deref(),
        run_protocol,
    )?;
    if !protocol.eval_backend.is_native() {
        bail!(
            "pherl record runs pherl's own simulator; the config's `eval_backend: sumo` is for \
             `pherl eval` and `pherl reproduce`"
        );
    }
    // Both outputs must be writable files before the episode runs (a bad --html failed
    // only after the recording was written).
    for (flag, path) in std::iter::once(("--out", args.out.as_path()))
        .chain(args.html.as_deref().map(|h| ("--html", h)))
    {
        crate::paths::check_output_file(flag, path)?;
    }
    let req = RecordRequest {
        scenario: args.scenario.as_deref(),
        method: policy,
        checkpoint: args.checkpoint.as_deref(),
        seed: args.seed,
        trial,
        reuse: false,
    };
    let s = record(&protocol, &req, &args.out)?;
    println!(
        "recorded {} frames ({} steps{}) of {} under {}, seed {}: {} ({:.2} MB) in {:.3} s",
        s.frames,
        s.steps,
        if s.all_arrived {
            ", every vehicle arrived"
        } else {
            ", step limit"
        },
        protocol.plan(args.scenario.as_deref())?.name,
        policy.name(),
        args.seed,
        s.path.display(),
        s.bytes as f64 / 1e6,
        s.record_s
    );
    if let Some(html) = args.html.as_deref() {
        let text = std::fs::read_to_string(&args.out)
            .with_context(|| format!("cannot read {}", args.out.display()))?;
        pherl_experiments::output::atomic_write(html, inline_html(&text).as_bytes())?;
        println!("viewer: {}", html.display());
    } else {
        println!(
            "watch it: pherl replay {} --html run.html, then open run.html in a browser",
            args.out.display()
        );
    }
    Ok(())
}

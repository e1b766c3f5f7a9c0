//! `pherl eval CONFIG.yaml --policy builtin|heuristic|irl|perl|neutral|best_rule`: one method on one
//! scenario under the evaluation protocol (seeds × trials, thesis §6.4), printed as a
//! table or, with `--json`, as one JSON object of `{metric: {mean, std, ...}}`.
//!
//! CONFIG is either a run config (`scenario:`, optional `learn:` and `eval:`; the
//! protocol defaults to 5 seeds × the 10-trial grid) or a reproduce config
//! (`scenarios:`; pick one with `--scenario` when it holds several).
//!
//! `--backend sumo` (or `eval_backend: sumo` in a reproduce config) runs every episode in
//! SUMO over TraCI instead of pherl's simulator (`pherl_traci::world`): the same
//! episodes, policies, observations, masks and metrics, computed in pherl from SUMO's
//! states. SUMO must be installed (`pip install eclipse-sumo==1.28.0`); every policy on
//! the highway, `builtin` at the junction scenarios for now.

use crate::paths::{Files, opt};
use crate::progress::TermProgress;
use crate::run_config::RunConfig;
use anyhow::{Result, bail};
use pherl_experiments::{EvalBackend, PolicyKind, ReproduceConfig, eval};
use std::path::{Path, PathBuf};

/// The arguments of `pherl eval`.
#[derive(clap::Args)]
pub struct Args {
    /// A run config (`scenario:` ...) or a reproduce config (`scenarios:` ...).
    pub config: PathBuf,
    /// builtin | heuristic | irl | perl | neutral | best_rule; for a `kind: signals` scenario
    /// fixed_time | max_pressure | random.
    #[arg(long)]
    pub policy: String,
    /// Folder written by `pherl train` (needed for irl / perl with a run config).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Scenario name, when a reproduce config holds several.
    #[arg(long)]
    pub scenario: Option<String>,
    /// One JSON object: `{metric: {mean, std, n, seed_std}}`.
    #[arg(long)]
    pub json: bool,
    /// Also write SUMO's FCD (fcd-export XML) of one episode: the first seed's first
    /// trial.
    #[arg(long)]
    pub fcd: Option<PathBuf>,
    /// The simulator the episodes run in: `native` (pherl's) or `sumo` (SUMO over
    /// TraCI, one process per run; any policy on the highway, builtin at junctions).
    /// Default: the config's `eval_backend`, else native.
    #[arg(long)]
    pub backend: Option<String>,
}

impl Args {
    /// `(what it is, path)` of the files it reads and of those it writes.
    pub fn files(&self) -> (Files<'_>, Files<'_>) {
        (
            vec![("the config", self.config.as_path())],
            opt("--fcd", &self.fcd).into_iter().collect(),
        )
    }
}

pub fn run(args: &Args) -> Result<()> {
    let text = crate::config_file::read_config_text(&args.config)?;
    if crate::cmd::signals::is_signals_config(&text) {
        return crate::cmd::signals::eval(&text, args);
    }
    let Some(policy) = PolicyKind::from_name(&args.policy) else {
        bail!(
            "--policy must be one of builtin, heuristic, irl, perl, neutral, best_rule (signals scenarios: fixed_time, max_pressure, random); got `{}`",
            args.policy
        );
    };
    let mut protocol = protocol_of(
        &text,
        &args.config,
        policy,
        args.checkpoint.as_deref(),
        RunConfig::to_protocol,
    )?;
    if let Some(b) = args.backend.as_deref() {
        let Some(b) = EvalBackend::from_name(b) else {
            bail!("--backend must be native or sumo; got `{b}`");
        };
        protocol.eval_backend = b;
    }
    if !protocol.eval_backend.is_native() && args.fcd.is_some() {
        bail!("--fcd writes the FCD of pherl's own simulator: leave it out with --backend sumo");
    }
    if let Some(path) = args.fcd.as_deref() {
        let (seed, steps) = crate::cmd::sim::eval_fcd(
            &protocol,
            args.scenario.as_deref(),
            policy,
            args.checkpoint.as_deref(),
            path,
        )?;
        eprintln!(
            "wrote {}: FCD of the first seed's first trial (episode seed {seed}, {steps} steps)",
            path.display()
        );
    }
    let summary = eval(
        &protocol,
        args.scenario.as_deref(),
        policy,
        args.checkpoint.as_deref(),
        &TermProgress::new(!args.json),
    )?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{summary}");
    }
    Ok(())
}

/// Whether `text` is a run config rather than a reproduce config (which has a top-level
/// `scenarios:`). The probe tolerates what the real parser refuses (NaN, duplicate keys),
/// so that parser, of the right kind, reports it; text that is not YAML at all is left
/// to the run-config parser.
/// Reads `config` once (it may be a pipe: `pherl eval <(cat f.yaml) ...`) as a run config,
/// whose protocol `run_protocol` gives, or a reproduce config; checks that a learned
/// `policy` of a run config has its `checkpoint` and that the folder exists. Shared by
/// `eval` and `record`.
pub(crate) fn read_protocol(
    config: &Path,
    policy: PolicyKind,
    checkpoint: Option<&Path>,
    run_protocol: impl Fn(&RunConfig) -> Result<ReproduceConfig>,
) -> Result<ReproduceConfig> {
    let text = crate::config_file::read_config_text(config)?;
    protocol_of(&text, config, policy, checkpoint, run_protocol)
}

/// [`read_protocol`] of a config already read (`text`, from `config`).
fn protocol_of(
    text: &str,
    config: &Path,
    policy: PolicyKind,
    checkpoint: Option<&Path>,
    run_protocol: impl Fn(&RunConfig) -> Result<ReproduceConfig>,
) -> Result<ReproduceConfig> {
    let text = text.to_string();
    let run_config = is_run_config(&text);
    let protocol = if run_config {
        run_protocol(&RunConfig::from_text(&text, config)?)?
    } else {
        crate::cmd::reproduce::parse(&text, config)?
    };
    if policy.is_learned() && checkpoint.is_none() && run_config {
        bail!(
            "--policy {} needs --checkpoint DIR (a folder written by `pherl train`)",
            policy.name()
        );
    }
    if checkpoint.is_some() && !policy.is_learned() {
        bail!(
            "--checkpoint is for the learned policies (irl, perl); --policy {} takes none",
            policy.name()
        );
    }
    if let Some(dir) = checkpoint
        && !dir.is_dir()
    {
        if dir.exists() {
            bail!(
                "--checkpoint {}: a file; give the folder `pherl train --out` wrote",
                dir.display()
            );
        }
        bail!("--checkpoint {}: no such folder", dir.display());
    }
    Ok(protocol)
}

fn is_run_config(text: &str) -> bool {
    #[derive(serde::Deserialize)]
    struct TopLevel {
        scenarios: Option<serde::de::IgnoredAny>,
    }
    let mut tolerant = serde_saphyr::Options::default();
    tolerant.non_finite_float_policy = serde_saphyr::NonFiniteFloatPolicy::PassThrough;
    tolerant.duplicate_keys = serde_saphyr::DuplicateKeyPolicy::LastWins;
    match serde_saphyr::from_str_with_options::<TopLevel>(text, tolerant) {
        Ok(t) => t.scenarios.is_none(),
        Err(_) => !text.lines().any(|l| l.starts_with("scenarios:")),
    }
}

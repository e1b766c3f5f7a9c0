//! `pherl eval CONFIG.yaml --policy builtin|heuristic|irl|perl`: one method on one
//! scenario under the evaluation protocol (seeds × trials, thesis §6.4), printed as a
//! table or, with `--json`, as one JSON object of `{metric: {mean, std, ...}}`.
//!
//! CONFIG is either a run config (`scenario:`, optional `learn:` and `eval:`; the
//! protocol defaults to 5 seeds × the 10-trial grid) or a reproduce config
//! (`scenarios:`; pick one with `--scenario` when it holds several).

use crate::progress::TermProgress;
use crate::run_config::RunConfig;
use anyhow::{Context, Result, bail};
use pherl_experiments::{PolicyKind, ReproduceConfig, eval};
use std::path::Path;

/// Arguments of `pherl eval`.
pub struct EvalArgs<'a> {
    pub config: &'a Path,
    pub policy: &'a str,
    pub checkpoint: Option<&'a Path>,
    pub scenario: Option<&'a str>,
    pub json: bool,
}

pub fn run(args: EvalArgs<'_>) -> Result<()> {
    let Some(policy) = PolicyKind::from_name(args.policy) else {
        bail!(
            "--policy must be one of builtin, heuristic, irl, perl; got `{}`",
            args.policy
        );
    };
    let run_config = is_run_config(args.config)?;
    let protocol = if run_config {
        RunConfig::read(args.config)?.to_protocol()?
    } else {
        ReproduceConfig::from_file(args.config)?
    };
    if policy.is_learned() && args.checkpoint.is_none() && run_config {
        bail!(
            "--policy {} needs --checkpoint DIR (a folder written by `pherl train`)",
            policy.name()
        );
    }
    if let Some(dir) = args.checkpoint
        && !dir.is_dir()
    {
        bail!("--checkpoint {}: no such folder", dir.display());
    }
    let summary = eval(
        &protocol,
        args.scenario,
        policy,
        args.checkpoint,
        &TermProgress::new(!args.json),
    )?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{summary}");
    }
    Ok(())
}

/// Whether `path` is a run config rather than a reproduce config (which has a top-level
/// `scenarios:`); a file that is not YAML is left for the real parser to report.
fn is_run_config(path: &Path) -> Result<bool> {
    #[derive(serde::Deserialize)]
    struct TopLevel {
        scenarios: Option<serde::de::IgnoredAny>,
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config file {}", path.display()))?;
    Ok(serde_saphyr::from_str::<TopLevel>(&text).map_or(true, |t| t.scenarios.is_none()))
}

//! `pherl reproduce CONFIG.yaml [--out DIR]`: the thesis's chapter-6 evaluation end to
//! end — trains what needs training (or reuses checkpoints), evaluates the four methods
//! on every scenario of the config, and writes `report.md`, raw CSV/JSON and plots.
//! An interrupted run resumes without redoing finished work; the output folder is locked
//! while it runs (one process per folder).

use crate::progress::TermProgress;
use anyhow::Result;
use pherl_experiments::{ExperimentError, ReproduceConfig, reproduce};
use std::path::{Path, PathBuf};

/// Parses and validates a reproduce config's `text`, read from `path`; every error names
/// the file (the parser's already do).
pub fn parse(text: &str, path: &Path) -> Result<ReproduceConfig> {
    let origin = path.display().to_string();
    ReproduceConfig::from_yaml_str(text, &origin).map_err(|e| match e {
        ExperimentError::Parse { path: ref p, .. } if *p == origin => e.into(),
        e => anyhow::anyhow!("{origin}: {e}"),
    })
}

/// The arguments of `pherl reproduce`.
#[derive(clap::Args)]
pub struct Args {
    /// A reproduce config (see configs/reproduce-quick.yaml).
    #[arg(default_value = "configs/reproduce-quick.yaml")]
    pub config: PathBuf,
    /// Output folder (default: the config's `output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: &Args) -> Result<()> {
    let config = &args.config;
    let cfg = parse(&crate::config_file::read_config_text(config)?, config)?;
    let out = args.out.clone().unwrap_or_else(|| cfg.output.clone());
    let _lock = crate::out_lock::lock_out_dir(&out, "reproduce")?;
    // Bars on a terminal (one per concurrent training); in logs, plain lines (each
    // concurrent training's prefixed `[scenario/method]`), throttled.
    let s = reproduce(&cfg, &out, &TermProgress::new(true))?;
    println!("{}", std::fs::read_to_string(&s.report).unwrap_or_default());
    println!(
        "{} runs ({} computed now, {} reused) in {:.1} s",
        s.runs_total,
        s.runs_computed,
        s.runs_total - s.runs_computed,
        s.wall_s
    );
    println!(
        "report: {}\nraw results: {}/results.csv, {}/results.json\nplots: {}/plots/",
        s.report.display(),
        out.display(),
        out.display(),
        out.display()
    );
    Ok(())
}

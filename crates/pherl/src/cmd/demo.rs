//! `pherl demo`: the pheromone field on its own (thesis §4.2, Algorithm 1 lines 12–20).
//!
//! A YAML file declares a zone graph, the field's parameters, the agents' features and a
//! schedule of deposits (how many agents report which feature values in which zone, from
//! which step). The command runs the field step by step and prints snapshots plus the
//! Gini index and Shannon entropy of the field (eq. 6.4, eq. 6.5) and their cumulative means
//! (§6.3). It knows nothing of traffic: any application's zones can be declared.

use crate::config_file::read_yaml;
use anyhow::{Context, Result, bail};
use pherl_pheromone::{
    Deposits, Feature, FeatureSet, Field, FieldConfig, GraphSpec, RunningMean, ZoneGraph, ZoneRef,
    ZonesSpec, field_entropy, field_gini,
};
use serde::Deserialize;
use std::path::PathBuf;

/// The demo description.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DemoConfig {
    /// Seed of the field's random initialisation.
    #[serde(default)]
    seed: u64,
    /// Number of steps to run (1..=100000).
    steps: u32,
    /// Print the whole field every this many steps (0: only at the end).
    #[serde(default)]
    show_every: u32,
    /// Zones and diffusion edges.
    graph: GraphSpec,
    /// Evaporation, diffusion, initialisation, rules.
    #[serde(default)]
    field: FieldConfig,
    /// The features every agent reports, with their bounds and signs (§4.2.5).
    features: Vec<Feature>,
    /// Deposit schedule.
    #[serde(default)]
    deposits: Vec<DepositPhase>,
}

/// From step `from` (inclusive) until `until` (exclusive, default: the end), `agents`
/// agents in `zone` report `features` each step.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DepositPhase {
    zone: ZoneRef,
    #[serde(default)]
    from: u32,
    until: Option<u32>,
    agents: u32,
    features: Vec<f32>,
}

/// The most zones a demo graph may declare (a field of this size takes a few MB).
const MAX_ZONES: usize = 1_000_000;
/// The most agents one deposit phase may declare, and all phases together.
const MAX_AGENTS_PER_PHASE: u32 = 100_000;
const MAX_AGENTS_TOTAL: u64 = 1_000_000;
/// The most feature values reported in one step (agents × features).
const MAX_REPORTED_VALUES: u64 = 10_000_000;

/// The arguments of `pherl demo`.
#[derive(clap::Args)]
pub struct Args {
    /// The demo description (see configs/field-demo.yaml).
    #[arg(default_value = "configs/field-demo.yaml")]
    pub config: PathBuf,
}

pub fn run(args: &Args) -> Result<()> {
    let path = args.config.as_path();
    let cfg: DemoConfig = read_yaml(path)?;
    if cfg.steps == 0 || cfg.steps > 100_000 {
        bail!(
            "{}: steps must be in 1..=100000, got {}",
            path.display(),
            cfg.steps
        );
    }
    // Sizes are checked before anything is allocated for them.
    let zones = match &cfg.graph.zones {
        ZonesSpec::Count(n) => *n,
        ZonesSpec::Labels(l) => l.len(),
    };
    if zones > MAX_ZONES {
        bail!(
            "{}: graph.zones must be at most {MAX_ZONES}, got {zones}",
            path.display()
        );
    }
    let mut total_agents = 0u64;
    for (i, p) in cfg.deposits.iter().enumerate() {
        if p.agents > MAX_AGENTS_PER_PHASE {
            bail!(
                "{}: deposits[{i}].agents must be at most {MAX_AGENTS_PER_PHASE}, got {}",
                path.display(),
                p.agents
            );
        }
        total_agents += u64::from(p.agents);
    }
    if total_agents > MAX_AGENTS_TOTAL {
        bail!(
            "{}: deposits: the agents of all phases must add up to at most \
             {MAX_AGENTS_TOTAL}, got {total_agents}",
            path.display()
        );
    }
    let reported = total_agents * cfg.features.len() as u64;
    if reported > MAX_REPORTED_VALUES {
        bail!(
            "{}: deposits × features: at most {MAX_REPORTED_VALUES} feature values a step, \
             got {total_agents} agents × {} features",
            path.display(),
            cfg.features.len()
        );
    }
    let graph = ZoneGraph::from_spec(&cfg.graph).context("graph")?;
    let features = FeatureSet::new(cfg.features).context("features")?;
    let mut phases = Vec::with_capacity(cfg.deposits.len());
    for (i, p) in cfg.deposits.iter().enumerate() {
        let zone = p
            .zone
            .resolve_in(&graph, &format!("deposits[{i}].zone"))
            .context("deposits")?;
        if let Some((j, v)) = p.features.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            bail!("deposits[{i}].features[{j}]: must be a finite number, got {v}");
        }
        if p.features.len() != features.len() {
            bail!(
                "deposits[{i}].features: expected {} values (one per feature), got {}",
                features.len(),
                p.features.len()
            );
        }
        if let Some(until) = p.until
            && until <= p.from
        {
            bail!(
                "deposits[{i}].until must be greater than from ({}), got {until}",
                p.from
            );
        }
        phases.push((zone.0, p));
    }
    let mut field = Field::new(graph, cfg.field, cfg.seed).context("field")?;

    println!("initial {field}");
    let mut zones: Vec<u32> = Vec::new();
    let mut values: Vec<f32> = Vec::new();
    let (mut gini_mean, mut entropy_mean) = (RunningMean::new(), RunningMean::new());
    println!(
        "{:>6} {:>7} {:>9} {:>8} {:>10}",
        "step", "agents", "gini", "entropy", "cum.gini"
    );
    for step in 0..cfg.steps {
        zones.clear();
        values.clear();
        for (zone, p) in &phases {
            if step >= p.from && p.until.is_none_or(|u| step < u) {
                for _ in 0..p.agents {
                    zones.push(*zone);
                    values.extend_from_slice(&p.features);
                }
            }
        }
        field.tick(Deposits::features(&features, &zones, &values))?;
        let g = field_gini(field.values())?;
        let h = field_entropy(field.values())?;
        let cg = gini_mean.push(g);
        entropy_mean.push(h);
        println!("{step:>6} {:>7} {g:>9.4} {h:>8.4} {cg:>10.4}", zones.len());
        if cfg.show_every > 0 && (step + 1) % cfg.show_every == 0 && step + 1 < cfg.steps {
            println!("after step {step}: {field}");
        }
    }
    println!("final {field}");
    println!(
        "cumulative mean over {} steps: gini {:.4}, entropy {:.4} bits",
        cfg.steps,
        gini_mean.mean().unwrap_or(f64::NAN),
        entropy_mean.mean().unwrap_or(f64::NAN)
    );
    Ok(())
}

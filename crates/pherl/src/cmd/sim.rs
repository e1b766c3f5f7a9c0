//! `pherl sim NETWORK.yaml [--routes ROU.rou.xml] [--tripinfo FILE] [--fcd FILE]`: a plain
//! simulation (the built-in driver, no agents) of a network description written by
//! `pherl sumo import` (or by hand), with SUMO's tripinfo and FCD outputs. Also the FCD of
//! one `pherl eval` episode ([`eval_fcd`]).

use anyhow::{Context, Result, bail};
use pherl_env::{MultiAgentEnv, StepOut, make_env};
use pherl_experiments::policies::{
    AnyPolicy, BuiltinPolicy, EvalPolicy, HeuristicPolicy, load_learned,
};
use pherl_experiments::{PolicyKind, ReproduceConfig};
use pherl_sumo::fcd::FcdWriter;
use pherl_sumo::netfile::NetworkFile;
use pherl_sumo::{Episode, import, run, tripinfo};
use pherl_traffic::{JunctionControl, LaneChangeModel, SimConfig};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Arguments of `pherl sim`.
pub struct SimArgs {
    pub network: PathBuf,
    pub routes: Option<PathBuf>,
    pub tripinfo: Option<PathBuf>,
    pub fcd: Option<PathBuf>,
    pub seed: u64,
    pub sigma: Option<f64>,
    pub end: f64,
    pub step_length: f64,
}

fn create(p: &Path) -> Result<BufWriter<std::fs::File>> {
    Ok(BufWriter::new(std::fs::File::create(p).with_context(
        || format!("cannot write {}", p.display()),
    )?))
}

pub fn run(a: SimArgs) -> Result<()> {
    let text = crate::config_file::read_data_text(&a.network, "network")?;
    let name = a.network.display().to_string();
    let mut file = NetworkFile::from_yaml(&name, &text)?;
    if let Some(r) = &a.routes {
        let t = crate::config_file::read_data_text(r, "routes file")?;
        for w in import::import_routes(&r.display().to_string(), &t, &mut file)? {
            eprintln!("warning: {w}");
        }
    }
    let built = file.build()?;
    if built.demand.is_empty() {
        bail!("{name} has no vehicles: add `vehicles:`/`flows:` or pass --routes ROU.rou.xml");
    }
    if !(a.step_length > 0.0 && a.step_length <= 10.0) {
        bail!("--step-length must be in (0, 10] s, got {}", a.step_length);
    }
    if !(a.end.is_finite() && a.end > 0.0) {
        bail!("--end must be > 0 s, got {}", a.end);
    }
    // A bound on the steps, not on either flag alone: `--step-length 1e-9` ran for hours
    // without a word.
    const MAX_STEPS: f64 = 1e8;
    if a.end / a.step_length > MAX_STEPS {
        bail!(
            "--end / --step-length must be at most {MAX_STEPS:e} steps, got {} / {} = {:e}",
            a.end,
            a.step_length,
            (a.end / a.step_length).ceil()
        );
    }
    let mut config = SimConfig {
        step_length: a.step_length,
        seed: a.seed,
        lane_change_model: LaneChangeModel::Builtin,
        junction_control: JunctionControl::Builtin(file.right_of_way),
        ..SimConfig::default()
    };
    if let Some(s) = a.sigma {
        config.sigma = s;
    }
    let mut demand = built.demand;
    if let Some(s) = a.sigma {
        for t in &mut demand.types {
            t.sigma = Some(s);
        }
    }
    let ep = Episode {
        name: a
            .network
            .file_stem()
            .map_or("network".into(), |s| s.to_string_lossy().into_owned()),
        seed: a.seed,
        network: built.network,
        demand,
        config,
        max_steps: (a.end / a.step_length).ceil() as u64,
    };
    let mut fcd = match &a.fcd {
        Some(p) => Some(create(p)?),
        None => None,
    };
    let r = run::run_episode(
        &ep,
        Some(&built.vehicle_names),
        fcd.as_mut().map(|w| w as &mut dyn std::io::Write),
    )?;
    if let Some(p) = &a.tripinfo {
        let mut trips = r.trips.clone();
        trips.sort_by(|x, y| {
            x.arrival
                .unwrap_or(f64::INFINITY)
                .total_cmp(&y.arrival.unwrap_or(f64::INFINITY))
        });
        std::fs::write(p, tripinfo::write(&trips, "pherl sim"))
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    let arrived = r.trips.iter().filter(|t| t.arrival.is_some()).count();
    println!(
        "{}: {} vehicles, {} inserted, {} arrived by t = {} s ({} steps); {} lane changes, {} collisions",
        ep.name,
        r.vehicles,
        r.trips.len(),
        arrived,
        r.end_time,
        r.steps,
        r.lane_changes,
        r.collisions
    );
    Ok(())
}

/// Writes the FCD of one episode of `pherl eval`: the protocol's first seed and first
/// trial, under `policy`.
pub fn eval_fcd(
    protocol: &ReproduceConfig,
    scenario: Option<&str>,
    policy: PolicyKind,
    checkpoint: Option<&Path>,
    path: &Path,
) -> Result<(u64, usize)> {
    let plan = protocol.plan(scenario)?;
    let base = policy.scenario_config(&plan.scenario);
    let cfg = match plan.trials.first() {
        Some(t) => t.apply(&base),
        None => base,
    };
    let mut env = make_env(&cfg)?;
    let mut pol: AnyPolicy = match policy {
        PolicyKind::Builtin => AnyPolicy::Builtin(BuiltinPolicy),
        PolicyKind::Heuristic => AnyPolicy::Heuristic(HeuristicPolicy),
        PolicyKind::Neutral => AnyPolicy::Neutral(pherl_experiments::policies::NeutralPolicy),
        PolicyKind::Irl | PolicyKind::Perl => {
            let Some(dir) = checkpoint else {
                bail!("--fcd with --policy {} needs --checkpoint", policy.name());
            };
            let id = cfg.scenario_id();
            AnyPolicy::Learned(Box::new(load_learned(
                dir,
                env.spec(),
                &id,
                &plan.name,
                policy,
            )?))
        }
    };
    let seed = pherl_experiments::runner::run_seed(protocol.seeds.first().copied().unwrap_or(0), 0);
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    env.reset(seed, &mut out);
    let mut w = FcdWriter::new(create(path)?, env.sim(), None)
        .with_context(|| format!("cannot write {}", path.display()))?;
    while !out.episode_done && out.step < spec.max_steps {
        pol.act(&spec, &out, &mut actions);
        env.step(&actions, &mut out);
        w.timestep(env.sim())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    w.finish()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok((seed, out.step as usize))
}

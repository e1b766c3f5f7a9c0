//! `pherl sim INPUT [--routes ROU.rou.xml] [--tripinfo FILE] [--fcd FILE]`: a plain
//! simulation (the built-in driver, no agents) with SUMO's tripinfo and FCD outputs, of
//! - a network description written by `pherl sumo import` (or by hand, YAML);
//! - a SUMO network (`.net.xml`) with its demand from `--routes`;
//! - a SUMO configuration (`.sumocfg`): its network, additional and route files (read in
//!   that order, as SUMO loads them) and its `begin`/`end`/`step-length`, which
//!   `--end`/`--step-length` given on the command line override. Vehicles departing
//!   before `begin` are dropped, as SUMO drops them; the run goes from `begin` to `end`.
//!
//! Also the FCD of one `pherl eval` episode ([`eval_fcd`]).

use crate::paths::{Files, opt};
use anyhow::{Context, Result, bail};
use pherl_env::{MultiAgentEnv, StepOut, make_env};
use pherl_experiments::policies::{
    AnyPolicy, BuiltinPolicy, EvalPolicy, HeuristicPolicy, load_learned,
};
use pherl_experiments::{PolicyKind, ReproduceConfig};
use pherl_sumo::fcd::FcdWriter;
use pherl_sumo::netfile::NetworkFile;
use pherl_sumo::routes::RouteReader;
use pherl_sumo::{Episode, import, run, sumocfg, tripinfo};
use pherl_traffic::{JunctionControl, LaneChangeModel, SimConfig};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The arguments of `pherl sim` (also built by `pherl sumo compare` and the signals
/// scenario's loader).
#[derive(clap::Args)]
pub struct Args {
    /// Network description YAML, SUMO network (.net.xml) or SUMO configuration
    /// (.sumocfg: its network, route and additional files, begin/end/step-length).
    pub network: PathBuf,
    /// SUMO routes (.rou.xml) to run on it, added to the input's own demand.
    #[arg(long)]
    pub routes: Option<PathBuf>,
    /// Write per-vehicle trips in SUMO's tripinfo layout.
    #[arg(long)]
    pub tripinfo: Option<PathBuf>,
    /// Write SUMO's fcd-export XML.
    #[arg(long)]
    pub fcd: Option<PathBuf>,
    /// Simulator seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Krauss dawdling of every vehicle type (default: each type's own).
    #[arg(long)]
    pub sigma: Option<f64>,
    /// End of the simulation (s) [default: the sumocfg's end, else 3600].
    #[arg(long)]
    pub end: Option<f64>,
    /// Step length (s) [default: the sumocfg's step-length, else 1].
    #[arg(long)]
    pub step_length: Option<f64>,
}

impl Args {
    /// `(what it is, path)` of the files it reads and of those it writes.
    pub fn files(&self) -> (Files<'_>, Files<'_>) {
        (
            std::iter::once(("the network", self.network.as_path()))
                .chain(opt("--routes", &self.routes))
                .collect(),
            opt("--tripinfo", &self.tripinfo)
                .into_iter()
                .chain(opt("--fcd", &self.fcd))
                .collect(),
        )
    }
}

/// What `pherl sim` runs: the description with its demand, and the time frame.
pub struct Loaded {
    /// The sumocfg's `begin` (s; 0 without one): the clock starts there.
    pub begin: f64,
    pub file: NetworkFile,
    /// SUMO's `time-to-teleport`: the sumocfg's (off if <= 0), else SUMO's 300 s.
    pub time_to_teleport: Option<f64>,
    pub end: f64,
    pub step_length: f64,
    pub warnings: Vec<String>,
}

/// SUMO's default `time-to-teleport` (s).
pub const SUMO_TIME_TO_TELEPORT: f64 = 300.0;

fn is_sumocfg(p: &Path) -> bool {
    p.extension().is_some_and(|e| e == "sumocfg")
}

fn is_net_xml(p: &Path) -> bool {
    p.file_name()
        .is_some_and(|n| n.to_string_lossy().ends_with(".net.xml"))
}

/// Reads a YAML description, a `.net.xml` or a `.sumocfg` and its demand (`routes`:
/// one more routes file), as [`Args`] say; `seed` draws the random flows.
pub fn load(
    input: &Path,
    routes: Option<&Path>,
    seed: u64,
    end: Option<f64>,
    step_length: Option<f64>,
) -> Result<Loaded> {
    let name = input.display().to_string();
    let mut warnings = Vec::new();
    let mut demand: Vec<PathBuf> = Vec::new();
    let (mut file, cfg) = if is_sumocfg(input) {
        let text = crate::config_file::read_data_text(input, "SUMO configuration")?;
        let dir = input.parent().unwrap_or(Path::new("."));
        let cfg = sumocfg::read_sumocfg(&name, &text, dir)?;
        warnings.extend(cfg.warnings.iter().cloned());
        let t = crate::config_file::read_data_text(&cfg.net, "network")?;
        let imp = import::import_net(&cfg.net.display().to_string(), &t)?;
        warnings.extend(imp.warnings);
        demand.extend(cfg.additional.iter().cloned());
        demand.extend(cfg.routes.iter().cloned());
        (imp.file, Some(cfg))
    } else if is_net_xml(input) {
        let t = crate::config_file::read_data_text(input, "network")?;
        let imp = import::import_net(&name, &t)?;
        warnings.extend(imp.warnings);
        (imp.file, None)
    } else {
        let text = crate::config_file::read_data_text(input, "network")?;
        (NetworkFile::from_yaml(&name, &text)?, None)
    };
    demand.extend(routes.map(Path::to_path_buf));
    let end = end.or(cfg.as_ref().and_then(|c| c.end)).unwrap_or(3600.0);
    let step_length = step_length
        .or(cfg.as_ref().and_then(|c| c.step_length))
        .unwrap_or(1.0);
    if !demand.is_empty() {
        let mut reader = RouteReader::new(&file)?.seed(seed).end(end);
        for r in &demand {
            let t = crate::config_file::read_data_text(r, "routes file")?;
            warnings.extend(reader.read(&r.display().to_string(), &t, &mut file)?);
        }
    }
    let begin = cfg.as_ref().and_then(|c| c.begin).unwrap_or(0.0);
    if !(begin.is_finite() && begin >= 0.0) {
        bail!("the configuration's begin must be a finite time >= 0 s, got {begin}");
    }
    file.vehicles.retain(|v| v.depart >= begin);
    let time_to_teleport = match cfg.as_ref().and_then(|c| c.time_to_teleport) {
        Some(t) if t <= 0.0 => None,
        Some(t) => Some(t),
        None => Some(SUMO_TIME_TO_TELEPORT),
    };
    Ok(Loaded {
        begin,
        file,
        time_to_teleport,
        end,
        step_length,
        warnings,
    })
}

fn create(p: &Path) -> Result<BufWriter<std::fs::File>> {
    Ok(BufWriter::new(std::fs::File::create(p).with_context(
        || format!("cannot write {}", p.display()),
    )?))
}

/// The episode `pherl sim` runs for `a` (its outputs aside), the vehicles' names, and
/// the warnings of the import.
pub fn episode(a: &Args) -> Result<(Episode, Vec<String>, Vec<String>)> {
    let name = a.network.display().to_string();
    let l = load(
        &a.network,
        a.routes.as_deref(),
        a.seed,
        a.end,
        a.step_length,
    )?;
    let (file, end, step_length, time_to_teleport) =
        (l.file, l.end, l.step_length, l.time_to_teleport);
    let built = file.build()?;
    if built.demand.is_empty() {
        bail!(
            "{name} has no vehicles: add `vehicles:`/`flows:` (YAML), route-files (.sumocfg) or pass --routes ROU.rou.xml"
        );
    }
    if !(step_length > 0.0 && step_length <= 10.0) {
        bail!("--step-length must be in (0, 10] s, got {}", step_length);
    }
    if !(end.is_finite() && end > 0.0) {
        bail!("--end must be > 0 s, got {}", end);
    }
    let begin = l.begin;
    if end <= begin {
        bail!("--end must be after the configuration's begin ({begin} s), got {end}");
    }
    // A bound on the steps, not on either flag alone: `--step-length 1e-9` ran for hours
    // without a word.
    const MAX_STEPS: f64 = 1e8;
    if (end - begin) / step_length > MAX_STEPS {
        bail!(
            "(--end - begin) / --step-length must be at most {MAX_STEPS:e} steps, got {} / {} = {:e}",
            end - begin,
            step_length,
            ((end - begin) / step_length).ceil()
        );
    }
    let mut config = SimConfig {
        step_length,
        seed: a.seed,
        lane_change_model: LaneChangeModel::Builtin,
        junction_control: JunctionControl::Builtin(file.right_of_way),
        time_to_teleport,
        begin,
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
        name: a.network.file_name().map_or("network".into(), |s| {
            let s = s.to_string_lossy();
            s.split('.').next().unwrap_or(&s).to_string()
        }),
        seed: a.seed,
        network: built.network,
        demand,
        config,
        max_steps: ((end - begin) / step_length).ceil() as u64,
    };
    Ok((ep, built.vehicle_names, l.warnings))
}

pub fn run(a: Args) -> Result<()> {
    let (ep, names, warnings) = episode(&a)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let mut fcd = match &a.fcd {
        Some(p) => Some(create(p)?),
        None => None,
    };
    let r = run::run_episode(
        &ep,
        Some(&names),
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
        PolicyKind::BestRule => AnyPolicy::Rule(pherl_experiments::rules::RulePolicy(
            pherl_experiments::rules::plan_rule(plan, None, false)?.rule,
        )),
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

//! pherl's built-in driver against real SUMO on the same episode: the same geometry
//! (exported plain XML built by netconvert), the same departure schedule, lanes and depart
//! speeds, the same vehicle parameters; blockages as lane closures on SUMO's side.
//!
//! Per seed: [`crate::Episode::from_scenario`], [`crate::export::export`], `netconvert`,
//! `sumo -c`, then pherl's run of the same episode ([`crate::run::run_episode`]); the
//! metrics of both runs ([`METRICS`]) are averaged over the seeds and shown with the ratio
//! pherl / SUMO.
//!
//! Metric definitions, identical on both sides (from tripinfo, lane-change output, FCD
//! and statistics on SUMO's side; from pherl's trip records and its own speed trace on
//! pherl's):
//! - `last_arrival`: the latest arrival time (s);
//! - `mean_trip_duration`: mean of arrival − insertion over arrived vehicles (s);
//! - `mean_depart_delay`: mean of insertion − scheduled departure over inserted vehicles (s);
//! - `mean_waiting_time`: mean time at speed ≤ 0.1 m/s per inserted vehicle (s);
//! - `stops_per_vehicle`: mean number of halts per inserted vehicle;
//! - `lane_changes_per_run`;
//! - `hard_decelerations_per_run`: vehicle-steps braking harder than the type's `decel`
//!   (speed drop between consecutive FCD timesteps on SUMO's side);
//! - `collisions`, `teleports` (SUMO's statistics; pherl: overlapping pairs, and its
//!   teleports under `SimConfig::time_to_teleport`);
//! - `arrived_fraction`: arrived / vehicles in the demand.
//!
//! On a SUMO configuration ([`compare_sumocfg`]) SUMO runs the `.sumocfg` itself and
//! pherl the same network and demand files ([`SUMOCFG_METRICS`], from tripinfo and
//! statistics): arrived vehicles, the means of duration, waitingTime, timeLoss and
//! departDelay, and teleports.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use pherl_env::ScenarioConfig;
use serde::Serialize;

use crate::Episode;
use crate::error::{Result, SumoError};
use crate::export::{build_net, export};
use crate::run::{RunResult, run_episode};
use crate::tripinfo::{TripInfo, count_lane_changes, read, read_statistics};

/// The metrics compared, in display order: (key, label).
pub const METRICS: [(&str, &str); 10] = [
    ("last_arrival", "last arrival (s)"),
    (
        "mean_trip_duration",
        "mean trip duration from insertion (s)",
    ),
    ("mean_depart_delay", "mean depart delay (s)"),
    (
        "mean_waiting_time",
        "mean waiting time, speed <= 0.1 m/s (s)",
    ),
    ("stops_per_vehicle", "stops per vehicle"),
    ("lane_changes_per_run", "lane changes per run"),
    (
        "hard_decelerations_per_run",
        "decelerations harder than decel per run",
    ),
    ("collisions", "collisions per run"),
    ("teleports", "teleports per run"),
    ("arrived_fraction", "arrived / vehicles"),
];

/// The metrics of a comparison on a SUMO configuration ([`compare_sumocfg`]), in
/// display order: (key, label). `arrived` counts vehicles arrived by the end; the
/// means are over tripinfo's vehicles (duration: over arrived ones).
pub const SUMOCFG_METRICS: [(&str, &str); 6] = [
    ("arrived", "arrived vehicles"),
    ("mean_trip_duration", "mean duration, arrived (s)"),
    ("mean_waiting_time", "mean waitingTime (s)"),
    ("mean_time_loss", "mean timeLoss (s)"),
    ("mean_depart_delay", "mean departDelay (s)"),
    ("teleports", "teleports per run"),
];

fn label(key: &str) -> &str {
    METRICS
        .iter()
        .chain(SUMOCFG_METRICS.iter())
        .find(|m| m.0 == key)
        .map_or(key, |m| m.1)
}

/// One simulator's run, reduced to the counters the metrics need.
#[derive(Clone, Debug)]
pub struct SideRun {
    /// Trips of inserted vehicles.
    pub trips: Vec<TripInfo>,
    /// Vehicles in the demand.
    pub vehicles: usize,
    /// Lane changes.
    pub lane_changes: u64,
    /// Vehicle-steps braking harder than decel.
    pub hard_decelerations: u64,
    /// Largest deceleration (m/s²).
    pub worst_deceleration: f64,
    /// Collisions.
    pub collisions: u64,
    /// Teleports.
    pub teleports: u64,
}

impl From<RunResult> for SideRun {
    fn from(r: RunResult) -> Self {
        SideRun {
            trips: r.trips,
            vehicles: r.vehicles,
            lane_changes: r.lane_changes,
            hard_decelerations: r.hard_decelerations,
            worst_deceleration: r.worst_deceleration,
            collisions: r.collisions,
            teleports: r.teleports,
        }
    }
}

fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

impl SideRun {
    /// The value of metric `key` (see [`METRICS`]); NaN where undefined.
    pub fn metric(&self, key: &str) -> f64 {
        let arrived = || self.trips.iter().filter(|t| t.arrival.is_some());
        match key {
            "last_arrival" => arrived().filter_map(|t| t.arrival).fold(f64::NAN, f64::max),
            "mean_trip_duration" => mean(arrived().map(|t| t.duration)),
            "mean_depart_delay" => mean(self.trips.iter().map(|t| t.depart_delay)),
            "mean_waiting_time" => mean(self.trips.iter().map(|t| t.waiting_time)),
            "stops_per_vehicle" => mean(self.trips.iter().map(|t| f64::from(t.waiting_count))),
            "lane_changes_per_run" => self.lane_changes as f64,
            "hard_decelerations_per_run" => self.hard_decelerations as f64,
            "collisions" => self.collisions as f64,
            "teleports" => self.teleports as f64,
            "arrived_fraction" => arrived().count() as f64 / self.vehicles.max(1) as f64,
            "arrived" => arrived().count() as f64,
            "mean_time_loss" => mean(self.trips.iter().map(|t| t.time_loss)),
            _ => f64::NAN,
        }
    }
}

/// One row per metric of `metrics`: the means over the runs of each side and their
/// ratio.
fn rows_of(metrics: &[(&str, &str)], runs: &[(SideRun, SideRun)]) -> Vec<Row> {
    metrics
        .iter()
        .map(|(k, _)| {
            let p = mean(runs.iter().map(|r| r.0.metric(k)));
            let s = mean(runs.iter().map(|r| r.1.metric(k)));
            Row {
                metric: k.to_string(),
                pherl: finite(p),
                sumo: finite(s),
                ratio: ratio(p, s),
            }
        })
        .collect()
}

/// Where and how to run SUMO.
#[derive(Clone, Debug, Default)]
pub struct CompareOptions {
    /// `sumo` binary (or its folder); default: PATH, then `$SUMO_HOME/bin`.
    pub sumo: Option<PathBuf>,
    /// Keep the exported files and SUMO's outputs here (one folder per seed), with the
    /// built-in driver's run of the same episode beside them (`pherl.tripinfo.xml`,
    /// `pherl.fcd.xml`); default: a temporary folder, removed afterwards.
    pub keep: Option<PathBuf>,
}

/// Runs pherl's built-in driver on `ep` and keeps its outputs beside SUMO's in `dir`,
/// in SUMO's layouts and with SUMO's vehicle ids (the demand index), so that the two can
/// be compared vehicle by vehicle: `pherl.tripinfo.xml` and `pherl.fcd.xml`.
fn keep_pherl_run(ep: &Episode, dir: &Path) -> Result<SideRun> {
    let mut fcd = Vec::new();
    let r = run_episode(ep, None, Some(&mut fcd))?;
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| SumoError::io(path.clone(), e))
    };
    write("pherl.fcd.xml", &fcd)?;
    write(
        "pherl.tripinfo.xml",
        crate::tripinfo::write(&r.trips, "pherl").as_bytes(),
    )?;
    Ok(r.into())
}

/// Runs SUMO on an exported episode in `dir`.
pub fn run_sumo(ep: &Episode, dir: &Path, sumo: &Path, netconvert: &Path) -> Result<SideRun> {
    let files = export(ep, dir, &ep.name)?;
    build_net(&files, netconvert)?;
    crate::tools::run(sumo, &["-c", &files.file("sumocfg")], dir)?;
    let read_file = |ext: &str| -> Result<(String, String)> {
        let p = files.path(ext);
        let t = std::fs::read_to_string(&p).map_err(|e| SumoError::io(&p, e))?;
        Ok((p.display().to_string(), t))
    };
    let (n, t) = read_file("tripinfo.xml")?;
    let trips = read(&n, &t)?;
    let (n, t) = read_file("lanechange.xml")?;
    let lane_changes = count_lane_changes(&n, &t)?;
    let (n, t) = read_file("stats.xml")?;
    let (collisions, teleports) = read_statistics(&n, &t)?;
    let (n, t) = read_file("fcd.xml")?;
    let types = &ep.demand.types;
    let decel = |ty: &str| -> f64 {
        let i = if ty == "pherl" {
            0
        } else {
            ty.strip_prefix("pherl")
                .and_then(|s| s.parse().ok())
                .unwrap_or(0)
        };
        types.get(i).map_or(f64::INFINITY, |t| t.decel)
    };
    let (hard, worst) = crate::fcd::hard_decelerations(&n, &t, &decel)?;
    Ok(SideRun {
        trips,
        vehicles: ep.demand.departures.len(),
        lane_changes,
        hard_decelerations: hard,
        worst_deceleration: worst,
        collisions,
        teleports,
    })
}

/// One compared metric: means over the seeds and the ratio pherl / SUMO.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Metric key (see [`METRICS`]).
    pub metric: String,
    /// pherl's value.
    pub pherl: Option<f64>,
    /// SUMO's value.
    pub sumo: Option<f64>,
    /// pherl / SUMO (1 when both are 0; none when SUMO's is 0 and pherl's is not).
    pub ratio: Option<f64>,
}

/// A whole comparison.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// Scenario kind.
    pub scenario: String,
    /// Episode seeds compared.
    pub seeds: Vec<u64>,
    /// SUMO's version line.
    pub sumo_version: String,
    /// Per seed: (pherl, SUMO).
    pub runs: Vec<(SideRun, SideRun)>,
    /// Averages and ratios.
    pub rows: Vec<Row>,
    /// What cannot be matched.
    pub notes: Vec<String>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Ratio a / b as in [`Row::ratio`].
pub fn ratio(a: f64, b: f64) -> Option<f64> {
    if !(a.is_finite() && b.is_finite()) {
        None
    } else if b == 0.0 {
        (a == 0.0).then_some(1.0)
    } else {
        Some(a / b)
    }
}

/// The first line of `sumo --version` (empty if it cannot be read).
fn sumo_version(sumo: &Path) -> String {
    crate::tools::run(sumo, &["--version"], Path::new("."))
        .map(|v| v.lines().next().unwrap_or("").trim().to_string())
        .unwrap_or_default()
}

/// The folder a comparison works in: `opts.keep`, else a temporary one unique per call
/// (comparisons may run in parallel threads of one process), named `PREFIX-PID-K`.
fn work_dir(opts: &CompareOptions, prefix: &str) -> PathBuf {
    match &opts.keep {
        Some(k) => k.clone(),
        None => {
            static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
            let k = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            std::env::temp_dir().join(format!("{prefix}-{}-{k}", std::process::id()))
        }
    }
}

/// Compares pherl and SUMO on scenario `cfg` for each of `seeds`.
pub fn compare(cfg: &ScenarioConfig, seeds: &[u64], opts: &CompareOptions) -> Result<Comparison> {
    if seeds.is_empty() {
        return Err(SumoError::Other("no seeds to compare".into()));
    }
    let sumo = crate::tools::find("sumo", opts.sumo.as_deref())?;
    let netconvert = crate::tools::find_netconvert(opts.sumo.as_deref())?;
    let version = sumo_version(&sumo);
    let base = work_dir(opts, "pherl-sumo-compare");
    let mut runs = Vec::new();
    let mut notes = Vec::new();
    let mut scenario = String::new();
    let result = (|| -> Result<()> {
        for &seed in seeds {
            let ep = Episode::from_scenario(cfg, seed)?;
            scenario = ep.name.clone();
            for n in crate::export::notes(&ep) {
                if !notes.contains(&n) {
                    notes.push(n);
                }
            }
            let dir = base.join(format!("seed{seed}"));
            let s = run_sumo(&ep, &dir, &sumo, &netconvert)?;
            let p: SideRun = if opts.keep.is_some() {
                keep_pherl_run(&ep, &dir)?
            } else {
                run_episode(&ep, None, None)?.into()
            };
            runs.push((p, s));
        }
        Ok(())
    })();
    if opts.keep.is_none() {
        let _ = std::fs::remove_dir_all(&base);
    }
    result?;
    let rows = rows_of(&METRICS, &runs);
    Ok(Comparison {
        scenario,
        seeds: seeds.to_vec(),
        sumo_version: version,
        runs,
        rows,
        notes,
    })
}

/// Runs real SUMO on the configuration `cfg` with `--seed seed`, its tripinfo (with the
/// unfinished vehicles) and statistics written into `dir`. A TraCI port the file asks
/// for is turned off (`--remote-port 0`): SUMO would wait for a client for ever.
pub fn run_sumocfg(sumo: &Path, cfg: &Path, seed: u64, dir: &Path) -> Result<SideRun> {
    std::fs::create_dir_all(dir).map_err(|e| SumoError::io(dir, e))?;
    let cfg = std::path::absolute(cfg).map_err(|e| SumoError::io(cfg, e))?;
    let dir = std::path::absolute(dir).map_err(|e| SumoError::io(dir, e))?;
    let trip = dir.join("tripinfo.xml");
    let stats = dir.join("stats.xml");
    let seed_s = seed.to_string();
    crate::tools::run(
        sumo,
        &[
            "-c",
            &cfg.display().to_string(),
            "--seed",
            &seed_s,
            "--tripinfo-output",
            &trip.display().to_string(),
            "--tripinfo-output.write-unfinished",
            "--statistic-output",
            &stats.display().to_string(),
            "--no-step-log",
            "--remote-port",
            "0",
        ],
        &dir,
    )?;
    let read_file = |p: &Path| -> Result<(String, String)> {
        let t = std::fs::read_to_string(p).map_err(|e| SumoError::io(p, e))?;
        Ok((p.display().to_string(), t))
    };
    let (n, t) = read_file(&trip)?;
    let trips = read(&n, &t)?;
    let (n, t) = read_file(&stats)?;
    let (collisions, teleports) = read_statistics(&n, &t)?;
    let f = crate::xml::parse(&n, &t)?;
    let loaded = f
        .doc
        .descendants()
        .find(|x| x.is_element() && x.tag_name().name() == "vehicles")
        .and_then(|x| x.attribute("loaded"))
        .and_then(|v| v.parse::<usize>().ok())
        .unwrap_or(trips.len());
    Ok(SideRun {
        trips,
        vehicles: loaded,
        lane_changes: 0,
        hard_decelerations: 0,
        worst_deceleration: 0.0,
        collisions,
        teleports,
    })
}

/// Compares pherl and real SUMO on the SUMO configuration `cfg` for each of `seeds`:
/// SUMO runs it as given (`sumo -c`, [`run_sumocfg`]); `pherl(seed, dir)` runs pherl on
/// the same files (with `dir` set where `opts.keep` asks its outputs kept). Metrics:
/// [`SUMOCFG_METRICS`].
pub fn compare_sumocfg(
    cfg: &Path,
    seeds: &[u64],
    opts: &CompareOptions,
    pherl: &mut dyn FnMut(u64, Option<&Path>) -> Result<SideRun>,
) -> Result<Comparison> {
    if seeds.is_empty() {
        return Err(SumoError::Other("no seeds to compare".into()));
    }
    let sumo = crate::tools::find("sumo", opts.sumo.as_deref())?;
    let version = sumo_version(&sumo);
    let base = work_dir(opts, "pherl-sumocfg-compare");
    let mut runs = Vec::new();
    let result = (|| -> Result<()> {
        for &seed in seeds {
            let dir = base.join(format!("seed{seed}"));
            let s = run_sumocfg(&sumo, cfg, seed, &dir)?;
            let p = pherl(seed, opts.keep.as_ref().map(|_| dir.as_path()))?;
            runs.push((p, s));
        }
        Ok(())
    })();
    if opts.keep.is_none() {
        let _ = std::fs::remove_dir_all(&base);
    }
    result?;
    let rows = rows_of(&SUMOCFG_METRICS, &runs);
    Ok(Comparison {
        scenario: cfg.display().to_string(),
        seeds: seeds.to_vec(),
        sumo_version: version,
        runs,
        rows,
        notes: vec!["both teleport a lane's front vehicle stuck longer than time-to-teleport (300 s unless the sumocfg sets it); SUMO also from inside junctions, pherl from road lanes only".into()],
    })
}

impl Comparison {
    /// One JSON object per metric, one per line.
    pub fn to_json_lines(&self) -> String {
        let mut s = String::new();
        for r in &self.rows {
            s.push_str(&serde_json::to_string(r).expect("plain data"));
            s.push('\n');
        }
        s
    }
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let opt = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2}"));
        let mut s = String::new();
        let _ = writeln!(
            s,
            "pherl (built-in driver) vs {} on `{}`, {} seed(s) {:?}, mean over seeds",
            if self.sumo_version.is_empty() {
                "SUMO"
            } else {
                &self.sumo_version
            },
            self.scenario,
            self.seeds.len(),
            self.seeds
        );
        let _ = writeln!(
            s,
            "{:<42} {:>10} {:>10} {:>11}",
            "metric", "pherl", "SUMO", "pherl/SUMO"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<42} {:>10} {:>10} {:>11}",
                label(&r.metric),
                opt(r.pherl),
                opt(r.sumo),
                opt(r.ratio)
            );
        }
        if !self.notes.is_empty() {
            let _ = writeln!(s, "not matched:");
            for n in &self.notes {
                let _ = writeln!(s, "- {n}");
            }
        }
        f.write_str(&s)
    }
}

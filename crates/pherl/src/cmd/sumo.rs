//! `pherl sumo export|import|compare`: the bridge to SUMO (crate `pherl-sumo`).
//!
//! - `export CONFIG --out DIR [--seed S] [--trial vehicles=N,depart_speed=V]`: one
//!   episode of a scenario as SUMO plain XML, routes, lane closures and a `.sumocfg`;
//!   runs nothing (prints the commands that do).
//! - `import NET.net.xml [--routes ROU.rou.xml] --out network.yaml`: a SUMO network
//!   (and demand, trips routed) as pherl's network description, for `pherl sim`.
//! - `compare CONFIG [--seeds N] [--trial ...] [--sumo PATH] [--keep DIR] [--json]`:
//!   real SUMO and pherl's built-in driver on the same episodes, side by side.
//! - `compare FILE.sumocfg [--seeds N] [--sumo PATH] [--keep DIR] [--json]`: real SUMO
//!   runs the configuration as given (`--seed S`), pherl the same files as `pherl sim
//!   FILE.sumocfg --seed S` does, for S in 0..N.

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use pherl_env::ScenarioConfig;
use pherl_sumo::{Episode, compare, export, import};
use std::path::{Path, PathBuf};

use crate::paths::{Files, opt};
use crate::run_config::RunConfig;

/// What to do.
#[derive(Subcommand)]
pub enum SumoWhat {
    /// Write one episode of a scenario for SUMO: plain XML (.nod/.edg/.con.xml) for
    /// netconvert, .rou.xml, the blockage as a lane closure (.add.xml) and a .sumocfg.
    Export {
        /// Run config with a `scenario:` section (e.g. configs/highway.yaml).
        config: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Episode seed (blockage, depart lanes, simulator seed), as `pherl eval` uses.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Demand override: `vehicles=N,depart_speed=V` (either or both; vehicles per
        /// flow at junctions).
        #[arg(long)]
        trial: Option<String>,
        /// File stem (default: the scenario kind).
        #[arg(long)]
        name: Option<String>,
    },
    /// Read a SUMO network (and demand) into pherl's network description (YAML).
    Import {
        /// The SUMO network.
        net: PathBuf,
        /// SUMO routes: vTypes, routes, vehicles, trips and flows (trips and from/to
        /// flows are routed here; random flows need a seed: `pherl sim --seed`).
        #[arg(long)]
        routes: Option<PathBuf>,
        /// Output YAML.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run real SUMO and pherl's built-in driver on the same episodes and print the
    /// metrics side by side with ratios pherl/SUMO.
    Compare {
        /// Run config with a `scenario:` section, or a SUMO configuration (.sumocfg) run
        /// as given by SUMO and as `pherl sim` reads it by pherl.
        config: PathBuf,
        /// Episode seeds 0..N.
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        /// Demand override: `vehicles=N,depart_speed=V`.
        #[arg(long)]
        trial: Option<String>,
        /// Scenario override: `sigma=S` (Krauss dawdling of both sides), `blockage=off`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The `sumo` binary or its folder (default: PATH, then $SUMO_HOME/bin).
        #[arg(long)]
        sumo: Option<PathBuf>,
        /// Keep the exported files and SUMO's outputs in this folder (one per seed), with
        /// pherl's run of the same episode beside them (pherl.tripinfo.xml, pherl.fcd.xml).
        #[arg(long)]
        keep: Option<PathBuf>,
        /// One JSON object per metric per line: {"metric","pherl","sumo","ratio"}.
        #[arg(long)]
        json: bool,
    },
}

impl SumoWhat {
    /// `(what it is, path)` of the files it reads and of those it writes, where an
    /// output could be an input (`import`).
    pub fn files(&self) -> (Files<'_>, Files<'_>) {
        match self {
            SumoWhat::Import { net, routes, out } => (
                std::iter::once(("the network", net.as_path()))
                    .chain(opt("--routes", routes))
                    .collect(),
                vec![("--out", out.as_path())],
            ),
            SumoWhat::Export { .. } | SumoWhat::Compare { .. } => (vec![], vec![]),
        }
    }
}

pub fn run(what: SumoWhat) -> Result<()> {
    match what {
        SumoWhat::Export {
            config,
            out,
            seed,
            trial,
            name,
        } => {
            let cfg = scenario(&config, trial.as_deref(), &[])?;
            let ep = Episode::from_scenario(&cfg, seed)?;
            let stem = name.unwrap_or_else(|| ep.name.clone());
            let files = export::export(&ep, &out, &stem)?;
            println!(
                "wrote {} ({} vehicles, seed {seed}):",
                out.display(),
                ep.demand.len()
            );
            for ext in [
                "nod.xml", "edg.xml", "con.xml", "rou.xml", "add.xml", "sumocfg",
            ] {
                if ext != "add.xml" || files.has_additional {
                    println!("  {}", files.file(ext));
                }
            }
            println!("run it:");
            println!("  cd {}", out.display());
            println!("  netconvert {}", files.netconvert_args().join(" "));
            println!(
                "  sumo -c {}        # or: sumo-gui -c {}",
                files.file("sumocfg"),
                files.file("sumocfg")
            );
            if !files.notes.is_empty() {
                println!("not matched exactly:");
                for n in &files.notes {
                    println!("  - {n}");
                }
            }
            Ok(())
        }
        SumoWhat::Import { net, routes, out } => {
            let text = read(&net)?;
            let mut imp = import::import_net(&net.display().to_string(), &text)?;
            if let Some(r) = &routes {
                let t = read(r)?;
                let w = import::import_routes(&r.display().to_string(), &t, &mut imp.file)?;
                imp.warnings.extend(w);
            }
            let comment = format!(
                "pherl network description imported from {}{} by `pherl sumo import`\nrun it: pherl sim {} --tripinfo tripinfo.xml --fcd fcd.xml",
                net.display(),
                routes
                    .as_ref()
                    .map_or(String::new(), |r| format!(" and {}", r.display())),
                out.display()
            );
            // The description must build (and its demand validate) before it is written.
            imp.file.build()?;
            let yaml = imp.file.to_yaml(&comment)?;
            pherl_util::fs::atomic_write(&out, yaml.as_bytes())
                .with_context(|| format!("cannot write {}", out.display()))?;
            let d = &imp.file;
            let rule = match d.right_of_way {
                pherl_traffic::RightOfWay::Network => "right of way per link".to_string(),
                r => format!("{} junctions", pherl_sumo::export::junction_type(r)),
            };
            eprintln!(
                "wrote {}: {} nodes, {} edges, {} connections, {} traffic lights, {} routes, {} vehicles, {} flows ({rule})",
                out.display(),
                d.network.nodes.len(),
                d.network.edges.len(),
                d.network.connections.len(),
                d.network.traffic_lights.len(),
                d.routes.len(),
                d.vehicles.len(),
                d.flows.len(),
            );
            for w in &imp.warnings {
                eprintln!("warning: {w}");
            }
            Ok(())
        }
        SumoWhat::Compare {
            config,
            seeds,
            trial,
            set,
            sumo,
            keep,
            json,
        } => {
            if seeds == 0 || seeds > 1000 {
                bail!("--seeds must be between 1 and 1000, got {seeds}");
            }
            if config.extension().is_some_and(|e| e == "sumocfg") {
                if trial.is_some() || !set.is_empty() {
                    bail!(
                        "--trial and --set change a pherl scenario: a .sumocfg is compared as given"
                    );
                }
                let seeds: Vec<u64> = (0..seeds).collect();
                let mut warned = false;
                let mut pherl = |seed: u64,
                                 keep: Option<&Path>|
                 -> pherl_sumo::Result<compare::SideRun> {
                    let args = crate::cmd::sim::Args {
                        network: config.clone(),
                        routes: None,
                        tripinfo: None,
                        fcd: None,
                        seed,
                        sigma: None,
                        end: None,
                        step_length: None,
                    };
                    let other = |e: anyhow::Error| pherl_sumo::SumoError::Other(format!("{e:#}"));
                    let (ep, names, warnings) = crate::cmd::sim::episode(&args).map_err(other)?;
                    if !warned {
                        for w in &warnings {
                            eprintln!("warning: {w}");
                        }
                        warned = true;
                    }
                    let r = pherl_sumo::run::run_episode(&ep, Some(&names), None)?;
                    if let Some(dir) = keep {
                        let p = dir.join("pherl.tripinfo.xml");
                        std::fs::write(&p, pherl_sumo::tripinfo::write(&r.trips, "pherl"))
                            .map_err(|e| pherl_sumo::SumoError::io(&p, e))?;
                    }
                    Ok(r.into())
                };
                let c = compare::compare_sumocfg(
                    &config,
                    &seeds,
                    &compare::CompareOptions { sumo, keep },
                    &mut pherl,
                )?;
                if json {
                    print!("{}", c.to_json_lines());
                } else {
                    print!("{c}");
                }
                return Ok(());
            }
            let cfg = scenario(&config, trial.as_deref(), &set)?;
            let seeds: Vec<u64> = (0..seeds).collect();
            let c = compare::compare(&cfg, &seeds, &compare::CompareOptions { sumo, keep })?;
            if json {
                print!("{}", c.to_json_lines());
            } else {
                print!("{c}");
            }
            Ok(())
        }
    }
}

fn read(p: &Path) -> Result<String> {
    crate::config_file::read_data_text(p, "SUMO file")
}

/// The scenario of a run config with the `--trial` and `--set` overrides applied.
pub fn scenario(config: &Path, trial: Option<&str>, set: &[String]) -> Result<ScenarioConfig> {
    let mut cfg = RunConfig::read(config)?.scenario;
    if let Some(t) = trial {
        for part in crate::cmd::record::trial_parts(t)? {
            let Some((k, v)) = part.split_once('=') else {
                bail!("--trial: expected KEY=VALUE, got `{part}`");
            };
            match k.trim() {
                "vehicles" => {
                    let n: u32 = v
                        .trim()
                        .parse()
                        .with_context(|| format!("--trial vehicles=`{v}`"))?;
                    let sc = cfg.scenario_mut();
                    let (_, speed) = sc.demand();
                    sc.set_demand(n, speed);
                    sc.reserve_slots(n);
                }
                "depart_speed" => {
                    let s: f64 = v
                        .trim()
                        .parse()
                        .with_context(|| format!("--trial depart_speed=`{v}`"))?;
                    let sc = cfg.scenario_mut();
                    let (n, _) = sc.demand();
                    sc.set_demand(n, s);
                }
                other => bail!("--trial: unknown key `{other}` (vehicles, depart_speed)"),
            }
        }
    }
    for s in set {
        let Some((k, v)) = s.split_once('=') else {
            bail!("--set: expected KEY=VALUE, got `{s}`");
        };
        match (k.trim(), v.trim()) {
            ("sigma", v) => {
                let x: f64 = v.parse().with_context(|| format!("--set sigma=`{v}`"))?;
                cfg.scenario_mut().vehicle_mut().sigma = x;
            }
            ("blockage", "off") => {
                // Only the highway has blockages; elsewhere there is nothing to switch off.
                if let ScenarioConfig::Highway(h) = &mut cfg {
                    h.blockage.count = 0;
                }
            }
            (k, v) => bail!("--set: unknown `{k}={v}` (sigma=S, blockage=off)"),
        }
    }
    cfg.validate().context("scenario")?;
    Ok(cfg)
}

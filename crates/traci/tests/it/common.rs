//! Helpers of the TraCI tests: SUMO's programs (missing: the test fails with what to do),
//! a small exported highway episode, scratch folders.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use pherl_env::ScenarioConfig;
use pherl_sumo::Episode;
use pherl_sumo::export::{build_net, export};
use pherl_traci::SumoOptions;

fn need(tool: &str) -> PathBuf {
    pherl_sumo::tools::find(tool, None).unwrap_or_else(|e| {
        panic!(
            "{e}\nThese tests run real SUMO 1.28 and fail without it: run `scripts/test` (it installs \
             SUMO into .venv from PyPI and puts it on PATH), or put a folder with `sumo` and `netconvert` on PATH."
        )
    })
}

/// An empty scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("traci-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository's highway config with `lanes`, `vehicles`, σ = 0 and no blockage.
pub fn highway(lanes: u32, vehicles: u32) -> ScenarioConfig {
    highway_with(lanes, vehicles, 0)
}

/// The same with `blockages` blockages.
pub fn highway_with(lanes: u32, vehicles: u32, blockages: u32) -> ScenarioConfig {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/highway.yaml");
    let mut c = ScenarioConfig::from_run_config_file(&p).unwrap();
    if let ScenarioConfig::Highway(h) = &mut c {
        h.lanes = lanes;
        h.demand.vehicles = vehicles;
        h.max_agents = h.max_agents.max(vehicles);
        h.vehicle.sigma = 0.0;
        h.blockage.count = blockages;
    }
    c.validate().unwrap();
    c
}

/// Exports episode `seed` of `cfg` into `dir`, builds its net (netconvert) and returns the
/// episode and SUMO options for its `.sumocfg` (short deadlines: tests never hang).
pub fn exported(cfg: &ScenarioConfig, seed: u64, dir: &Path) -> (Episode, SumoOptions) {
    let ep = Episode::from_scenario(cfg, seed).unwrap();
    let files = export(&ep, dir, &ep.name).unwrap();
    need("sumo");
    build_net(&files, &need("netconvert")).unwrap();
    let mut o = SumoOptions::new(files.path("sumocfg"));
    o.seed = seed;
    o.connect_deadline = Duration::from_secs(30);
    o.timeout = Duration::from_secs(20);
    (ep, o)
}

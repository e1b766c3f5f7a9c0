//! Helpers of the SUMO tests: the SUMO programs (a missing one FAILS the test with what to
//! do, never skips it), the thesis configs, scratch folders.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use pherl_env::ScenarioConfig;
use pherl_sumo::Episode;
use pherl_sumo::export::{ExportFiles, build_net, export};

fn need(tool: &str) -> PathBuf {
    pherl_sumo::tools::find(tool, None).unwrap_or_else(|e| {
        panic!(
            "{e}\nThese tests run real SUMO 1.28 and fail without it: run `scripts/test` (it installs \
             SUMO into .venv from PyPI and puts it on PATH), or put a folder with `sumo` and `netconvert` on PATH."
        )
    })
}

/// The `sumo` binary.
pub fn sumo() -> PathBuf {
    need("sumo")
}

/// The `netconvert` binary.
pub fn netconvert() -> PathBuf {
    need("netconvert")
}

/// A thesis config of the repository (`configs/NAME.yaml`).
pub fn config(name: &str) -> ScenarioConfig {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(format!("{name}.yaml"));
    ScenarioConfig::from_run_config_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// An empty scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sumo-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Exports `ep` into `dir` and builds its net with netconvert; returns the files and the
/// net's text.
pub fn export_and_build(ep: &Episode, dir: &Path, stem: &str) -> (ExportFiles, String) {
    let files = export(ep, dir, stem).expect("export");
    let net = build_net(&files, &netconvert()).expect("netconvert builds the export unchanged");
    let text = std::fs::read_to_string(&net).unwrap();
    (files, text)
}

/// The grid config with `rows`×`cols` and `per_flow` vehicles per flow.
pub fn grid(rows: u32, cols: u32, per_flow: u32) -> ScenarioConfig {
    let mut c = config("grid");
    if let ScenarioConfig::Grid(g) = &mut c {
        g.rows = rows;
        g.cols = cols;
        g.demand.vehicles_per_flow = per_flow;
        g.max_agents_per_flow = g.max_agents_per_flow.max(per_flow);
    }
    c.validate().unwrap();
    c
}

/// The highway config with the given lanes, vehicles, sigma and blockage count.
pub fn highway(lanes: u32, vehicles: u32, sigma: f64, blockages: u32) -> ScenarioConfig {
    let mut c = config("highway");
    if let ScenarioConfig::Highway(h) = &mut c {
        h.lanes = lanes;
        h.demand.vehicles = vehicles;
        h.max_agents = h.max_agents.max(vehicles);
        h.vehicle.sigma = sigma;
        h.blockage.count = blockages;
    }
    c.validate().unwrap();
    c
}

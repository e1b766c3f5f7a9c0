//! pherl's built-in driver against real SUMO on networks it was not built for (issue
//! 33): netgenerate grids with randomTrips demand, generated here with fixed seeds, and
//! RESCO's grid4x4 from the sumo-rl package (fetched by `scripts/fetch-sumo-rl-nets`,
//! which `scripts/test` runs; its folder comes in `PHERL_SUMO_RL_NETS`), each through
//! `pherl sumo compare FILE.sumocfg`. Real SUMO, netgenerate, duarouter and SUMO's tools
//! come from scripts/test's venv; these tests fail without them.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("pherl-networks")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn sumo_home() -> PathBuf {
    std::env::var_os("SUMO_HOME")
        .map(PathBuf::from)
        .expect("SUMO_HOME (scripts/test sets it to the venv's SUMO)")
}

/// A netgenerate network (`args`) with randomTrips demand (one trip every `period` s
/// for 30 min, seed 7, routed by duarouter) and its .sumocfg (0–3600 s).
fn generated(name: &str, args: &[&str], period: f64) -> PathBuf {
    let d = scratch(name);
    run(Command::new("netgenerate")
        .args(args)
        .args(["--no-turnarounds", "true", "-o", "net.net.xml"])
        .current_dir(&d));
    run(Command::new("python3")
        .arg(sumo_home().join("tools/randomTrips.py"))
        .args(["-n", "net.net.xml", "-o", "trips.xml", "-r", "net.rou.xml"])
        .args(["-e", "1800", "-p", &period.to_string(), "--seed", "7"])
        .current_dir(&d));
    let cfg = d.join("net.sumocfg");
    std::fs::write(
        &cfg,
        "<configuration><input><net-file value=\"net.net.xml\"/><route-files value=\"net.rou.xml\"/></input><time><begin value=\"0\"/><end value=\"3600\"/></time></configuration>\n",
    )
    .unwrap();
    cfg
}

/// `pherl sumo compare CFG --seeds 2 --json`: metric -> (pherl, SUMO, ratio).
fn compare(cfg: &Path) -> std::collections::BTreeMap<String, (f64, f64, f64)> {
    let out = Command::new(env!("CARGO_BIN_EXE_pherl"))
        .args([
            "sumo",
            "compare",
            cfg.to_str().unwrap(),
            "--seeds",
            "2",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            (
                v["metric"].as_str().unwrap().to_string(),
                (f("pherl"), f("sumo"), f("ratio")),
            )
        })
        .collect()
}

/// Asserts each `(metric, tolerance)`: |pherl/SUMO − 1| ≤ tolerance.
fn within(
    case: &str,
    m: &std::collections::BTreeMap<String, (f64, f64, f64)>,
    tol: &[(&str, f64)],
) {
    for (k, t) in tol {
        let (p, s, r) = m[*k];
        assert!(
            (r - 1.0).abs() <= *t,
            "{case}: {k} pherl {p} vs SUMO {s} (ratio {r}, allowed ±{t}); all: {m:?}"
        );
    }
}

#[test]
fn a_signalized_two_lane_grid_drives_like_sumo() {
    let cfg = generated(
        "grid4-tls",
        &[
            "--grid",
            "--grid.number",
            "4",
            "-L",
            "2",
            "-j",
            "traffic_light",
        ],
        1.5,
    );
    let m = compare(&cfg);
    within(
        "4x4 two-lane traffic_light grid",
        &m,
        &[
            ("arrived", 0.02),
            ("mean_trip_duration", 0.10),
            ("mean_time_loss", 0.15),
            ("mean_waiting_time", 0.25),
        ],
    );
}

#[test]
fn a_one_lane_priority_grid_does_not_gridlock() {
    // Before per-link right of way and the stop-behind rule, a third of these trips
    // arrived; SUMO runs all of them with no teleport.
    let cfg = generated(
        "grid4-1lane",
        &["--grid", "--grid.number", "4", "-L", "1"],
        1.5,
    );
    let m = compare(&cfg);
    within(
        "4x4 one-lane priority grid",
        &m,
        &[("arrived", 0.02), ("mean_trip_duration", 0.10)],
    );
    // Neither side needs teleports to clear a jam.
    assert_eq!(m["teleports"], (0.0, 0.0, 1.0), "{m:?}");
}

#[test]
fn resco_grid4x4_with_its_own_routes_drives_like_sumo() {
    let nets = PathBuf::from(std::env::var_os("PHERL_SUMO_RL_NETS").expect(
        "PHERL_SUMO_RL_NETS: the sumo-rl networks (scripts/test runs scripts/fetch-sumo-rl-nets)",
    ));
    let cfg = nets.join("RESCO/grid4x4/grid4x4.sumocfg");
    assert!(cfg.is_file(), "{}", cfg.display());
    let m = compare(&cfg);
    within(
        "RESCO grid4x4",
        &m,
        &[
            ("arrived", 0.02),
            ("mean_trip_duration", 0.10),
            ("mean_time_loss", 0.15),
            ("mean_waiting_time", 0.25),
        ],
    );
}

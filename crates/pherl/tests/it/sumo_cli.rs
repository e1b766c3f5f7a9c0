//! End-to-end tests of `pherl sumo export|import|compare`, `pherl sim` and `pherl eval
//! --fcd` (real SUMO on PATH, as `scripts/test` sets it up; these fail without it).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pherl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pherl"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("the pherl binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = pherl(args);
    assert!(
        out.status.success(),
        "pherl {args:?}\nstdout: {}\nstderr: {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("pherl-sumo-cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn export_import_sim_round_trip_through_the_cli() {
    let dir = scratch("roundtrip");
    let out = ok(&[
        "sumo",
        "export",
        "configs/intersection.yaml",
        "--out",
        s(&dir),
        "--trial",
        "vehicles=20",
    ]);
    assert!(
        out.contains("netconvert --node-files intersection.nod.xml"),
        "{out}"
    );
    for f in ["nod.xml", "edg.xml", "con.xml", "rou.xml", "sumocfg"] {
        assert!(dir.join(format!("intersection.{f}")).is_file(), "{f}");
    }
    let netconvert = pherl_sumo_tool("netconvert");
    let st = Command::new(netconvert)
        .args([
            "--node-files",
            "intersection.nod.xml",
            "--edge-files",
            "intersection.edg.xml",
        ])
        .args([
            "--connection-files",
            "intersection.con.xml",
            "-o",
            "intersection.net.xml",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let yaml = dir.join("net.yaml");
    ok(&[
        "sumo",
        "import",
        s(&dir.join("intersection.net.xml")),
        "--routes",
        s(&dir.join("intersection.rou.xml")),
        "--out",
        s(&yaml),
    ]);
    let (trip, fcd) = (dir.join("trip.xml"), dir.join("fcd.xml"));
    let out = ok(&[
        "sim",
        s(&yaml),
        "--tripinfo",
        s(&trip),
        "--fcd",
        s(&fcd),
        "--sigma",
        "0",
    ]);
    assert!(
        out.contains("40 vehicles, 40 inserted, 40 arrived"),
        "{out}"
    );
    let t = std::fs::read_to_string(&trip).unwrap();
    assert_eq!(t.matches("<tripinfo ").count(), 40);
    assert!(
        std::fs::read_to_string(&fcd)
            .unwrap()
            .contains("<timestep time=\"1.00\">")
    );
}

/// `pherl sumo export` of the intersection (40 vehicles) built by netconvert in `dir`:
/// a .sumocfg with its .net.xml and .rou.xml.
fn exported_sumocfg(dir: &Path) -> PathBuf {
    ok(&[
        "sumo",
        "export",
        "configs/intersection.yaml",
        "--out",
        s(dir),
        "--trial",
        "vehicles=20",
    ]);
    let st = Command::new(pherl_sumo_tool("netconvert"))
        .args(["--node-files", "intersection.nod.xml"])
        .args(["--edge-files", "intersection.edg.xml"])
        .args(["--connection-files", "intersection.con.xml"])
        .args(["-o", "intersection.net.xml"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    dir.join("intersection.sumocfg")
}

#[test]
fn sim_reads_a_sumocfg_and_a_net_xml_with_routes() {
    let dir = scratch("sumocfg");
    let cfg = exported_sumocfg(&dir);
    let trip = dir.join("trip.xml");
    let out = ok(&["sim", s(&cfg), "--tripinfo", s(&trip), "--sigma", "0"]);
    assert!(
        out.contains("40 vehicles, 40 inserted, 40 arrived"),
        "{out}"
    );
    assert_eq!(
        std::fs::read_to_string(&trip)
            .unwrap()
            .matches("<tripinfo ")
            .count(),
        40
    );
    // --end overrides the sumocfg's 3600 s.
    let out = ok(&["sim", s(&cfg), "--end", "30"]);
    assert!(out.contains("by t = 30 s (30 steps)"), "{out}");
    let out = ok(&[
        "sim",
        s(&dir.join("intersection.net.xml")),
        "--routes",
        s(&dir.join("intersection.rou.xml")),
    ]);
    assert!(
        out.contains("40 vehicles, 40 inserted, 40 arrived"),
        "{out}"
    );
    // A sumocfg naming a missing route file: the error names it.
    let bad = dir.join("bad.sumocfg");
    std::fs::write(
        &bad,
        "<configuration>\n<input>\n<net-file value=\"intersection.net.xml\"/>\n<route-files value=\"nope.rou.xml\"/>\n</input>\n</configuration>\n",
    )
    .unwrap();
    let e = pherl(&["sim", s(&bad)]);
    assert!(!e.status.success());
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(err.contains("nope.rou.xml"), "{err}");
}

#[test]
fn compare_runs_a_sumocfg_in_sumo_and_pherl() {
    let dir = scratch("compare-sumocfg");
    let cfg = exported_sumocfg(&dir);
    let keep = dir.join("keep");
    let out = ok(&[
        "sumo",
        "compare",
        s(&cfg),
        "--seeds",
        "2",
        "--json",
        "--keep",
        s(&keep),
    ]);
    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let keys: Vec<&str> = rows.iter().map(|r| r["metric"].as_str().unwrap()).collect();
    assert_eq!(
        keys,
        [
            "arrived",
            "mean_trip_duration",
            "mean_waiting_time",
            "mean_time_loss",
            "mean_depart_delay",
            "teleports"
        ]
    );
    // Both run the 40 vehicles to the end; the durations agree within 20 %.
    assert_eq!(rows[0]["pherl"], 40.0);
    assert_eq!(rows[0]["sumo"], 40.0);
    let r = rows[1]["ratio"].as_f64().unwrap();
    assert!((0.8..1.2).contains(&r), "{out}");
    for seed in ["seed0", "seed1"] {
        for f in ["tripinfo.xml", "stats.xml", "pherl.tripinfo.xml"] {
            assert!(keep.join(seed).join(f).is_file(), "{seed}/{f}");
        }
    }
    let e = pherl(&["sumo", "compare", s(&cfg), "--trial", "vehicles=3"]);
    assert!(!e.status.success());
}

fn pherl_sumo_tool(tool: &str) -> PathBuf {
    std::env::var_os("PATH")
        .and_then(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(tool))
                .find(|c| c.is_file())
        })
        .unwrap_or_else(|| {
            panic!("`{tool}` is not on PATH: run scripts/test, which installs SUMO into .venv")
        })
}

#[test]
fn compare_prints_one_json_object_per_metric() {
    pherl_sumo_tool("sumo");
    let out = ok(&[
        "sumo",
        "compare",
        "configs/highway.yaml",
        "--seeds",
        "2",
        "--trial",
        "vehicles=30",
        "--json",
    ]);
    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 10, "{out}");
    for r in &rows {
        let o = r.as_object().unwrap();
        assert_eq!(o.len(), 4, "{r}");
        for k in ["metric", "pherl", "sumo", "ratio"] {
            assert!(o.contains_key(k), "{r}");
        }
    }
    let get = |m: &str| rows.iter().find(|r| r["metric"] == m).unwrap().clone();
    assert_eq!(get("arrived_fraction")["sumo"], 1.0);
    assert_eq!(get("teleports")["sumo"], 0.0);
    assert_eq!(get("collisions")["pherl"], 0.0);
    // The table names what cannot be matched.
    let text = ok(&[
        "sumo",
        "compare",
        "configs/highway.yaml",
        "--seeds",
        "1",
        "--trial",
        "vehicles=30",
    ]);
    assert!(
        text.contains("pherl/SUMO") && text.contains("closingLaneReroute"),
        "{text}"
    );
}

#[test]
fn bad_inputs_are_one_clear_error() {
    let dir = scratch("bad");
    let junk = dir.join("junk.net.xml");
    std::fs::write(&junk, "<net><edge id=\"a\">").unwrap();
    let out = pherl(&["sumo", "import", s(&junk), "--out", s(&dir.join("x.yaml"))]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("junk.net.xml:1:") && err.contains("not well-formed"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let out = pherl(&[
        "sumo",
        "compare",
        "configs/highway.yaml",
        "--sumo",
        "/nonexistent/sumo",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("cannot find `sumo`"),
        "{err}"
    );
    let out = pherl(&[
        "sumo",
        "export",
        "configs/highway.yaml",
        "--out",
        s(&dir),
        "--trial",
        "cars=3",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("unknown key `cars`"),
        "{err}"
    );
}

#[test]
fn eval_writes_the_fcd_of_one_episode() {
    let dir = scratch("eval-fcd");
    let cfg = dir.join("run.yaml");
    std::fs::write(
        &cfg,
        "scenario:\n  kind: intersection\n  demand:\n    vehicles_per_flow: 5\neval:\n  seeds: [0]\n  trials: [{vehicles: 5, depart_speed: 10}]\n",
    )
    .unwrap();
    let fcd = dir.join("e.fcd.xml");
    let out = pherl(&[
        "eval",
        s(&cfg),
        "--policy",
        "builtin",
        "--fcd",
        s(&fcd),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = std::fs::read_to_string(&fcd).unwrap();
    assert!(t.starts_with("<?xml") && t.trim_end().ends_with("</fcd-export>"));
    assert!(t.contains("<vehicle id=\"9\""), "10 vehicles");
}

#[test]
fn eval_backend_sumo_runs_the_episodes_in_sumo_with_the_same_outputs() {
    let dir = scratch("eval-backend");
    let cfg = dir.join("highway.yaml");
    std::fs::write(
        &cfg,
        "scenario: {kind: highway, max_agents: 30, demand: {vehicles: 30}}\n\
         eval: {seeds: [0], trials: [{vehicles: 30, depart_speed: 20}]}\n",
    )
    .unwrap();
    let json = |backend: &str| -> serde_json::Value {
        let out = ok(&[
            "eval",
            s(&cfg),
            "--policy",
            "neutral",
            "--backend",
            backend,
            "--json",
        ]);
        serde_json::from_str(&out).unwrap()
    };
    let (native, sumo) = (json("native"), json("sumo"));
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&native), keys(&sumo));
    assert!(sumo["simulation_time"]["mean"].as_f64().unwrap() > 0.0);
    // A bad backend, --fcd with SUMO, and SUMO missing: one clear error each.
    for (args, want) in [
        (
            vec!["--backend", "sumoo"],
            "--backend must be native or sumo",
        ),
        (
            vec!["--backend", "sumo", "--fcd", "x.xml"],
            "leave it out with --backend sumo",
        ),
    ] {
        let mut a = vec!["eval", s(&cfg), "--policy", "neutral"];
        a.extend(args);
        let out = pherl(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_pherl"))
        .args(["eval", s(&cfg), "--policy", "builtin", "--backend", "sumo"])
        .env("PATH", "/usr/bin:/bin")
        .env_remove("SUMO_HOME")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("pip install eclipse-sumo==1.28.0"),
        "{err}"
    );
}

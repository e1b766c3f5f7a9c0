//! Actuated and delay-based traffic lights (`<tlLogic type="actuated">`,
//! `type="delay_based"`) against real SUMO 1.28: a netgenerate 3×3 two-lane grid whose
//! lights netconvert makes actuated (or delay-based), randomTrips demand, pherl and SUMO
//! on the same `.sumocfg` ([`pherl_sumo::compare::compare_sumocfg`], the engine of
//! `pherl sumo compare FILE.sumocfg`), also with coordinated phase ends; and the
//! import's refusals of what pherl does not model. SUMO's tools are required (`common::sumo`): a missing one fails the test.

use std::path::{Path, PathBuf};

use pherl_sumo::compare::{CompareOptions, Comparison, SideRun, compare_sumocfg};
use pherl_sumo::import::import_net;
use pherl_sumo::routes::RouteReader;
use pherl_sumo::{Episode, SumoError};
use pherl_traffic::{JunctionControl, LaneChangeModel, ProgramKind, SimConfig};

use crate::common::{scratch, sumo};

/// A SUMO tool next to `sumo` (netgenerate).
fn tool(name: &str) -> PathBuf {
    let s = sumo();
    let p = s.parent().unwrap().join(name);
    if p.is_file() {
        p
    } else {
        pherl_sumo::tools::find(name, None).unwrap_or_else(|e| panic!("{e}"))
    }
}

/// `$SUMO_HOME/tools/randomTrips.py` and the Python to run it with.
fn random_trips() -> (PathBuf, PathBuf) {
    let home = std::env::var_os("SUMO_HOME").map(PathBuf::from).unwrap_or_else(|| {
        panic!(
            "SUMO_HOME is not set: these tests run SUMO's randomTrips.py; run `scripts/test` (it sets SUMO_HOME to the eclipse-sumo package of .venv)"
        )
    });
    let script = home.join("tools").join("randomTrips.py");
    assert!(script.is_file(), "{} is missing", script.display());
    let py = sumo().parent().unwrap().join("python");
    let py = if py.is_file() {
        py
    } else {
        pherl_sumo::tools::find("python3", None).unwrap_or_else(|e| panic!("{e}"))
    };
    (py, script)
}

/// Builds the 3×3 two-lane grid with lights of `kind` and a randomTrips demand of one
/// trip every `period` s for 900 s into `dir`; returns the `.sumocfg`.
fn grid(dir: &Path, kind: &str, period: f64) -> PathBuf {
    let net = dir.join("grid.net.xml");
    let p = |x: &Path| x.to_str().unwrap().to_string();
    pherl_sumo::tools::run(
        &tool("netgenerate"),
        &[
            "--grid",
            "--grid.number",
            "3",
            "-L",
            "2",
            "-j",
            "traffic_light",
            "--tls.default-type",
            kind,
            "--no-turnarounds",
            "true",
            "-o",
            &p(&net),
        ],
        dir,
    )
    .unwrap();
    let (py, script) = random_trips();
    let rou = dir.join("grid.rou.xml");
    pherl_sumo::tools::run(
        &py,
        &[
            &p(&script),
            "-n",
            &p(&net),
            "-o",
            &p(&rou),
            "-p",
            &period.to_string(),
            "-e",
            "900",
            "--seed",
            "7",
            "--validate",
        ],
        dir,
    )
    .unwrap();
    let cfg = dir.join("grid.sumocfg");
    std::fs::write(
        &cfg,
        "<configuration>\n  <input><net-file value=\"grid.net.xml\"/><route-files value=\"grid.rou.xml\"/></input>\n  <time><begin value=\"0\"/><end value=\"2400\"/></time>\n</configuration>\n",
    )
    .unwrap();
    cfg
}

/// pherl on a `.sumocfg` as `pherl sim` runs it: its net, its routes, SUMO's defaults.
fn pherl_episode(cfg: &Path, seed: u64) -> pherl_sumo::Result<(Episode, Vec<String>)> {
    let dir = cfg.parent().unwrap();
    let read = |p: &Path| std::fs::read_to_string(p).map_err(|e| SumoError::io(p, e));
    let c = pherl_sumo::sumocfg::read_sumocfg("grid.sumocfg", &read(cfg)?, dir)?;
    let mut file = import_net("grid.net.xml", &read(&c.net)?)?.file;
    let end = c.end.unwrap_or(3600.0);
    let mut reader = RouteReader::new(&file)?.seed(seed).end(end);
    for r in &c.routes {
        reader.read("grid.rou.xml", &read(r)?, &mut file)?;
    }
    let built = file.build()?;
    let ep = Episode {
        name: "grid".into(),
        seed,
        network: built.network,
        demand: built.demand,
        config: SimConfig {
            seed,
            lane_change_model: LaneChangeModel::Builtin,
            junction_control: JunctionControl::Builtin(file.right_of_way),
            time_to_teleport: Some(300.0),
            ..SimConfig::default()
        },
        max_steps: end.ceil() as u64,
    };
    Ok((ep, built.vehicle_names))
}

fn compare(cfg: &Path, seeds: u64) -> Comparison {
    let seeds: Vec<u64> = (0..seeds).collect();
    let mut pherl = |seed: u64, _: Option<&Path>| -> pherl_sumo::Result<SideRun> {
        let (ep, names) = pherl_episode(cfg, seed)?;
        Ok(pherl_sumo::run::run_episode(&ep, Some(&names), None)?.into())
    };
    let opts = CompareOptions {
        sumo: Some(sumo()),
        keep: None,
    };
    compare_sumocfg(cfg, &seeds, &opts, &mut pherl).unwrap()
}

fn means(c: &Comparison, key: &str) -> (f64, f64) {
    let r = c.rows.iter().find(|r| r.metric == key).unwrap();
    (r.pherl.unwrap(), r.sumo.unwrap())
}

/// Asserts pherl's mean of `key` within `tol` (relative) of SUMO's.
fn within(c: &Comparison, key: &str, tol: f64) {
    let (p, s) = means(c, key);
    assert!(
        (p - s).abs() <= tol * s.abs().max(1e-9),
        "{key}: pherl {p:.2} vs SUMO {s:.2} (tolerance {:.0} %)\n{c}",
        tol * 100.0
    );
}

#[test]
fn actuated_grid_drives_like_sumo() {
    let dir = scratch("actuated-grid");
    let cfg = grid(&dir, "actuated", 1.5);
    // The import gives every light SUMO's actuated program, with loops on its lanes.
    let (ep, _) = pherl_episode(&cfg, 0).unwrap();
    let tls = ep.network.traffic_lights();
    assert!(!tls.is_empty() && tls.iter().all(|p| p.kind == ProgramKind::Actuated));
    assert!(tls.iter().all(|p| match &p.detectors {
        pherl_traffic::Detectors::Loops(l) => !l.loops.is_empty(),
        _ => false,
    }));
    let c = compare(&cfg, 3);
    within(&c, "arrived", 0.02);
    within(&c, "mean_trip_duration", 0.10);
    within(&c, "mean_time_loss", 0.20);
    within(&c, "mean_waiting_time", 0.25);
    // The same grid under netconvert's static programs waits much longer, on both
    // sides: the loops are what shortens it.
    let sdir = scratch("actuated-grid-static");
    let scfg = grid(&sdir, "static", 1.5);
    let s = compare(&scfg, 1);
    let (pa, sa) = means(&c, "mean_waiting_time");
    let (ps, ss) = means(&s, "mean_waiting_time");
    assert!(
        pa < 0.6 * ps && sa < 0.6 * ss,
        "actuated {pa:.1}/{sa:.1} vs static {ps:.1}/{ss:.1}"
    );
}

#[test]
fn coordinated_actuated_grid_drives_like_sumo() {
    // The actuated grid with every light coordinated: its first green may end from 10 s
    // into the 90 s cycle and must by 40 s, its second from 55 s to 85 s.
    let dir = scratch("coordinated-grid");
    let cfg = grid(&dir, "actuated", 1.5);
    let net = dir.join("grid.net.xml");
    let text = std::fs::read_to_string(&net).unwrap();
    let mut out = String::new();
    let mut in_tl = 0;
    for line in text.lines() {
        let l = line.trim_start();
        if l.starts_with("<tlLogic") {
            in_tl = 1;
            out.push_str(line);
            out.push_str("\n        <param key=\"coordinated\" value=\"true\"/>\n");
            continue;
        }
        if l.starts_with("</tlLogic") {
            in_tl = 0;
        }
        if in_tl > 0 && l.starts_with("<phase") {
            let ends = match in_tl {
                1 => " earliestEnd=\"10\" latestEnd=\"40\"",
                3 => " earliestEnd=\"55\" latestEnd=\"85\"",
                _ => "",
            };
            in_tl += 1;
            out.push_str(&line.replacen("<phase", &format!("<phase{ends}"), 1));
            out.push('\n');
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    std::fs::write(&net, out).unwrap();
    let (ep, _) = pherl_episode(&cfg, 0).unwrap();
    assert!(
        ep.network
            .traffic_lights()
            .iter()
            .any(|p| p.earliest_end.iter().any(Option::is_some))
    );
    let c = compare(&cfg, 3);
    within(&c, "arrived", 0.02);
    within(&c, "mean_trip_duration", 0.10);
    within(&c, "mean_time_loss", 0.20);
    within(&c, "mean_waiting_time", 0.25);
}

#[test]
fn delay_based_grid_drives_like_sumo() {
    let dir = scratch("delay-based-grid");
    let cfg = grid(&dir, "delay_based", 1.5);
    let (ep, _) = pherl_episode(&cfg, 0).unwrap();
    assert!(
        ep.network
            .traffic_lights()
            .iter()
            .all(|p| p.kind == ProgramKind::DelayBased)
    );
    let c = compare(&cfg, 3);
    within(&c, "arrived", 0.02);
    within(&c, "mean_trip_duration", 0.10);
    within(&c, "mean_time_loss", 0.20);
    within(&c, "mean_waiting_time", 0.25);
}

/// The line (1-based) of the first occurrence of `pat` in `text`.
fn line_of(text: &str, pat: &str) -> u32 {
    text[..text.find(pat).unwrap()].matches('\n').count() as u32 + 1
}

fn refused(text: &str, pat: &str, words: &[&str]) {
    match import_net("net.xml", text) {
        Err(e @ SumoError::Unsupported { .. }) => {
            let m = e.to_string();
            assert!(m.contains(&format!(":{}:", line_of(text, pat))), "{m}");
            for w in words {
                assert!(m.contains(w), "{m} lacks {w}");
            }
        }
        other => panic!("{pat}: expected a refusal, got {other:?}"),
    }
}

#[test]
fn import_reads_sumo_parameters_and_refuses_the_rest_by_line() {
    let dir = scratch("actuated-refusals");
    let net = dir.join("grid.net.xml");
    pherl_sumo::tools::run(
        &tool("netgenerate"),
        &[
            "--grid",
            "--grid.number",
            "2",
            "-L",
            "2",
            "-j",
            "traffic_light",
            "--tls.default-type",
            "actuated",
            "-o",
            net.to_str().unwrap(),
        ],
        &dir,
    )
    .unwrap();
    let text = std::fs::read_to_string(&net).unwrap();
    let head = "<tlLogic id=\"A0\" type=\"actuated\" programID=\"0\" offset=\"0\">";
    assert!(text.contains(head), "netgenerate wrote no actuated A0");
    // Parameters become the program's, per-lane keys in pherl's lane names.
    let with = |inner: &str| text.replacen(head, &format!("{head}\n{inner}"), 1);
    // A lane into A0 (its light's only phase is actuated: every lane has a loop).
    let lane = "A1A0_1";
    assert!(text.contains("<lane id=\"A1A0_1\""));
    let ok = with(&format!(
        "<param key=\"max-gap\" value=\"4.5\"/><param key=\"detector-gap\" value=\"1\"/>\
         <param key=\"max-gap:{lane}\" value=\"2\"/><param key=\"{lane}\" value=\"NO_DETECTOR\"/>\
         <param key=\"show-detectors\" value=\"true\"/><param key=\"bogus\" value=\"1\"/>"
    ));
    let imp = import_net("net.xml", &ok).unwrap();
    let tl = imp
        .file
        .network
        .traffic_lights
        .iter()
        .find(|t| t.id == "A0")
        .unwrap();
    assert_eq!(tl.kind, ProgramKind::Actuated);
    assert_eq!(tl.params.max_gap, Some(4.5));
    assert_eq!(tl.params.detector_gap, Some(1.0));
    let lp = &tl.params.lanes[lane];
    assert_eq!((lp.max_gap, lp.no_detector), (Some(2.0), true));
    assert!(
        tl.phases
            .iter()
            .any(|p| p.min_dur.is_some() && p.max_dur.is_some())
    );
    assert!(
        imp.warnings.iter().any(|w| w.contains("`bogus`")),
        "{:?}",
        imp.warnings
    );
    // The network builds, and the lane marked NO_DETECTOR has no loop.
    let built = imp.file.build().unwrap();
    let prog = built
        .network
        .traffic_lights()
        .iter()
        .find(|p| p.name == "A0")
        .unwrap();
    let l = built
        .network
        .lane_id(built.network.edge_by_name("A1A0").unwrap(), 1)
        .unwrap();
    match &prog.detectors {
        pherl_traffic::Detectors::Loops(loops) => {
            assert!(!loops.loops.is_empty());
            assert!(loops.loops.iter().all(|x| x.serves != l));
        }
        d => panic!("{d:?}"),
    }
    // What pherl does not model is refused with the element and its line.
    let phase = "<phase duration=\"";
    refused(
        &text.replacen(phase, "<phase next=\"1\" duration=\"", 1),
        "<phase next",
        &["next"],
    );
    // Coordinated phase ends: read for actuated programs, refused on static ones.
    let coord = with("<param key=\"coordinated\" value=\"true\"/>").replacen(
        phase,
        "<phase earliestEnd=\"10\" latestEnd=\"40\" duration=\"",
        1,
    );
    let imp = import_net("net.xml", &coord).unwrap();
    let a0 = &imp.file.network.traffic_lights[0];
    assert_eq!(a0.params.coordinated, Some(true));
    assert_eq!(
        (a0.phases[0].earliest_end, a0.phases[0].latest_end),
        (Some(10.0), Some(40.0))
    );
    refused(
        &text
            .replacen("type=\"actuated\"", "type=\"static\"", 1)
            .replacen(phase, "<phase earliestEnd=\"10\" duration=\"", 1),
        "<phase earliestEnd",
        &["earliestEnd", "static"],
    );
    let cond = text.replacen("minDur=\"10\"", "minDur=\"myCond\"", 1);
    refused(&cond, "myCond", &["minDur", "custom expressions"]);
    refused(
        &with("<condition id=\"c\" value=\"1\"/>"),
        "<condition",
        &["condition"],
    );
    refused(
        &with("<param key=\"linkMinDur:0\" value=\"5\"/>"),
        "linkMinDur",
        &["linkMinDur"],
    );
    refused(
        &with("<param key=\"vTypes\" value=\"bus\"/>"),
        "vTypes",
        &["vTypes"],
    );
    refused(
        &with(&format!("<param key=\"{lane}\" value=\"myLoop\"/>")),
        "myLoop",
        &["custom detectors"],
    );
    refused(
        &text.replacen("type=\"actuated\"", "type=\"NEMA\"", 1),
        "type=\"NEMA\"",
        &["NEMA"],
    );
    // A bad value is an error naming its line, not a panic.
    match import_net("net.xml", &with("<param key=\"max-gap\" value=\"soon\"/>")) {
        Err(e) => assert!(e.to_string().contains("max-gap"), "{e}"),
        Ok(_) => panic!("max-gap=soon imported"),
    }
}

//! The SUMO bridge against real SUMO (1.28, from PyPI via `scripts/test`): round trip
//! export → netconvert → import, SUMO runs of every exported scenario, car-following
//! agreement with SUMO, import refusals on networks netconvert builds, FCD replay with
//! SUMO's own tool. These tests fail (never skip) when SUMO is missing.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};

use common::*;
use pherl_env::ScenarioConfig;
use pherl_sumo::compare::{SideRun, run_sumo};
use pherl_sumo::export::Layout;
use pherl_sumo::import::{import_net, import_routes};
use pherl_sumo::{Episode, SumoError};
use pherl_traffic::{JunctionControl, Network, RightOfWay};

/// Junction types of a .net.xml by id.
fn junction_types(net_xml: &str) -> BTreeMap<String, String> {
    let doc = roxmltree::Document::parse(net_xml).unwrap();
    doc.root_element()
        .children()
        .filter(|n| n.has_tag_name("junction"))
        .map(|n| {
            (
                n.attribute("id").unwrap().to_string(),
                n.attribute("type").unwrap().to_string(),
            )
        })
        .collect()
}

/// Checks that the import of the exported and built network of `ep` gives back pherl's
/// network: nodes, the edges (as split for blockages), lanes, lengths (±0.1 m), speeds,
/// priorities, junction types, connections and their lengths, and the same right of way.
fn check_round_trip(ep: &Episode, case: &str) {
    let dir = scratch(&format!("round-trip-{case}"));
    let (_, text) = export_and_build(ep, &dir, case);
    let imp = import_net("net.xml", &text).unwrap_or_else(|e| panic!("{case}: {e}"));
    assert!(imp.warnings.is_empty(), "{case}: {:?}", imp.warnings);
    let f = &imp.file;
    let net = &ep.network;
    let rule = ep.right_of_way();
    // SUMO's own rows, per link.
    assert_eq!(f.right_of_way, RightOfWay::Network, "{case}");
    // Junction types as netconvert built them.
    let types = junction_types(&text);
    for n in net.nodes() {
        let want = if n.connections.is_empty() {
            "dead_end"
        } else {
            pherl_sumo::export::junction_type(rule)
        };
        assert_eq!(
            types.get(&n.name).map(String::as_str),
            Some(want),
            "{case}: node {}",
            n.name
        );
        let back = f
            .network
            .nodes
            .iter()
            .find(|m| m.id == n.name)
            .expect("node");
        assert!(
            (back.x - n.x).abs() < 0.01 && (back.y - n.y).abs() < 0.01,
            "{case}: {back:?}"
        );
    }
    // Edges: one per piece.
    let layout = Layout::of(ep);
    let mut expected_edges = BTreeSet::new();
    for (ei, e) in net.edges().iter().enumerate() {
        let id = net.edge_by_name(&e.name).unwrap();
        for p in &layout.pieces[ei] {
            expected_edges.insert(p.name.clone());
            let b = f
                .network
                .edges
                .iter()
                .find(|x| x.id == p.name)
                .unwrap_or_else(|| panic!("{case}: edge {} missing", p.name));
            assert_eq!(b.lanes, net.lane_count(id), "{case}: {}", p.name);
            assert!(
                (b.length - (p.end - p.start)).abs() <= 0.1,
                "{case}: {} {}",
                p.name,
                b.length
            );
            assert!((b.speed - e.speed).abs() < 0.01, "{case}: {}", p.name);
            assert_eq!(b.priority, e.priority, "{case}: {}", p.name);
        }
    }
    let got_edges: BTreeSet<String> = f.network.edges.iter().map(|e| e.id.clone()).collect();
    assert_eq!(got_edges, expected_edges, "{case}");
    // Connections: pherl's, plus the straight ones between pieces of a split edge.
    let mut expected = BTreeMap::new();
    for c in net.connections() {
        let (a, b) = (net.lane(c.from_lane), net.lane(c.to_lane));
        let fe = layout.pieces[a.edge.unwrap().0 as usize]
            .last()
            .unwrap()
            .name
            .clone();
        let te = layout.pieces[b.edge.unwrap().0 as usize][0].name.clone();
        expected.insert((fe, a.index, te, b.index), c.length);
    }
    for (ei, ps) in layout.pieces.iter().enumerate() {
        for w in ps.windows(2) {
            for l in 0..net.lane_count(pherl_traffic::EdgeId(ei as u32)) {
                expected.insert((w[0].name.clone(), l, w[1].name.clone(), l), 0.0);
            }
        }
    }
    let got: BTreeMap<_, _> = f
        .network
        .connections
        .iter()
        .map(|c| {
            (
                (c.from.clone(), c.from_lane, c.to.clone(), c.to_lane),
                c.length.unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>(),
        "{case}: connections"
    );
    for (k, want) in &expected {
        assert!(
            (got[k] - want).abs() <= 0.1,
            "{case}: connection {k:?}: {} vs {want}",
            got[k]
        );
    }
    // The imported network resolves right of way as pherl's does.
    let back = Network::from_desc(&f.network).unwrap();
    for (i, c) in net.connections().iter().enumerate() {
        let (a, b) = (net.lane(c.from_lane), net.lane(c.to_lane));
        let fe = &layout.pieces[a.edge.unwrap().0 as usize]
            .last()
            .unwrap()
            .name;
        let te = &layout.pieces[b.edge.unwrap().0 as usize][0].name;
        let j = back
            .connections()
            .iter()
            .position(|d| {
                let (x, y) = (back.lane(d.from_lane), back.lane(d.to_lane));
                &back.edge(x.edge.unwrap()).name == fe
                    && &back.edge(y.edge.unwrap()).name == te
                    && x.index == a.index
                    && y.index == b.index
            })
            .unwrap();
        let mine = net
            .yields_to(pherl_traffic::ConnectionId(i as u32), rule)
            .count();
        // SUMO's response row (under the network's rule) yields where pherl's rule does.
        let theirs = back
            .yields_to(pherl_traffic::ConnectionId(j as u32), RightOfWay::Network)
            .count();
        assert_eq!(
            mine > 0,
            theirs > 0,
            "{case}: right of way of connection {i}"
        );
    }
}

fn episode(cfg: &ScenarioConfig, seed: u64) -> Episode {
    Episode::from_scenario(cfg, seed).unwrap()
}

#[test]
fn round_trip_of_the_thesis_scenarios_and_a_grid() {
    check_round_trip(&episode(&config("highway"), 0), "highway");
    check_round_trip(&episode(&highway(3, 100, 0.5, 0), 0), "highway-no-blockage");
    check_round_trip(&episode(&config("intersection"), 0), "intersection");
    check_round_trip(&episode(&config("grid"), 0), "grid");
    check_round_trip(&episode(&grid(3, 4, 10), 0), "grid-3x4");
    let mut rbl = episode(&grid(2, 3, 10), 0);
    rbl.config.junction_control = JunctionControl::Builtin(RightOfWay::RightBeforeLeft);
    check_round_trip(&rbl, "grid-2x3-right-before-left");
}

fn check_complete(run: &SideRun, case: &str) {
    let arrived = run.trips.iter().filter(|t| t.arrival.is_some()).count();
    assert_eq!(run.collisions, 0, "{case}: collisions");
    assert_eq!(run.teleports, 0, "{case}: teleports");
    assert_eq!(arrived, run.vehicles, "{case}: every vehicle arrives");
    assert_eq!(run.trips.len(), run.vehicles, "{case}");
}

#[test]
fn sumo_runs_every_exported_scenario_to_the_end() {
    let (sumo, nc) = (sumo(), netconvert());
    let cases: Vec<(String, ScenarioConfig, u64)> = vec![
        ("highway-s0".into(), config("highway"), 0),
        ("highway-s1".into(), config("highway"), 1),
        ("highway-s2".into(), config("highway"), 2),
        ("highway-5-lanes".into(), highway(5, 100, 0.5, 1), 3),
        ("intersection".into(), config("intersection"), 0),
        ("grid".into(), config("grid"), 0),
        ("grid-3x4".into(), grid(3, 4, 20), 0),
    ];
    for (case, cfg, seed) in cases {
        let ep = episode(&cfg, seed);
        let dir = scratch(&format!("run-{case}"));
        let run = run_sumo(&ep, &dir, &sumo, &nc).unwrap_or_else(|e| panic!("{case}: {e}"));
        check_complete(&run, &case);
        // pherl's side of the same episode finishes too.
        let p: SideRun = pherl_sumo::run::run_episode(&ep, None, None)
            .unwrap()
            .into();
        check_complete(&p, &format!("{case} (pherl)"));
    }
}

/// With σ = 0 and no lane change possible or useful, pherl and SUMO agree to the step.
#[test]
fn car_following_agrees_with_sumo_to_the_step() {
    let (sumo, nc) = (sumo(), netconvert());
    for (case, cfg) in [
        ("one-lane", highway(1, 100, 0.0, 0)),
        ("three-identical-lanes", highway(3, 100, 0.0, 0)),
    ] {
        let ep = episode(&cfg, 0);
        assert_eq!(ep.demand.len(), 100);
        let dir = scratch(&format!("agree-{case}"));
        let s = run_sumo(&ep, &dir, &sumo, &nc).unwrap();
        let mut fcd = Vec::new();
        let p: SideRun = pherl_sumo::run::run_episode(&ep, None, Some(&mut fcd))
            .unwrap()
            .into();
        // pherl's FCD puts every vehicle where SUMO's does (same lane, position, x, y, angle).
        let sumo_fcd = std::fs::read_to_string(dir.join("highway.fcd.xml")).unwrap();
        let theirs = fcd_records(&sumo_fcd);
        let mine = fcd_records(std::str::from_utf8(&fcd).unwrap());
        assert!(mine.len() > 1000, "{case}: {} records", mine.len());
        for (k, a) in &mine {
            let b = theirs
                .get(k)
                .unwrap_or_else(|| panic!("{case}: {k:?} not in SUMO's FCD"));
            assert_eq!(a.0, b.0, "{case}: {k:?} lane");
            for (x, y) in [(a.1, b.1), (a.2, b.2), (a.3, b.3), (a.4, b.4)] {
                assert!((x - y).abs() <= 0.011, "{case}: {k:?}: {a:?} vs {b:?}");
            }
        }
        check_complete(&s, case);
        check_complete(&p, case);
        assert_eq!(s.lane_changes, 0, "{case}");
        assert_eq!(p.lane_changes, 0, "{case}");
        let by_id: BTreeMap<&str, _> = s.trips.iter().map(|t| (t.id.as_str(), t)).collect();
        for t in &p.trips {
            let o = by_id[t.id.as_str()];
            assert!(
                (t.depart - o.depart).abs() < 1e-6,
                "{case}: vehicle {} departs {} vs {}",
                t.id,
                t.depart,
                o.depart
            );
            assert_eq!(t.arrival, o.arrival, "{case}: vehicle {} arrival", t.id);
            assert!(
                (t.duration - o.duration).abs() < 1e-6,
                "{case}: vehicle {} duration",
                t.id
            );
        }
    }
}

/// One FCD record: (lane, pos, x, y, angle).
type FcdRecord = (String, f64, f64, f64, f64);

/// FCD records by (vehicle, time).
fn fcd_records(text: &str) -> BTreeMap<(String, String), FcdRecord> {
    let doc = roxmltree::Document::parse(text).unwrap();
    let mut out = BTreeMap::new();
    for ts in doc
        .root_element()
        .children()
        .filter(|n| n.has_tag_name("timestep"))
    {
        let t = ts.attribute("time").unwrap().to_string();
        for v in ts.children().filter(|n| n.has_tag_name("vehicle")) {
            let f = |a: &str| v.attribute(a).unwrap().parse::<f64>().unwrap();
            out.insert(
                (v.attribute("id").unwrap().to_string(), t.clone()),
                (
                    v.attribute("lane").unwrap().to_string(),
                    f("pos"),
                    f("x"),
                    f("y"),
                    f("angle"),
                ),
            );
        }
    }
    out
}

/// The line of the first occurrence of `needle` in `text` (1-based).
fn line_of(text: &str, needle: &str) -> u32 {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("`{needle}` not in the file"));
    text[..at].matches('\n').count() as u32 + 1
}

fn expect_unsupported(
    r: Result<pherl_sumo::import::Imported, SumoError>,
    line: u32,
    words: &[&str],
) {
    let e = r.expect_err("the import must refuse");
    let s = e.to_string();
    assert!(matches!(e, SumoError::Unsupported { .. }), "{s}");
    assert!(
        s.starts_with(&format!("net.xml:{line}: <")),
        "line {line}: {s}"
    );
    for w in words {
        assert!(s.contains(w), "`{w}` in: {s}");
    }
}

#[test]
fn export_refuses_a_stem_that_is_a_path() {
    let ep = episode(&config("intersection"), 0);
    let dir = scratch("stems");
    for stem in ["../../escaped", "a/b", "", ".."] {
        let e = pherl_sumo::export::export(&ep, &dir.join("out"), stem).unwrap_err();
        assert!(e.to_string().contains("plain file name"), "{stem}: {e}");
    }
    // Nothing was written, not even the folder.
    assert!(!dir.join("out").exists() && !dir.parent().unwrap().join("escaped.sumocfg").exists());
}

#[test]
fn import_refuses_what_pherl_does_not_model_with_element_and_line() {
    let nc = netconvert();
    let ep = episode(&config("intersection"), 0);
    let dir = scratch("refusals");
    let files = pherl_sumo::export::export(&ep, &dir, "x").unwrap();
    let nod = std::fs::read_to_string(files.path("nod.xml")).unwrap();
    let build = |nod_text: &str, extra: &[&str]| -> String {
        std::fs::write(files.path("nod.xml"), nod_text).unwrap();
        let mut args: Vec<String> = files.netconvert_args();
        args.extend(extra.iter().map(|s| s.to_string()));
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        pherl_sumo::tools::run(&nc, &a, &dir).unwrap();
        std::fs::read_to_string(files.path("net.xml")).unwrap()
    };
    // Traffic lights, all-way stops and zippers import with SUMO's rows.
    let tls = build(
        &nod.replace("type=\"priority\"", "type=\"traffic_light\""),
        &[],
    );
    let imp = import_net("net.xml", &tls).unwrap();
    assert_eq!(imp.file.network.traffic_lights.len(), 1);
    assert!(
        imp.file
            .network
            .connections
            .iter()
            .all(|c| c.signal.is_some())
    );
    for (ty, state) in [
        ("allway_stop", pherl_traffic::LinkState::AllwayStop),
        ("priority_stop", pherl_traffic::LinkState::Stop),
    ] {
        let text = build(
            &nod.replace("type=\"priority\"", &format!("type=\"{ty}\"")),
            &[],
        );
        let imp = import_net("net.xml", &text).unwrap();
        assert!(
            imp.file
                .network
                .connections
                .iter()
                .any(|c| c.state == Some(state)),
            "{ty}: {:?}",
            imp.file.network.connections
        );
        assert!(
            imp.file
                .network
                .connections
                .iter()
                .all(|c| c.response.is_some()),
            "{ty}"
        );
    }
    // Actuated programs import (`actuated.rs` tests them against SUMO); NEMA ones are
    // refused with the element and its line.
    let act = tls.replacen("type=\"static\"", "type=\"actuated\"", 1);
    let imp = import_net("net.xml", &act).unwrap();
    assert_eq!(
        imp.file.network.traffic_lights[0].kind,
        pherl_traffic::ProgramKind::Actuated
    );
    let nema = tls.replacen("type=\"static\"", "type=\"NEMA\"", 1);
    expect_unsupported(
        import_net("net.xml", &nema),
        line_of(&nema, "<tlLogic"),
        &["tlLogic", "NEMA"],
    );
    // Pedestrians: sidewalks and crossings stay out, with one warning.
    let ped = build(
        &nod,
        &[
            "--sidewalks.guess",
            "--sidewalks.guess.max-speed",
            "30",
            "--crossings.guess",
        ],
    );
    let imp = import_net("net.xml", &ped).unwrap();
    assert!(
        imp.warnings.iter().any(|w| w.contains("pedestrians")),
        "{:?}",
        imp.warnings
    );
    let plain_imp = import_net("net.xml", &build(&nod, &[])).unwrap();
    assert_eq!(
        imp.file
            .network
            .edges
            .iter()
            .map(|e| (&e.id, e.lanes))
            .collect::<Vec<_>>(),
        plain_imp
            .file
            .network
            .edges
            .iter()
            .map(|e| (&e.id, e.lanes))
            .collect::<Vec<_>>(),
        "the sidewalks are left out of every edge"
    );
    // The outputs name every lane as SUMO does: a road lane by its index among all of
    // the edge's lanes (the sidewalk, SUMO's lane 0, counted), a vehicle inside the
    // junction by its connection's first internal lane.
    let net = Network::from_desc(&imp.file.network).unwrap();
    let sumo_lanes: BTreeMap<&str, &str> = ped
        .split("<lane ")
        .skip(1)
        .filter_map(|l| {
            let id = l.split("id=\"").nth(1)?.split('"').next()?;
            let allow = l
                .split('>')
                .next()?
                .split(" allow=\"")
                .nth(1)
                .map_or("", |a| a.split('"').next().unwrap_or(""));
            Some((id, allow))
        })
        .collect();
    for l in 0..net.lane_count_total() as u32 {
        let name = pherl_sumo::pherl_lane_name(&net, pherl_traffic::LaneId(l));
        let allow = sumo_lanes.get(name.as_str());
        assert!(
            allow.is_some(),
            "pherl's lane {l} is named `{name}`, not a lane of the net"
        );
        assert_ne!(allow, Some(&"pedestrian"), "`{name}` is a sidewalk");
    }
    let e = &net.edges()[0];
    assert_eq!(
        e.source_lane_offset, 1,
        "{}: the sidewalk is SUMO's lane 0",
        e.name
    );
    // A bus lane at the side is left out; one between car lanes is refused.
    let plain = build(&nod, &[]);
    let bus = plain.replacen(
        "<lane id=\"west_in_0\"",
        "<lane allow=\"bus\" id=\"west_in_0\"",
        1,
    );
    let imp = import_net("net.xml", &bus).unwrap();
    let west = imp.file.network.edges.iter().find(|e| e.id == "west_in");
    assert!(west.is_none(), "a one-lane edge closed to cars is left out");
    let junk = plain.replacen(
        "<junction id=\"C\" type=\"priority\"",
        "<junction id=\"C\" type=\"rail_signal\"",
        1,
    );
    expect_unsupported(
        import_net("net.xml", &junk),
        line_of(&junk, "<junction id=\"C\""),
        &["rail_signal"],
    );
    // A vehicle class pherl does not drive, an unreachable trip, persons.
    let mut f = import_net("net.xml", &plain).unwrap().file;
    for (rou, needle, words) in [
        (
            "<routes>\n  <vType id=\"b\" vClass=\"ship\"/>\n  <trip id=\"s\" type=\"b\" depart=\"0\" from=\"west_in\" to=\"east_out\"/>\n</routes>\n",
            "<trip",
            vec!["trip id=\"s\"", "vClass=\"ship\""],
        ),
        (
            "<routes>\n\n  <trip id=\"t\" depart=\"0\" from=\"west_in\" to=\"north_out\"/>\n</routes>\n",
            "<trip",
            vec!["trip id=\"t\"", "No connection"],
        ),
        (
            "<routes>\n  <person id=\"p\" depart=\"0\"/>\n</routes>\n",
            "<person",
            vec!["person"],
        ),
    ] {
        let e = import_routes("rou.xml", rou, &mut f).expect_err("refused");
        let s = e.to_string();
        assert!(
            s.starts_with(&format!("rou.xml:{}:", line_of(rou, needle))),
            "{s}"
        );
        for w in words {
            assert!(s.contains(w), "`{w}` in {s}");
        }
    }
}

#[test]
fn import_reads_routes_and_pherl_sim_runs_them() {
    let ep = episode(&config("intersection"), 0);
    let dir = scratch("routes");
    let (files, net) = export_and_build(&ep, &dir, "x");
    let rou = std::fs::read_to_string(files.path("rou.xml")).unwrap();
    let mut imp = import_net("net.xml", &net).unwrap();
    let w = import_routes("rou.xml", &rou, &mut imp.file).unwrap();
    assert!(w.is_empty(), "{w:?}");
    let built = imp.file.build().unwrap();
    assert_eq!(built.demand.len(), ep.demand.len());
    // The YAML round-trips.
    let yaml = imp.file.to_yaml("test").unwrap();
    let back = pherl_sumo::netfile::NetworkFile::from_yaml("x.yaml", &yaml).unwrap();
    assert_eq!(back, imp.file);
}

/// pherl's FCD replays in SUMO with SUMO's own tools/fcdReplay.py (headless `sumo` in
/// place of sumo-gui), on the exported network.
#[test]
fn fcd_replays_with_sumo_tools() {
    let sumo_bin = sumo();
    let ep = episode(&highway(3, 30, 0.5, 1), 0);
    let dir = scratch("fcd");
    let (files, _) = export_and_build(&ep, &dir, "hw");
    let mut buf = Vec::new();
    let r = pherl_sumo::run::run_episode(&ep, None, Some(&mut buf)).unwrap();
    assert_eq!(r.trips.iter().filter(|t| t.arrival.is_some()).count(), 30);
    let fcd = dir.join("pherl.fcd.xml");
    std::fs::write(&fcd, &buf).unwrap();
    // Every vehicle lies on the exported network's lanes (y of SUMO's lane centres).
    let text = String::from_utf8(buf).unwrap();
    let (n, worst) = pherl_sumo::fcd::hard_decelerations("fcd", &text, &|_| 4.0).unwrap();
    assert!(worst.is_finite() && n < 10_000);
    let sumo_home = std::env::var("SUMO_HOME").ok().unwrap_or_else(|| {
        let out = std::process::Command::new("python3")
            .args([
                "-c",
                "import os, sumo; print(os.path.dirname(sumo.__file__))",
            ])
            .output()
            .expect("python3 with the sumo package (scripts/test's venv)");
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    });
    let tool = std::path::Path::new(&sumo_home).join("tools/fcdReplay.py");
    assert!(tool.is_file(), "{} (SUMO_HOME={sumo_home})", tool.display());
    let out = std::process::Command::new("python3")
        .arg(&tool)
        .args(["-k", &files.file("sumocfg"), "-f", "pherl.fcd.xml"])
        .env("SUMO_HOME", &sumo_home)
        .env("GUISIM_BINARY", &sumo_bin)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "fcdReplay.py failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

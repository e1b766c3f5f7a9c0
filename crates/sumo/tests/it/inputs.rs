//! Import on bad input, without SUMO: a truncated or non-XML file is a clear error with
//! its line, and no input makes the import panic (mutated real files, proptest).
//! `data/intersection.net.xml` was built by netconvert 1.28 from `pherl sumo export
//! configs/intersection.yaml`.

use pherl_sumo::SumoError;
use pherl_sumo::import::{import_net, import_routes};
use pherl_sumo::netfile::NetworkFile;
use proptest::prelude::*;

const NET: &str = include_str!("data/intersection.net.xml");
const ROU: &str = include_str!("data/intersection.rou.xml");

#[test]
fn the_fixture_imports_with_its_demand() {
    let mut imp = import_net("i.net.xml", NET).unwrap();
    assert!(imp.warnings.is_empty(), "{:?}", imp.warnings);
    let f = &imp.file;
    assert_eq!(f.network.edges.len(), 4);
    assert_eq!(f.network.connections.len(), 2);
    for c in &f.network.connections {
        assert!((c.length.unwrap() - 8.0).abs() < 1e-9);
    }
    // netconvert's netOffset is undone: the centre is back at (0, 0).
    let c = f.network.nodes.iter().find(|n| n.id == "C").unwrap();
    assert_eq!((c.x, c.y), (0.0, 0.0));
    import_routes("i.rou.xml", ROU, &mut imp.file).unwrap();
    let b = imp.file.build().unwrap();
    // v0, v1, f: ceil((40-2)/4) = 10, g: 5
    assert_eq!(b.demand.len(), 17);
    assert_eq!(b.vehicle_names[2], "f.0");
    assert_eq!(b.demand.departures[0].speed, 20.0, "departSpeed max");
    let g0 = &b.demand.departures[12];
    assert_eq!(g0.time, 3.0);
    assert_eq!(b.demand.departures[13].time, 5.0, "1800 veh/h = every 2 s");
}

#[test]
fn attributes_that_change_sumos_driving_are_warned_of_not_dropped() {
    let net = NET.replace(
        r#"<connection from="west_in" to="east_out" fromLane="0" toLane="0""#,
        r#"<connection from="west_in" to="east_out" fromLane="0" toLane="0" pass="1""#,
    );
    let imp = import_net("i.net.xml", &net).unwrap();
    assert!(
        imp.warnings
            .iter()
            .any(|w| w.contains("connection west_in -> east_out") && w.contains("pass=\"1\"")),
        "{:?}",
        imp.warnings
    );
    // SUMO's default value is no change and no warning.
    let same = NET.replace(
        r#"<connection from="west_in" to="east_out" fromLane="0" toLane="0""#,
        r#"<connection from="west_in" to="east_out" fromLane="0" toLane="0" pass="0""#,
    );
    assert!(import_net("i.net.xml", &same).unwrap().warnings.is_empty());
    let mut imp = import_net("i.net.xml", NET).unwrap();
    let rou = ROU.replace(
        r#"speedDev="0"/>"#,
        r#"speedDev="0" actionStepLength="2" lcStrategic="0"/>"#,
    );
    let w = import_routes("i.rou.xml", &rou, &mut imp.file).unwrap();
    for attr in ["actionStepLength=\"2\"", "lcStrategic=\"0\""] {
        assert!(
            w.iter()
                .any(|m| m.contains("vType `car`") && m.contains(attr) && m.contains("ignored")),
            "{attr}: {w:?}"
        );
    }
}

#[test]
fn simulator_errors_name_the_files_types_and_vehicles() {
    let mut imp = import_net("i.net.xml", NET).unwrap();
    let rou = ROU.replace(r#"sigma="0.5""#, r#"sigma="2""#);
    import_routes("i.rou.xml", &rou, &mut imp.file).unwrap();
    let e = imp.file.build().map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("vehicle type `car`.sigma = 2"), "{e}");
}

#[test]
fn repeated_vehicle_ids_are_refused_as_sumo_does() {
    let build = |rou: &str| {
        let mut imp = import_net("i.net.xml", NET).unwrap();
        import_routes("i.rou.xml", rou, &mut imp.file).unwrap();
        imp.file.build().map(|_| ()).unwrap_err().to_string()
    };
    // A vehicle given twice, and a vehicle named like a flow's first vehicle.
    let twice = ROU.replace(r#"<vehicle id="v1""#, r#"<vehicle id="v0""#);
    let e = build(&twice);
    assert!(e.contains("duplicate vehicle id `v0`"), "{e}");
    let clash = ROU.replace(r#"<vehicle id="v1""#, r#"<vehicle id="f.3""#);
    let e = build(&clash);
    assert!(e.contains("duplicate vehicle id `f.3`"), "{e}");
}

#[test]
fn truncated_and_non_xml_files_are_clear_errors() {
    for cut in [NET.len() / 3, NET.len() / 2, NET.len() - 10] {
        let e = import_net("t.net.xml", &NET[..cut]).expect_err("refused");
        let s = e.to_string();
        assert!(matches!(e, SumoError::Xml { .. }), "{s}");
        assert!(
            s.starts_with("t.net.xml:") && s.contains("not well-formed XML"),
            "{s}"
        );
    }
    for junk in ["", "hello world", "{\"net\": 1}", "\u{0}\u{1}\u{2}", "<net"] {
        let e = import_net("j.net.xml", junk).expect_err("refused");
        assert!(e.to_string().starts_with("j.net.xml:"), "{e}");
    }
    let e = import_net("r.net.xml", ROU).err().unwrap().to_string();
    assert!(e.contains("expected a SUMO network"), "{e}");
    let mut f = import_net("i.net.xml", NET).unwrap().file;
    let e = import_routes("n.rou.xml", NET, &mut f)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("expected SUMO routes"), "{e}");
}

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize, usize),
    Insert(usize, String),
    Duplicate(usize, usize, usize),
    /// Replace the n-th attribute value with a new one.
    Value(usize, String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let text = prop::collection::vec(
        prop::sample::select(vec![
            "<",
            ">",
            "/",
            "\"",
            "=",
            " ",
            "a",
            "1",
            "-1",
            ".",
            "e9",
            "nan",
            "inf",
            ":",
            "#",
            "<lane/>",
            "<edge id=\"x\"/>",
            "<connection/>",
            "&amp;",
            "&bad;",
            "<!--",
            "-->",
            "<junction id=\"Q\" type=\"traffic_light\"/>",
            "99999999999",
            "0",
            "\n",
        ]),
        1..6,
    )
    .prop_map(|v| v.concat());
    prop_oneof![
        (any::<usize>(), 1usize..200).prop_map(|(a, n)| Mutation::Delete(a, n)),
        (any::<usize>(), text.clone()).prop_map(|(a, t)| Mutation::Insert(a, t)),
        (any::<usize>(), 1usize..300, any::<usize>())
            .prop_map(|(a, n, b)| Mutation::Duplicate(a, n, b)),
        (any::<usize>(), text).prop_map(|(k, t)| Mutation::Value(k, t)),
    ]
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(base: &str, ms: &[Mutation]) -> String {
    let mut s = base.to_string();
    for m in ms {
        if s.is_empty() {
            break;
        }
        match m {
            Mutation::Delete(a, n) => {
                let a = floor_boundary(&s, a % s.len());
                let b = floor_boundary(&s, a + n);
                s.replace_range(a..b, "");
            }
            Mutation::Insert(a, t) => {
                let a = floor_boundary(&s, a % (s.len() + 1));
                s.insert_str(a, t);
            }
            Mutation::Duplicate(a, n, b) => {
                let a = floor_boundary(&s, a % s.len());
                let e = floor_boundary(&s, a + n);
                let chunk = s[a..e].to_string();
                let at = floor_boundary(&s, b % (s.len() + 1));
                s.insert_str(at, &chunk);
            }
            Mutation::Value(k, t) => {
                let quotes: Vec<usize> = s.match_indices("=\"").map(|(i, _)| i + 2).collect();
                if quotes.is_empty() {
                    continue;
                }
                let start = quotes[k % quotes.len()];
                if let Some(len) = s[start..].find('"') {
                    s.replace_range(start..start + len, t);
                }
            }
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Whatever the damage, import returns (a network or an error), it never panics, and
    /// an imported network builds or is refused with an error.
    #[test]
    fn no_panic_on_mutated_networks_and_routes(
        net_m in prop::collection::vec(mutation(), 1..5),
        rou_m in prop::collection::vec(mutation(), 0..5),
    ) {
        let net = apply(NET, &net_m);
        let rou = apply(ROU, &rou_m);
        if let Ok(mut imp) = import_net("m.net.xml", &net) {
            let _ = imp.file.build();
            if import_routes("m.rou.xml", &rou, &mut imp.file).is_ok()
                && let Ok(yaml) = imp.file.to_yaml("fuzz")
            {
                let _ = NetworkFile::from_yaml("m.yaml", &yaml).map(|f| f.build());
            }
        }
    }

    /// Damaged network YAML is an error, never a panic.
    #[test]
    fn no_panic_on_mutated_network_yaml(ms in prop::collection::vec(mutation(), 1..4)) {
        let mut imp = import_net("i.net.xml", NET).unwrap();
        import_routes("i.rou.xml", ROU, &mut imp.file).unwrap();
        let yaml = imp.file.to_yaml("fuzz").unwrap();
        let bad = apply(&yaml, &ms);
        if let Ok(f) = NetworkFile::from_yaml("m.yaml", &bad) {
            let _ = f.build();
        }
    }
}

/// A city-sized description (here a 30,000-edge road in a line: about 330,000 YAML nodes,
/// over the YAML parser's default budget of 250,000 that once refused a 20x20 grid's
/// import) reads back and builds.
#[test]
fn a_description_over_the_parsers_default_node_budget_reads() {
    let n = 30_000;
    let mut y = String::from("network:\n  nodes:\n");
    for i in 0..=n {
        y.push_str(&format!("  - {{id: n{i}, x: {}.0, \"y\": 0.0}}\n", i * 100));
    }
    y.push_str("  edges:\n");
    for i in 0..n {
        y.push_str(&format!(
            "  - {{id: e{i}, from: n{i}, to: n{}, length: 100.0, speed: 13.89, lanes: 1}}\n",
            i + 1
        ));
    }
    y.push_str("  connections:\n");
    for i in 0..n - 1 {
        y.push_str(&format!(
            "  - {{from: e{i}, from_lane: 0, to: e{}, to_lane: 0}}\n",
            i + 1
        ));
    }
    let f = NetworkFile::from_yaml("city.yaml", &y).expect("a big description reads");
    let built = f.build().expect("and builds");
    assert_eq!(built.network.edges().len(), n);
}

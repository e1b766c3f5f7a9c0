//! Demand as SUMO reads it, without SUMO: trips and from/to flows routed by free-flow
//! travel time, TAZs, random flows drawn from the seed, the depart attributes pherl
//! reads its own way, distributions, vehicle classes; errors name file, line, element.
//! On `data/intersection.net.xml` (two crossing one-way roads: west_in -> east_out,
//! south_in -> north_out).

use pherl_sumo::import::{import_net, import_routes};
use pherl_sumo::netfile::NetworkFile;
use pherl_sumo::routes::RouteReader;

const NET: &str = include_str!("data/intersection.net.xml");

fn net() -> NetworkFile {
    import_net("i.net.xml", NET).unwrap().file
}

fn routes(f: &NetworkFile, route: &str) -> Vec<String> {
    f.routes
        .iter()
        .find(|r| r.id == route)
        .unwrap()
        .edges
        .clone()
}

#[test]
fn trips_and_od_flows_are_routed_and_unreachable_ones_are_errors() {
    let mut f = net();
    let rou = r#"<routes>
    <trip id="t0" depart="0" from="west_in" to="east_out" departLane="best" departSpeed="max"/>
    <trip id="t1" depart="1" from="west_in" to="east_out"/>
    <flow id="f" begin="0" end="10" period="2" from="south_in" to="north_out"/>
</routes>
"#;
    import_routes("t.rou.xml", rou, &mut f).unwrap();
    assert_eq!(f.vehicles.len(), 2);
    // Trips of one OD share one route.
    assert_eq!(f.vehicles[0].route, f.vehicles[1].route);
    assert_eq!(routes(&f, &f.vehicles[0].route), ["west_in", "east_out"]);
    assert_eq!(routes(&f, &f.flows[0].route), ["south_in", "north_out"]);
    assert!(f.vehicles[0].speed > 0.0, "departSpeed max");
    let b = f.build().unwrap();
    assert_eq!(b.demand.len(), 7);
    let bad = "<routes>\n  <trip id=\"lost\" depart=\"0\" from=\"west_in\" to=\"north_out\"/>\n</routes>\n";
    let e = import_routes("b.rou.xml", bad, &mut net())
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("b.rou.xml:2:")
            && e.contains("trip id=\"lost\"")
            && e.contains("No connection between edge 'west_in' and edge 'north_out'"),
        "{e}"
    );
}

#[test]
fn taz_picks_the_fastest_source_and_sink() {
    let mut f = net();
    let rou = r#"<additional>
    <taz id="W" edges="west_in south_in"/>
    <taz id="E">
        <tazSink id="north_out" weight="0"/>
        <tazSink id="east_out" weight="1"/>
    </taz>
</additional>
"#;
    let trips = r#"<routes>
    <trip id="z" depart="0" fromTaz="W" toTaz="E"/>
</routes>
"#;
    let mut r = RouteReader::new(&f).unwrap();
    r.read("t.add.xml", rou, &mut f).unwrap();
    r.read("z.rou.xml", trips, &mut f).unwrap();
    assert_eq!(routes(&f, &f.vehicles[0].route), ["west_in", "east_out"]);
    // Without the TAZ file first: a clear error.
    let e = import_routes("z.rou.xml", trips, &mut net())
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("z.rou.xml:2:") && e.contains("fromTaz=\"W\""),
        "{e}"
    );
}

#[test]
fn random_flows_need_a_seed_and_follow_it() {
    let rou = r#"<routes>
    <flow id="p" begin="0" end="1000" probability="0.25" from="west_in" to="east_out"/>
</routes>
"#;
    let e = import_routes("p.rou.xml", rou, &mut net())
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("p.rou.xml:2:") && e.contains("seed"), "{e}");
    let draw = |seed| {
        let mut f = net();
        RouteReader::new(&f)
            .unwrap()
            .seed(seed)
            .end(500.0)
            .read("p.rou.xml", rou, &mut f)
            .unwrap();
        f.vehicles
            .iter()
            .map(|v| (v.id.clone(), v.depart))
            .collect::<Vec<_>>()
    };
    let a = draw(1);
    assert_eq!(a, draw(1), "the same seed, the same vehicles");
    assert_ne!(a, draw(2));
    // About 0.25 per second over the 500 s of the run, each at a whole second.
    assert!((90..160).contains(&a.len()), "{}", a.len());
    assert!(a.iter().all(|(_, t)| *t < 500.0 && t.fract() == 0.0));
    assert_eq!(a[0].0, "p.0");
}

#[test]
fn depart_attributes_distributions_and_classes() {
    let mut f = net();
    let rou = r#"<routes>
    <vType id="bus" vClass="bus"/>
    <vType id="bike" vClass="bicycle"/>
    <vTypeDistribution id="mix">
        <vType id="a" probability="1" speedDev="0"/>
        <vType id="b" probability="3" speedDev="0"/>
    </vTypeDistribution>
    <route id="we" edges="west_in east_out"/>
    <vehicle id="v0" type="bus" route="we" depart="0" departPos="random" departSpeed="random" departLane="random"/>
    <vehicle id="v1" type="mix" route="we" depart="1" departPos="last" departSpeed="avg" departLane="free"/>
    <vehicle id="v2" type="mix" depart="2">
        <routeDistribution>
            <route edges="west_in east_out" probability="1"/>
        </routeDistribution>
    </vehicle>
</routes>
"#;
    let w = import_routes("d.rou.xml", rou, &mut f).unwrap();
    assert!(w.iter().any(|w| w.contains("vClass bus")), "{w:?}");
    let bus = f.vehicle_types.iter().find(|t| t.id == "bus").unwrap();
    assert_eq!((bus.length, bus.accel, bus.max_speed), (12.0, 1.2, 27.78));
    let v0 = &f.vehicles[0];
    let len = f
        .network
        .edges
        .iter()
        .find(|e| e.id == "west_in")
        .unwrap()
        .length;
    let p = v0.pos.unwrap();
    assert!(p >= 12.0 && p <= len, "{p}");
    assert!(v0.speed >= 0.0 && v0.speed <= 27.78);
    assert_eq!(f.vehicles[1].pos, None);
    assert!(["a", "b"].contains(&f.vehicles[1].vtype.as_deref().unwrap()));
    assert_eq!(routes(&f, &f.vehicles[2].route), ["west_in", "east_out"]);
    f.build().unwrap();
    // A bicycle type may be defined; a vehicle of it is refused, naming both.
    let bad = "<routes>\n  <vType id=\"bike\" vClass=\"bicycle\"/>\n  <trip id=\"b\" type=\"bike\" depart=\"0\" from=\"west_in\" to=\"east_out\"/>\n</routes>\n";
    let e = import_routes("b.rou.xml", bad, &mut net())
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("b.rou.xml:3:") && e.contains("bicycle"),
        "{e}"
    );
    let e = import_routes(
        "l.rou.xml",
        "<routes>\n<trip id=\"x\" depart=\"0\" from=\"west_in\" to=\"east_out\" departLane=\"3\"/>\n</routes>",
        &mut net(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("l.rou.xml:2:") && e.contains("1 lanes"),
        "{e}"
    );
}

#[test]
fn a_vehicle_longer_than_its_depart_edge_departs_as_in_sumo_and_additionals_read() {
    // SUMO's `base`: the front at the end of a lane shorter than the vehicle, the back
    // sticking out behind (RESCO's ingolstadt nets depart cars on 0.2 m edges).
    let rou = "<additionals>\n  <vType id=\"long\" length=\"900\"/>\n  <trip id=\"x\" type=\"long\" depart=\"0\" from=\"west_in\" to=\"east_out\"/>\n</additionals>\n";
    let mut f = net();
    import_routes("a.add.xml", rou, &mut f).unwrap();
    let b = f.build().unwrap();
    let west = b.network.edge_by_name("west_in").unwrap();
    let len = b.network.edge_length(west);
    assert!(len < 900.0);
    let mut sim =
        pherl_traffic::Simulation::new(b.network, b.demand, pherl_traffic::SimConfig::default())
            .unwrap();
    sim.step();
    let v = sim.vehicle(pherl_traffic::VehicleId(0)).expect("inserted");
    // Inserted with its front at the lane's end: after one step it is in the junction.
    assert!(v.in_junction && v.edge == west, "{v:?} (lane {len} m)");
    sim.run_until_all_arrived(3600);
    assert!(sim.all_arrived());
}

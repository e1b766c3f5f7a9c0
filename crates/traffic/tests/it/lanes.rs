//! Lane choice and short lanes on hand-built networks: vehicles take the lane their
//! route needs before an edge too short to change lanes on (SUMO's best lanes over the
//! route), and a vehicle longer than such an edge still crosses the junction after it.

use pherl_traffic::*;

fn node(id: &str, x: f64, y: f64) -> NodeDesc {
    NodeDesc {
        id: id.into(),
        x,
        y,
    }
}

fn edge(id: &str, from: &str, to: &str, length: f64, lanes: u32) -> EdgeDesc {
    EdgeDesc {
        id: id.into(),
        from: from.into(),
        to: to.into(),
        length,
        speed: 13.9,
        lanes,
        priority: 0,
        source_lane_offset: 0,
    }
}

/// `a` (2 lanes, 150 m) → `b` (2 lanes, `b_len` m) → `left` from `b`'s lane 1 only,
/// `right` from its lane 0 only; `a`'s lanes lead straight into `b`'s.
fn fork(b_len: f64) -> Network {
    let desc = NetworkDesc {
        nodes: vec![
            node("s", 0.0, 0.0),
            node("m", 150.0, 0.0),
            node("f", 150.0 + b_len, 0.0),
            node("l", 150.0 + b_len, 200.0),
            node("r", 150.0 + b_len, -200.0),
        ],
        edges: vec![
            edge("a", "s", "m", 150.0, 2),
            edge("b", "m", "f", b_len, 2),
            edge("left", "f", "l", 200.0, 1),
            edge("right", "f", "r", 200.0, 1),
        ],
        connections: vec![
            ConnectionDesc::new("a", 0, "b", 0),
            ConnectionDesc::new("a", 1, "b", 1),
            ConnectionDesc::new("b", 1, "left", 0),
            ConnectionDesc::new("b", 0, "right", 0),
        ],
        traffic_lights: vec![],
    };
    Network::from_desc(&desc).unwrap()
}

#[test]
fn vehicles_change_to_the_lane_their_route_needs_before_a_short_edge() {
    let net = fork(6.0);
    let (a, b, left) = (
        net.edge_by_name("a").unwrap(),
        net.edge_by_name("b").unwrap(),
        net.edge_by_name("left").unwrap(),
    );
    let mut d = Demand::new();
    let r = d.add_route(vec![a, b, left]);
    // Inserted on the right lane of `a`: only `a`'s left lane leads on to `left`.
    d.add_flow(Departure::new(0.0, r), 10, 4.0);
    let cfg = SimConfig {
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    let mut on_b = std::collections::BTreeMap::new();
    for _ in 0..300 {
        sim.step();
        for v in sim.running_vehicles() {
            let x = sim.vehicle(v).unwrap();
            if x.edge == b && !x.in_junction {
                on_b.entry(v).or_insert(x.lane_index);
            }
        }
        if sim.all_arrived() {
            break;
        }
    }
    assert!(sim.all_arrived(), "not all arrived by t = {}", sim.time());
    assert_eq!(on_b.len(), 10);
    // Each came onto `b` on its lane 1: it changed lanes on `a`, where it could.
    for (v, lane) in on_b {
        assert_eq!(lane, 1, "vehicle {v:?} entered b on lane {lane}");
    }
}

#[test]
fn a_vehicle_longer_than_a_short_edge_crosses_the_junction_after_it() {
    // s → m: 100 m; m → f: 8 m; f → e: 100 m; a 12 m bus.
    let desc = NetworkDesc {
        nodes: vec![
            node("s", 0.0, 0.0),
            node("m", 100.0, 0.0),
            node("f", 108.0, 0.0),
            node("e", 208.0, 0.0),
        ],
        edges: vec![
            edge("a", "s", "m", 100.0, 1),
            edge("b", "m", "f", 8.0, 1),
            edge("c", "f", "e", 100.0, 1),
        ],
        connections: vec![
            ConnectionDesc::new("a", 0, "b", 0),
            ConnectionDesc::new("b", 0, "c", 0),
        ],
        traffic_lights: vec![],
    };
    let net = Network::from_desc(&desc).unwrap();
    let route: Vec<EdgeId> = ["a", "b", "c"]
        .iter()
        .map(|e| net.edge_by_name(e).unwrap())
        .collect();
    let mut d = Demand::new();
    let bus = d.add_type(VehicleType {
        length: 12.0,
        ..VehicleType::default()
    });
    let r = d.add_route(route);
    d.add_departure(Departure {
        vtype: bus,
        ..Departure::new(0.0, r)
    });
    let cfg = SimConfig {
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    // Free flow: about 208 m at up to 13.9 m/s.
    sim.run_until_all_arrived(60);
    assert!(
        sim.all_arrived(),
        "the bus still runs at t = {}",
        sim.time()
    );
}

/// West → east straight and west → north left from one lane, the left turn yielding
/// to the opposing east → west flow; with `wait_pos`, its internal junction.
fn shared_left_lane(wait_pos: Option<f64>) -> Network {
    let rows = |foes: Vec<u32>, response: Vec<u32>| (Some(foes), Some(response));
    let mut connections = vec![
        ConnectionDesc::new("w_in", 0, "e_out", 0),
        ConnectionDesc::new("w_in", 0, "n_out", 0),
        ConnectionDesc::new("e_in", 0, "w_out", 0),
    ];
    for (c, (foes, response)) in connections.iter_mut().zip([
        rows(vec![], vec![]),
        rows(vec![2], vec![2]),
        rows(vec![1], vec![]),
    ]) {
        c.foes = foes;
        c.response = response;
        c.length = Some(15.0);
    }
    connections[1].wait_pos = wait_pos;
    let desc = NetworkDesc {
        nodes: vec![
            node("W", -200.0, 0.0),
            node("C", 0.0, 0.0),
            node("E", 200.0, 0.0),
            node("N", 0.0, 200.0),
        ],
        edges: vec![
            edge("w_in", "W", "C", 200.0, 1),
            edge("e_out", "C", "E", 200.0, 1),
            edge("n_out", "C", "N", 200.0, 1),
            edge("e_in", "E", "C", 200.0, 1),
            edge("w_out", "C", "W", 200.0, 1),
        ],
        connections,
        traffic_lights: vec![],
    };
    Network::from_desc(&desc).unwrap()
}

/// `shared_left_lane(wait_pos)` under an opposing flow of `flow` vehicles at 13.9 m/s,
/// one every `headway` s from t = 0, with vehicles from `w_in` departing at
/// `(time, exit edge)`: runs `steps` steps, checks every vehicle arrived and that no
/// conflict was left, and returns the arrival time of each `w_in` vehicle.
fn opposed_from_west(
    wait_pos: Option<f64>,
    flow: u32,
    headway: f64,
    west: &[(f64, &str)],
    steps: usize,
) -> Vec<f64> {
    let net = shared_left_lane(wait_pos);
    let e = |n: &str| net.edge_by_name(n).unwrap();
    let mut d = Demand::new();
    let opposing = d.add_route(vec![e("e_in"), e("w_out")]);
    d.add_flow(
        Departure {
            speed: 13.9,
            ..Departure::new(0.0, opposing)
        },
        flow,
        headway,
    );
    let ids: Vec<_> = west
        .iter()
        .map(|&(t, exit)| {
            let r = d.add_route(vec![e("w_in"), e(exit)]);
            d.add_departure(Departure::new(t, r))
        })
        .collect();
    let cfg = SimConfig {
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    let mut arrival = vec![f64::NAN; ids.len()];
    for _ in 0..steps {
        sim.step();
        for (k, &v) in ids.iter().enumerate() {
            if arrival[k].is_nan() && sim.status(v) == Some(VehicleStatus::Arrived) {
                arrival[k] = sim.time();
            }
        }
    }
    assert!(sim.all_arrived());
    assert_eq!(sim.last_step_stats().conflicts, 0);
    arrival
}

/// The arrival times of a left-turner (t = 20 s) and a straight vehicle behind it
/// (t = 22 s) on the shared lane, under an opposing flow every 2 s until t = 80 s.
fn left_then_straight(wait_pos: Option<f64>) -> (f64, f64) {
    let a = opposed_from_west(wait_pos, 40, 2.0, &[(20.0, "n_out"), (22.0, "e_out")], 400);
    (a[0], a[1])
}

#[test]
fn a_left_turner_waits_inside_the_junction_and_frees_the_lane_behind_it() {
    // Without an internal junction the left-turner waits at the stop line for the end
    // of the opposing flow, and the straight vehicle behind it with it.
    let (l, s) = left_then_straight(None);
    assert!(s > l && s > 80.0, "without: left {l}, straight {s}");
    // With one it drives in to the waiting position: the straight one passes it.
    let (l, s) = left_then_straight(Some(5.0));
    assert!(s < 60.0 && s < l, "with: left {l}, straight {s}");
    assert!(
        l > 80.0,
        "the left-turner waited for the opposing flow: {l}"
    );
}

#[test]
fn best_lane_departures_start_on_a_lane_of_their_route_with_the_most_room() {
    // `fork`: only `a`'s lane 1 leads on to `left` (through `b`'s lane 1), only its lane
    // 0 on to `right`.
    let net = fork(6.0);
    let e = |n: &str| net.edge_by_name(n).unwrap();
    let mut d = Demand::new();
    let left = d.add_route(vec![e("a"), e("b"), e("left")]);
    let right = d.add_route(vec![e("a"), e("b"), e("right")]);
    let one = d.add_route(vec![e("a")]);
    let best = |t: f64, r: RouteId| Departure {
        lane: BEST_LANE,
        ..Departure::new(t, r)
    };
    let l = d.add_departure(best(0.0, left));
    let r = d.add_departure(best(0.0, right));
    // On a one-edge route both lanes are best: the first takes the rightmost, the next
    // (inserted while the first still stands at the start) the other one.
    let o1 = d.add_departure(best(40.0, one));
    let o2 = d.add_departure(best(40.0, one));
    let cfg = SimConfig {
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    let mut first_lane = std::collections::BTreeMap::new();
    for _ in 0..50 {
        sim.step();
        for v in sim.running_vehicles() {
            first_lane
                .entry(v)
                .or_insert(sim.vehicle(v).unwrap().lane_index);
        }
    }
    assert_eq!(first_lane[&l], 1);
    assert_eq!(first_lane[&r], 0);
    assert_eq!((first_lane[&o1], first_lane[&o2]), (0, 1));
}

#[test]
fn a_minor_movement_takes_a_gap_of_its_clearing_time_plus_the_time_gap() {
    // The opposing flow every 8 s at 13.9 m/s (until 112 s). The left turn (15 m
    // movement, standing at the line) clears in about 3.2 s and needs 1 s on top (SUMO's
    // `jmTimegapMinor`): it goes in a gap of the flow, long before it ends (it used to
    // want the gap after the foe's decision point, 54 m further).
    let arrival = opposed_from_west(None, 15, 8.0, &[(10.0, "n_out")], 300)[0];
    assert!(arrival < 90.0, "the left-turner arrived at {arrival}");
}

#[test]
fn a_foe_whose_way_out_is_full_does_not_hold_a_minor_movement() {
    // A vehicle stands at the start of `w_out` (before a closure): the opposing vehicle
    // stands at the stop line of `e_in` for good (no room after it). SUMO's foes ignore
    // such a vehicle (`willPass = false`): the left-turner goes.
    let net = shared_left_lane(None);
    let e = |n: &str| net.edge_by_name(n).unwrap();
    let mut d = Demand::new();
    let parked = d.add_route(vec![e("w_out")]);
    let opposing = d.add_route(vec![e("e_in"), e("w_out")]);
    let left = d.add_route(vec![e("w_in"), e("n_out")]);
    d.add_departure(Departure {
        pos: Some(5.5),
        ..Departure::new(0.0, parked)
    });
    let o = d.add_departure(Departure::new(0.0, opposing));
    let l = d.add_departure(Departure::new(20.0, left));
    let cfg = SimConfig {
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        blockages: vec![Blockage {
            lane: net.lane_id(e("w_out"), 0).unwrap(),
            start: 8.0,
            length: 10.0,
            from: 0.0,
            until: None,
        }],
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    for _ in 0..200 {
        sim.step();
    }
    let foe = sim.vehicle(o).expect("the opposing vehicle waits");
    assert!(!foe.in_junction && foe.position > 199.0, "{foe:?}");
    assert_eq!(
        sim.status(l),
        Some(VehicleStatus::Arrived),
        "the left-turner"
    );
}

/// The number of vehicles of a flow every 2 s from t = 0 (queued at a red light until
/// t = 30 s) that cross in the following 40 s of green: SUMO's passenger cars, dawdling
/// with `sigma`.
fn crossed_in_green(sigma: f64, seed: u64) -> usize {
    let net = super::signals::signalized_intersection(&[("rr", 30.0), ("Gr", 40.0), ("rr", 100.0)]);
    let w = net.edge_by_name("west_in").unwrap();
    let mut d = Demand::new();
    let r = d.add_route(vec![w, net.edge_by_name("east_out").unwrap()]);
    // SUMO's passenger car.
    let car = d.add_type(VehicleType {
        accel: 2.6,
        decel: 4.5,
        sigma: Some(sigma),
        ..VehicleType::default()
    });
    d.add_flow(
        Departure {
            vtype: car,
            ..Departure::new(0.0, r)
        },
        30,
        2.0,
    );
    let cfg = SimConfig {
        seed,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    for _ in 0..70 {
        sim.step();
    }
    (0..30)
        .filter(|&k| {
            sim.status(VehicleId(k)) == Some(VehicleStatus::Arrived)
                || sim
                    .vehicle(VehicleId(k))
                    .is_some_and(|x| x.in_junction || x.edge != w)
        })
        .count()
}

#[test]
fn a_queue_discharges_at_green_without_creeping_to_the_line() {
    // A vehicle asks for the crossing while it could still stop after speeding up in
    // the step. Deciding by its speed alone, a dawdling one (SUMO's sigma 0.5) found
    // itself too slow to ask until it had crept to the line: 66 crossed over these five
    // seeds, 79 now.
    let n: usize = (0..5).map(|s| crossed_in_green(0.5, s)).sum();
    assert!(n >= 75, "{n} crossed");
    // Without dawdling nobody creeps: 19 of 30 each time, as before.
    assert_eq!(crossed_in_green(0.0, 0), 19);
}

#[test]
fn a_turn_is_driven_at_its_connection_speed() {
    // The highest speed on the movement west_in -> east_out (40 m) of a lone vehicle.
    let top = |speed: Option<f64>| {
        let mut desc = Network::intersection_desc(200.0, 13.9);
        for c in &mut desc.connections {
            c.speed = speed;
            c.length = Some(40.0);
        }
        let net = Network::from_desc(&desc).unwrap();
        let e = |n: &str| net.edge_by_name(n).unwrap();
        let mut d = Demand::new();
        let r = d.add_route(vec![e("west_in"), e("east_out")]);
        d.add_departure(Departure {
            speed: 13.9,
            ..Departure::new(0.0, r)
        });
        let cfg = SimConfig {
            sigma: 0.0,
            junction_control: JunctionControl::Builtin(RightOfWay::Network),
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(net, d, cfg).unwrap();
        let mut top: f64 = 0.0;
        for _ in 0..60 {
            sim.step();
            for v in sim.running_vehicles() {
                let x = sim.vehicle(v).unwrap();
                if x.in_junction {
                    top = top.max(x.speed);
                }
            }
        }
        top
    };
    // SUMO's internal lanes carry the turning speed (netconvert: from the radius).
    assert!(top(Some(6.0)) <= 6.0 + 1e-9, "{}", top(Some(6.0)));
    assert!(top(None) > 10.0, "{}", top(None));
}

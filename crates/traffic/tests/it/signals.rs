//! Traffic lights, per-link right of way (`RightOfWay::Network`) and teleports:
//! vehicles enter a signalized link only while its light lets them (never at red; at
//! yellow only when they could no longer stop), queues discharge at green, stop signs
//! make vehicles halt, stuck vehicles teleport along their route.

use pherl_traffic::*;

/// The single intersection (west→east major, south→north minor) under a light that
/// gives `green` s of green to each in turn with 3 s of yellow, and two flows.
/// The two-leg intersection (200 m legs, 13.9 m/s) under one light `C` running `phases`
/// (state over its two links, duration s), every connection signalized in order.
pub(crate) fn signalized_intersection(phases: &[(&str, f64)]) -> Network {
    let mut desc = Network::intersection_desc(200.0, 13.9);
    desc.traffic_lights = vec![TrafficLightDesc {
        id: "C".into(),
        offset: 0.0,
        phases: phases
            .iter()
            .map(|&(s, d)| PhaseDesc {
                duration: d,
                state: s.into(),
                ..PhaseDesc::default()
            })
            .collect(),
        ..TrafficLightDesc::default()
    }];
    for (k, c) in desc.connections.iter_mut().enumerate() {
        c.signal = Some(SignalLink {
            tl: "C".into(),
            index: k as u32,
        });
    }
    Network::from_desc(&desc).unwrap()
}

fn signalized(green: f64, per_flow: u32, period: f64) -> Simulation {
    let net = signalized_intersection(&[("Gr", green), ("yr", 3.0), ("rG", green), ("ry", 3.0)]);
    let mut d = Demand::new();
    for leg in ["west_in", "south_in"] {
        let e = net.edge_by_name(leg).unwrap();
        let to = if leg == "west_in" {
            "east_out"
        } else {
            "north_out"
        };
        let r = d.add_route(vec![e, net.edge_by_name(to).unwrap()]);
        d.add_flow(
            Departure {
                speed: 10.0,
                ..Departure::new(0.0, r)
            },
            per_flow,
            period,
        );
    }
    let cfg = SimConfig {
        seed: 3,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

#[test]
fn vehicles_enter_a_signalized_link_only_when_its_light_allows() {
    let mut sim = signalized(20.0, 30, 2.0);
    let legs: Vec<EdgeId> = ["west_in", "south_in"]
        .iter()
        .map(|l| sim.network().edge_by_name(l).unwrap())
        .collect();
    // Vehicles on each approach (not yet past the stop line) after the last step.
    let mut approaching: Vec<Vec<VehicleId>> = vec![vec![]; 2];
    let mut entered = [0usize; 2];
    let mut yellow_entries = 0;
    for _ in 0..1200 {
        let t0 = sim.time();
        sim.step();
        // The states this step's right of way saw (set at its start).
        let seen: Vec<LinkState> = (0..2).map(|k| sim.link_state(ConnectionId(k))).collect();
        for k in 0..2 {
            let on = |sim: &Simulation, v: VehicleId| {
                sim.vehicle(v)
                    .is_some_and(|x| !x.in_junction && x.edge == legs[k])
            };
            for &v in &approaching[k] {
                if on(&sim, v) {
                    continue;
                }
                entered[k] += 1;
                // Granted in this step or before (a reservation is taken back at red
                // from a vehicle that can stop): never across a red line.
                let state = seen[k];
                assert_ne!(
                    state,
                    LinkState::Red,
                    "vehicle {v:?} crossed link {k} at red (t = {t0})"
                );
                if state == LinkState::Yellow {
                    yellow_entries += 1;
                }
            }
            approaching[k] = sim.running_vehicles().filter(|&v| on(&sim, v)).collect();
        }
        assert_eq!(sim.last_step_stats().conflicts, 0, "at t = {}", sim.time());
        if sim.all_arrived() {
            break;
        }
    }
    assert!(sim.all_arrived(), "not all arrived by t = {}", sim.time());
    assert_eq!(entered, [30, 30]);
    assert!(yellow_entries <= 6, "{yellow_entries} entries at yellow");
}

#[test]
fn a_red_light_holds_the_queue_and_green_discharges_it() {
    // 60 s of green each way: the south flow waits through the first green.
    let mut sim = signalized(60.0, 10, 1.5);
    let south = sim.network().connection(ConnectionId(1)).via;
    let mut first_south_entry = None;
    for _ in 0..400 {
        sim.step();
        if first_south_entry.is_none()
            && sim
                .running_vehicles()
                .any(|v| sim.vehicle(v).unwrap().lane == south)
        {
            first_south_entry = Some(sim.time());
        }
    }
    let t = first_south_entry.expect("the south flow crossed");
    // Red for south until 60 + 3 s; it enters within a few seconds of its green.
    assert!((63.0..70.0).contains(&t), "first south entry at {t}");
    assert!(sim.all_arrived());
    assert!(sim.signal_phase(0).is_some());
}

#[test]
fn a_stop_sign_makes_every_vehicle_halt_before_it_enters() {
    let mut desc = Network::intersection_desc(200.0, 13.9);
    desc.connections[1].state = Some(LinkState::Stop);
    desc.connections[1].response = Some(vec![0]);
    let net = Network::from_desc(&desc).unwrap();
    let mut d = Demand::new();
    let s_in = net.edge_by_name("south_in").unwrap();
    let r = d.add_route(vec![s_in, net.edge_by_name("north_out").unwrap()]);
    d.add_flow(
        Departure {
            speed: 13.0,
            ..Departure::new(0.0, r)
        },
        5,
        8.0,
    );
    let cfg = SimConfig {
        seed: 1,
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    sim.run_until_all_arrived(600);
    assert!(sim.all_arrived());
    for k in 0..5 {
        let trip = sim.trip(VehicleId(k)).unwrap();
        assert!(
            trip.stops >= 1,
            "vehicle {k} crossed a stop sign without halting: {trip:?}"
        );
    }
}

#[test]
fn explicit_rows_replace_the_geometric_conflicts() {
    let mut desc = Network::intersection_desc(100.0, 13.9);
    // Declared not to conflict (as SUMO's rows would for a separated crossing).
    desc.connections[0].foes = Some(vec![]);
    let net = Network::from_desc(&desc).unwrap();
    assert_eq!(net.foes(ConnectionId(0)).count(), 0);
    assert_eq!(net.foes(ConnectionId(1)).count(), 0);
    // A row naming a connection of another junction or itself is refused by field.
    let mut bad = Network::intersection_desc(100.0, 13.9);
    bad.connections[0].response = Some(vec![0]);
    let e = Network::from_desc(&bad).unwrap_err().to_string();
    assert!(
        e.contains("connection 0.response") && e.contains("itself"),
        "{e}"
    );
    bad.connections[0].response = Some(vec![7]);
    let e = Network::from_desc(&bad).unwrap_err().to_string();
    assert!(e.contains("7 is not a connection index"), "{e}");
    bad.connections[0].response = None;
    bad.connections[0].signal = Some(SignalLink {
        tl: "nope".into(),
        index: 0,
    });
    let e = Network::from_desc(&bad).unwrap_err().to_string();
    assert!(
        e.contains("connection 0.signal.tl") && e.contains("nope"),
        "{e}"
    );
}

#[test]
fn stuck_vehicles_teleport_along_their_route_and_arrive() {
    // A lane closed for good in front of five vehicles: each in turn stands at the
    // closure, is teleported after 30 s onto the next edge of its route, and arrives.
    let net = Network::intersection(200.0, 13.9).unwrap();
    let west = net.edge_by_name("west_in").unwrap();
    let east = net.edge_by_name("east_out").unwrap();
    let lane = net.lane_id(west, 0).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(vec![west, east]);
    d.add_flow(Departure::new(0.0, r), 5, 2.0);
    let mut cfg = SimConfig {
        seed: 1,
        blockages: vec![Blockage {
            lane,
            start: 150.0,
            length: 50.0,
            from: 0.0,
            until: None,
        }],
        ..SimConfig::default()
    };
    // Without teleports nobody arrives.
    let mut stuck = Simulation::new(net.clone(), d.clone(), cfg.clone()).unwrap();
    stuck.run_until_all_arrived(600);
    assert_eq!((stuck.arrived(), stuck.teleports()), (0, 0));
    cfg.time_to_teleport = Some(30.0);
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    let mut on_east = 0;
    for _ in 0..600 {
        sim.step();
        for v in sim.running_vehicles().collect::<Vec<_>>() {
            let view = sim.vehicle(v).unwrap();
            // Never past the closure on its own lane.
            assert!(view.edge != west || view.in_junction || view.position <= 150.0 + 1e-9);
            if view.edge == east {
                on_east += 1;
            }
        }
        if sim.all_arrived() {
            break;
        }
    }
    assert!(
        sim.all_arrived(),
        "arrived {} by t = {}",
        sim.arrived(),
        sim.time()
    );
    assert_eq!(sim.teleports(), 5);
    assert!(on_east > 0, "they came back on the next edge and drove it");
    // One vehicle teleports at a time: the front one, 30 s after it stopped.
    let arrivals: Vec<f64> = (0..5)
        .map(|k| sim.trip(VehicleId(k)).unwrap().arrival.unwrap())
        .collect();
    assert!(
        arrivals.windows(2).all(|w| w[1] - w[0] >= 29.0),
        "{arrivals:?}"
    );
    let bad = SimConfig {
        time_to_teleport: Some(0.0),
        ..SimConfig::default()
    };
    let net = Network::intersection(200.0, 13.9).unwrap();
    let e = Simulation::new(net, Demand::new(), bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("time_to_teleport"), "{e}");
}

/// The intersection of [`signalized_intersection`] under an actuated program (greens
/// min 5 s, max 30 s, 3 s yellows), with `per_flow` vehicles every `period` s on the
/// west leg only.
fn actuated_west_only(per_flow: u32, period: f64) -> Simulation {
    let mut desc = Network::intersection_desc(200.0, 13.9);
    let ph = |d: f64, s: &str, green: bool| PhaseDesc {
        duration: d,
        state: s.into(),
        min_dur: green.then_some(5.0),
        max_dur: green.then_some(30.0),
        ..PhaseDesc::default()
    };
    desc.traffic_lights = vec![TrafficLightDesc {
        id: "C".into(),
        kind: ProgramKind::Actuated,
        phases: vec![
            ph(20.0, "Gr", true),
            ph(3.0, "yr", false),
            ph(20.0, "rG", true),
            ph(3.0, "ry", false),
        ],
        ..TrafficLightDesc::default()
    }];
    for (k, c) in desc.connections.iter_mut().enumerate() {
        c.signal = Some(SignalLink {
            tl: "C".into(),
            index: k as u32,
        });
    }
    let net = Network::from_desc(&desc).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(vec![
        net.edge_by_name("west_in").unwrap(),
        net.edge_by_name("east_out").unwrap(),
    ]);
    if per_flow > 0 {
        d.add_flow(
            Departure {
                speed: 13.9,
                ..Departure::new(0.0, r)
            },
            per_flow,
            period,
        );
    }
    let cfg = SimConfig {
        seed: 1,
        sigma: 0.0,
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

/// The phase of light 0 at each second `0..secs` (after each step).
fn phases(sim: &mut Simulation, secs: usize) -> Vec<usize> {
    (0..secs)
        .map(|_| {
            sim.step();
            sim.signal_phase(0).unwrap()
        })
        .collect()
}

/// The lengths of the runs of `phase` in `seq`, the last (unfinished) one left out.
fn runs(seq: &[usize], phase: usize) -> Vec<usize> {
    let mut out = vec![];
    let mut n = 0;
    for w in seq.windows(2) {
        if w[0] == phase {
            n += 1;
            if w[1] != phase {
                out.push(n);
                n = 0;
            }
        }
    }
    out
}

#[test]
fn an_actuated_light_places_its_loops_where_sumo_does() {
    let sim = actuated_west_only(0, 1.0);
    let net = sim.network();
    let Detectors::Loops(l) = &net.traffic_lights()[0].detectors else {
        panic!("no loops")
    };
    // One loop per incoming lane, min(2 s · 13.9 m/s, (5 / 1.9 + 0.5) · 7.5 m) = 23.49 m
    // before the 200 m lane's end, each extending the green of its own phase.
    assert_eq!(l.loops.len(), 2);
    for lo in &l.loops {
        assert_eq!(lo.lane, lo.serves);
        assert!(
            (lo.pos - (200.0 - (5.0 / 1.9 + 0.5) * 7.5)).abs() < 1e-9,
            "{lo:?}"
        );
        assert_eq!(lo.end, lo.pos);
    }
    assert_eq!(l.by_phase, vec![vec![0], vec![], vec![1], vec![]]);
}

#[test]
fn an_actuated_light_without_traffic_runs_its_min_durations() {
    let mut sim = actuated_west_only(0, 1.0);
    let seq = phases(&mut sim, 120);
    // SUMO's start: the first phase is tried after its minDur; then 5 s greens, 3 s yellows.
    assert_eq!(&seq[..5], &[0; 5]);
    assert!(runs(&seq, 0)[1..].iter().all(|&n| n == 5), "{seq:?}");
    assert!(runs(&seq, 2).iter().all(|&n| n == 5), "{seq:?}");
    assert!(runs(&seq, 1).iter().all(|&n| n == 3), "{seq:?}");
}

#[test]
fn an_actuated_light_holds_green_for_a_steady_flow_until_max_dur() {
    // A vehicle every 2 s on the west leg (gaps below max-gap 3 s): its green runs to
    // maxDur 30 s; the empty south leg gets only its minDur.
    let mut sim = actuated_west_only(200, 2.0);
    let seq = phases(&mut sim, 300);
    let west = runs(&seq, 0);
    assert!(
        west.len() >= 4 && west[1..].iter().all(|&n| n == 30),
        "{west:?}"
    );
    assert!(runs(&seq, 2).iter().all(|&n| n == 5), "{seq:?}");
    // A vehicle every 6 s (gaps over max-gap): the green ends soon after each passes.
    let mut sparse = actuated_west_only(60, 6.0);
    let seq = phases(&mut sparse, 300);
    let w = runs(&seq, 0);
    assert!(w[1..].iter().all(|&n| n < 30), "{w:?}");
    assert!(w[1..].iter().any(|&n| n > 5), "{w:?}");
}

#[test]
fn actuated_programs_refuse_bad_descriptions_by_field() {
    let mut desc = Network::intersection_desc(200.0, 13.9);
    let base = TrafficLightDesc {
        id: "C".into(),
        kind: ProgramKind::Actuated,
        phases: vec![
            PhaseDesc {
                duration: 20.0,
                state: "Gr".into(),
                min_dur: Some(5.0),
                max_dur: Some(30.0),
                ..PhaseDesc::default()
            },
            PhaseDesc {
                duration: 20.0,
                state: "rG".into(),
                ..PhaseDesc::default()
            },
        ],
        ..TrafficLightDesc::default()
    };
    for (k, c) in desc.connections.iter_mut().enumerate() {
        c.signal = Some(SignalLink {
            tl: "C".into(),
            index: k as u32,
        });
    }
    let err = |tl: TrafficLightDesc| {
        let mut d = desc.clone();
        d.traffic_lights = vec![tl];
        Network::from_desc(&d).unwrap_err().to_string()
    };
    let mut t = base.clone();
    t.phases[0].max_dur = Some(4.0);
    assert!(err(t).contains("phases[0].max_dur"));
    let mut t = base.clone();
    t.kind = ProgramKind::Static;
    assert!(err(t).contains("phases[0].min_dur"));
    let mut t = base.clone();
    t.params.min_time_loss = Some(1.0);
    assert!(err(t).contains("params"));
    let mut t = base.clone();
    t.params.max_gap = Some(-1.0);
    assert!(err(t).contains("params.max_gap"));
    let mut t = base.clone();
    t.params
        .lanes
        .insert("nowhere_0".into(), LaneSignalParams::default());
    assert!(err(t).contains("params.lanes.nowhere_0"));
    let mut t = base;
    t.params.lanes.insert(
        "west_in_0".into(),
        LaneSignalParams {
            no_detector: true,
            ..LaneSignalParams::default()
        },
    );
    let mut d = desc.clone();
    d.traffic_lights = vec![t];
    let net = Network::from_desc(&d).unwrap();
    let Detectors::Loops(l) = &net.traffic_lights()[0].detectors else {
        panic!()
    };
    assert!(l.loops.is_empty(), "NO_DETECTOR lane got a loop: {l:?}");
}

#[test]
fn an_externally_controlled_light_shows_what_it_was_set_to_until_released() {
    // The program would give the west flow green at once; the controller holds it red.
    let mut sim = signalized(20.0, 10, 2.0);
    assert!(!sim.signal_is_external(0));
    sim.set_signal_state(0, "rG").unwrap();
    assert!(sim.signal_is_external(0));
    let west_via = sim.network().connection(ConnectionId(0)).via;
    let mut south_in = 0;
    for _ in 0..120 {
        sim.step();
        assert_eq!(sim.link_state(ConnectionId(0)), LinkState::Red);
        assert_eq!(sim.link_state(ConnectionId(1)), LinkState::Major);
        assert_eq!(sim.lane_vehicles(west_via).count(), 0, "t = {}", sim.time());
        south_in += sim
            .lane_vehicles(sim.network().connection(ConnectionId(1)).via)
            .count();
    }
    assert!(south_in > 0, "the south flow never crossed at its green");
    assert_eq!(
        sim.signal_links(0).unwrap(),
        vec![LinkState::Red, LinkState::Major]
    );
    // The per-link form, then the program again: the west queue discharges.
    sim.set_signal_links(0, &[LinkState::Yellow, LinkState::Red])
        .unwrap();
    sim.step();
    assert_eq!(sim.link_state(ConnectionId(0)), LinkState::Yellow);
    sim.release_signal(0);
    assert!(!sim.signal_is_external(0));
    sim.run_until_all_arrived(2000);
    assert!(sim.all_arrived());
    // Bad input: errors naming the light, nothing changes.
    let e = sim.set_signal_state(0, "G").unwrap_err().to_string();
    assert!(e.contains("'C'.state") && e.contains("controls 2"), "{e}");
    let e = sim.set_signal_state(0, "Gq").unwrap_err().to_string();
    assert!(e.contains("'q'"), "{e}");
    assert!(!sim.signal_is_external(0));
    let e = sim.set_signal_state(7, "Gr").unwrap_err().to_string();
    assert!(
        e.contains("index 7") && e.contains("1 traffic lights"),
        "{e}"
    );
    assert!(sim.set_signal_links(0, &[LinkState::Red]).is_err());
}

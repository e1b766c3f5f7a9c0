//! Invalid networks, demands, blockages and configs are rejected when built.

use pherl_traffic::*;

fn road() -> Network {
    Network::straight_road(2, 500.0, 20.0).unwrap()
}

fn demand_on(net: &Network) -> (Demand, RouteId) {
    let mut d = Demand::new();
    let r = d.add_route(net.builtin_routes()[0].clone());
    (d, r)
}

#[test]
fn bad_builder_arguments() {
    assert!(matches!(
        Network::straight_road(0, 100.0, 20.0),
        Err(TrafficError::InvalidValue { .. })
    ));
    assert!(matches!(
        Network::straight_road(2, -5.0, 20.0),
        Err(TrafficError::InvalidValue { .. })
    ));
    assert!(matches!(
        Network::straight_road(2, 100.0, f64::NAN),
        Err(TrafficError::InvalidValue { .. })
    ));
    assert!(matches!(
        Network::intersection(0.0, 20.0),
        Err(TrafficError::InvalidValue { .. })
    ));
    assert!(matches!(
        Network::grid(0, 3, 100.0, 20.0),
        Err(TrafficError::InvalidValue { .. })
    ));
    let e = Network::straight_road(2, -5.0, 20.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("edge 'road'.length") && e.contains("> 0"), "{e}");
}

#[test]
fn bad_descriptions() {
    let mut d = Network::intersection_desc(100.0, 20.0);
    d.connections[0].from_lane = 3;
    assert!(matches!(
        Network::from_desc(&d),
        Err(TrafficError::LaneOutOfRange {
            lane: 3,
            lanes: 1,
            ..
        })
    ));
    let mut d = Network::intersection_desc(100.0, 20.0);
    d.connections[0].to = "north_out".into();
    d.connections[0].from = "east_out".into();
    assert!(matches!(
        Network::from_desc(&d),
        Err(TrafficError::DisjointConnection { .. })
    ));
    let mut d = Network::intersection_desc(100.0, 20.0);
    d.edges[0].to = "nowhere".into();
    assert!(matches!(
        Network::from_desc(&d),
        Err(TrafficError::UnknownNode { .. })
    ));
    let mut d = Network::intersection_desc(100.0, 20.0);
    d.edges[1].id = "west_in".into();
    assert!(matches!(
        Network::from_desc(&d),
        Err(TrafficError::DuplicateId { .. })
    ));
    let mut d = Network::intersection_desc(100.0, 20.0);
    d.connections[1].length = Some(-1.0);
    assert!(matches!(
        Network::from_desc(&d),
        Err(TrafficError::InvalidValue { .. })
    ));
}

#[test]
fn bad_routes_and_departures() {
    let net = Network::intersection(100.0, 20.0).unwrap();
    let we = net.edge_by_name("west_in").unwrap();
    let no = net.edge_by_name("north_out").unwrap();
    let mut d = Demand::new();
    let r = d.add_route(vec![we, no]);
    d.add_departure(Departure::new(0.0, r));
    let e = Simulation::new(net.clone(), d, SimConfig::default()).unwrap_err();
    assert!(matches!(e, TrafficError::UnconnectedRoute { .. }), "{e}");

    let mut d = Demand::new();
    let r = d.add_route(vec![]);
    d.add_departure(Departure::new(0.0, r));
    assert!(matches!(
        Simulation::new(net.clone(), d, SimConfig::default()),
        Err(TrafficError::EmptyRoute { .. })
    ));

    let mut d = Demand::new();
    let r = d.add_route(vec![EdgeId(99)]);
    d.add_departure(Departure::new(0.0, r));
    assert!(matches!(
        Simulation::new(net.clone(), d, SimConfig::default()),
        Err(TrafficError::UnknownEdge { .. })
    ));

    let net = road();
    type Mutator = Box<dyn Fn(&mut Departure)>;
    let cases: Vec<Mutator> = vec![
        Box::new(|x| x.lane = 2),
        Box::new(|x| x.time = -1.0),
        Box::new(|x| x.speed = 25.0),
        Box::new(|x| x.pos = Some(600.0)),
        Box::new(|x| x.route = RouteId(7)),
        Box::new(|x| x.vtype = VehicleTypeId(3)),
    ];
    for f in cases {
        let (mut d, r) = demand_on(&net);
        let mut dep = Departure::new(0.0, r);
        f(&mut dep);
        d.add_departure(dep);
        assert!(Simulation::new(net.clone(), d, SimConfig::default()).is_err());
    }
    let (mut d, r) = demand_on(&net);
    let t = d.add_type(VehicleType {
        decel: 0.0,
        ..VehicleType::default()
    });
    d.add_departure(Departure {
        vtype: t,
        ..Departure::new(0.0, r)
    });
    assert!(matches!(
        Simulation::new(net.clone(), d, SimConfig::default()),
        Err(TrafficError::InvalidValue { .. })
    ));
}

#[test]
fn bad_blockages_and_config() {
    let net = road();
    let lane = net.lane_id(EdgeId(0), 1).unwrap();
    let ok = Blockage {
        lane,
        start: 100.0,
        length: 50.0,
        from: 0.0,
        until: None,
    };
    let bad = [
        Blockage { start: 480.0, ..ok },
        Blockage { start: -1.0, ..ok },
        Blockage { length: 0.0, ..ok },
        Blockage {
            lane: LaneId(2),
            ..ok
        },
        Blockage {
            lane: LaneId(99),
            ..ok
        },
        Blockage {
            until: Some(0.0),
            ..ok
        },
    ];
    for b in bad {
        let (d, _) = demand_on(&net);
        let cfg = SimConfig {
            blockages: vec![b],
            ..SimConfig::default()
        };
        assert!(
            Simulation::new(net.clone(), d, cfg).is_err(),
            "{b:?} accepted"
        );
    }
    let (d, _) = demand_on(&net);
    let e = Simulation::new(
        net.clone(),
        d,
        SimConfig {
            blockages: vec![bad[0]],
            ..SimConfig::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, TrafficError::BlockageOutsideLane { .. }), "{e}");
    for cfg in [
        SimConfig {
            step_length: 0.0,
            ..SimConfig::default()
        },
        SimConfig {
            sigma: 1.5,
            ..SimConfig::default()
        },
    ] {
        let (d, _) = demand_on(&net);
        assert!(Simulation::new(net.clone(), d, cfg).is_err());
    }
    // Foe visibility: a distance >= 0, per junction by an existing node name.
    let (d, _) = demand_on(&net);
    let e = Simulation::new(
        net.clone(),
        d,
        SimConfig {
            foe_visibility: -1.0,
            ..SimConfig::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("foe_visibility"), "{e}");
    let (d, _) = demand_on(&net);
    let e = Simulation::new(
        net.clone(),
        d,
        SimConfig {
            junction_visibility: [("nowhere".to_string(), 10.0)].into_iter().collect(),
            ..SimConfig::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, TrafficError::UnknownNode { .. }), "{e}");
    let (d, _) = demand_on(&net);
    let e = Simulation::new(
        net.clone(),
        d,
        SimConfig {
            junction_visibility: [("end".to_string(), f64::NAN)].into_iter().collect(),
            ..SimConfig::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("junction_visibility.end"), "{e}");
    let (d, _) = demand_on(&net);
    assert!(
        Simulation::new(
            net.clone(),
            d,
            SimConfig {
                blockages: vec![ok],
                ..SimConfig::default()
            }
        )
        .is_ok()
    );
}

#[test]
fn geometry_queries() {
    let net = Network::grid(2, 2, 100.0, 20.0).unwrap();
    assert_eq!(net.edge_count(), 12);
    assert_eq!(net.junctions().count(), 4);
    for j in net.junctions() {
        assert_eq!(net.incoming_legs(j).len(), 2);
        assert_eq!(net.outgoing_legs(j).len(), 2);
        let cs = net.junction_connections(j);
        assert_eq!(cs.len(), 2);
        assert_eq!(net.foes(cs[0]).collect::<Vec<_>>(), vec![cs[1]]);
        // Priority: exactly one of the two yields; right-before-left likewise.
        for rule in [RightOfWay::Priority, RightOfWay::RightBeforeLeft] {
            let y = net.yields_to(cs[0], rule).count() + net.yields_to(cs[1], rule).count();
            assert_eq!(y, 1);
        }
    }
    let r0 = &net.builtin_routes()[0];
    assert_eq!(r0.len(), 3);
    assert!(net.junction_at_end(r0[0]).is_some());
    assert!(net.junction_at_end(r0[2]).is_none());
    assert_eq!(net.edge_length(r0[1]), 100.0);
    assert_eq!(net.lane_count(r0[1]), 1);
    let single = Network::intersection(100.0, 20.0).unwrap();
    let c = single.junction_connections(single.junctions().next().unwrap())[0];
    // west_in (major) does not yield under priority, but yields to south under right-before-left.
    assert_eq!(single.yields_to(c, RightOfWay::Priority).count(), 0);
    assert_eq!(single.yields_to(c, RightOfWay::RightBeforeLeft).count(), 1);
}

#[test]
fn large_grid_builds() {
    // 30×30: 1,860 edges, 1,800 connections; building must stay near-linear.
    let net = Network::grid(30, 30, 100.0, 20.0).unwrap();
    assert_eq!(net.edge_count(), 30 * 31 * 2);
    assert_eq!(net.builtin_routes().len(), 60);
}

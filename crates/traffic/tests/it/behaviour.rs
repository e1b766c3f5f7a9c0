//! Behavioural tests with numbers derived by hand.

use crate::common;

use pherl_traffic::*;

fn lone(dt: f64, road: f64) -> Simulation {
    let net = Network::straight_road(1, road, 20.0).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(net.builtin_routes()[0].clone());
    d.add_departure(Departure {
        pos: Some(0.0),
        ..Departure::new(0.0, r)
    });
    let cfg = SimConfig {
        step_length: dt,
        sigma: 0.0,
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

#[test]
fn lone_vehicle_accelerates_and_covers_1000m_dt1() {
    // v_k = min(4k, 20); x_k = sum v_i (Euler): 4, 12, 24, 40, 60 after 5 s, then +20/s.
    // 60 + 20 (n - 5) >= 1000  =>  n = 52 exactly.
    let mut sim = lone(1.0, 1000.0);
    let expect_x = [4.0, 12.0, 24.0, 40.0, 60.0, 80.0];
    for (k, x) in expect_x.iter().enumerate() {
        sim.step();
        let v = sim.vehicle(VehicleId(0)).unwrap();
        assert!((v.speed - (4.0 * (k + 1) as f64).min(20.0)).abs() < 1e-12);
        assert!((v.position - x).abs() < 1e-9, "step {k}: {}", v.position);
        assert!(v.acceleration <= 4.0 + 1e-12);
    }
    sim.run_until_all_arrived(100);
    let t = sim.trip(VehicleId(0)).unwrap();
    assert_eq!(t.depart, Some(0.0));
    assert_eq!(t.arrival, Some(52.0));
    assert_eq!(t.travel_time(), Some(52.0));
    assert_eq!(t.stops, 0);
    // It was at rest at insertion but moved in its first step: no waiting.
    assert_eq!(t.waiting_time, 0.0);
}

#[test]
fn lone_vehicle_dt_0_1() {
    // 50 steps of +0.4 m/s reach 20 m/s at t = 5 s having covered 0.04·(1+…+50) = 51 m;
    // then 2 m per step: 51 + 2 (n - 50) >= 1000  =>  n = 525 (t = 52.5 s, the
    // continuous-time answer 2.5 s + 50 s as well).
    let mut sim = lone(0.1, 1000.0);
    for _ in 0..50 {
        sim.step();
    }
    let v = sim.vehicle(VehicleId(0)).unwrap();
    assert!((v.speed - 20.0).abs() < 1e-9);
    assert!((v.position - 51.0).abs() < 1e-9);
    sim.run_until_all_arrived(10_000);
    let a = sim.trip(VehicleId(0)).unwrap().arrival.unwrap();
    assert!((a - 52.5).abs() < 1e-9, "{a}");
}

fn one_lane_blockage(until: Option<f64>) -> Simulation {
    let net = Network::straight_road(1, 1000.0, 20.0).unwrap();
    let lane = net.lane_id(EdgeId(0), 0).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(net.builtin_routes()[0].clone());
    d.add_flow(
        Departure {
            speed: 10.0,
            ..Departure::new(0.0, r)
        },
        20,
        2.0,
    );
    let cfg = SimConfig {
        sigma: 0.5,
        seed: 3,
        lane_change_model: LaneChangeModel::None,
        blockages: vec![Blockage {
            lane,
            start: 500.0,
            length: 200.0,
            from: 0.0,
            until,
        }],
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

#[test]
fn queue_forms_behind_blockage_and_dissolves() {
    let mut sim = one_lane_blockage(Some(120.0));
    while sim.time() < 110.0 {
        sim.step();
        for id in sim.running_vehicles() {
            let v = sim.vehicle(id).unwrap();
            assert!(
                v.position <= 500.0 - 2.5 + 1e-9,
                "passed the blockage: {}",
                v.position
            );
        }
    }
    // All 20 inserted (queue length 20 × 7.5 m = 150 m < 500 m) and standing.
    assert_eq!(sim.running(), 20);
    let standing = sim
        .running_vehicles()
        .filter(|&id| sim.vehicle(id).unwrap().speed < 0.1)
        .count();
    assert_eq!(standing, 20);
    let front = sim.lane_vehicles(LaneId(0)).next().unwrap();
    assert!(sim.vehicle(front).unwrap().position > 497.0);
    sim.run_until_all_arrived(1000);
    assert!(sim.all_arrived());
    for t in sim.trip_records() {
        assert!(t.stops >= 1 && t.waiting_time > 10.0, "{t:?}");
        assert!(t.arrival.unwrap() > 120.0);
    }
}

#[test]
fn blockage_until_end_holds_queue_forever_without_lane_change() {
    let mut sim = one_lane_blockage(None);
    sim.run_until_all_arrived(600);
    assert_eq!(sim.arrived(), 0);
    assert_eq!(sim.running(), 20);
}

#[test]
fn builtin_lane_change_leaves_blocked_lane_before_blockage() {
    let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
    let lane0 = net.lane_id(EdgeId(0), 0).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(net.builtin_routes()[0].clone());
    d.add_flow(
        Departure {
            lane: 0,
            speed: 15.0,
            ..Departure::new(0.0, r)
        },
        30,
        2.0,
    );
    let cfg = SimConfig {
        seed: 7,
        lane_change_model: LaneChangeModel::Builtin,
        blockages: vec![Blockage {
            lane: lane0,
            start: 750.0,
            length: 250.0,
            from: 0.0,
            until: None,
        }],
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    while !sim.all_arrived() && sim.time() < 600.0 {
        sim.step();
        for id in sim.running_vehicles() {
            let v = sim.vehicle(id).unwrap();
            if v.lane == lane0 {
                assert!(
                    v.position <= 750.0,
                    "vehicle {id:?} in the blocked lane at {}",
                    v.position
                );
            }
        }
    }
    assert!(sim.all_arrived(), "arrived {}", sim.arrived());
    for t in sim.trip_records() {
        assert!(t.lane_changes >= 1, "{t:?}");
    }
}

fn junction_sim(control: JunctionControl, majors: u32) -> Simulation {
    junction_sim_vis(control, majors, DEFAULT_FOE_VISIBILITY)
}

fn junction_sim_vis(control: JunctionControl, majors: u32, foe_visibility: f64) -> Simulation {
    let net = Network::intersection(100.0, 20.0).unwrap();
    let routes = net.builtin_routes().to_vec();
    let mut d = Demand::new();
    let we = d.add_route(routes[0].clone());
    let sn = d.add_route(routes[1].clone());
    // Vehicle 0: one minor vehicle from the south; then a platoon on the major road.
    d.add_departure(Departure {
        speed: 10.0,
        ..Departure::new(0.0, sn)
    });
    d.add_flow(
        Departure {
            speed: 15.0,
            ..Departure::new(0.0, we)
        },
        majors,
        2.0,
    );
    let cfg = SimConfig {
        sigma: 0.0,
        junction_control: control,
        foe_visibility,
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

fn entry_times(sim: &mut Simulation) -> Vec<f64> {
    let n = sim.vehicle_count();
    let mut entered = vec![f64::NAN; n];
    while !sim.all_arrived() && sim.time() < 600.0 {
        sim.step();
        for id in sim.running_vehicles() {
            let v = sim.vehicle(id).unwrap();
            // Fast vehicles can cross the 8 m junction within one step: count the step in
            // which the front passed the stop line.
            if (v.in_junction || v.route_index > 0) && entered[id.0 as usize].is_nan() {
                entered[id.0 as usize] = sim.time();
            }
        }
    }
    assert!(sim.all_arrived());
    entered
}

#[test]
fn minor_road_waits_while_major_traffic_passes() {
    let mut sim = junction_sim(JunctionControl::Builtin(RightOfWay::Priority), 8);
    let entered = entry_times(&mut sim);
    let last_major = entered[1..].iter().cloned().fold(0.0, f64::max);
    assert!(
        entered[0] > last_major,
        "minor entered at {} before major {}",
        entered[0],
        last_major
    );
    let minor = sim.trip(VehicleId(0)).unwrap();
    assert!(minor.waiting_time > 0.0 && minor.stops >= 1, "{minor:?}");
    for i in 1..sim.vehicle_count() {
        let t = sim.trip(VehicleId(i as u32)).unwrap();
        assert_eq!(t.stops, 0, "major vehicle {i} stopped: {t:?}");
    }
}

#[test]
fn right_before_left_lets_the_south_vehicle_go_first() {
    // West→east traffic has the south approach on its right and yields to it.
    let mut sim = junction_sim(JunctionControl::Builtin(RightOfWay::RightBeforeLeft), 8);
    let entered = entry_times(&mut sim);
    let first_major = entered[1..].iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(
        entered[0] < first_major,
        "south {} vs first major {}",
        entered[0],
        first_major
    );
    assert_eq!(sim.trip(VehicleId(0)).unwrap().stops, 0);
}

#[test]
fn commanded_go_go_is_resolved_by_the_safety_layer() {
    let mut sim = junction_sim(
        JunctionControl::Commanded {
            fallback: RightOfWay::Priority,
        },
        8,
    );
    let net = sim.network().clone();
    let mut conflicts = 0;
    while !sim.all_arrived() && sim.time() < 600.0 {
        let ids: Vec<VehicleId> = sim.running_vehicles().collect();
        for id in ids {
            if sim.can_command_junction(id, JunctionCommand::Go) {
                sim.command_junction(id, JunctionCommand::Go).unwrap();
            }
        }
        sim.step();
        conflicts += sim.conflicts().len();
        // Never two vehicles inside conflicting movements.
        let inside: Vec<ConnectionId> = net
            .connections()
            .iter()
            .enumerate()
            .filter(|(_, c)| sim.vehicles_on_lane(c.via) > 0)
            .map(|(i, _)| ConnectionId(i as u32))
            .collect();
        for &a in &inside {
            for f in net.foes(a) {
                assert!(!inside.contains(&f), "conflict at t={}", sim.time());
            }
        }
    }
    assert!(sim.all_arrived());
    assert!(
        conflicts > 0,
        "the Go/Go situation should have been resolved at least once"
    );
}

#[test]
fn minor_vehicle_approaches_slowly_and_can_always_stop() {
    // SUMO's foe visibility (4.5 m): alone on the minor road, vehicle 0 approaches as if
    // to stop at the line until within 4.5 m of it, so a yield is never refused, and it
    // crosses slowly: the speed that brought it to its last position d farther than
    // 4.5 m from the line was planned from d + v, so v <= sqrt(2·4·(d + v)), and the
    // stop speed from at most ~14 m keeps it below 12 m/s (it could drive 20).
    let mut sim = junction_sim(
        JunctionControl::Commanded {
            fallback: RightOfWay::Priority,
        },
        0,
    );
    let id = VehicleId(0);
    let mut approach = vec![];
    while !sim.all_arrived() && sim.time() < 100.0 {
        sim.step();
        let Some(a) = sim.junction_approach(id) else {
            continue;
        };
        if a.inside {
            break;
        }
        assert_eq!(
            sim.check_junction_command(id, JunctionCommand::Yield),
            Ok(())
        );
        approach.push((a.distance, sim.vehicle(id).unwrap().speed));
    }
    let &(d, v) = approach.iter().rev().find(|(d, _)| *d > 4.5).unwrap();
    assert!(v <= (2.0 * 4.0 * (d + v)).sqrt() + 1e-9, "{v} m/s at {d} m");
    assert!(v < 12.0, "{v} m/s at {d} m");
    assert!(approach.iter().any(|&(_, v)| v > 15.0));
}

#[test]
fn yield_is_refused_when_stopping_is_not_comfortable() {
    // Without the slow approach (visibility beyond the leg), the minor vehicle drives at up
    // to 20 m/s towards the stop line 100 m ahead.
    let mut sim = junction_sim_vis(
        JunctionControl::Commanded {
            fallback: RightOfWay::Priority,
        },
        0,
        1e9,
    );
    let id = VehicleId(0);
    let mut refused = false;
    let mut accepted = false;
    while !sim.all_arrived() && sim.time() < 100.0 {
        sim.step();
        let Some(a) = sim.junction_approach(id) else {
            continue;
        };
        if a.inside {
            assert_eq!(
                sim.check_junction_command(id, JunctionCommand::Yield),
                Err(JunctionRefused::InsideJunction)
            );
            break;
        }
        let v = sim.vehicle(id).unwrap();
        let braking = v.speed * v.speed / (2.0 * 4.0);
        match sim.check_junction_command(id, JunctionCommand::Yield) {
            Ok(()) => accepted = true,
            Err(JunctionRefused::CannotStopComfortably) => {
                assert!(
                    a.distance < braking + v.speed,
                    "refused at {} m with speed {}",
                    a.distance,
                    v.speed
                );
                refused = true
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert!(accepted && refused);
}

#[test]
fn commanded_yield_stops_at_the_stop_line() {
    let mut sim = junction_sim(
        JunctionControl::Commanded {
            fallback: RightOfWay::Priority,
        },
        0,
    );
    let id = VehicleId(0);
    for _ in 0..60 {
        if sim.status(id) == Some(VehicleStatus::Running) {
            let _ = sim.command_junction(id, JunctionCommand::Yield);
        }
        sim.step();
    }
    let v = sim.vehicle(id).unwrap();
    assert!(!v.in_junction && v.speed < 0.1);
    assert!(v.position > 99.0 && v.position <= 100.0, "{}", v.position);
    let a = sim.junction_approach(id).unwrap();
    assert_eq!(a.command, Some(JunctionCommand::Yield));
    sim.command_junction(id, JunctionCommand::Go).unwrap();
    sim.run_until_all_arrived(200);
    assert!(sim.all_arrived());
}

#[test]
fn commanded_lane_change_refused_next_to_a_vehicle() {
    let net = Network::straight_road(2, 500.0, 20.0).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(net.builtin_routes()[0].clone());
    d.add_departure(Departure {
        lane: 0,
        pos: Some(100.0),
        speed: 10.0,
        ..Departure::new(0.0, r)
    });
    d.add_departure(Departure {
        lane: 1,
        pos: Some(100.0),
        speed: 10.0,
        ..Departure::new(0.0, r)
    });
    d.add_departure(Departure {
        lane: 1,
        pos: Some(300.0),
        speed: 10.0,
        ..Departure::new(0.0, r)
    });
    let cfg = SimConfig {
        sigma: 0.0,
        lane_change_model: LaneChangeModel::Commanded,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    sim.step();
    assert_eq!(
        sim.command_lane_change(VehicleId(0), LaneChange::Left),
        Err(LaneChangeRefused::UnsafeLeader)
    );
    assert_eq!(
        sim.command_lane_change(VehicleId(0), LaneChange::Right),
        Err(LaneChangeRefused::NoSuchLane)
    );
    assert!(!sim.can_change_lane(VehicleId(1), LaneChange::Right));
    assert!(sim.can_change_lane(VehicleId(2), LaneChange::Right));
    sim.command_lane_change(VehicleId(2), LaneChange::Right)
        .unwrap();
    assert_eq!(sim.vehicle(VehicleId(2)).unwrap().lane_index, 0);
    assert_eq!(sim.trip(VehicleId(2)).unwrap().lane_changes, 1);
}

#[test]
fn insertion_waits_for_room() {
    let net = Network::straight_road(1, 300.0, 20.0).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(net.builtin_routes()[0].clone());
    d.add_flow(
        Departure {
            speed: 0.0,
            ..Departure::new(0.0, r)
        },
        5,
        0.0,
    );
    let mut sim = Simulation::new(
        net,
        d,
        SimConfig {
            sigma: 0.0,
            ..SimConfig::default()
        },
    )
    .unwrap();
    sim.step();
    assert_eq!(sim.inserted(), 1);
    assert_eq!(sim.waiting_to_depart(), 4);
    assert_eq!(sim.last_step_stats().waiting_to_depart, 4);
    sim.run_until_all_arrived(500);
    assert!(sim.all_arrived());
    let delays: Vec<f64> = sim
        .trip_records()
        .map(|t| t.depart_delay().unwrap())
        .collect();
    assert!(delays.windows(2).all(|w| w[1] > w[0]), "{delays:?}");
}

#[test]
fn same_seed_same_trajectories_other_seed_differs() {
    let run = |seed| {
        let mut s = common::highway_with_blockage();
        s.step();
        let mut sim = {
            let mut c = s.config().clone();
            c.seed = seed;
            let net = s.network().clone();
            let _ = &mut s;
            let hw = common::highway_with_blockage();
            let _ = hw;
            let mut d = Demand::new();
            let r = d.add_route(net.builtin_routes()[0].clone());
            for k in 0..60u32 {
                d.add_departure(Departure {
                    lane: k % 3,
                    speed: 10.0,
                    ..Departure::new(0.5 * k as f64, r)
                });
            }
            Simulation::new(net, d, c).unwrap()
        };
        let mut trace = Vec::new();
        while !sim.all_arrived() && sim.time() < 1000.0 {
            sim.step();
            for id in sim.running_vehicles() {
                let v = sim.vehicle(id).unwrap();
                trace.push((v.position.to_bits(), v.speed.to_bits(), v.lane.0));
            }
        }
        trace
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

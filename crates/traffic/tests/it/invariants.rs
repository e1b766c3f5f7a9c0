//! Property tests over random networks, demands, seeds and step lengths: no overlap,
//! no conflicting junction occupancy, speed and acceleration bounds, conservation,
//! determinism.

use pherl_traffic::*;
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Case {
    kind: u8,
    lanes: u32,
    length: f64,
    rows: u32,
    cols: u32,
    vehicles: u32,
    headway: f64,
    speed_frac: f64,
    dt: f64,
    sigma: f64,
    seed: u64,
    lc: u8,
    jc: u8,
    blockage: Option<(u32, f64, f64, f64, Option<f64>)>,
}

fn case() -> impl Strategy<Value = Case> {
    (
        0u8..3,
        1u32..5,
        150.0..800.0f64,
        (1u32..4, 1u32..4),
        1u32..40,
        0.0..3.0f64,
        0.0..1.0f64,
        prop::sample::select(vec![1.0, 0.5, 0.2, 0.1]),
        prop::sample::select(vec![0.0, 0.5]),
        any::<u64>(),
        (0u8..3, 0u8..3),
        prop::option::of((
            0u32..4,
            0.0..1.0f64,
            20.0..200.0f64,
            0.0..60.0f64,
            prop::option::of(1.0..200.0f64),
        )),
    )
        .prop_map(
            |(
                kind,
                lanes,
                length,
                (rows, cols),
                vehicles,
                headway,
                speed_frac,
                dt,
                sigma,
                seed,
                (lc, jc),
                blockage,
            )| Case {
                kind,
                lanes,
                length,
                rows,
                cols,
                vehicles,
                headway,
                speed_frac,
                dt,
                sigma,
                seed,
                lc,
                jc,
                blockage,
            },
        )
}

fn build(c: &Case) -> Simulation {
    let net = match c.kind {
        0 => Network::straight_road(c.lanes, c.length, 20.0),
        1 => Network::intersection(c.length / 2.0, 15.0),
        _ => Network::grid(c.rows, c.cols, 60.0 + c.length / 8.0, 15.0),
    }
    .unwrap();
    let routes = net.builtin_routes().to_vec();
    let mut d = Demand::new();
    let ids: Vec<RouteId> = routes.iter().map(|r| d.add_route(r.clone())).collect();
    let fast = d.add_type(VehicleType {
        length: 4.0,
        min_gap: 1.5,
        max_speed: 25.0,
        accel: 3.0,
        decel: 5.0,
        tau: 0.8,
        sigma: None,
        ..VehicleType::default()
    });
    for k in 0..c.vehicles {
        let r = ids[k as usize % ids.len()];
        let first = routes[r.0 as usize][0];
        let lanes = net.lane_count(first);
        let vt = if k % 3 == 0 { fast } else { VehicleTypeId(0) };
        let vmax = if vt == fast { 25.0f64 } else { 20.0 }.min(net.edge(first).speed);
        d.add_departure(Departure {
            lane: k % lanes,
            speed: c.speed_frac * vmax,
            vtype: vt,
            ..Departure::new(k as f64 * c.headway, r)
        });
    }
    let mut blockages = vec![];
    if let (0, Some((lane, start, len, from, dur))) = (c.kind, c.blockage) {
        let lane = net.lane_id(EdgeId(0), lane % c.lanes).unwrap();
        let len = len.min(c.length * 0.5);
        let start = start * (c.length - len);
        blockages.push(Blockage {
            lane,
            start,
            length: len,
            from,
            until: dur.map(|x| from + x),
        });
    }
    let cfg = SimConfig {
        step_length: c.dt,
        sigma: c.sigma,
        seed: c.seed,
        lane_change_model: [
            LaneChangeModel::Builtin,
            LaneChangeModel::Commanded,
            LaneChangeModel::None,
        ][c.lc as usize],
        junction_control: [
            JunctionControl::Builtin(RightOfWay::Priority),
            JunctionControl::Builtin(RightOfWay::RightBeforeLeft),
            JunctionControl::Commanded {
                fallback: RightOfWay::Priority,
            },
        ][c.jc as usize],
        blockages,
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

/// Drives a case for `seconds`, issuing pseudo-random commands, checking invariants after
/// each step; returns a trace of all states.
fn drive(c: &Case, seconds: f64) -> Vec<(u32, u64, u64, u32)> {
    let mut sim = build(c);
    let net = sim.network().clone();
    let mut trace = vec![];
    let mut prev_emerg = vec![0u32; sim.vehicle_count()];
    let mut k: u64 = c.seed;
    while sim.time() < seconds && !sim.all_arrived() {
        let ids: Vec<VehicleId> = sim.running_vehicles().collect();
        for &id in &ids {
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = (k >> 33) % 6;
            let dir = [LaneChange::Left, LaneChange::Right, LaneChange::Stay][(r % 3) as usize];
            let can = sim.can_change_lane(id, dir);
            let res = sim.command_lane_change(id, dir);
            if c.lc == 1 {
                assert_eq!(can, res.is_ok(), "mask and command disagree: {res:?}");
            }
            let cmd = if r < 3 {
                JunctionCommand::Go
            } else {
                JunctionCommand::Yield
            };
            let can = sim.can_command_junction(id, cmd);
            assert_eq!(can, sim.command_junction(id, cmd).is_ok());
        }
        let before: Vec<(VehicleId, f64)> = sim
            .running_vehicles()
            .map(|id| (id, sim.vehicle(id).unwrap().speed))
            .collect();
        sim.step();
        let dt = sim.step_length();
        // Conservation.
        assert_eq!(sim.inserted(), sim.running() + sim.arrived());
        let on_lanes: usize = (0..net.lane_count_total())
            .map(|l| sim.vehicles_on_lane(LaneId(l as u32)))
            .sum();
        assert_eq!(on_lanes, sim.running());
        assert_eq!(sim.running_vehicles().count(), sim.running());
        // No overlap on a lane, and across lane boundaries.
        for l in 0..net.lane_count_total() {
            let lane = LaneId(l as u32);
            let vs: Vec<VehicleView> = sim
                .lane_vehicles(lane)
                .map(|id| sim.vehicle(id).unwrap())
                .collect();
            for w in vs.windows(2) {
                assert!(w[0].position >= w[1].position);
                let gap = w[0].position - length_of(&sim, w[0].id) - w[1].position;
                assert!(
                    gap >= -1e-9,
                    "overlap on lane {l}: gap {gap} at t={}",
                    sim.time()
                );
            }
            for v in &vs {
                let ln = net.lane(lane);
                assert!(
                    v.position <= ln.length + 1e-9 && v.position >= -1e-9,
                    "position {} outside lane {}",
                    v.position,
                    ln.length
                );
                assert!(
                    v.speed <= ln.speed + 1e-9,
                    "speed {} above limit {}",
                    v.speed,
                    ln.speed
                );
            }
        }
        for (i, cn) in net.connections().iter().enumerate() {
            // from_lane front -> via back, via front -> to_lane back.
            for (a, b, alen) in [
                (cn.from_lane, cn.via, net.lane(cn.from_lane).length),
                (cn.via, cn.to_lane, cn.length),
            ] {
                let (Some(f), Some(l)) = (sim.lane_vehicles(a).next(), sim.lane_vehicles(b).last())
                else {
                    continue;
                };
                let (fv, lv) = (sim.vehicle(f).unwrap(), sim.vehicle(l).unwrap());
                if a == cn.from_lane
                    && sim.junction_approach(f).map(|x| x.connection)
                        != Some(ConnectionId(i as u32))
                {
                    continue;
                }
                let gap = alen - fv.position + lv.position - length_of(&sim, l);
                assert!(gap >= -1e-9, "overlap across lanes: {gap}");
            }
        }
        // Junction safety: no two conflicting movements occupied (bodies or right of way).
        let occupied = |c: ConnectionId| {
            let cn = net.connection(c);
            sim.vehicles_on_lane(cn.via) > 0
                || sim.lane_vehicles(cn.to_lane).any(|id| {
                    let v = sim.vehicle(id).unwrap();
                    v.position - length_of(&sim, id) < 0.0
                        && sim.lane_vehicles(cn.via).next().is_none()
                        && came_via(&sim, &net, id, c)
                })
        };
        for a in 0..net.connections().len() {
            let a = ConnectionId(a as u32);
            for f in net.foes(a) {
                assert!(
                    !(sim.connection_occupancy(a) > 0 && sim.connection_occupancy(f) > 0),
                    "both foes hold right of way"
                );
                if occupied(a) && occupied(f) {
                    for c in [a, f] {
                        let cn = net.connection(c);
                        for l in [cn.from_lane, cn.via, cn.to_lane] {
                            let vs: Vec<_> = sim
                                .lane_vehicles(l)
                                .map(|id| {
                                    (
                                        id,
                                        sim.vehicle(id).unwrap().position,
                                        sim.vehicle(id).unwrap().speed,
                                        sim.junction_approach(id).map(|x| x.has_right_of_way),
                                    )
                                })
                                .collect();
                            eprintln!("conn {c:?} lane {l:?}: {vs:?}");
                        }
                    }
                    panic!("conflicting movements occupied at t={}", sim.time());
                }
            }
        }
        // Speed / acceleration bounds.
        for (id, s0) in before {
            let t = sim.trip(id).unwrap();
            let emerg = t.emergency_brakes > prev_emerg[id.0 as usize];
            prev_emerg[id.0 as usize] = t.emergency_brakes;
            if let Some(v) = sim.vehicle(id) {
                let (a, b, vmax, _) = type_bounds(&sim, id);
                assert!(v.speed >= 0.0 && v.speed <= vmax + 1e-9);
                assert!(v.acceleration <= a + 1e-9, "accel {}", v.acceleration);
                assert!(
                    v.acceleration >= -b - 1e-9 || emerg,
                    "decel {} without emergency flag",
                    v.acceleration
                );
                assert!(((v.speed - s0) / dt - v.acceleration).abs() < 1e-6);
                trace.push((id.0, v.position.to_bits(), v.speed.to_bits(), v.lane.0));
            }
        }
    }
    if std::env::var("TRAFFIC_DEBUG").is_ok() {
        eprintln!(
            "kind {} steps {} arrived {}/{} conflicts-ok",
            c.kind,
            sim.steps(),
            sim.arrived(),
            sim.vehicle_count()
        );
    }
    trace
}

fn came_via(sim: &Simulation, net: &Network, id: VehicleId, c: ConnectionId) -> bool {
    let v = sim.vehicle(id).unwrap();
    let cn = net.connection(c);
    v.lane == cn.to_lane && v.route_index > 0
}

fn length_of(sim: &Simulation, id: VehicleId) -> f64 {
    type_bounds(sim, id).3
}

fn type_bounds(_sim: &Simulation, id: VehicleId) -> (f64, f64, f64, f64) {
    // build() gives every third vehicle the fast type.
    if id.0 % 3 == 0 {
        (3.0, 5.0, 25.0, 4.0)
    } else {
        (4.0, 4.0, 20.0, 5.0)
    }
}

/// Runs a case under the built-in driver only (built-in lane changing and right of way,
/// no commands) and returns the emergency brakes of the run, checking no overlap on
/// the way (the full invariants are `drive`'s).
fn drive_builtin(c: &Case, seconds: f64) -> u32 {
    let c = Case {
        lc: 0,
        jc: c.jc % 2,
        ..c.clone()
    };
    let mut sim = build(&c);
    let net = sim.network().clone();
    while sim.time() < seconds && !sim.all_arrived() {
        sim.step();
        for l in 0..net.lane_count_total() {
            let ids: Vec<VehicleId> = sim.lane_vehicles(LaneId(l as u32)).collect();
            for w in ids.windows(2) {
                let (a, b) = (sim.vehicle(w[0]).unwrap(), sim.vehicle(w[1]).unwrap());
                assert!(a.position - length_of(&sim, w[0]) - b.position >= -1e-9);
            }
        }
    }
    sim.trip_records().map(|t| t.emergency_brakes).sum()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: std::env::var("TRAFFIC_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(48), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn invariants_hold(c in case()) {
        drive(&c, 150.0);
    }

    /// The built-in driver never brakes harder than `decel`: lane changes and insertions
    /// keep secure gaps, the hard no-overlap cap accounts for the leader's own move, and
    /// a blockage switching on too close ahead is passed.
    #[test]
    fn builtin_driver_never_brakes_beyond_decel(c in case()) {
        prop_assert_eq!(drive_builtin(&c, 150.0), 0);
    }

    #[test]
    fn same_seed_is_bit_identical(c in case()) {
        prop_assert_eq!(drive(&c, 40.0), drive(&c, 40.0));
    }
}

/// Vehicles are conserved on a busy 2×2 grid: at every step each vehicle is exactly one of
/// not yet departed, running or arrived (the counters and the trip records agree), and
/// every vehicle arrives, with `scheduled_depart <= depart <= arrival`.
#[test]
fn vehicles_are_conserved_until_all_arrive() {
    let c = Case {
        kind: 2,
        lanes: 2,
        length: 400.0,
        rows: 2,
        cols: 2,
        vehicles: 30,
        headway: 0.5,
        speed_frac: 0.5,
        dt: 0.5,
        sigma: 0.5,
        seed: 3,
        lc: 0,
        jc: 1,
        blockage: None,
    };
    let mut sim = build(&c);
    let n = sim.vehicle_count();
    assert_eq!(n, 30);
    while !sim.all_arrived() && sim.time() < 3600.0 {
        sim.step();
        let running = sim.running_vehicles().count();
        assert_eq!(running, sim.inserted() - sim.arrived(), "t={}", sim.time());
        let departed = sim.trip_records().filter(|t| t.depart.is_some()).count();
        let arrived = sim.trip_records().filter(|t| t.arrival.is_some()).count();
        assert_eq!((departed, arrived), (sim.inserted(), sim.arrived()));
        assert!(sim.inserted() <= n);
    }
    assert!(
        sim.all_arrived(),
        "{} of {n} arrived by t={}",
        sim.arrived(),
        sim.time()
    );
    for t in sim.trip_records() {
        let (d, a) = (t.depart.unwrap(), t.arrival.unwrap());
        assert!(t.scheduled_depart <= d && d <= a, "{t:?}");
    }
}

//! A pherl scenario exported and stepped in SUMO over TraCI: vehicles depart and arrive
//! as the demand says, subscriptions report them, and commands (changeLane, slowDown,
//! setSpeed, the modes) take effect.

use crate::common::*;

use std::collections::BTreeSet;

use pherl_traci::wire::id;
use pherl_traci::{Sumo, VehicleState};

#[test]
fn an_exported_highway_departs_and_arrives_every_vehicle() {
    let dir = scratch("episode");
    let (ep, opts) = exported(&highway(2, 12), 3, &dir);
    let mut sumo = Sumo::start(&opts).unwrap();
    assert!(
        sumo.version().contains("1.28") || sumo.version().contains("1_28"),
        "{}",
        sumo.version()
    );
    sumo.subscribe_departed_arrived().unwrap();
    let want: BTreeSet<String> = (0..ep.demand.departures.len())
        .map(|i| i.to_string())
        .collect();
    assert_eq!(want.len(), 12);
    let (mut departed, mut arrived) = (BTreeSet::new(), BTreeSet::new());
    let mut steps = 0u64;
    let mut states = 0usize;
    while sumo.min_expected().unwrap() > 0 && steps < ep.max_steps {
        let subs = sumo.simulation_step(0.0).unwrap();
        steps += 1;
        for s in &subs {
            if s.response == 0xeb {
                for (var, set) in [
                    (id::VAR_DEPARTED_VEHICLES_IDS, &mut departed),
                    (id::VAR_ARRIVED_VEHICLES_IDS, &mut arrived),
                ] {
                    match s.get(var) {
                        Some(pherl_traci::Value::StrList(l)) => set.extend(l.iter().cloned()),
                        other => panic!("simulation variable 0x{var:02x}: {other:?}"),
                    }
                }
            } else {
                let st = VehicleState::from_subscription(s).unwrap();
                assert!(st.speed >= 0.0 && st.speed <= 20.0 + 1e-9, "{st:?}");
                assert!(st.lane_id.starts_with(&st.road_id), "{st:?}");
                states += 1;
            }
        }
        // Subscribe every vehicle that entered (this step's departed list: same as the
        // polled one).
        let now = sumo.departed().unwrap();
        for v in &now {
            let st = sumo.subscribe_vehicle_state(v, 100.0).unwrap();
            assert!((0..2).contains(&st.lane_index), "{st:?}");
        }
        // Insertion state: vehicles due but not yet in, and all still expected.
        let pending = sumo.pending().unwrap();
        assert!(pending.iter().all(|v| want.contains(v)), "{pending:?}");
        let running = sumo.vehicle_ids().unwrap().len();
        assert!(sumo.min_expected().unwrap() as usize >= running + pending.len());
        let t = sumo.time().unwrap();
        assert!(
            (t - steps as f64 * ep.config.step_length).abs() < 1e-9,
            "time {t} after {steps} steps"
        );
    }
    assert_eq!(departed, want, "departed");
    assert_eq!(arrived, want, "arrived");
    assert!(
        states > 12,
        "vehicle subscriptions reported {states} states"
    );
    assert!(sumo.vehicle_ids().unwrap().is_empty());
    // 1000 m at ≤ 20 m/s: at least 50 s; all in well under the limit.
    assert!((50..600).contains(&steps), "{steps} steps");
    let status = sumo.close().unwrap();
    assert!(status.success(), "{status}");
    // close let SUMO write its outputs.
    let trips = std::fs::read_to_string(dir.join("highway.tripinfo.xml")).unwrap();
    assert_eq!(trips.matches("<tripinfo ").count(), 12);
}

/// Steps until vehicle `v` is in the network; returns its state.
fn run_until_in(sumo: &mut Sumo, v: &str) -> VehicleState {
    for _ in 0..100 {
        sumo.simulation_step(0.0).unwrap();
        if sumo.vehicle_ids().unwrap().iter().any(|x| x == v) {
            return sumo.subscribe_vehicle_state(v, 100.0).unwrap();
        }
    }
    panic!("vehicle {v} never departed");
}

fn state_of(subs: &[pherl_traci::Subscription], v: &str) -> VehicleState {
    let s = subs
        .iter()
        .find(|s| s.object == v)
        .expect("subscribed vehicle");
    VehicleState::from_subscription(s).unwrap()
}

#[test]
fn change_lane_and_slow_down_take_effect() {
    let dir = scratch("commands");
    let (_, opts) = exported(&highway(3, 6), 1, &dir);
    let mut sumo = Sumo::start(&opts).unwrap();
    let st = run_until_in(&mut sumo, "0");
    // Only commanded lane changes from now on.
    sumo.set_lane_change_mode("0", 0).unwrap();
    let target = if st.lane_index == 2 { 0 } else { 2 };
    sumo.change_lane("0", target as u8, 100.0).unwrap();
    let mut lanes = Vec::new();
    let mut last = st.clone();
    for _ in 0..6 {
        let subs = sumo.simulation_step(0.0).unwrap();
        last = state_of(&subs, "0");
        lanes.push(last.lane_index);
    }
    assert_eq!(
        last.lane_index, target,
        "lanes after changeLane({target}): {lanes:?} from {}",
        st.lane_index
    );
    assert!(last.lane_id.ends_with(&format!("_{target}")), "{last:?}");

    // slowDown to 14 m/s over 3 s (2 m/s², within decel): 18, 16, 14; then held at 5
    // by setSpeed (at most decel 4 m/s² per step down: 10, 6, 5, 5).
    let v0 = last.speed;
    assert!((v0 - 20.0).abs() < 1e-6, "{last:?}");
    sumo.slow_down("0", 14.0, 3.0).unwrap();
    let mut speeds = Vec::new();
    for _ in 0..3 {
        speeds.push(state_of(&sumo.simulation_step(0.0).unwrap(), "0").speed);
    }
    for (s, want) in speeds.iter().zip([18.0, 16.0, 14.0]) {
        assert!(
            (s - want).abs() < 0.05,
            "slowDown(14, 3 s) from {v0}: {speeds:?}"
        );
    }
    sumo.set_speed("0", 5.0).unwrap();
    for _ in 0..3 {
        sumo.simulation_step(0.0).unwrap();
    }
    for _ in 0..3 {
        let s = state_of(&sumo.simulation_step(0.0).unwrap(), "0").speed;
        assert!((s - 5.0).abs() < 1e-6, "setSpeed(5): {s}");
    }
    // Speed mode 0 (no checks) then back to the default, and control back to SUMO:
    // it speeds up again.
    sumo.set_speed_mode("0", 0).unwrap();
    sumo.set_speed_mode("0", 31).unwrap();
    sumo.set_speed("0", -1.0).unwrap();
    let s = state_of(&sumo.simulation_step(0.0).unwrap(), "0").speed;
    assert!(s > 5.0 + 1.0, "after setSpeed(-1): {s}");
    assert_eq!(sumo.lane_index("0").unwrap(), target);
    assert!((sumo.speed("0").unwrap() - s).abs() < 1e-9);
    // No traffic lights on the highway.
    assert!(sumo.traffic_light_ids().unwrap().is_empty());
}

#[test]
fn traffic_light_state_and_phase_get_and_set() {
    // The single intersection, its junction built as a traffic light by netconvert.
    let dir = scratch("tls");
    let p =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/intersection.yaml");
    let cfg = pherl_env::ScenarioConfig::from_run_config_file(&p).unwrap();
    let ep = pherl_sumo::Episode::from_scenario(&cfg, 0).unwrap();
    let files = pherl_sumo::export::export(&ep, &dir, "x").unwrap();
    let node = ep
        .network
        .nodes()
        .iter()
        .find(|n| !n.connections.is_empty())
        .unwrap()
        .name
        .clone();
    let netconvert = pherl_sumo::tools::find("netconvert", None).unwrap();
    let mut args = files.netconvert_args();
    args.extend(["--tls.set".to_string(), node.clone()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    pherl_sumo::tools::run(&netconvert, &args, &dir).unwrap();
    let mut opts = pherl_traci::SumoOptions::new(files.path("sumocfg"));
    opts.timeout = std::time::Duration::from_secs(20);
    let mut sumo = Sumo::start(&opts).unwrap();
    assert_eq!(sumo.traffic_light_ids().unwrap(), vec![node.clone()]);
    let state = sumo.tl_state(&node).unwrap();
    assert!(
        !state.is_empty() && state.chars().all(|c| "rRyYgGsuoO".contains(c)),
        "{state}"
    );
    assert_eq!(sumo.tl_phase(&node).unwrap(), 0);
    sumo.set_tl_phase(&node, 2).unwrap();
    sumo.simulation_step(0.0).unwrap();
    assert_eq!(sumo.tl_phase(&node).unwrap(), 2);
    let red = "r".repeat(state.len());
    sumo.set_tl_state(&node, &red).unwrap();
    sumo.simulation_step(0.0).unwrap();
    assert_eq!(sumo.tl_state(&node).unwrap(), red);
    // A phase that does not exist: SUMO refuses, the error names the command.
    let e = sumo.set_tl_phase(&node, 99).unwrap_err();
    assert!(matches!(e, pherl_traci::TraciError::Refused { .. }), "{e}");
    assert!(e.to_string().contains("trafficlight.setPhase"), "{e}");
}

/// The trips pherl computes from the states it mirrors each step are SUMO's own: the
/// tripinfo and lane-change outputs SUMO writes in the same run.
fn check_mirror(case: &str, cfg: &pherl_env::ScenarioConfig, seed: u64) {
    let dir = scratch(&format!("mirror-{case}"));
    let ep = pherl_sumo::Episode::from_scenario(cfg, seed).unwrap();
    let run = pherl_traci::episode::run_builtin(&ep, &dir, &Default::default()).unwrap();
    let text = std::fs::read_to_string(dir.join(format!("{}.tripinfo.xml", ep.name))).unwrap();
    let sumo = pherl_sumo::tripinfo::read("tripinfo", &text).unwrap();
    assert_eq!(run.trips.len(), ep.demand.departures.len(), "{case}");
    assert_eq!(sumo.len(), run.trips.len(), "{case}");
    let by_id: std::collections::BTreeMap<_, _> = sumo.iter().map(|t| (t.id.as_str(), t)).collect();
    let mut waits = 0.0;
    for t in &run.trips {
        let s = by_id[t.id.as_str()];
        assert!(
            (t.depart - s.depart).abs() < 1e-9,
            "{case} {}: depart {} vs {}",
            t.id,
            t.depart,
            s.depart
        );
        assert_eq!(t.arrival, s.arrival, "{case} {}: arrival", t.id);
        assert!(
            (t.waiting_time - s.waiting_time).abs() < 1e-9,
            "{case} {}: waiting {} vs {}",
            t.id,
            t.waiting_time,
            s.waiting_time
        );
        assert_eq!(t.stops, s.waiting_count, "{case} {}: stops", t.id);
        waits += t.waiting_time;
    }
    let lc = std::fs::read_to_string(dir.join(format!("{}.lanechange.xml", ep.name))).unwrap();
    let sumo_changes = pherl_sumo::tripinfo::count_lane_changes("lanechange", &lc).unwrap();
    let changes: u64 = run.trips.iter().map(|t| u64::from(t.lane_changes)).sum();
    assert_eq!(changes, sumo_changes, "{case}: lane changes");
    assert!(
        run.vehicle_steps > run.trips.len() as u64 * 40,
        "{case}: {}",
        run.vehicle_steps
    );
    eprintln!(
        "{case}: {} trips, {changes} lane changes, {waits} s waiting, {} steps",
        run.trips.len(),
        run.steps
    );
}

#[test]
fn mirrored_trips_are_sumos_own() {
    // Free flow, and a blockage that makes vehicles change lanes and queue.
    check_mirror("free", &highway(2, 20), 0);
    check_mirror("blocked", &highway_with(3, 60, 1), 2);
}

#[test]
fn neighbours_are_the_vehicles_beside() {
    // Round-robin departures: vehicles 0, 1, 2 enter lanes 0, 1, 2 side by side.
    let dir = scratch("neighbours");
    let (ep, opts) = exported(&highway(3, 6), 0, &dir);
    let lanes: Vec<u32> = ep
        .demand
        .departures
        .iter()
        .take(3)
        .map(|d| d.lane)
        .collect();
    let mut sumo = Sumo::start(&opts).unwrap();
    let st = run_until_in(&mut sumo, "1");
    sumo.simulation_step(0.0).unwrap();
    let mut beside = BTreeSet::new();
    let mut right = BTreeSet::new();
    for mode in 0..4u8 {
        for (v, gap) in sumo.neighbors("1", mode).unwrap() {
            assert!(gap.is_finite(), "{v} {gap}");
            beside.insert(v.clone());
            if mode & 1 == 1 {
                right.insert(v);
            }
        }
    }
    let lane_of = |v: usize| lanes[v] as i32;
    assert_eq!(st.lane_index, lane_of(1), "{st:?} {lanes:?}");
    let want: BTreeSet<String> = [0usize, 2]
        .into_iter()
        .filter(|&v| (lane_of(v) - lane_of(1)).abs() == 1)
        .map(|v| v.to_string())
        .collect();
    assert!(!want.is_empty(), "{lanes:?}");
    assert!(
        want.is_subset(&beside),
        "neighbours of 1 on lane {}: {beside:?}, lanes {lanes:?}",
        lane_of(1)
    );
    for v in &right {
        let i: usize = v.parse().unwrap();
        assert!(
            lane_of(i) < lane_of(1),
            "{v} is on the right of 1: {lanes:?}"
        );
    }
    // An unknown vehicle: refused, naming the command.
    let e = sumo.neighbors("nobody", 0).unwrap_err();
    assert!(e.to_string().contains("vehicle.getNeighbors"), "{e}");
}

#[test]
fn two_sumos_run_side_by_side() {
    // One SUMO per worker: separate ports, processes and runs.
    let dir = scratch("two");
    let (_, opts) = exported(&highway(2, 4), 0, &dir);
    let mut a = Sumo::start(&opts).unwrap();
    let mut b = Sumo::start(&opts).unwrap();
    assert_ne!(a.port(), b.port());
    assert_ne!(a.pid(), b.pid());
    for _ in 0..3 {
        a.simulation_step(0.0).unwrap();
    }
    b.simulation_step(0.0).unwrap();
    assert_eq!(a.time().unwrap(), 3.0);
    assert_eq!(b.time().unwrap(), 1.0);
}

//! Workloads shared by the integration tests (the benchmark cases of `pherl-bench` are
//! the same shapes; the simulator's tests keep their own so they need no other crate).
#![allow(dead_code)]

use pherl_traffic::*;

/// A 3-lane 1000 m road at 20 m/s, 100 vehicles departing every 0.5 s round-robin over
/// the lanes at 10 m/s, a blockage on lane 1 over 800–1000 m from t = 10 s, built-in
/// lane changing, seed 1.
pub fn highway_with_blockage() -> Simulation {
    let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
    let road = net.builtin_routes()[0].clone();
    let lane1 = net.lane_id(road[0], 1).expect("lane 1");
    let mut d = Demand::new();
    let r = d.add_route(road);
    for k in 0..100u32 {
        d.add_departure(Departure {
            lane: k % 3,
            speed: 10.0,
            ..Departure::new(0.5 * k as f64, r)
        });
    }
    let cfg = SimConfig {
        seed: 1,
        lane_change_model: LaneChangeModel::Builtin,
        blockages: vec![Blockage {
            lane: lane1,
            start: 800.0,
            length: 200.0,
            from: 10.0,
            until: None,
        }],
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

/// A `rows × cols` grid with `leg` m legs and `vehicles` placed at rest at t = 0, spread
/// evenly over all edges, each driving straight to the end of its road; built-in priority
/// right of way; after the insertion step.
pub fn filled_grid(rows: u32, cols: u32, leg: f64, vehicles: usize) -> Simulation {
    let net = Network::grid(rows, cols, leg, 20.0).unwrap();
    let lines = net.builtin_routes().to_vec();
    let edges: usize = lines.iter().map(|l| l.len()).sum();
    let mut d = Demand::new();
    let mut e_ix = 0usize;
    for line in &lines {
        for k in 0..line.len() {
            let count = vehicles / edges + usize::from(e_ix < vehicles % edges);
            e_ix += 1;
            if count == 0 {
                continue;
            }
            let r = d.add_route(line[k..].to_vec());
            let spacing = (leg - 15.0) / count as f64;
            for j in 0..count {
                d.add_departure(Departure {
                    pos: Some(leg - 10.0 - j as f64 * spacing),
                    ..Departure::new(0.0, r)
                });
            }
        }
    }
    let cfg = SimConfig {
        seed: 1,
        junction_control: JunctionControl::Builtin(RightOfWay::Priority),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(net, d, cfg).unwrap();
    sim.step();
    sim
}

//! Simulator benchmark cases and a timing harness, shared by the criterion bench
//! (`benches/sim_step.rs`) and the `pherl bench sim` command (moved here from
//! `pherl_traffic::bench`, so the simulator's public API holds no timing code).
//!
//! A *vehicle update* is one running vehicle advanced by one step (plan + move + lane
//! change + counters); the rate is vehicle updates / wall-clock seconds of `step()` calls
//! only (building and cloning the simulation is not timed).
//!
//! Cases:
//! - `highway_3x1000_100veh_blockage`: 3-lane 1000 m road at 20 m/s, 100 vehicles
//!   departing every 0.5 s round-robin over the lanes at 10 m/s, a blockage on lane 1 over
//!   800–1000 m from t = 10 s to the end, built-in lane changing, σ = 0.5, Δt = 1 s; one
//!   repetition is the whole episode until every vehicle has arrived.
//! - `grid_10x10_10000veh`: 10×10 grid of unilane intersections with 1000 m legs
//!   (220 edges, 220 km of lane), 10,000 vehicles placed at t = 0 at rest, 45–46 per edge
//!   evenly spaced (≈ 21.7 m), each driving straight to the end of its road; built-in
//!   priority right of way, σ = 0.5, Δt = 1 s. After one untimed warm-up step (the
//!   insertion of all 10,000), one repetition times [`GRID_STEPS`] steps; about 10,000
//!   vehicles are present throughout (those reaching the boundary leave).

use std::time::Instant;

use pherl_traffic::{
    Blockage, Demand, Departure, JunctionControl, LaneChangeModel, Network, PhaseTimes, RightOfWay,
    SimConfig, Simulation, TrafficError,
};

/// Timed steps per repetition of the grid case.
pub const GRID_STEPS: u64 = 100;

/// One benchmark result (the median repetition).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SimBenchResult {
    /// Case name.
    pub case: String,
    /// Vehicle updates per second (median over repetitions).
    pub vehicle_updates_per_sec: f64,
    /// Steps timed in the median repetition.
    pub steps: u64,
    /// Vehicle updates in the median repetition.
    pub vehicle_updates: u64,
    /// Seconds of the median repetition.
    pub seconds: f64,
    /// Seconds of each phase of the step summed over one more repetition with phase
    /// timing on (`StepStats::phase_seconds`; the timed repetitions run without it).
    pub phase_seconds: PhaseTimes,
}

/// The highway case, ready to step.
pub fn highway_case() -> Result<Simulation, TrafficError> {
    let net = Network::straight_road(3, 1000.0, 20.0)?;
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
    Simulation::new(net, d, cfg)
}

/// The 10×10 grid case with 10,000 vehicles, after its warm-up (insertion) step.
pub fn grid_case() -> Result<Simulation, TrafficError> {
    grid_case_sized(10, 10, 1000.0, 10_000)
}

/// A grid case of any size: `vehicles` spread over all edges at t = 0.
pub fn grid_case_sized(
    rows: u32,
    cols: u32,
    leg: f64,
    vehicles: usize,
) -> Result<Simulation, TrafficError> {
    let net = Network::grid(rows, cols, leg, 20.0)?;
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
                let pos = leg - 10.0 - j as f64 * spacing;
                d.add_departure(Departure {
                    pos: Some(pos),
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
    let mut sim = Simulation::new(net, d, cfg)?;
    sim.step();
    Ok(sim)
}

fn time_rep(sim: &mut Simulation, max_steps: u64) -> (u64, u64, f64, PhaseTimes) {
    let mut updates = 0u64;
    let mut steps = 0u64;
    let mut phases = PhaseTimes::default();
    let t0 = Instant::now();
    while steps < max_steps && !sim.all_arrived() {
        sim.step();
        let st = sim.last_step_stats();
        updates += st.vehicle_updates as u64;
        phases.add(&st.phase_seconds);
        steps += 1;
    }
    (steps, updates, t0.elapsed().as_secs_f64(), phases)
}

fn measure(case: &str, base: &Simulation, max_steps: u64, min_seconds: f64) -> SimBenchResult {
    let mut reps: Vec<(u64, u64, f64, PhaseTimes)> = Vec::new();
    let start = Instant::now();
    while reps.len() < 3 || (start.elapsed().as_secs_f64() < min_seconds && reps.len() < 10_000) {
        let mut sim = base.clone();
        reps.push(time_rep(&mut sim, max_steps));
    }
    reps.sort_by(|a, b| (a.1 as f64 / a.2).total_cmp(&(b.1 as f64 / b.2)));
    let (steps, vehicle_updates, seconds, _) = reps[reps.len() / 2];
    let mut sim = base.clone();
    sim.set_phase_timing(true);
    let phase_seconds = time_rep(&mut sim, max_steps).3;
    SimBenchResult {
        case: case.into(),
        vehicle_updates_per_sec: vehicle_updates as f64 / seconds,
        steps,
        vehicle_updates,
        seconds,
        phase_seconds,
    }
}

/// Builds both cases and times them: repetitions until `min_seconds_per_case` have
/// passed (at least 3), reporting the median repetition by rate.
pub fn run_sim_benchmarks(min_seconds_per_case: f64) -> Result<Vec<SimBenchResult>, TrafficError> {
    let hw = highway_case()?;
    let grid = grid_case()?;
    Ok(vec![
        measure(
            "highway_3x1000_100veh_blockage",
            &hw,
            3600,
            min_seconds_per_case,
        ),
        measure(
            "grid_10x10_10000veh",
            &grid,
            GRID_STEPS,
            min_seconds_per_case,
        ),
    ])
}

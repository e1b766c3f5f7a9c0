//! Digest of simulator trajectories, to check that a change of the simulator's code keeps
//! its behaviour bit-identical: run it on two builds and compare the lines.
//!
//! `cargo run --release -p pherl-bench --example sim_digest [-- --quick]`
//!
//! Per case one line `case steps digest`: an FNV-1a hash over every step's running
//! vehicles (id, lane, position, speed, acceleration bits, in lane order), the step
//! statistics, the conflicts, and at the end every trip record. Cases: every registered
//! scenario kind (`ScenarioKind::ALL`, from its `configs/<kind>.yaml`) under the
//! built-in driver, plus the highway without its blockage and at Δt = 0.5 s and a 3×3
//! grid, for several seeds at σ = 0.5; the same scenarios driven by a random agent
//! policy (commanded lane changes and yield/go); and the `pherl bench sim` cases.

use std::path::Path;

use pherl_bench::env::{FastRng, random_policy};
use pherl_bench::sim::{grid_case_sized, highway_case};
use pherl_env::config::Control;
use pherl_env::{MultiAgentEnv, ScenarioConfig, ScenarioKind, StepOut, make_env};
use pherl_traffic::Simulation;

struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn u64(&mut self, x: u64) {
        for b in x.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
}

fn hash_step(h: &mut Fnv, sim: &Simulation) {
    let net = sim.network();
    for l in 0..net.lane_count_total() {
        let lane = pherl_traffic::LaneId(l as u32);
        for id in sim.lane_vehicles(lane) {
            let v = sim.vehicle(id).expect("running");
            h.u64(u64::from(id.0));
            h.u64(u64::from(v.lane.0));
            h.f64(v.position);
            h.f64(v.speed);
            h.f64(v.acceleration);
            h.f64(v.waiting_time);
        }
    }
    let s = sim.last_step_stats();
    h.f64(s.time);
    h.f64(s.mean_speed);
    for x in [
        s.running,
        s.inserted,
        s.arrived,
        s.waiting_to_depart,
        s.lane_changes,
        s.emergency_brakes,
        s.conflicts,
        s.vehicle_updates,
    ] {
        h.u64(x as u64);
    }
    for c in sim.conflicts() {
        h.u64(u64::from(c.vehicle.0));
        h.u64(u64::from(c.foe_vehicle.0));
        h.u64(u64::from(c.connection.0));
    }
}

fn hash_trips(h: &mut Fnv, sim: &Simulation) {
    for t in sim.trip_records() {
        h.u64(u64::from(t.vehicle.0));
        h.f64(t.depart.unwrap_or(-1.0));
        h.f64(t.arrival.unwrap_or(-1.0));
        h.f64(t.waiting_time);
        h.u64(u64::from(t.stops));
        h.u64(u64::from(t.lane_changes));
        h.u64(u64::from(t.emergency_brakes));
    }
}

fn run_sim(name: &str, mut sim: Simulation, max_steps: u64) {
    let mut h = Fnv::new();
    let mut steps = 0;
    while steps < max_steps && !sim.all_arrived() {
        sim.step();
        hash_step(&mut h, &sim);
        steps += 1;
    }
    hash_trips(&mut h, &sim);
    println!("{name} {steps} {:016x}", h.0);
}

fn config(name: &str) -> ScenarioConfig {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(format!("{name}.yaml"));
    ScenarioConfig::from_run_config_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn variants() -> Vec<(String, ScenarioConfig)> {
    let mut v = vec![];
    for kind in ScenarioKind::ALL {
        v.push((kind.name().to_string(), config(kind.name())));
    }
    let mut nb = config("highway");
    let mut half = config("highway");
    if let ScenarioConfig::Highway(h) = &mut nb {
        h.blockage.count = 0;
    }
    if let ScenarioConfig::Highway(h) = &mut half {
        h.step_length = 0.5;
        h.max_steps = 7200;
    }
    v.push(("highway-noblock".into(), nb));
    v.push(("highway-dt0.5".into(), half));
    let mut g = config("grid");
    if let ScenarioConfig::Grid(c) = &mut g {
        c.rows = 3;
        c.cols = 3;
        c.demand.vehicles_per_flow = 30;
        c.max_agents_per_flow = c.max_agents_per_flow.max(30);
    }
    v.push(("grid-3x3".into(), g));
    for (_, c) in &mut v {
        c.validate().expect("valid");
    }
    v
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let seeds: &[u64] = if quick { &[0, 1] } else { &[0, 1, 2, 3, 4] };
    for (name, cfg) in variants() {
        for &seed in seeds {
            // Built-in driver: the simulation alone.
            let mut c = cfg.clone();
            c.set_control(Control::Builtin);
            let mut env = make_env(&c).expect("env");
            let mut out = StepOut::new(env.spec());
            env.reset(seed, &mut out);
            let max_steps = u64::from(env.spec().max_steps);
            let s = env.sim();
            let sim = Simulation::new(s.network().clone(), s.demand().clone(), s.config().clone())
                .expect("sim");
            run_sim(&format!("builtin/{name}/seed{seed}"), sim, max_steps);
            // Agents with a random policy: commanded lane changes and yield/go.
            let mut env = make_env(&cfg).expect("env");
            let spec = env.spec().clone();
            let mut out = StepOut::new(&spec);
            let mut actions = vec![spec.neutral_action; spec.num_slots];
            let mut rng = FastRng::new(seed + 17);
            env.reset(seed, &mut out);
            let mut h = Fnv::new();
            let mut steps = 0u64;
            while !out.episode_done {
                random_policy(&mut rng, &out, spec.action_count, &mut actions);
                env.step(&actions, &mut out);
                hash_step(&mut h, env.sim());
                for r in &out.reward {
                    h.u64(u64::from(r.to_bits()));
                }
                steps += 1;
            }
            hash_trips(&mut h, env.sim());
            println!("agents/{name}/seed{seed} {steps} {:016x}", h.0);
        }
    }
    run_sim("bench/highway", highway_case().expect("highway"), 3600);
    let grid_steps = if quick { 20 } else { 100 };
    run_sim(
        "bench/grid_10x10_10000veh",
        grid_case_sized(10, 10, 1000.0, 10_000).expect("grid"),
        grid_steps,
    );
    run_sim(
        "bench/grid_4x4_2000veh",
        grid_case_sized(4, 4, 300.0, 2000).expect("grid"),
        600,
    );
}

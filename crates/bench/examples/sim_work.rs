//! A fixed amount of simulator work, for instruction counts (`valgrind --tool=callgrind`)
//! and profiles: `sim_work highway EPISODES` steps the highway case of `pherl bench sim`
//! to the end EPISODES times; `sim_work grid STEPS` steps the 10×10 grid case STEPS times
//! after its warm-up. `--timing` switches the per-phase timers on.
use pherl_bench::sim::{grid_case, highway_case};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let case = args.get(1).map_or("highway", String::as_str);
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let timing = args.iter().any(|a| a == "--timing");
    let mut updates = 0u64;
    match case {
        "highway" => {
            let base = highway_case().expect("highway");
            for _ in 0..n {
                let mut sim = base.clone();
                sim.set_phase_timing(timing);
                while !sim.all_arrived() && sim.steps() < 3600 {
                    sim.step();
                    updates += sim.last_step_stats().vehicle_updates as u64;
                }
            }
        }
        "grid" => {
            let mut sim = grid_case().expect("grid");
            sim.set_phase_timing(timing);
            for _ in 0..n {
                sim.step();
                updates += sim.last_step_stats().vehicle_updates as u64;
            }
        }
        other => panic!("unknown case {other}"),
    }
    println!("{case}: {updates} vehicle updates");
}

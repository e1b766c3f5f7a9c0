//! Prints the simulator benchmarks as JSON lines (what `pherl bench sim --json` prints).
fn main() {
    let secs = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    for r in pherl_bench::sim::run_sim_benchmarks(secs).expect("bench cases") {
        println!(
            "{{\"case\":\"{}\",\"vehicle_updates_per_sec\":{:.0},\"steps\":{},\"vehicle_updates\":{},\"seconds\":{:.4}}}",
            r.case, r.vehicle_updates_per_sec, r.steps, r.vehicle_updates, r.seconds
        );
    }
}

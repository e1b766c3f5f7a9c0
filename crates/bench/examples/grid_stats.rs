//! Prints how the benchmark grid evolves (vehicles present, mean speed, conflicts).
fn main() {
    let mut sim = pherl_bench::sim::grid_case().expect("grid");
    for k in 0..=300u32 {
        if k % 50 == 0 {
            let s = sim.last_step_stats();
            println!(
                "t={:>4} running={:>5} arrived={:>5} mean_speed={:.2} conflicts={}",
                sim.time(),
                sim.running(),
                sim.arrived(),
                s.mean_speed,
                s.conflicts
            );
        }
        sim.step();
    }
}

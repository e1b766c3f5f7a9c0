//! Prints `pherl bench env`-style JSON lines: `cargo run --release -p pherl-bench --example
//! bench_env -- [SECONDS_PER_CASE]`.

fn main() -> Result<(), pherl_env::EnvError> {
    let secs = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    for r in pherl_bench::env::run_env_benchmarks(secs)? {
        println!("{}", r.to_json_line());
    }
    Ok(())
}

//! N TD3 gradient steps at the intersection's shapes on one thread, for profilers
//! (`perf record`, `valgrind --tool=callgrind`) and quick timings:
//! `cargo run --release -p pherl-bench --example td3_updates -- [N]` (default 200).

use pherl_learn::bench_support::{Td3Bench, intersection_td3};

fn main() {
    let n: usize = match std::env::args().nth(1).map(|s| s.parse()) {
        None => 200,
        Some(Ok(n)) => n,
        Some(Err(e)) => {
            eprintln!("N must be a count of updates: {e}");
            std::process::exit(2);
        }
    };
    let mut cfg = intersection_td3();
    cfg.threads = 1;
    let fill: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    cfg.td3.buffer_size = cfg.td3.buffer_size.max(fill);
    let mut b = Td3Bench::new(&cfg, 9, 2, fill);
    let t = std::time::Instant::now();
    for _ in 0..n {
        b.update();
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{n} updates in {s:.3} s: {:.1} us per update",
        s * 1e6 / n.max(1) as f64
    );
}

//! End-to-end timing of the thesis's learners on the default scenarios (64×64 nets):
//! highway + PPO (Table 6.6) or intersection + TD3 (Table 6.10).
//!
//! `cargo run --release -p pherl-bench --example thesis_timing -- highway|intersection
//! [AGENT_STEPS] [OUT_DIR] [EVAL_EPISODES] [unmasked]` (default 100000 steps, a temp
//! dir, 2 evaluation episodes; `unmasked` clears the highway's
//! `mask_unsafe_lane_changes`, on by default). Prints the summary, the SGD and collection seconds summed from
//! `metrics.csv`, and the load average.

use pherl_env::config::{HighwayConfig, IntersectionConfig, ScenarioConfig};
use pherl_env::scenario::make_env;
use pherl_learn::{Algorithm, LearnConfig, TrainOptions, train};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let which = args.next().unwrap_or_else(|| "highway".into());
    let steps: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let out = args
        .next()
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join(format!("pherl-timing-{which}")));
    let eval_episodes: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(2);
    let mask_unsafe = args.next().is_none_or(|s| s != "unmasked");
    let _ = std::fs::remove_dir_all(&out);
    let (scenario, algorithm) = match which.as_str() {
        "highway" => {
            let h = HighwayConfig {
                mask_unsafe_lane_changes: mask_unsafe,
                ..HighwayConfig::default()
            };
            (ScenarioConfig::Highway(h), Algorithm::Ppo)
        }
        "intersection" => (
            ScenarioConfig::Intersection(IntersectionConfig::default()),
            Algorithm::Td3,
        ),
        other => return Err(format!("unknown scenario `{other}` (highway | intersection)").into()),
    };
    let mut cfg = LearnConfig::new(algorithm);
    cfg.total_steps = steps;
    cfg.eval_episodes = eval_episodes;
    let t = std::time::Instant::now();
    let s = train(
        |_| make_env(&scenario).expect("valid default scenario"),
        &cfg,
        &out,
        &which,
        TrainOptions::default(),
    )?;
    let csv = std::fs::read_to_string(out.join("metrics.csv"))?;
    let sum = |name: &str| -> f64 {
        let col = csv
            .lines()
            .next()
            .and_then(|h| h.split(',').position(|c| c == name));
        let Some(col) = col else { return f64::NAN };
        csv.lines()
            .skip(1)
            .filter_map(|l| l.split(',').nth(col).and_then(|v| v.parse::<f64>().ok()))
            .sum()
    };
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "{which}: steps {} iterations {} wall {:.1}s (sgd {:.1}s, collect {:.1}s; the rest is \
         evaluation and checkpoints) load average {}\nevaluations {:?}",
        s.steps,
        s.iterations,
        t.elapsed().as_secs_f64(),
        sum("sgd_s"),
        sum("collect_s"),
        load.trim(),
        s.evaluations
    );
    Ok(())
}

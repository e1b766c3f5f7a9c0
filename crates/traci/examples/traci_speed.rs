//! Steps per second of the same episodes four ways, in one run on one machine: pherl's
//! simulator alone, pherl's env under `control: builtin` (observations and the pheromone
//! field each step), SUMO stepped over TraCI with every vehicle's state mirrored each
//! step ([`pherl_traci::episode::run_builtin`]), and SUMO alone (`sumo -c`, its file
//! outputs, start-up included).
//!
//! `cargo run --release -p pherl-traci --example traci_speed -- [CONFIG.yaml] [SEEDS]`
//! (default `configs/highway.yaml`, 3 seeds). Needs `sumo` and `netconvert` (PATH or
//! `$SUMO_HOME/bin`).

use std::path::PathBuf;
use std::time::Instant;

use pherl_env::{Control, MultiAgentEnv, ScenarioConfig, StepOut, make_env};
use pherl_sumo::Episode;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let config = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("configs/highway.yaml"));
    let seeds: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);
    let mut cfg = ScenarioConfig::from_run_config_file(&config)?;
    cfg.set_control(Control::Builtin);
    let sumo = pherl_sumo::tools::find("sumo", None)?;
    let tmp = std::env::temp_dir().join(format!("pherl-traci-speed-{}", std::process::id()));
    println!("config {} , {seeds} seeds", config.display());
    println!(
        "| seed | steps pherl | pherl sim steps/s | pherl env steps/s | steps SUMO | SUMO TraCI steps/s | SUMO TraCI vehicle-steps/s | SUMO alone steps/s (with start-up) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut sums = [0.0f64; 4];
    for seed in 0..seeds {
        let ep = Episode::from_scenario(&cfg, seed)?;
        // pherl's simulator alone.
        let mut sim = ep.simulation()?;
        let t = Instant::now();
        let mut steps = 0u64;
        while steps < ep.max_steps && !sim.all_arrived() {
            sim.step();
            steps += 1;
        }
        let sim_rate = steps as f64 / t.elapsed().as_secs_f64();
        // pherl's env, builtin control.
        let mut env = make_env(&cfg)?;
        let mut out = StepOut::new(env.spec());
        let actions = vec![env.spec().neutral_action; env.spec().num_slots];
        env.reset(seed, &mut out);
        let t = Instant::now();
        let mut env_steps = 0u64;
        while !out.episode_done {
            env.step(&actions, &mut out);
            env_steps += 1;
        }
        let env_rate = env_steps as f64 / t.elapsed().as_secs_f64();
        // SUMO over TraCI.
        let dir = tmp.join(format!("s{seed}"));
        let run = pherl_traci::episode::run_builtin(&ep, &dir, &Default::default())?;
        let w = run.wall.as_secs_f64();
        let traci_rate = run.steps as f64 / w;
        // SUMO alone on the same export.
        let t = Instant::now();
        pherl_sumo::tools::run(&sumo, &["-c", &format!("{}.sumocfg", ep.name)], &dir)?;
        let alone = run.steps as f64 / t.elapsed().as_secs_f64();
        println!(
            "| {seed} | {steps} | {sim_rate:.0} | {env_rate:.0} | {} | {traci_rate:.0} | {:.0} | {alone:.0} |",
            run.steps,
            run.vehicle_steps as f64 / w
        );
        for (s, x) in sums.iter_mut().zip([sim_rate, env_rate, traci_rate, alone]) {
            *s += x / seeds as f64;
        }
    }
    println!(
        "| mean | | {:.0} | {:.0} | | {:.0} | | {:.0} |",
        sums[0], sums[1], sums[2], sums[3]
    );
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

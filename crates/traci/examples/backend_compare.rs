//! The same env episodes in both backends, side by side, in one run on one machine:
//! pherl's env over its own simulator and over SUMO ([`pherl_traci::sumo_env`]), per
//! seed and policy: simulation time, mean travel time, lane changes, and env steps per
//! second (the stepping loop; SUMO's with and without its per-episode start-up: export,
//! netconvert, process start).
//!
//! `cargo run --release -p pherl-traci --example backend_compare -- [CONFIG.yaml] [SEEDS]`
//! (default `configs/highway.yaml`, 5 seeds; episode seed = seed, the thesis config's
//! demand). Policies: `builtin` (`control: builtin`, every vehicle SUMO's / pherl's own
//! driver), `stay` (agents, always the neutral action) and `heuristic` (agents, the
//! pheromone heuristic: argmax of the action pheromones over the legal actions); at the
//! junction scenarios `builtin` only (the SUMO backend's scope). Needs `sumo` and
//! `netconvert` (PATH or `$SUMO_HOME/bin`).

use std::path::PathBuf;
use std::time::Instant;

use pherl_env::{
    Control, MultiAgentEnv, ScenarioConfig, ScenarioEnv, StepOut, World, make_env, masked_argmax,
};
use pherl_traci::{WorldOptions, sumo_env};

#[derive(Clone, Copy, PartialEq)]
enum Policy {
    Builtin,
    Stay,
    Heuristic,
}

struct Run {
    steps: u32,
    travel: f64,
    lane_changes: f64,
    loop_secs: f64,
    total_secs: f64,
}

fn run<W: World>(env: &mut ScenarioEnv<W>, seed: u64, p: Policy) -> Result<Run, String> {
    let spec = env.spec().clone();
    let a = spec.action_count;
    let mut out = StepOut::new(&spec);
    let t0 = Instant::now();
    env.reset(seed, &mut out);
    let t1 = Instant::now();
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    while !out.episode_done {
        if p == Policy::Heuristic {
            for (s, act) in actions.iter_mut().enumerate() {
                let row = s * a..(s + 1) * a;
                *act = if out.active[s] {
                    masked_argmax(&out.action_pheromone[row.clone()], &out.action_mask[row])
                        .map_or(spec.neutral_action, |i| i as u32)
                } else {
                    spec.neutral_action
                };
            }
        }
        env.step(&actions, &mut out);
    }
    let loop_secs = t1.elapsed().as_secs_f64();
    if let Some(why) = env.world_failure() {
        return Err(why.to_string());
    }
    let trips: Vec<_> = env.trip_records().collect();
    let tt: Vec<f64> = trips.iter().filter_map(|t| t.travel_time()).collect();
    let inserted = trips.iter().filter(|t| t.depart.is_some()).count().max(1) as f64;
    Ok(Run {
        steps: out.step,
        travel: tt.iter().sum::<f64>() / tt.len().max(1) as f64,
        lane_changes: trips.iter().map(|t| f64::from(t.lane_changes)).sum::<f64>() / inserted,
        loop_secs,
        total_secs: t0.elapsed().as_secs_f64(),
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let config = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("configs/highway.yaml"));
    let seeds: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let base = ScenarioConfig::from_run_config_file(&config)?;
    println!("config {}, {seeds} seeds", config.display());
    println!(
        "| policy | seed | steps pherl / SUMO | sim time ratio | travel pherl / SUMO (s) | travel ratio | lane changes/veh pherl / SUMO | env steps/s pherl | SUMO loop | SUMO with start-up |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, p) in [
        ("builtin", Policy::Builtin),
        ("stay", Policy::Stay),
        ("heuristic", Policy::Heuristic),
    ] {
        let junction = !matches!(base, ScenarioConfig::Highway(_));
        if junction && p != Policy::Builtin {
            continue;
        }
        let mut cfg = base.clone();
        cfg.set_control(if p == Policy::Builtin {
            Control::Builtin
        } else {
            Control::Agents
        });
        let mut native = make_env(&cfg)?;
        let mut sumo = sumo_env(&cfg, &WorldOptions::default())?;
        let (mut st, mut tt, mut rate) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 3]);
        let mut sent = (0u64, 0u64);
        for seed in 0..seeds {
            let n = run(&mut native, seed, p)?;
            let s = run(&mut sumo, seed, p)?;
            let (a, b) = sumo.world().commanded_lane_changes();
            sent = (sent.0 + a, sent.1 + b);
            let (rn, rs, rs0) = (
                f64::from(n.steps) / n.loop_secs,
                f64::from(s.steps) / s.loop_secs,
                f64::from(s.steps) / s.total_secs,
            );
            println!(
                "| {name} | {seed} | {} / {} | {:.3} | {:.2} / {:.2} | {:.3} | {:.2} / {:.2} | {rn:.0} | {rs:.0} | {rs0:.0} |",
                n.steps,
                s.steps,
                f64::from(s.steps) / f64::from(n.steps),
                n.travel,
                s.travel,
                s.travel / n.travel,
                n.lane_changes,
                s.lane_changes,
            );
            st[0] += f64::from(n.steps);
            st[1] += f64::from(s.steps);
            tt[0] += n.travel;
            tt[1] += s.travel;
            rate[0] += rn;
            rate[1] += rs;
            rate[2] += rs0;
        }
        let k = seeds as f64;
        println!(
            "| **{name}, mean** | | {:.1} / {:.1} | **{:.3}** | {:.2} / {:.2} | **{:.3}** | | {:.0} | {:.0} | {:.0} |",
            st[0] / k,
            st[1] / k,
            st[1] / st[0],
            tt[0] / k,
            tt[1] / k,
            tt[1] / tt[0],
            rate[0] / k,
            rate[1] / k,
            rate[2] / k,
        );
        if sent.0 > 0 {
            println!(
                "({name}: {} lane changes commanded over TraCI, {} executed in their step)",
                sent.0, sent.1
            );
        }
    }
    Ok(())
}

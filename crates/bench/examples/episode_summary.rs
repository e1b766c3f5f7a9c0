//! One episode per scenario and control (random policy for the agents), summarised:
//! `cargo run --release -p pherl-bench --example episode_summary`.

use pherl_bench::env::{FastRng, run_episode};
use pherl_env::config::{GridConfig, HighwayConfig, IntersectionConfig};
use pherl_env::{Control, MultiAgentEnv, ScenarioConfig, StepOut, make_env};

fn main() -> Result<(), pherl_env::EnvError> {
    let scen = [
        ScenarioConfig::Highway(HighwayConfig::default()),
        ScenarioConfig::Intersection(IntersectionConfig::default()),
        ScenarioConfig::Grid(GridConfig::default()),
    ];
    for base in scen {
        for control in [Control::Builtin, Control::Agents] {
            let mut cfg = base.clone();
            cfg.set_control(control);
            let mut env = make_env(&cfg)?;
            let spec = env.spec().clone();
            let mut out = StepOut::new(&spec);
            let mut actions = vec![spec.neutral_action; spec.num_slots];
            let n = run_episode(&mut env, &mut out, &mut actions, &mut FastRng::new(1), 3);
            let trips: Vec<_> = env.trip_records().collect();
            let tt: Vec<f64> = trips.iter().filter_map(|t| t.travel_time()).collect();
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
            let wait: Vec<f64> = trips.iter().map(|t| t.waiting_time).collect();
            let lc: Vec<f64> = trips.iter().map(|t| f64::from(t.lane_changes)).collect();
            let stops: Vec<f64> = trips.iter().map(|t| f64::from(t.stops)).collect();
            println!(
                "{:<40} steps {:>4} arrived {:>3}/{:<3} agent-steps {:>6} travel {:>6.1}s wait {:>6.1}s stops {:>4.2} lc {:>4.2} illegal {:>5} joint {:>4} refused-lc {:>5} blockage {:?}",
                cfg.scenario_id(),
                out.step,
                env.sim().arrived(),
                env.sim().vehicle_count(),
                n,
                mean(&tt),
                mean(&wait),
                mean(&stops),
                mean(&lc),
                env.stats().illegal_actions,
                env.stats().joint_illegal_actions,
                env.stats().refused_lane_changes,
                env.blockages().first().map(|b| (
                    b.lane.0,
                    b.start.round(),
                    b.end().round(),
                    b.from.round(),
                    b.until.map(f64::round)
                )),
            );
        }
    }
    Ok(())
}

//! The `signals` scenario on a small signalized grid built here (the RESCO networks are
//! tested from `pherl-experiments` and the CLI): the env contract, sumo-rl's spaces, the
//! min-green mask, yellow between greens as the lights show them, fixed time, and the
//! errors of bad input naming the config key.

use pherl_env::signals::{SignalReward, SignalsConfig, SignalsEnv};
use pherl_env::{MultiAgentEnv, StepOut};
use pherl_env_api::contract::{ContractConfig, check_contract};
use pherl_traffic::*;

use crate::signal_grid::signalized_grid;

/// [`signalized_grid`] with one flow per road of `per_flow` vehicles.
fn grid(rows: u32, cols: u32, phases: &[(&str, f64)], per_flow: u32) -> (Network, Demand) {
    let net = signalized_grid(rows, cols, phases);
    let mut d = Demand::new();
    let roads: Vec<Vec<String>> = (0..rows)
        .map(|r| (0..=cols).map(|k| format!("r{r}_{k}")).collect())
        .chain((0..cols).map(|c| (0..=rows).map(|k| format!("c{c}_{k}")).collect()))
        .collect();
    for road in roads {
        let r = d.add_route(road.iter().map(|e| net.edge_by_name(e).unwrap()).collect());
        d.add_flow(
            Departure {
                speed: 10.0,
                ..Departure::new(0.0, r)
            },
            per_flow,
            4.0,
        );
    }
    (net, d)
}

const PROGRAM: &[(&str, f64)] = &[("Gr", 20.0), ("yr", 3.0), ("rG", 20.0), ("ry", 3.0)];

fn sim_config() -> SimConfig {
    SimConfig {
        junction_control: JunctionControl::Builtin(RightOfWay::Network),
        ..SimConfig::default()
    }
}

fn env(cfg: &SignalsConfig) -> SignalsEnv {
    let (net, d) = grid(2, 2, PROGRAM, 60);
    SignalsEnv::new(cfg, net, d, sim_config(), 600.0).unwrap()
}

#[test]
fn the_signals_env_keeps_the_env_contract() {
    for reward in [
        SignalReward::DiffWaitingTime,
        SignalReward::Pressure,
        SignalReward::Queue,
        SignalReward::AverageSpeed,
    ] {
        let mut cfg = SignalsConfig::new("grid");
        cfg.reward = reward;
        cfg.num_seconds = Some(300.0);
        let mut e = env(&cfg);
        let r = check_contract(&mut e, &ContractConfig::default()).unwrap();
        assert_eq!(r.steps, 2 * 60, "{reward:?}");
        assert!(r.illegal_actions > 0);
    }
}

#[test]
fn spaces_are_sumo_rls_and_masks_follow_min_green() {
    let cfg = SignalsConfig::new("grid");
    let mut e = env(&cfg);
    let spec = e.spec().clone();
    // Two greens, one incoming lane per link: 2 + 1 + 2 * 2.
    assert_eq!(spec.observation.dim(), 7);
    assert_eq!(spec.action_count, 2);
    assert_eq!(spec.num_slots, 4);
    assert_eq!(spec.max_steps, 120);
    assert_eq!(
        e.agent_ids().collect::<Vec<_>>(),
        ["J0_0", "J0_1", "J1_0", "J1_1"]
    );
    assert_eq!(
        spec.observation.names[..3],
        ["phase_0", "phase_1", "min_green"]
    );
    let mut out = StepOut::new(&spec);
    e.reset(3, &mut out);
    // Start: green 0, min green not passed: only green 0 is legal.
    assert_eq!(&out.obs[..3], &[1.0, 0.0, 0.0]);
    assert_eq!(&out.action_mask[..2], &[true, false]);
    let t = e.timing();
    let mut since = 0u32;
    let mut green = 0usize;
    let mut changes = 0;
    for k in 0..spec.max_steps {
        // Always ask for the other green: it is taken as soon as the mask allows.
        let want = 1 - green;
        let legal = out.action_mask[want];
        e.step(&[want as u32; 4], &mut out);
        since += t.delta;
        if legal {
            assert!(since - t.delta >= t.yellow + t.min_green);
            green = want;
            since = t.delta;
            changes += 1;
        }
        let flag = since >= t.yellow + t.min_green;
        assert_eq!(out.obs[green], 1.0, "step {k}");
        assert_eq!(out.obs[2], f32::from(u8::from(flag)), "step {k}");
        if !out.episode_done {
            assert_eq!(out.action_mask[1 - green], flag, "step {k}");
            assert!(out.action_mask[green]);
        }
    }
    assert!(out.episode_done && out.truncated[0]);
    // Decisions at 0, 5, ..., 595 s; changes at 10 s, then every 10 s: 59 of 120.
    assert_eq!(changes, 59);
    assert_eq!(e.stats().phase_changes, 4 * 59);
    assert_eq!(e.stats().illegal_actions, 4 * (120 - 59));
}

#[test]
fn after_each_interval_the_lights_show_their_agents_green() {
    // (Yellow between greens, step by step, is the controller's property test in
    // `signals/phases.rs`; here: the env shows what the controllers say.)
    let cfg = SignalsConfig::new("grid");
    let mut e = env(&cfg);
    let spec = e.spec().clone();
    let mut out = StepOut::new(&spec);
    e.reset(1, &mut out);
    let mut rng = 7u64;
    for _ in 0..60 {
        let acts: Vec<u32> = (0..4)
            .map(|_| {
                rng = rng
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((rng >> 33) % 2) as u32
            })
            .collect();
        e.step(&acts, &mut out);
        for (s, a) in e.agents().iter().enumerate() {
            // Yellow (2 s) ends within the 5-s interval: the green is shown.
            assert_eq!(
                e.sim().signal_links(a.tl).unwrap(),
                a.phases.green_links[a.ctl.green],
                "slot {s}"
            );
            assert!(e.sim().signal_is_external(a.tl));
        }
    }
    assert!(e.stats().phase_changes > 0);
}

#[test]
fn fixed_time_runs_the_programs_untouched() {
    let cfg = SignalsConfig::new("grid");
    let (net, d) = grid(2, 2, PROGRAM, 60);
    let mut plain = Simulation::new(net.clone(), d.clone(), sim_config()).unwrap();
    let mut e = SignalsEnv::new(&cfg, net, d, sim_config(), 600.0).unwrap();
    e.set_fixed_time(true);
    let spec = e.spec().clone();
    let mut out = StepOut::new(&spec);
    e.reset(0, &mut out);
    while !out.episode_done {
        e.step(&[1, 1, 1, 1], &mut out);
        for _ in 0..5 {
            plain.step();
        }
        assert_eq!(e.sim().signal_phase(0), plain.signal_phase(0));
        // The one-hot follows the program's green (phase 0 -> green 0, 2 -> 1).
        let g = match plain.signal_phase(0).unwrap() {
            0 | 1 => 0,
            _ => 1,
        };
        assert_eq!(out.obs[g], 1.0);
    }
    let trips = |it: Vec<TripRecord>| {
        it.iter()
            .map(|t| (t.arrival, t.waiting_time))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        trips(e.trip_records().collect()),
        trips(plain.trip_records().collect())
    );
    assert_eq!(e.stats().decisions, 0);
}

#[test]
fn bad_input_is_one_error_naming_the_key() {
    let cfg = SignalsConfig::new("net.xml");
    // No light at all.
    let desc = Network::grid_desc(1, 1, 100.0, 13.9).unwrap();
    let net = Network::from_desc(&desc).unwrap();
    let e = SignalsEnv::new(&cfg, net, Demand::new(), sim_config(), 60.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("signals.net:") && e.contains("traffic lights"),
        "{e}"
    );
    // A ts_ids entry that is no tlLogic.
    let mut c = cfg.clone();
    c.ts_ids = Some(vec!["J0_0".into(), "K9".into()]);
    let (net, d) = grid(1, 2, PROGRAM, 1);
    let e = SignalsEnv::new(&c, net, d, sim_config(), 60.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("signals.ts_ids[1]:") && e.contains("'K9'") && e.contains("J0_1"),
        "{e}"
    );
    // A light without green.
    let (net, d) = grid(1, 1, &[("rr", 10.0), ("yy", 3.0)], 1);
    let e = SignalsEnv::new(&cfg, net.clone(), d.clone(), sim_config(), 60.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("signals.net:") && e.contains("'J0_0' has no green"),
        "{e}"
    );
    c.ts_ids = Some(vec!["J0_0".into()]);
    let e = SignalsEnv::new(&c, net, d, sim_config(), 60.0)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("signals.ts_ids[0]:"), "{e}");
    // Times that are no whole number of steps.
    let mut c = cfg.clone();
    c.delta_time = 5.5;
    let (net, d) = grid(1, 1, PROGRAM, 1);
    let e = SignalsEnv::new(&c, net, d, sim_config(), 60.0)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("signals.delta_time:"), "{e}");
}

//! The `signals` scenario on RESCO's grid4x4 (the sumo-rl 1.4.5 package's network,
//! fetched by `scripts/fetch-sumo-rl-nets`, which `scripts/test` runs; its folder comes in
//! `PHERL_SUMO_RL_NETS`, and these tests fail without it): sumo-rl's spaces, the env
//! contract over whole 3600-s episodes, masks against min green under random actions,
//! fixed time equal to the plain simulation, and max pressure ahead of fixed time.

use pherl_env::signals::{SignalsConfig, SignalsEnv};
use pherl_env::{MultiAgentEnv, StepOut};
use pherl_env_api::contract::{ContractConfig, check_contract};
use pherl_experiments::signals::{SignalsPolicy, run_episode};
use pherl_sumo::routes::RouteReader;
use pherl_sumo::{import, sumocfg};
use pherl_traffic::{Demand, JunctionControl, Network, SimConfig, Simulation};
use std::path::PathBuf;

/// grid4x4's network, demand and simulation config, as `pherl sim` reads its sumocfg.
fn grid4x4() -> (Network, Demand, SimConfig) {
    let nets = PathBuf::from(std::env::var_os("PHERL_SUMO_RL_NETS").expect(
        "PHERL_SUMO_RL_NETS: the sumo-rl networks (scripts/test runs scripts/fetch-sumo-rl-nets)",
    ));
    let cfg = nets.join("RESCO/grid4x4/grid4x4.sumocfg");
    let text = std::fs::read_to_string(&cfg).unwrap_or_else(|e| panic!("{}: {e}", cfg.display()));
    let c = sumocfg::read_sumocfg("grid4x4", &text, cfg.parent().unwrap()).unwrap();
    let net = std::fs::read_to_string(&c.net).unwrap();
    let mut file = import::import_net("grid4x4.net.xml", &net).unwrap().file;
    let mut reader = RouteReader::new(&file).unwrap().seed(0).end(3600.0);
    for r in &c.routes {
        let t = std::fs::read_to_string(r).unwrap();
        reader.read("routes", &t, &mut file).unwrap();
    }
    let built = file.build().unwrap();
    let config = SimConfig {
        junction_control: JunctionControl::Builtin(file.right_of_way),
        ..SimConfig::default()
    };
    (built.network, built.demand, config)
}

fn env(cfg: &SignalsConfig) -> SignalsEnv {
    let (n, d, c) = grid4x4();
    SignalsEnv::new(cfg, n, d, c, 3600.0).unwrap()
}

#[test]
fn grid4x4_has_sumo_rls_agents_and_spaces() {
    let e = env(&SignalsConfig::new("grid4x4.sumocfg"));
    let spec = e.spec();
    let ids: Vec<&str> = e.agent_ids().collect();
    let want: Vec<String> = ["A", "B", "C", "D"]
        .iter()
        .flat_map(|c| (0..4).map(move |k| format!("{c}{k}")))
        .collect();
    assert_eq!(ids, want);
    // 8 greens (phases without `y`), 12 incoming lanes: 8 + 1 + 2 * 12 = 33 (sumo-rl's
    // observation_space on grid4x4).
    for s in 0..16 {
        assert_eq!(e.agent_action_count(s), 8);
        assert_eq!(e.agent_obs_dim(s), 33);
    }
    assert_eq!((spec.observation.dim(), spec.action_count), (33, 8));
    assert_eq!(spec.max_steps, 720);
    assert_eq!(spec.observation.names[8], "min_green");
    // A0's incoming lanes in sumo-rl's order (`ts.lanes` of sumo-rl 1.4.5 over SUMO 1.28:
    // `getControlledLanes` in link-index order, each once).
    let lanes = [
        "A1A0_0",
        "A1A0_1",
        "A1A0_2",
        "B0A0_0",
        "B0A0_1",
        "B0A0_2",
        "bottom0A0_0",
        "bottom0A0_1",
        "bottom0A0_2",
        "left0A0_0",
        "left0A0_1",
        "left0A0_2",
    ];
    for (j, l) in lanes.iter().enumerate() {
        assert_eq!(spec.observation.names[9 + j], format!("density_{l}"));
        assert_eq!(spec.observation.names[21 + j], format!("queue_{l}"));
    }
    // Its greens, as sumo-rl builds them.
    assert_eq!(
        e.agents()[0].phases.greens[1],
        "sssrrrGGGsssrrrrrrsssrrrGGGsssrrrrrr"
    );
    assert_eq!(
        e.agents()[0].phases.greens[7],
        "sssrrrrrrGGGGGGGGGsssrrrrrrsssrrrrrr"
    );
}

#[test]
fn grid4x4_keeps_the_env_contract_over_a_whole_episode() {
    let mut e = env(&SignalsConfig::new("grid4x4.sumocfg"));
    let r = check_contract(
        &mut e,
        &ContractConfig {
            episodes: 1,
            ..ContractConfig::default()
        },
    )
    .unwrap();
    assert_eq!((r.steps, r.agent_steps), (720, 720 * 16));
    assert_eq!(r.truncated, 16);
    assert!(r.illegal_actions > 0);
}

#[test]
fn random_actions_on_grid4x4_respect_min_green_in_the_masks() {
    let mut e = env(&SignalsConfig::new("grid4x4.sumocfg"));
    let spec = e.spec().clone();
    let (d, a) = (spec.observation.dim(), spec.action_count);
    let mut out = StepOut::new(&spec);
    e.reset(11, &mut out);
    let mut rng = 5u64;
    let mut actions = vec![0u32; 16];
    let (mut held, mut free, mut nonzero) = (0, 0, 0);
    while !out.episode_done {
        for (s, act) in actions.iter_mut().enumerate() {
            let row = &out.obs[s * d..(s + 1) * d];
            let mask = &out.action_mask[s * a..(s + 1) * a];
            let green = row[..8].iter().position(|&x| x == 1.0).unwrap();
            assert_eq!(row[..8].iter().sum::<f32>(), 1.0);
            if row[8] == 0.0 {
                // Before yellow + min green: only the current green.
                let legal: Vec<usize> = (0..8).filter(|&k| mask[k]).collect();
                assert_eq!(legal, [green]);
                held += 1;
            } else {
                assert!(mask.iter().all(|&m| m));
                free += 1;
            }
            for j in 0..12 {
                let (dens, queue) = (row[9 + j], row[21 + j]);
                assert!((0.0..=1.0).contains(&dens) && queue <= dens + 1e-6);
                nonzero += usize::from(dens > 0.0);
            }
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *act = ((rng >> 33) % 8) as u32;
        }
        e.step(&actions, &mut out);
    }
    assert!(
        held > 1000 && free > 1000 && nonzero > 1000,
        "{held} {free} {nonzero}"
    );
    assert!(e.stats().illegal_actions > 0 && e.stats().phase_changes > 0);
}

#[test]
fn fixed_time_on_grid4x4_is_the_plain_simulation_and_max_pressure_beats_it() {
    let (n, d, c) = grid4x4();
    let mut plain = Simulation::new(n, d, c).unwrap();
    for _ in 0..3600 {
        plain.step();
    }
    let mut e = env(&SignalsConfig::new("grid4x4.sumocfg"));
    let fixed = run_episode(&mut e, SignalsPolicy::FixedTime, 0);
    let trips = |it: Vec<pherl_traffic::TripRecord>| -> Vec<_> {
        it.iter()
            .map(|t| (t.depart, t.arrival, t.waiting_time, t.time_loss))
            .collect()
    };
    assert_eq!(
        trips(e.trip_records().collect()),
        trips(plain.trip_records().collect())
    );
    assert_eq!(fixed.steps, 720);
    let mp = run_episode(&mut e, SignalsPolicy::MaxPressure, 0);
    assert_eq!(mp.illegal_actions, 0);
    assert!(
        mp.mean_trip_duration < fixed.mean_trip_duration,
        "max pressure {} s, fixed time {} s",
        mp.mean_trip_duration,
        fixed.mean_trip_duration
    );
    let rnd = run_episode(&mut e, SignalsPolicy::Random, 0);
    assert_eq!(rnd.illegal_actions, 0);
    assert!(rnd.phase_changes > 0);
}

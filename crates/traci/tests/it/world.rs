//! pherl's env over SUMO ([`pherl_traci::world`]): the same episodes as the native env
//! under `control: builtin` end alike (simulation and travel time within 5 %), fixed
//! policies under agent control run through both backends with the same masks, and what
//! the backend cannot run, or a SUMO that is missing, is a clear error.

use std::path::{Path, PathBuf};

use pherl_env::{
    Control, MultiAgentEnv, ScenarioConfig, ScenarioEnv, StepOut, World, make_env, obs,
};
use pherl_traci::{SumoWorld, WorldOptions, sumo_env};

fn thesis(name: &str) -> ScenarioConfig {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../configs/{name}.yaml"));
    ScenarioConfig::from_run_config_file(&p).unwrap()
}

fn opts(tag: &str) -> WorldOptions {
    WorldOptions {
        dir: Some(crate::common::scratch(tag)),
        ..WorldOptions::default()
    }
}

/// What an episode ended with.
#[derive(Debug)]
struct Ended {
    steps: u32,
    all_arrived: bool,
    mean_travel: f64,
    lane_changes: u32,
    illegal: u64,
}

/// Runs one episode of `env` from `seed`, every active agent choosing `choose(mask)`.
fn run<W: World>(env: &mut ScenarioEnv<W>, seed: u64, choose: impl Fn(&[bool]) -> u32) -> Ended {
    let spec = env.spec().clone();
    let a = spec.action_count;
    let mut out = StepOut::new(&spec);
    env.reset(seed, &mut out);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    while !out.episode_done {
        for (s, act) in actions.iter_mut().enumerate() {
            *act = if out.active[s] {
                choose(&out.action_mask[s * a..(s + 1) * a])
            } else {
                spec.neutral_action
            };
        }
        env.step(&actions, &mut out);
    }
    assert_eq!(env.world_failure(), None);
    let trips: Vec<_> = env.trip_records().collect();
    let tt: Vec<f64> = trips.iter().filter_map(|t| t.travel_time()).collect();
    Ended {
        steps: out.step,
        all_arrived: env.all_arrived(),
        mean_travel: tt.iter().sum::<f64>() / tt.len().max(1) as f64,
        lane_changes: trips.iter().map(|t| t.lane_changes).sum(),
        illegal: env.stats().illegal_actions,
    }
}

fn close(what: &str, native: f64, sumo: f64, tol: f64) {
    let r = sumo / native;
    assert!(
        (r - 1.0).abs() <= tol,
        "{what}: SUMO {sumo} vs pherl {native} (ratio {r:.3})"
    );
}

#[test]
fn builtin_highway_ends_as_natively_within_five_percent() {
    let mut cfg = thesis("highway");
    cfg.set_control(Control::Builtin);
    let mut native = make_env(&cfg).unwrap();
    let mut sumo = sumo_env(&cfg, &opts("world-builtin")).unwrap();
    let (mut n_steps, mut s_steps, mut n_tt, mut s_tt) = (0.0, 0.0, 0.0, 0.0);
    for seed in 0..3 {
        let n = run(&mut native, seed, |_| obs::STAY);
        let s = run(&mut sumo, seed, |_| obs::STAY);
        assert!(n.all_arrived && s.all_arrived, "seed {seed}: {n:?} {s:?}");
        assert!(s.lane_changes > 0, "SUMO's own driver changes lanes: {s:?}");
        assert_eq!(s.illegal, 0);
        n_steps += f64::from(n.steps);
        s_steps += f64::from(s.steps);
        n_tt += n.mean_travel;
        s_tt += s.mean_travel;
    }
    close("simulation time", n_steps, s_steps, 0.05);
    close("mean travel time", n_tt, s_tt, 0.05);
}

#[test]
fn fixed_policies_run_through_both_backends_with_legal_actions() {
    let mut cfg = thesis("highway");
    cfg.set_control(Control::Agents);
    let mut native = make_env(&cfg).unwrap();
    let mut sumo = sumo_env(&cfg, &opts("world-agents")).unwrap();
    // Always stay: nobody changes lanes in either simulator.
    let n = run(&mut native, 1, |_| obs::STAY);
    let s = run(&mut sumo, 1, |_| obs::STAY);
    assert_eq!((n.lane_changes, s.lane_changes), (0, 0), "{n:?} {s:?}");
    assert!(s.steps > 0 && s.steps <= cfg.max_steps());
    // Left when the mask allows it, else right, else stay: lane changes happen in SUMO
    // through TraCI, never an illegal action.
    let weave = |m: &[bool]| {
        if m[obs::LEFT as usize] {
            obs::LEFT
        } else if m[obs::RIGHT as usize] {
            obs::RIGHT
        } else {
            obs::STAY
        }
    };
    let n = run(&mut native, 1, weave);
    let s = run(&mut sumo, 1, weave);
    assert_eq!((n.illegal, s.illegal), (0, 0));
    assert!(n.lane_changes > 0 && s.lane_changes > 0, "{n:?} {s:?}");
    assert!(n.all_arrived && s.all_arrived, "{n:?} {s:?}");
}

#[test]
fn builtin_junctions_run_in_sumo_with_the_junction_flags_mirrored() {
    for kind in ["intersection", "grid"] {
        let mut cfg = thesis(kind);
        cfg.set_control(Control::Builtin);
        let mut native = make_env(&cfg).unwrap();
        let mut sumo = sumo_env(&cfg, &opts(&format!("world-{kind}"))).unwrap();
        let n = run(&mut native, 0, |_| obs::GO);
        let s = run(&mut sumo, 0, |_| obs::GO);
        assert!(n.all_arrived && s.all_arrived, "{kind}: {n:?} {s:?}");
        close(
            &format!("{kind} simulation time"),
            f64::from(n.steps),
            f64::from(s.steps),
            0.1,
        );
        close(
            &format!("{kind} travel time"),
            n.mean_travel,
            s.mean_travel,
            0.15,
        );
        // Agents at junctions are not sent over TraCI yet: refused with the reason.
        cfg.set_control(Control::Agents);
        let e = sumo_env(&cfg, &WorldOptions::default()).unwrap_err();
        assert!(e.to_string().contains("highway only"), "{kind}: {e}");
    }
}

/// The junction booleans SUMO's mirror gives, counted over an episode: vehicles are seen
/// inside the junction and with foes, as in pherl.
#[test]
fn sumo_intersection_agents_see_the_junction_and_their_foes() {
    let mut cfg = thesis("intersection");
    cfg.set_control(Control::Builtin);
    let mut env = sumo_env(&cfg, &opts("world-flags")).unwrap();
    let spec = env.spec().clone();
    let d = spec.observation.dim();
    let names = &spec.observation.names;
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (inside, foes) = (col("at_intersection"), col("has_foes"));
    let mut out = StepOut::new(&spec);
    env.reset(0, &mut out);
    let actions = vec![spec.neutral_action; spec.num_slots];
    let (mut seen_inside, mut seen_foes) = (0, 0);
    while !out.episode_done {
        env.step(&actions, &mut out);
        for s in (0..spec.num_slots).filter(|&s| out.active[s]) {
            seen_inside += usize::from(out.obs[s * d + inside] == 1.0);
            seen_foes += usize::from(out.obs[s * d + foes] == 1.0);
        }
    }
    assert_eq!(env.world_failure(), None);
    assert!(
        seen_inside > 0 && seen_foes > 0,
        "{seen_inside} {seen_foes}"
    );
}

#[test]
fn a_missing_sumo_ends_the_episode_with_how_to_install_it() {
    let o = WorldOptions {
        sumo: Some(PathBuf::from("/nonexistent/sumo-bin")),
        ..opts("world-missing")
    };
    let mut env = sumo_env(&thesis("highway"), &o).unwrap();
    let mut out = StepOut::new(env.spec());
    env.reset(0, &mut out);
    assert!(out.episode_done, "no SUMO: the episode ends at once");
    let why = env.world_failure().expect("a failure").to_string();
    assert!(why.contains("pip install eclipse-sumo"), "{why}");
    // Stepping on is a no-op, not a panic.
    let actions = vec![obs::STAY; env.spec().num_slots];
    env.step(&actions, &mut out);
    assert!(out.episode_done);
    let _: &SumoWorld = env.world();
}

#[cfg(target_os = "linux")]
#[test]
fn sumo_dying_mid_episode_ends_it_with_the_reason_and_no_hang() {
    let mut env = sumo_env(&thesis("highway"), &opts("world-killed")).unwrap();
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    env.reset(0, &mut out);
    let actions = vec![obs::STAY; spec.num_slots];
    for _ in 0..20 {
        env.step(&actions, &mut out);
    }
    assert!(!out.episode_done && env.world_failure().is_none());
    let pid = env.world().sumo_pid().expect("SUMO runs");
    let killed = std::process::Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let t = std::time::Instant::now();
    env.step(&actions, &mut out);
    assert!(out.episode_done, "the episode ends when SUMO is gone");
    assert!(out.active.iter().all(|&a| !a), "every slot finished");
    let why = env.world_failure().expect("a failure").to_string();
    assert!(
        why.contains("simulationStep") || why.contains("changeLane"),
        "{why}"
    );
    assert!(t.elapsed() < std::time::Duration::from_secs(30));
    // A new episode starts a new SUMO.
    env.reset(1, &mut out);
    assert!(env.world_failure().is_none());
    assert_ne!(env.world().sumo_pid(), Some(pid));
}

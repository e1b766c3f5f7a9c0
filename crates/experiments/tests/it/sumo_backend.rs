//! `eval` with `eval_backend: sumo`: the protocol's runs in SUMO over TraCI (real SUMO
//! 1.28; the test fails, never skips, without it), metrics computed as natively, and a
//! scenario the backend cannot run refused with a reason.

use pherl_experiments::{EvalBackend, Metric, PolicyKind, ReproduceConfig, eval};

const CFG: &str = "
seeds: [0, 1]
methods: [builtin, neutral, heuristic]
threads: 2
scenarios:
  - name: highway
    scenario:
      kind: highway
      lanes: 3
      length: 1000
      max_agents: 30
      max_steps: 600
      demand: {vehicles: 30, depart_speed: 20}
      blockage: {start_time_min: 10, start_time_max: 30}
    trials:
      - {vehicles: 30, depart_speed: 20}
    learn: {algorithm: ppo, total_steps: 1000}
  - name: intersection
    scenario:
      kind: intersection
      max_agents_per_flow: 10
      demand: {vehicles_per_flow: 10}
    trials:
      - {vehicles: 10, depart_speed: 15}
    learn: {algorithm: ppo, total_steps: 1000}
";

fn cfg(backend: EvalBackend) -> ReproduceConfig {
    let mut c = ReproduceConfig::from_yaml_str(CFG, "sumo-backend").unwrap();
    c.eval_backend = backend;
    c
}

#[test]
fn a_sumo_backend_eval_gives_the_native_metrics_for_each_fixed_policy() {
    assert_eq!(
        ReproduceConfig::from_yaml_str(&format!("{CFG}eval_backend: sumo\n"), "k")
            .unwrap()
            .eval_backend,
        EvalBackend::Sumo
    );
    let none = &pherl_learn::NoProgress;
    for policy in [
        PolicyKind::Builtin,
        PolicyKind::Neutral,
        PolicyKind::Heuristic,
    ] {
        let n = eval(
            &cfg(EvalBackend::Native),
            Some("highway"),
            policy,
            None,
            none,
        )
        .unwrap();
        let s = eval(&cfg(EvalBackend::Sumo), Some("highway"), policy, None, none).unwrap();
        assert_eq!((n.runs, s.runs), (2, 2));
        let keys =
            |m: &std::collections::BTreeMap<Metric, _>| m.keys().copied().collect::<Vec<_>>();
        assert_eq!(keys(&n.metrics), keys(&s.metrics), "{policy:?}");
        let sim = |m: &pherl_experiments::EvalSummary| m.metrics[&Metric::SimulationTime].mean;
        let r = sim(&s) / sim(&n);
        assert!(
            (0.8..1.25).contains(&r),
            "{policy:?}: SUMO/pherl simulation time {r}"
        );
        let g = s.metrics[&Metric::PheromoneGini].mean;
        assert!(g.is_finite() && (0.0..=1.0).contains(&g), "{policy:?}: {g}");
    }
}

#[test]
fn junctions_run_builtin_in_sumo_and_refuse_agents_and_recordings_up_front() {
    let none = &pherl_learn::NoProgress;
    let c = cfg(EvalBackend::Sumo);
    let n = eval(
        &cfg(EvalBackend::Native),
        Some("intersection"),
        PolicyKind::Builtin,
        None,
        none,
    )
    .unwrap();
    let s = eval(&c, Some("intersection"), PolicyKind::Builtin, None, none).unwrap();
    let sim = |m: &pherl_experiments::EvalSummary| m.metrics[&Metric::SimulationTime].mean;
    let r = sim(&s) / sim(&n);
    assert!(
        (0.8..1.25).contains(&r),
        "intersection builtin SUMO/pherl simulation time {r}"
    );
    let e = eval(&c, Some("intersection"), PolicyKind::Neutral, None, none).unwrap_err();
    assert!(e.to_string().contains("highway only"), "{e}");
    let highway_only = CFG.split("  - name: intersection").next().unwrap();
    let recording = format!(
        "{highway_only}eval_backend: sumo\nrecord: [{{scenario: highway, method: builtin}}]\n"
    );
    let e = ReproduceConfig::from_yaml_str(&recording, "k").unwrap_err();
    assert!(e.to_string().contains("replays"), "{e}");
}

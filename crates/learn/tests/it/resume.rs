//! Resume after a kill equals the uninterrupted run bit for bit, whatever the thread
//! count; bad checkpoints and configs are clear errors.

use crate::common;
use common::*;
use pherl_env_api::MultiAgentEnv;
use pherl_learn::checkpoint::CHECKPOINT_FILE;
use pherl_learn::toy::Corridor;
use pherl_learn::{LearnConfig, LearnError, load_policy, read_contents, train};
use std::path::Path;

fn corridor(_: usize) -> Corridor {
    Corridor::new(4, 6, 2, 40)
}

/// Tensors bit for bit, and the run state (minus nothing: same config, same counters).
fn assert_same_checkpoint(a: &Path, b: &Path) {
    let ca = read_contents(&a.join(CHECKPOINT_FILE)).unwrap();
    let cb = read_contents(&b.join(CHECKPOINT_FILE)).unwrap();
    assert_eq!(
        ca.tensors.keys().collect::<Vec<_>>(),
        cb.tensors.keys().collect::<Vec<_>>()
    );
    for (name, (shape, va)) in &ca.tensors {
        let (shape_b, vb) = &cb.tensors[name];
        assert_eq!(shape, shape_b, "{name}");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(bits(va) == bits(vb), "tensor {name} differs");
    }
    // The run states agree except for `threads`, which never changes results.
    let state = |s: &str| {
        let mut v: serde_json::Value = serde_json::from_str(s).unwrap();
        v["config"]["threads"] = serde_json::Value::Null;
        v
    };
    assert_eq!(state(&ca.state_json), state(&cb.state_json));
}

/// The logged rows without their wall-clock columns.
fn metrics_without_timing(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let timing = |h: &str| h.ends_with("_s") || h == "steps_per_s";
    lines
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !timing(h))
                .map(|(v, _)| v.to_string())
                .collect()
        })
        .collect()
}

fn resume_equals_uninterrupted(mut cfg: LearnConfig, name: &str) {
    cfg.total_steps = 2400;
    cfg.eval_every = 600;
    cfg.early_stop_patience = 0;
    // Uninterrupted, on 2 threads.
    let a = tmp_dir(&format!("{name}-a"));
    cfg.threads = 2;
    let sa = train(corridor, &cfg, &a, "corridor", quiet()).unwrap();
    // Half, then "killed": a new call with the full budget resumes, on 1 thread.
    let b = tmp_dir(&format!("{name}-b"));
    cfg.threads = 1;
    let mut half = cfg.clone();
    half.total_steps = 1200;
    let sh = train(corridor, &half, &b, "corridor", quiet()).unwrap();
    assert!(sh.steps >= 1200 && sh.steps < 2400);
    // A killed run may have logged iterations after its last checkpoint: fake one.
    let mut csv = std::fs::read_to_string(b.join("metrics.csv")).unwrap();
    csv.push_str("999,1,2,3\n");
    std::fs::write(b.join("metrics.csv"), csv).unwrap();
    let sb = train(corridor, &cfg, &b, "corridor", quiet()).unwrap();
    assert_eq!(sb.resumed_from, Some(sh.steps));
    assert_eq!((sa.steps, sa.iterations), (sb.steps, sb.iterations));
    assert_eq!(sa.evaluations, sb.evaluations);
    assert_same_checkpoint(&a, &b);
    assert_eq!(metrics_without_timing(&a), metrics_without_timing(&b));
    // A finished run called again does nothing and says so.
    let again = train(corridor, &cfg, &b, "corridor", quiet()).unwrap();
    assert_eq!(again.steps, sb.steps);
}

#[test]
fn ppo_resume_equals_uninterrupted() {
    resume_equals_uninterrupted(small_ppo(), "ppo-resume");
}

#[test]
fn td3_resume_equals_uninterrupted() {
    resume_equals_uninterrupted(small_td3(), "td3-resume");
}

#[test]
fn dqn_resume_equals_uninterrupted() {
    resume_equals_uninterrupted(small_dqn(), "dqn-resume");
}

#[test]
fn dqn_same_seed_same_run_other_seed_other_run() {
    let mut cfg = small_dqn();
    cfg.total_steps = 600;
    cfg.eval_every = 600;
    let (a, b, c) = (
        tmp_dir("dqn-seed-a"),
        tmp_dir("dqn-seed-b"),
        tmp_dir("dqn-seed-c"),
    );
    train(corridor, &cfg, &a, "corridor", quiet()).unwrap();
    train(corridor, &cfg, &b, "corridor", quiet()).unwrap();
    assert_same_checkpoint(&a, &b);
    cfg.seed = 1;
    train(corridor, &cfg, &c, "corridor", quiet()).unwrap();
    let ta = read_contents(&a.join(CHECKPOINT_FILE)).unwrap().tensors;
    let tc = read_contents(&c.join(CHECKPOINT_FILE)).unwrap().tensors;
    assert_ne!(ta["actor.layers.0.weight"], tc["actor.layers.0.weight"]);
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let mut cfg = small_ppo();
    cfg.total_steps = 600;
    cfg.eval_every = 600;
    let (a, b, c) = (tmp_dir("seed-a"), tmp_dir("seed-b"), tmp_dir("seed-c"));
    train(corridor, &cfg, &a, "corridor", quiet()).unwrap();
    train(corridor, &cfg, &b, "corridor", quiet()).unwrap();
    assert_same_checkpoint(&a, &b);
    cfg.seed = 1;
    train(corridor, &cfg, &c, "corridor", quiet()).unwrap();
    let ta = read_contents(&a.join(CHECKPOINT_FILE)).unwrap().tensors;
    let tc = read_contents(&c.join(CHECKPOINT_FILE)).unwrap().tensors;
    assert_ne!(ta["actor.layers.0.weight"], tc["actor.layers.0.weight"]);
}

#[test]
fn bad_checkpoints_and_configs_are_clear_errors() {
    let dir = tmp_dir("bad");
    let mut cfg = small_ppo();
    cfg.total_steps = 300;
    cfg.eval_every = 300;
    train(corridor, &cfg, &dir, "corridor", quiet()).unwrap();
    let spec = corridor(0).spec().clone();

    // Another scenario.
    let e = train(corridor, &cfg, &dir, "highway", quiet()).unwrap_err();
    assert!(matches!(e, LearnError::ScenarioMismatch { .. }), "{e}");
    let e = load_policy(&dir, "highway", &spec).unwrap_err();
    assert!(
        e.to_string().contains("highway") && e.to_string().contains("corridor"),
        "{e}"
    );
    // Other spaces.
    let other = Corridor::new(4, 7, 2, 40);
    let e = load_policy(&dir, "corridor", other.spec()).unwrap_err();
    assert!(
        matches!(
            e,
            LearnError::SpecMismatch {
                what: "observation dim",
                expected: 7,
                found: 6,
                ..
            }
        ),
        "{e}"
    );
    // A changed hyperparameter cannot silently continue the old run.
    let mut changed = cfg.clone();
    changed.ppo.lr = 1e-3;
    changed.total_steps = 600;
    let e = train(corridor, &changed, &dir, "corridor", quiet()).unwrap_err();
    assert!(
        matches!(&e, LearnError::ConfigMismatch { field, .. } if field == "ppo.lr"),
        "{e}"
    );
    // Invalid config: typed error, nothing trained.
    let mut invalid = cfg.clone();
    invalid.ppo.minibatch_size = 10_000;
    let e = train(corridor, &invalid, &tmp_dir("bad-cfg"), "corridor", quiet()).unwrap_err();
    assert!(e.to_string().contains("ppo.minibatch_size"), "{e}");
    // Truncated checkpoint: resume and load both refuse it.
    let ck = dir.join(CHECKPOINT_FILE);
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let e = train(corridor, &cfg, &dir, "corridor", quiet()).unwrap_err();
    assert!(matches!(e, LearnError::Corrupt { .. }), "{e}");
    std::fs::remove_file(dir.join("best.safetensors")).unwrap();
    let e = load_policy(&dir, "corridor", &spec).unwrap_err();
    assert!(matches!(e, LearnError::Corrupt { .. }), "{e}");
    // Nothing there at all.
    let e = load_policy(&tmp_dir("empty"), "corridor", &spec).unwrap_err();
    assert!(matches!(e, LearnError::NoPolicy { .. }), "{e}");
}

#[test]
fn early_stopping_after_five_evaluations_without_improvement() {
    // A bandit with a constant reward: the first evaluation is the best forever.
    let dir = tmp_dir("early");
    let mut cfg = small_ppo();
    cfg.total_steps = 100_000;
    cfg.eval_every = 256;
    let s = train(
        |_| pherl_learn::toy::Bandit::new(2, 4, false, 0.0),
        &cfg,
        &dir,
        "flat",
        quiet(),
    );
    let s = s.unwrap();
    // Either it improved a few times and then stalled, or stalled at once: in both cases
    // the last 5 evaluations did not beat the best.
    assert!(s.stopped_early, "{s:?}");
    let n = s.evaluations.len();
    let best_before = s.evaluations[..n - 5]
        .iter()
        .map(|e| e.mean_reward)
        .fold(f64::MIN, f64::max);
    assert!(
        s.evaluations[n - 5..]
            .iter()
            .all(|e| e.mean_reward <= best_before)
    );
    assert!(s.steps < 100_000);
}

//! The SGD split across threads (PPO actor ‖ critic, TD3 critic 1 ‖ critic 2) changes no
//! bit: a run on 2 threads equals the run on 1 thread, tensors and logged metrics, for
//! both learners and both TD3 action forms, with KL penalty, entropy bonus, value clip
//! and gradient clipping switched on (each couples the halves' arithmetic differently).

use crate::common;
use common::*;
use pherl_learn::checkpoint::CHECKPOINT_FILE;
use pherl_learn::toy::Corridor;
use pherl_learn::{LearnConfig, Td3Discrete, read_contents, train};
use std::path::Path;

fn corridor(_: usize) -> Corridor {
    Corridor::new(4, 6, 2, 40)
}

fn tensors(dir: &Path) -> Vec<(String, Vec<u32>)> {
    read_contents(&dir.join(CHECKPOINT_FILE))
        .unwrap()
        .tensors
        .into_iter()
        .map(|(k, (_, v))| (k, v.iter().map(|x| x.to_bits()).collect()))
        .collect()
}

/// metrics.csv without its wall-clock columns.
fn metrics(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !(h.ends_with("_s") || **h == "steps_per_s"))
                .map(|(v, _)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

fn same_on_one_and_two_threads(mut cfg: LearnConfig, name: &str) {
    cfg.eval_every = cfg.total_steps;
    let mut dirs = Vec::new();
    for threads in [1, 2] {
        cfg.threads = threads;
        let d = tmp_dir(&format!("{name}-t{threads}"));
        train(corridor, &cfg, &d, "corridor", quiet()).unwrap();
        dirs.push(d);
    }
    let (a, b) = (tensors(&dirs[0]), tensors(&dirs[1]));
    assert_eq!(a.len(), b.len());
    for ((ka, va), (kb, vb)) in a.iter().zip(&b) {
        assert_eq!(ka, kb);
        assert!(
            va == vb,
            "{name}: tensor {ka} differs between 1 and 2 threads"
        );
    }
    assert_eq!(metrics(&dirs[0]), metrics(&dirs[1]), "{name}: metrics");
}

#[test]
fn ppo_is_bit_identical_on_one_and_two_threads() {
    let mut cfg = small_ppo();
    cfg.total_steps = 1024;
    cfg.ppo.hidden = vec![64, 64];
    cfg.ppo.kl_coef = 0.2;
    cfg.ppo.vf_loss_clip = Some(0.5);
    cfg.ppo.max_grad_norm = Some(0.5);
    same_on_one_and_two_threads(cfg, "sgd-ppo");
}

#[test]
fn td3_is_bit_identical_on_one_and_two_threads() {
    for discrete in [Td3Discrete::Expected, Td3Discrete::Vector] {
        let mut cfg = small_td3();
        cfg.total_steps = 1000;
        cfg.td3.hidden = vec![64, 64];
        cfg.td3.discrete = discrete;
        cfg.td3.max_grad_norm = Some(1.0);
        same_on_one_and_two_threads(cfg, &format!("sgd-td3-{discrete:?}"));
    }
}

//! The identity of an evaluation run, so that an interrupted `pherl reproduce` resumes
//! where it stopped: a run whose file holds the same fingerprint (scenario, trial, method,
//! seed, metric options, policy, backend) is not redone.

use crate::config::{PolicyKind, ReproduceConfig, ScenarioPlan};
use crate::results::RUN_FORMAT;

/// FNV-1a 64 of bytes, as hex.
pub(crate) fn fnv(s: impl AsRef<[u8]>) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in s.as_ref() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The fingerprint of run (`method`, `seed`, `trial`) of `plan` with the policy tagged
/// `tag`: a hash of everything its result depends on.
pub(crate) fn fingerprint(
    plan: &ScenarioPlan,
    method: PolicyKind,
    tag: &str,
    seed: u64,
    trial: usize,
    cfg: &ReproduceConfig,
    snapshots: bool,
) -> String {
    let scen = plan.trials[trial].apply(&method.scenario_config(&plan.scenario));
    let mut text = serde_json::json!({
        "format": RUN_FORMAT,
        "scenario": scen,
        "method": method,
        "policy": tag,
        "seed": seed,
        "trial": trial,
        "metrics": cfg.metrics,
        "snapshots": if snapshots { plan.snapshot_steps.clone() } else { Vec::new() },
    });
    // Native runs keep the fingerprints they had before backends existed.
    if !cfg.eval_backend.is_native() {
        text["backend"] = serde_json::json!(cfg.eval_backend);
    }
    fnv(text.to_string())
}

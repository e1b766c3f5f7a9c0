//! The scenario added by `docs/EXTENDING.md` (the merge: its module, `configs/merge.yaml`
//! and one registration line) runs through the CLI end to end: `pherl eval` with the
//! rule-based policies and `pherl reproduce` with training, tables, plots and report.

use std::path::PathBuf;
use std::process::{Command, Output};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pherl(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_pherl"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("the pherl binary runs");
    assert!(
        out.status.success(),
        "pherl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn merge_evaluates_with_builtin_and_heuristic() {
    for policy in ["builtin", "heuristic"] {
        let out = pherl(&["eval", "configs/merge.yaml", "--policy", policy, "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let travel = &v["mean_travel_time"];
        assert_eq!(travel["n"], 6, "{policy}: 2 seeds x 3 trials: {v}");
        let mean = travel["mean"].as_f64().unwrap();
        // Three 100 m legs' worth of route (200 m) at <= 20 m/s: at least 10 s.
        assert!(mean >= 10.0 && mean.is_finite(), "{policy}: {mean}");
        assert!(v["mean_lane_changes"]["mean"].as_f64().unwrap() == 0.0);
    }
}

#[test]
fn merge_reproduces_without_a_thesis_table() {
    let out_dir = std::env::temp_dir().join(format!("pherl-merge-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out_dir);
    let dir = out_dir.to_str().unwrap();
    pherl(&["reproduce", "configs/reproduce-merge.yaml", "--out", dir]);
    let csv = std::fs::read_to_string(out_dir.join("results.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4 * 2 * 2, "4 methods x 2 seeds x 2 trials");
    assert!(rows.iter().all(|r| r.starts_with("merge,")));
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(
        report.contains(
            "### Scenario `merge` (merge; reward profile `as_printed`; the thesis has no table for it)"
        ),
        "{report}"
    );
    assert!(report.contains("trials of (vehicles per flow, insertion speed)"));
    assert!(
        report.contains("PPO-PERL (ours)"),
        "the default learner is PPO"
    );
    // Junction-like reporting from the scenario's KindInfo: stops, no lane changes.
    assert!(report.contains("| Mean number of stops |"), "{report}");
    assert!(!report.contains("Mean number of lane changes"), "{report}");
    assert!(out_dir.join("plots/merge-stops.svg").exists());
    let _ = std::fs::remove_dir_all(&out_dir);
}

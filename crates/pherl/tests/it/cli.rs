//! End-to-end tests of the `pherl` binary: shipped configs run, bad input gives one clear
//! error and a non-zero exit, never a panic.

use std::path::PathBuf;
use std::process::{Command, Output};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pherl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pherl"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("the pherl binary runs")
}

/// Runs `pherl ARGS`, asserts success, and parses stdout as one JSON object per line.
fn json_lines(args: &[&str]) -> Vec<serde_json::Value> {
    let out = pherl(args);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is one JSON object"))
        .collect()
}

fn write_temp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pherl-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn demo_runs_the_shipped_config_and_the_blockage_lowers_lane_1() {
    let out = pherl(&["demo", "configs/field-demo.yaml"]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("cumulative mean over 30 steps"));
    // The final snapshot: the blocked zone l1z3 must read clearly lower than a free-flow
    // zone (free flow deposits (1 + 0) / 2 = 0.5; the blockage (-0.9 - 0.75) / 2 < 0).
    let final_part = &text[text.rfind("final pheromone field").unwrap()..];
    let value_of = |label: &str| -> f32 {
        let line = final_part
            .lines()
            .find(|l| l.split_whitespace().nth(1) == Some(label))
            .unwrap_or_else(|| panic!("no line for {label}"));
        line.split_whitespace().nth(2).unwrap().parse().unwrap()
    };
    assert!(value_of("l1z3") < 0.0);
    assert!((value_of("l0z3") - 0.5).abs() < 0.01);
}

#[test]
fn demo_rejects_an_out_of_range_factor_naming_it() {
    let path = write_temp(
        "bad-factor.yaml",
        "steps: 3\ngraph: {zones: 2}\nfield: {evaporation: 1.5}\nfeatures: [{name: s, min: 0, max: 1}]\n",
    );
    let out = pherl(&["demo", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("evaporation"), "stderr: {err}");
    assert!(err.contains("[0, 1]"), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
}

#[test]
fn demo_rejects_unknown_keys_and_missing_files() {
    let path = write_temp(
        "unknown.yaml",
        "steps: 3\ngraph: {zones: 2}\nfeatures: [{name: s, min: 0, max: 1}]\nspeling: 1\n",
    );
    let out = pherl(&["demo", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("speling"), "stderr: {err}");

    let out = pherl(&["demo", "/nonexistent/demo.yaml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read config file"));
}

#[test]
fn bench_sim_json_prints_one_object_per_case_with_the_documented_keys() {
    let cases = json_lines(&["bench", "sim", "--json", "--seconds", "0.05"]);
    assert_eq!(cases.len(), 2);
    for c in &cases {
        assert!(c["case"].is_string());
        let rate = c["vehicle_updates_per_sec"].as_f64().unwrap();
        let (updates, secs) = (
            c["vehicle_updates"].as_f64().unwrap(),
            c["seconds"].as_f64().unwrap(),
        );
        assert!(rate > 0.0 && (rate - updates / secs).abs() / rate < 1e-6);
    }
}

#[test]
fn bench_rejects_a_nonsense_duration() {
    let out = pherl(&["bench", "sim", "--seconds=-1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--seconds must be in"));
}

#[test]
fn train_writes_a_checkpoint_resumes_and_refuses_another_scenario() {
    let out_dir = std::env::temp_dir().join(format!("pherl-cli-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out_dir);
    let out = out_dir.to_str().unwrap();
    let first = pherl(&[
        "train",
        "configs/intersection.yaml",
        "--out",
        out,
        "--steps",
        "3000",
    ]);
    assert!(
        first.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&first.stderr)
    );
    for file in ["checkpoint.safetensors", "metrics.csv", "run.yaml"] {
        assert!(out_dir.join(file).exists(), "{file} missing");
    }
    let again = pherl(&[
        "train",
        "configs/intersection.yaml",
        "--out",
        out,
        "--steps",
        "3000",
    ]);
    assert!(again.status.success());
    assert!(String::from_utf8_lossy(&again.stdout).contains("resumed from the checkpoint"));

    let run_yaml = std::fs::read_to_string(out_dir.join("run.yaml")).unwrap();
    let other = pherl(&[
        "train",
        "configs/highway.yaml",
        "--out",
        out,
        "--steps",
        "100",
    ]);
    assert!(!other.status.success());
    let err = String::from_utf8_lossy(&other.stderr);
    assert!(err.contains("written for scenario"), "stderr: {err}");
    assert_eq!(
        std::fs::read_to_string(out_dir.join("run.yaml")).unwrap(),
        run_yaml
    );

    // A truncated checkpoint is one clear error, stated once, never a panic.
    let cut_dir = out_dir.join("truncated");
    std::fs::create_dir_all(&cut_dir).unwrap();
    for file in ["best.safetensors", "checkpoint.safetensors"] {
        let bytes = std::fs::read(out_dir.join(file)).unwrap();
        std::fs::write(cut_dir.join(file), &bytes[..bytes.len() / 2]).unwrap();
    }
    let cut = pherl(&[
        "eval",
        "configs/intersection.yaml",
        "--policy",
        "perl",
        "--checkpoint",
        cut_dir.to_str().unwrap(),
    ]);
    assert!(!cut.status.success());
    let err = String::from_utf8_lossy(&cut.stderr);
    assert!(
        err.contains("not a valid pherl checkpoint"),
        "stderr: {err}"
    );
    assert_eq!(
        err.matches("not a valid pherl checkpoint").count(),
        1,
        "stderr: {err}"
    );
    assert!(!err.contains("panicked"), "stderr: {err}");
}

#[test]
fn train_rejects_impossible_learner_values_naming_the_field() {
    let cases = [
        ("learn: {algorithm: sac}", "unknown variant `sac`"),
        (
            "learn: {algorithm: dqn, dqn: {target_update_every: 0}}",
            "dqn.target_update_every",
        ),
        (
            "learn: {algorithm: ppo, ppo: {minibatch_size: 9000}}",
            "ppo.minibatch_size",
        ),
        ("learn: {algorithm: td3, td3: {lr: -1}}", "td3.lr"),
        ("learn: {algorithm: td3}\nextra: 1", "unknown field `extra`"),
    ];
    for (i, (learn, expected)) in cases.iter().enumerate() {
        let path = write_temp(
            &format!("bad-learn-{i}.yaml"),
            &format!("scenario: {{kind: intersection}}\n{learn}\n"),
        );
        let out = pherl(&[
            "train",
            path.to_str().unwrap(),
            "--out",
            "/tmp/pherl-never-written",
        ]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expected), "case {i}: stderr: {err}");
        assert!(!err.contains("panicked"), "case {i}: stderr: {err}");
    }
}

#[test]
fn bench_env_json_prints_one_object_per_case() {
    let cases = json_lines(&["bench", "env", "--json", "--seconds", "0.02"]);
    assert!(
        cases.len() >= 6,
        "single and vectorised cases of three scenarios"
    );
    for c in &cases {
        assert!(c["case"].is_string());
        assert!(c["agent_steps_per_sec"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn eval_builtin_json_gives_mean_and_std_per_metric() {
    let path = write_temp(
        "eval-small.yaml",
        "scenario:\n  kind: intersection\n  max_agents_per_flow: 10\n  demand: {vehicles_per_flow: 10}\n\
         eval:\n  seeds: [0, 1]\n  trials: [{vehicles: 5, depart_speed: 10}, {vehicles: 10, depart_speed: 20}]\n",
    );
    let out = pherl(&[
        "eval",
        path.to_str().unwrap(),
        "--policy",
        "builtin",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in [
        "simulation_time",
        "mean_travel_time",
        "mean_waiting_time",
        "mean_stops",
    ] {
        let m = &v[key];
        assert!(m["mean"].as_f64().unwrap().is_finite(), "{key}");
        assert!(m["std"].as_f64().unwrap() >= 0.0, "{key}");
        assert_eq!(m["n"].as_u64(), Some(4), "{key}: 2 seeds × 2 trials");
    }
}

#[test]
fn eval_refuses_unknown_policies_and_learned_ones_without_a_checkpoint() {
    let out = pherl(&["eval", "configs/highway.yaml", "--policy", "greedy"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("builtin, heuristic, irl, perl, neutral")
    );
    let out = pherl(&["eval", "configs/highway.yaml", "--policy", "perl"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs --checkpoint"));
}

#[test]
fn record_then_replay_writes_a_self_contained_page_and_rejects_a_truncated_file() {
    let cfg = write_temp(
        "rec.yaml",
        "scenario: {kind: highway, lanes: 2, length: 500, max_agents: 10, max_steps: 300, demand: {vehicles: 10}, blockage: {position_min: 300, position_max: 500}}\n",
    );
    let dir = cfg.parent().unwrap();
    let (nd, html) = (dir.join("rec.ndjson"), dir.join("rec.html"));
    let out = pherl(&[
        "record",
        cfg.to_str().unwrap(),
        "--policy",
        "builtin",
        "--seed",
        "3",
        "--out",
        nd.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&nd).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines[0]["format"], "pherl-replay");
    assert_eq!(lines[0]["seed"], 3);
    let steps = lines.iter().filter(|l| l["type"] == "step").count();
    assert_eq!(lines.last().unwrap()["frames"], steps);
    let out = pherl(&[
        "replay",
        nd.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("window.pherl") && page.contains("\"format\":\"pherl-replay\""));
    // Cut in the middle of line 5: refused, naming line 5; no page written.
    let cut: usize = text.lines().take(4).map(|l| l.len() + 1).sum::<usize>() + 10;
    let bad = dir.join("bad.ndjson");
    std::fs::write(&bad, &text[..cut]).unwrap();
    let bad_html = dir.join("bad.html");
    let out = pherl(&[
        "replay",
        bad.to_str().unwrap(),
        "--html",
        bad_html.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("line 5:") && err.contains("truncated"),
        "{err}"
    );
    assert!(!bad_html.exists());
}

#[test]
fn record_rejects_bad_policies_and_trials_clearly() {
    let cfg = "configs/highway.yaml";
    for (args, want) in [
        (vec!["--policy", "nope"], "--policy must be one of builtin"),
        (vec!["--policy", "perl"], "--checkpoint"),
        (
            vec!["--policy", "heuristic", "--trial", "vehicles=10"],
            "depart_speed",
        ),
        (
            vec!["--policy", "heuristic", "--trial", "speed=3,vehicles=2"],
            "unknown key `speed`",
        ),
        (vec!["--policy", "heuristic", "--trial", "99"], "trial"),
    ] {
        // A writable --out: every case is refused before anything is written.
        let dir = std::env::temp_dir().join(format!("pherl-cli-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out_path = dir.join("x.ndjson");
        let mut a = vec!["record", cfg];
        a.extend(args);
        a.extend(["--out", out_path.to_str().unwrap()]);
        let out = pherl(&a);
        assert!(!out.status.success(), "{a:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(want) && !err.contains("panicked"),
            "{a:?}: {err}"
        );
        assert!(!out_path.exists(), "{a:?} wrote {}", out_path.display());
    }
}

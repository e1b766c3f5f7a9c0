//! A corpus of bad inputs: each case is a shipped config with one value changed (a range,
//! a type, NaN/inf, a size, a YAML 1.1 boolean, a path), and each must be refused with
//! exit status 1, no panic, and a message naming the key — within 20 s and 4 GiB of
//! virtual memory.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin() -> PathBuf {
    std::env::var_os("PHERL_BIN")
        .map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pherl")), PathBuf::from)
}

const MEM_LIMIT_KIB: u64 = 4 * 1024 * 1024;
const TIME_LIMIT: Duration = Duration::from_secs(20);

/// Runs `pherl ARGS` under the memory bound; kills it and panics after [`TIME_LIMIT`].
fn bounded(args: &[&str]) -> Output {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEM_LIMIT_KIB}; exec \"$0\" \"$@\""))
        .arg(bin())
        .args(args)
        .current_dir(repo_root())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`pherl {}` still ran after {TIME_LIMIT:?}", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `shipped` with the first occurrence of `from` replaced by `to` (which must occur).
fn mutate(shipped: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(repo_root().join(shipped)).unwrap();
    assert!(text.contains(from), "{shipped} has no `{from}`");
    text.replacen(from, to, 1)
}

/// One case: the subcommand, the shipped config, the change, and what the message names.
struct Case {
    cmd: &'static str,
    shipped: &'static str,
    from: &'static str,
    to: &'static str,
    names: &'static [&'static str],
}

const fn case(
    cmd: &'static str,
    shipped: &'static str,
    from: &'static str,
    to: &'static str,
    names: &'static [&'static str],
) -> Case {
    Case {
        cmd,
        shipped,
        from,
        to,
        names,
    }
}

const HW: &str = "configs/highway.yaml";
const IX: &str = "configs/intersection.yaml";
const GR: &str = "configs/grid.yaml";
const DEMO: &str = "configs/field-demo.yaml";
const REP: &str = "configs/reproduce-quick.yaml";

const CASES: &[Case] = &[
    // Ranges.
    case("train", HW, "lanes: 3 ", "lanes: 0 ", &["lanes"]),
    case(
        "train",
        HW,
        "evaporation: 0.5",
        "evaporation: 1.5",
        &["evaporation"],
    ),
    case(
        "train",
        HW,
        "max_speed: 20",
        "max_speed: -20",
        &["max_speed"],
    ),
    case("train", IX, "headway: 2.0", "headway: 0", &["headway"]),
    case("train", GR, "rows: 2", "rows: 0", &["rows"]),
    case(
        "demo",
        DEMO,
        "diffusion: 0.5",
        "diffusion: -0.1",
        &["diffusion"],
    ),
    case("reproduce", REP, "seeds: [0, 1]", "seeds: []", &["seeds"]),
    case(
        "reproduce",
        REP,
        "equilibrium_warmup: 10",
        "equilibrium_warmup: -1",
        &["equilibrium_warmup"],
    ),
    // Types.
    case("train", HW, "lanes: 3 ", "lanes: three ", &["lanes"]),
    case(
        "train",
        IX,
        "control: agents",
        "control: [agents]",
        &["control"],
    ),
    case("demo", DEMO, "steps: 30", "steps: thirty", &["steps"]),
    case("reproduce", REP, "threads: 0", "threads: 1.5", &["threads"]),
    // NaN and infinity.
    case("train", HW, "beta: 1.0", "beta: .nan", &["beta"]),
    case("train", IX, "accel: 4 ", "accel: .inf ", &["accel"]),
    case(
        "train",
        GR,
        "step_length: 1.0",
        "step_length: -.inf",
        &["step_length"],
    ),
    case(
        "demo",
        DEMO,
        "evaporation: 0.5",
        "evaporation: .nan",
        &["evaporation"],
    ),
    case(
        "reproduce",
        REP,
        "recovery_tolerance: 0.1",
        "recovery_tolerance: .nan",
        &["recovery_tolerance"],
    ),
    // Sizes.
    case(
        "train",
        HW,
        "max_agents: 100 ",
        "max_agents: 4000000000 ",
        &["max_agents"],
    ),
    case(
        "train",
        IX,
        "max_agents_per_flow: 100",
        "max_agents_per_flow: 1e9",
        &["max_agents_per_flow"],
    ),
    case("demo", DEMO, "steps: 30", "steps: 4000000000", &["steps"]),
    case(
        "demo",
        DEMO,
        "zones: [l0z0, l0z1, l0z2, l0z3, l1z0, l1z1, l1z2, l1z3, l2z0, l2z1, l2z2, l2z3]\n  edges:",
        "zones: 4000000000\n  edges: [] #",
        &["graph.zones"],
    ),
    case(
        "demo",
        DEMO,
        "{zone: l0z0, agents: 3,",
        "{zone: l0z0, agents: 4000000000,",
        &["agents"],
    ),
    case(
        "train",
        HW,
        "length: 1000 ",
        "length: 1e300 ",
        &["length", "1e300"],
    ),
    // YAML 1.1 booleans: refused, never guessed.
    case(
        "train",
        HW,
        "in_reward: true",
        "in_reward: off",
        &["in_reward"],
    ),
    case(
        "train",
        HW,
        "mask_unsafe_lane_changes: true",
        "mask_unsafe_lane_changes: yes",
        &["mask_unsafe_lane_changes"],
    ),
    case(
        "train",
        IX,
        "in_observation: true",
        "in_observation: y",
        &["in_observation"],
    ),
    // Unknown keys and enum values.
    case(
        "train",
        HW,
        "kind: highway",
        "kind: motorway",
        &["motorway"],
    ),
    case(
        "train",
        GR,
        "multi_influencer: mean_of_influencers",
        "multi_influencer: median",
        &["median"],
    ),
    case(
        "reproduce",
        REP,
        "methods: [builtin, heuristic, irl, perl, neutral, best_rule]",
        "methods: [builtin, greedy]",
        &["greedy"],
    ),
];

fn check(c: &Case, i: usize, dir: &Path) {
    let path = dir.join(format!("case-{i}.yaml"));
    std::fs::write(&path, mutate(c.shipped, c.from, c.to)).unwrap();
    let out_dir = dir.join(format!("out-{i}"));
    let (p, o) = (path.to_str().unwrap(), out_dir.to_str().unwrap());
    let args: Vec<&str> = match c.cmd {
        "train" => vec!["train", p, "--out", o],
        "reproduce" => vec!["reproduce", p, "--out", o],
        _ => vec![c.cmd, p],
    };
    let out = bounded(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    let what = format!("case {i} ({} `{}` -> `{}`)", c.shipped, c.from, c.to);
    assert_eq!(out.status.code(), Some(1), "{what}: stderr: {err}");
    assert!(!err.contains("panicked"), "{what}: stderr: {err}");
    for key in c.names {
        assert!(err.contains(key), "{what}: no `{key}` in: {err}");
    }
    // Numbers stay readable (no 309-digit rendering of 1e308).
    let longest_digits = err
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(longest_digits < 22, "{what}: unreadable number in: {err}");
    // A refused config writes nothing into its output folder.
    assert!(
        !out_dir.join("run.yaml").exists(),
        "{what}: run.yaml written"
    );
}

#[test]
fn every_bad_input_of_the_corpus_is_refused_naming_its_key() {
    let dir = std::env::temp_dir().join(format!("pherl-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (i, c) in CASES.iter().enumerate() {
        check(c, i, &dir);
    }
}

#[test]
fn bad_paths_are_refused_naming_the_path() {
    for args in [
        &["demo", "/nonexistent/demo.yaml"][..],
        &[
            "train",
            "/nonexistent/run.yaml",
            "--out",
            "/tmp/pherl-never",
        ][..],
        &["eval", "/nonexistent/run.yaml", "--policy", "builtin"][..],
        &["reproduce", "/nonexistent/rep.yaml"][..],
        &["demo", "/dev/zero"][..],
        &["demo", "/"][..],
        &[
            "eval",
            "configs/intersection.yaml",
            "--policy",
            "perl",
            "--checkpoint",
            "/nonexistent/run",
        ][..],
    ] {
        let out = bounded(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        let path = args.iter().find(|a| a.starts_with('/')).unwrap();
        assert!(err.contains(path), "{args:?}: {err}");
    }
}

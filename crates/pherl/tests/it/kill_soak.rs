//! kill -9 soak: `pherl train` and `pherl reproduce` killed at random moments (several
//! times), then run to completion, must leave the same bytes as an uninterrupted run.
//! Bounded for CI: small configs, three kills each, well under a minute in all.
//!
//! The kill moments are drawn from a seed printed on failure; `PHERL_SOAK_SEED=N` replays
//! one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin() -> PathBuf {
    std::env::var_os("PHERL_BIN")
        .map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pherl")), PathBuf::from)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pherl-soak-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn command(args: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.args(args)
        .current_dir(repo_root())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

/// Runs to completion (at most 120 s); returns how long it took.
fn complete(args: &[&str]) -> Duration {
    let start = Instant::now();
    let out = command(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    start.elapsed()
}

/// splitmix64: the kill moments' generator.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn seed() -> u64 {
    std::env::var("PHERL_SOAK_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        })
}

/// Starts `args` `kills` times, each killed (SIGKILL) at a random moment within `span`,
/// then runs it to completion. A run that finished before its kill interrupted nothing:
/// the folder `out` is then cleared and the draws start again within half the span, so
/// at least one kill always lands mid-run.
fn killed_then_completed(args: &[&str], out: &Path, kills: usize, span: Duration, seed: u64) {
    let mut state = seed;
    let mut span_ms = span.as_millis().max(2) as u64;
    'attempt: for _ in 0..8 {
        for k in 0..kills {
            let at = Duration::from_millis(next(&mut state) % span_ms);
            let mut child = command(args).spawn().unwrap();
            std::thread::sleep(at);
            let _ = child.kill(); // SIGKILL; it may have finished already
            if child.wait().unwrap().success() {
                if k > 0 {
                    return; // finished after at least one interruption
                }
                let _ = std::fs::remove_dir_all(out);
                span_ms = (span_ms / 2).max(2);
                continue 'attempt;
            }
        }
        complete(args);
        return;
    }
    panic!("no kill landed mid-run of {args:?} (PHERL_SOAK_SEED={seed})");
}

fn assert_same_files(a: &Path, b: &Path, files: &[&str], seed: u64) {
    for f in files {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        assert!(
            x.as_ref().ok() == y.as_ref().ok() && x.is_ok(),
            "{f} differs after kill -9 and resume (PHERL_SOAK_SEED={seed})"
        );
    }
}

const TRAIN: &str = "\
scenario:
  kind: intersection
  max_agents_per_flow: 5
  max_steps: 200
  demand: {vehicles_per_flow: 5}
learn:
  algorithm: td3
  total_steps: 2000
  num_envs: 1
  threads: 1
  eval_every: 400
  eval_episodes: 1
  seed: 5
  td3: {buffer_size: 2000, learning_starts: 200, batch_size: 32}
";

#[test]
fn train_killed_at_random_moments_resumes_to_the_same_bytes() {
    let dir = scratch("train");
    let cfg = dir.join("run.yaml");
    std::fs::write(&cfg, TRAIN).unwrap();
    let (a, b) = (dir.join("straight"), dir.join("killed"));
    let took = complete(&["train", cfg.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    let seed = seed();
    killed_then_completed(
        &["train", cfg.to_str().unwrap(), "--out", b.to_str().unwrap()],
        &b,
        3,
        took,
        seed,
    );
    assert_same_files(
        &a,
        &b,
        &["checkpoint.safetensors", "best.safetensors"],
        seed,
    );
}

const REPRODUCE: &str = "\
seeds: [0, 1, 2]
methods: [builtin, heuristic]
threads: 1
scenarios:
  - name: intersection
    scenario:
      kind: intersection
      max_agents_per_flow: 8
      max_steps: 300
      demand: {vehicles_per_flow: 8}
    trials:
      - {vehicles: 4, depart_speed: 10}
      - {vehicles: 8, depart_speed: 15}
    snapshot_steps: [1, 50]
    learn: {algorithm: td3, total_steps: 1000}
";

#[test]
fn reproduce_killed_at_random_moments_resumes_to_the_same_bytes() {
    let dir = scratch("reproduce");
    let cfg = dir.join("rep.yaml");
    std::fs::write(&cfg, REPRODUCE).unwrap();
    let (a, b) = (dir.join("straight"), dir.join("killed"));
    let took = complete(&[
        "reproduce",
        cfg.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    let seed = seed();
    killed_then_completed(
        &[
            "reproduce",
            cfg.to_str().unwrap(),
            "--out",
            b.to_str().unwrap(),
        ],
        &b,
        3,
        took,
        seed,
    );
    assert_same_files(
        &a,
        &b,
        &["results.csv", "results.json", "summary.csv", "curves.csv"],
        seed,
    );
}

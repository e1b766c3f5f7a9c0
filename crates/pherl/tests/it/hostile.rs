//! The CLI as a careless or hostile user meets it (issue 13): a closed stdout, configs that
//! ask for unbounded memory or name special files, resumes with changed settings, two
//! processes on one folder, damaged or crafted checkpoints, and kill -9 at random moments.
//! Every refusal must be a non-zero exit with one message naming the key, never a panic,
//! within a time and memory bound.
//!
//! `PHERL_BIN=/path/to/pherl cargo test -p pherl --test it hostile::` runs these against another
//! build (how they were seen to fail before the fixes).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin() -> PathBuf {
    std::env::var_os("PHERL_BIN")
        .map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pherl")), PathBuf::from)
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pherl-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The memory bound every refusal runs under (virtual memory, KiB): far below what the
/// unbounded requests of issue 13 allocated (3–96 GB), well above a real run's needs.
const MEM_LIMIT_KIB: u64 = 4 * 1024 * 1024;

/// Runs `pherl ARGS` under [`MEM_LIMIT_KIB`] and kills it after `limit`; panics if it
/// had to be killed. Returns its output and how long it took.
fn bounded(args: &[&str], stdin: Option<&[u8]>, limit: Duration) -> (Output, Duration) {
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(format!("ulimit -v {MEM_LIMIT_KIB}; exec \"$0\" \"$@\""))
        .arg(bin())
        .args(args)
        .current_dir(repo_root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        });
    let start = Instant::now();
    let mut child = cmd.spawn().expect("pherl runs");
    if let Some(bytes) = stdin {
        let mut pipe = child.stdin.take().unwrap();
        pipe.write_all(bytes).unwrap();
    }
    let out = wait_bounded(child, limit, &args.join(" "));
    (out, start.elapsed())
}

/// Waits for `child`, reading its output; kills it and panics after `limit`.
fn wait_bounded(mut child: Child, limit: Duration, what: &str) -> Output {
    let (mut so, mut se) = (child.stdout.take(), child.stderr.take());
    let t_out = std::thread::spawn(move || {
        let mut b = Vec::new();
        if let Some(s) = so.as_mut() {
            let _ = s.read_to_end(&mut b);
        }
        b
    });
    let t_err = std::thread::spawn(move || {
        let mut b = Vec::new();
        if let Some(s) = se.as_mut() {
            let _ = s.read_to_end(&mut b);
        }
        b
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`pherl {what}` still ran after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Output {
        status,
        stdout: t_out.join().unwrap(),
        stderr: t_err.join().unwrap(),
    }
}

fn pherl(args: &[&str]) -> Output {
    bounded(args, None, Duration::from_secs(300)).0
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn assert_ok(out: &Output, what: &str) {
    assert!(out.status.success(), "{what}: stderr: {}", stderr(out));
}

/// A refusal: exit status 1, no panic, one `error:` line naming every one of `keys`.
fn assert_refused(out: &Output, keys: &[&str], what: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(1), "{what}: stderr: {err}");
    assert!(!err.contains("panicked"), "{what}: stderr: {err}");
    assert!(err.contains("error: "), "{what}: stderr: {err}");
    for key in keys {
        assert!(err.contains(key), "{what}: no `{key}` in stderr: {err}");
    }
}

/// A refusal of `args` within 20 s under the memory bound.
fn refused_quickly(args: &[&str], keys: &[&str]) {
    let (out, took) = bounded(args, None, Duration::from_secs(20));
    assert_refused(&out, keys, &args.join(" "));
    assert!(took < Duration::from_secs(20), "{args:?} took {took:?}");
}

// ---------------------------------------------------------------------------------------
// Small, fast configs.

/// An intersection run that trains TD3 in well under a second per thousand agent-steps.
const SMALL_TRAIN: &str = "\
scenario:
  kind: intersection
  max_agents_per_flow: 5
  max_steps: 200
  demand: {vehicles_per_flow: 5}
  pheromone: {evaporation: 0.5}
  reward: {step_penalty: -0.1}
learn:
  algorithm: td3
  total_steps: 1500
  num_envs: 1
  threads: 1
  eval_every: 500
  eval_episodes: 1
  seed: 3
  td3: {buffer_size: 2000, learning_starts: 200, batch_size: 32}
eval:
  seeds: [0]
  trials: [{vehicles: 5, depart_speed: 10}]
";

/// A reproduce config with the two untrained methods only: seconds, no training.
const SMALL_REPRODUCE: &str = "\
seeds: [0, 1]
methods: [builtin, heuristic]
threads: 1
metrics:
  recovery_tolerance: 0.1
  equilibrium_warmup: 10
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

/// The files of a reproduce run that must be byte-identical across reruns and resumes.
const REPRODUCE_TABLES: [&str; 4] = ["results.csv", "results.json", "summary.csv", "curves.csv"];

// ---------------------------------------------------------------------------------------
// Finding 1: a closed stdout is a quiet exit.

/// Runs `pherl ARGS` with its stdout closed from the start (or after the first line
/// with `read_first_line`), and asserts it ends without a panic or a message.
fn closed_stdout(args: &[&str], read_first_line: bool) {
    let mut child = Command::new(bin())
        .args(args)
        .current_dir(repo_root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    if read_first_line {
        let mut byte = [0u8; 1];
        while stdout.read(&mut byte).unwrap() == 1 && byte[0] != b'\n' {}
    }
    drop(stdout);
    let out = wait_bounded(child, Duration::from_secs(120), &args.join(" "));
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{args:?}: stderr: {err}");
    assert!(!err.contains("Broken pipe"), "{args:?}: stderr: {err}");
    assert!(!err.contains("error"), "{args:?}: stderr: {err}");
    assert_ne!(out.status.code(), Some(101), "{args:?}");
}

#[test]
fn a_closed_stdout_ends_every_subcommand_quietly() {
    let dir = scratch("epipe");
    // Enough output to overflow any pipe buffer.
    let demo = write(
        &dir,
        "demo.yaml",
        "steps: 3000\nshow_every: 1\ngraph: {zones: 40}\nfeatures: [{name: s, min: 0, max: 1}]\n\
         deposits: [{zone: 0, agents: 2, features: [1]}]\n",
    );
    closed_stdout(&["demo", demo.to_str().unwrap()], true);
    closed_stdout(&["demo", demo.to_str().unwrap()], false);
    closed_stdout(&["bench", "sim", "--json", "--seconds", "0.01"], false);
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    for extra in [&["--json"][..], &[][..]] {
        let mut args = vec!["eval", run.to_str().unwrap(), "--policy", "builtin"];
        args.extend_from_slice(extra);
        closed_stdout(&args, false);
    }
    let out = dir.join("train");
    closed_stdout(
        &[
            "train",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--steps",
            "300",
        ],
        true,
    );
    let rep = write(&dir, "rep.yaml", SMALL_REPRODUCE);
    let rep_out = dir.join("rep");
    closed_stdout(
        &[
            "reproduce",
            rep.to_str().unwrap(),
            "--out",
            rep_out.to_str().unwrap(),
        ],
        false,
    );
}

// ---------------------------------------------------------------------------------------
// Finding 2: memory bounds and special files.

#[test]
fn demo_refuses_huge_sizes_before_allocating() {
    let dir = scratch("demo-sizes");
    let base = "steps: 5\nfeatures: [{name: s, min: 0, max: 1}]\n";
    for (i, (body, key)) in [
        ("graph: {zones: 4000000000}\n", "graph.zones"),
        ("graph: {zones: 1e8}\n", "zones"),
        (
            "graph: {zones: 2}\ndeposits: [{zone: 0, agents: 4e9, features: [1]}]\n",
            "agents",
        ),
        (
            "graph: {zones: 2}\ndeposits: [{zone: 0, agents: 4000000000, features: [1]}]\n",
            "deposits[0].agents",
        ),
        // Refused before the run starts (it failed after printing the first field).
        (
            "graph: {zones: 2}\ndeposits: [{zone: 0, agents: 1, features: [.nan]}]\n",
            "deposits[0].features[0]: must be a finite number",
        ),
    ]
    .iter()
    .enumerate()
    {
        let p = write(&dir, &format!("big-{i}.yaml"), &format!("{base}{body}"));
        refused_quickly(&["demo", p.to_str().unwrap()], &[key]);
    }
}

#[test]
fn config_paths_that_are_not_regular_files_are_refused_at_once() {
    let dir = scratch("special");
    for cmd in ["demo", "reproduce"] {
        refused_quickly(&[cmd, "/dev/zero"], &["/dev/zero", "not a regular file"]);
        refused_quickly(&[cmd, dir.to_str().unwrap()], &["not a regular file"]);
    }
    refused_quickly(
        &[
            "train",
            "/dev/zero",
            "--out",
            dir.join("o").to_str().unwrap(),
        ],
        &["not a regular file"],
    );
    refused_quickly(
        &["eval", "/dev/zero", "--policy", "builtin"],
        &["not a regular file"],
    );
    // A FIFO nobody writes to: an error, not a hang.
    let fifo = dir.join("fifo.yaml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    refused_quickly(&["demo", fifo.to_str().unwrap()], &["fifo.yaml"]);
    // Too big to be a config: refused without reading it whole.
    let big = dir.join("big.yaml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(50 * 1024 * 1024).unwrap();
    refused_quickly(&["demo", big.to_str().unwrap()], &["big.yaml", "at most"]);
    // The other inputs (recordings, networks, SUMO files) likewise, at their own bound:
    // `replay /dev/zero` read until the kernel killed it.
    let o = dir.join("o.out");
    let o = o.to_str().unwrap();
    for args in [
        vec!["replay", "/dev/zero", "--html", o],
        vec!["sumo", "import", "/dev/zero", "--out", o],
        vec!["sim", "/dev/zero"],
    ] {
        refused_quickly(&args, &["/dev/zero", "not a regular file"]);
    }
    let huge = dir.join("huge.ndjson");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(2 << 30)
        .unwrap();
    refused_quickly(
        &["replay", huge.to_str().unwrap(), "--html", o],
        &["huge.ndjson", "at most 1073741824 bytes"],
    );
}

// ---------------------------------------------------------------------------------------
// Finding 7: the config is read once; reproduce configs get their own errors.

#[test]
fn eval_reads_a_piped_config() {
    let (out, _) = bounded(
        &["eval", "/dev/stdin", "--policy", "builtin", "--json"],
        Some(SMALL_TRAIN.as_bytes()),
        Duration::from_secs(120),
    );
    assert_ok(&out, "eval /dev/stdin");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mean_travel_time"]["n"].as_u64(), Some(1));
}

#[test]
fn reproduce_configs_with_nan_or_duplicate_keys_name_them() {
    let dir = scratch("rep-bad");
    let cases = [
        (
            SMALL_REPRODUCE.replace("recovery_tolerance: 0.1", "recovery_tolerance: .nan"),
            "recovery_tolerance",
        ),
        (
            SMALL_REPRODUCE.replace("recovery_tolerance: 0.1", "recovery_tolerance: .inf"),
            "recovery_tolerance",
        ),
        (
            SMALL_REPRODUCE.replace("threads: 1\n", "threads: 1\nthreads: 2\n"),
            "threads",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let p = write(&dir, &format!("bad-{i}.yaml"), text);
        for args in [
            vec!["eval", p.to_str().unwrap(), "--policy", "builtin"],
            vec![
                "reproduce",
                p.to_str().unwrap(),
                "--out",
                dir.join("o").to_str().unwrap(),
            ],
        ] {
            let (out, _) = bounded(&args, None, Duration::from_secs(20));
            assert_refused(&out, &[key], &format!("case {i}: {args:?}"));
            assert!(
                !stderr(&out).contains("unknown field `output`"),
                "case {i}: {}",
                stderr(&out)
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Finding 5: one process per output folder.

/// Starts `pherl ARGS` in the background and waits until it holds `out`'s lock.
fn start_holding_lock(args: &[&str], out: &Path) -> Child {
    let child = Command::new(bin())
        .args(args)
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lock = out.join(".pherl.lock");
    let start = Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |s| s.is_empty()) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no lock file {}",
            lock.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child
}

#[test]
fn a_second_process_on_one_output_folder_is_refused_naming_the_first() {
    let dir = scratch("lock");
    // No evaluations, so no early stop: the first process runs until killed.
    let run = write(
        &dir,
        "run.yaml",
        &SMALL_TRAIN.replace("eval_every: 500", "eval_every: 100000000"),
    );
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    let mut first = start_holding_lock(
        &[
            "train",
            run.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "1000000",
        ],
        &out,
    );
    let pid = format!("pid {}", first.id());
    let second = pherl(&[
        "train",
        run.to_str().unwrap(),
        "--out",
        out_s,
        "--steps",
        "300",
    ]);
    let rep = write(&dir, "rep.yaml", SMALL_REPRODUCE);
    let third = pherl(&["reproduce", rep.to_str().unwrap(), "--out", out_s]);
    let first_still_ran = first.try_wait().unwrap().is_none();
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(
        first_still_ran,
        "the first train ended before the others started"
    );
    assert_refused(
        &second,
        &["in use by another pherl process", &pid],
        "second train",
    );
    assert_refused(
        &third,
        &["in use by another pherl process", &pid],
        "reproduce",
    );
    // The lock dies with its holder, kill -9 included.
    let again = pherl(&[
        "train",
        run.to_str().unwrap(),
        "--out",
        out_s,
        "--steps",
        "300",
    ]);
    assert_ok(&again, "train after the holder was killed");
}

// ---------------------------------------------------------------------------------------
// Finding 3: resume compares the whole resolved config.

#[test]
fn resume_refuses_changed_settings_naming_them_unless_forced() {
    let dir = scratch("resume");
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    assert_ok(
        &pherl(&[
            "train",
            run.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "300",
        ]),
        "first",
    );
    let recorded = std::fs::read_to_string(out.join("run.yaml")).unwrap();

    let changed = write(
        &dir,
        "changed.yaml",
        &SMALL_TRAIN
            .replace("evaporation: 0.5", "evaporation: 0.9")
            .replace("step_penalty: -0.1", "step_penalty: -5.0"),
    );
    let args = [
        "train",
        changed.to_str().unwrap(),
        "--out",
        out_s,
        "--steps",
        "600",
    ];
    let refused = pherl(&args);
    assert_refused(
        &refused,
        &[
            "scenario.pheromone.evaporation",
            "scenario.reward.step_penalty",
            "--force",
        ],
        "changed resume",
    );
    assert_eq!(
        std::fs::read_to_string(out.join("run.yaml")).unwrap(),
        recorded
    );

    // More steps alone is a plain resume.
    assert_ok(
        &pherl(&[
            "train",
            run.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "600",
        ]),
        "more steps",
    );

    let mut forced_args = args.to_vec();
    forced_args[5] = "900";
    forced_args.push("--force");
    assert_ok(&pherl(&forced_args), "forced resume");
    let now = std::fs::read_to_string(out.join("run.yaml")).unwrap();
    assert!(now.contains("evaporation: 0.9"), "run.yaml: {now}");
    let log = std::fs::read_to_string(out.join("config-changes.log")).unwrap();
    assert!(log.contains("scenario.pheromone.evaporation"), "log: {log}");
    assert!(log.contains("at agent-step 6"), "log: {log}");

    // A learner hyperparameter is refused without --force and accepted (and recorded)
    // with it.
    let batch = write(
        &dir,
        "batch.yaml",
        &std::fs::read_to_string(&changed)
            .unwrap()
            .replace("batch_size: 32", "batch_size: 64"),
    );
    let batch_args = |steps: &'static str, force: bool| {
        let mut a = vec![
            "train".to_string(),
            batch.to_str().unwrap().to_string(),
            "--out".into(),
            out_s.to_string(),
            "--steps".into(),
            steps.into(),
        ];
        if force {
            a.push("--force".into());
        }
        a
    };
    fn refs(a: &[String]) -> Vec<&str> {
        a.iter().map(String::as_str).collect()
    }
    let unforced = batch_args("1200", false);
    assert_refused(
        &pherl(&refs(&unforced)),
        &["learn.td3.batch_size", "--force"],
        "learner change without --force",
    );
    let forced = batch_args("1200", true);
    assert_ok(&pherl(&refs(&forced)), "forced learner change");
    let log = std::fs::read_to_string(out.join("config-changes.log")).unwrap();
    assert!(log.contains("learn.td3.batch_size"), "log: {log}");
    assert!(
        std::fs::read_to_string(out.join("run.yaml"))
            .unwrap()
            .contains("batch_size: 64")
    );

    // A forced change on a finished run (no new iteration would run) is refused, and
    // run.yaml and the log stay as they were: accepting it left a folder that neither the
    // old nor the new config could resume.
    let (yaml_before, log_before) = (
        std::fs::read_to_string(out.join("run.yaml")).unwrap(),
        std::fs::read_to_string(out.join("config-changes.log")).unwrap(),
    );
    let late = write(
        &dir,
        "late.yaml",
        &std::fs::read_to_string(&batch)
            .unwrap()
            .replace("evaporation: 0.9", "evaporation: 0.7"),
    );
    let late_s = late.to_str().unwrap();
    let finished = pherl(&[
        "train", late_s, "--out", out_s, "--steps", "1200", "--force",
    ]);
    assert_refused(
        &finished,
        &[
            "the run is finished",
            "scenario.pheromone.evaporation",
            "--steps",
        ],
        "forced change on a finished run",
    );
    assert_eq!(
        std::fs::read_to_string(out.join("run.yaml")).unwrap(),
        yaml_before
    );
    assert_eq!(
        std::fs::read_to_string(out.join("config-changes.log")).unwrap(),
        log_before
    );
    assert_ok(
        &pherl(&[
            "train",
            batch.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "1200",
        ]),
        "the recorded config still resumes",
    );

    // What the checkpoint's tensors depend on cannot change, even forced.
    let hidden = write(
        &dir,
        "hidden.yaml",
        &std::fs::read_to_string(&batch)
            .unwrap()
            .replace("batch_size: 64}", "batch_size: 64, hidden: [8, 8]}"),
    );
    let out_hidden = pherl(&[
        "train",
        hidden.to_str().unwrap(),
        "--out",
        out_s,
        "--steps",
        "1500",
        "--force",
    ]);
    assert_refused(&out_hidden, &["learn.td3.hidden"], "structural change");
}

// ---------------------------------------------------------------------------------------
// Finding 4: identical content, identical bytes.

#[test]
fn identical_runs_write_identical_checkpoint_bytes() {
    let dir = scratch("bytes");
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    let (a, b) = (dir.join("a"), dir.join("b"));
    for d in [&a, &b] {
        assert_ok(
            &pherl(&[
                "train",
                run.to_str().unwrap(),
                "--out",
                d.to_str().unwrap(),
                "--steps",
                "600",
            ]),
            "train",
        );
    }
    for f in ["checkpoint.safetensors", "best.safetensors"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
}

#[test]
fn reproduce_reruns_rewrite_identical_tables() {
    let dir = scratch("rep-bytes");
    let rep = write(&dir, "rep.yaml", SMALL_REPRODUCE);
    let out = dir.join("out");
    let args = [
        "reproduce",
        rep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    assert_ok(&pherl(&args), "first");
    let first: Vec<Vec<u8>> = REPRODUCE_TABLES
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let again = pherl(&args);
    assert_ok(&again, "rerun");
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 computed now"));
    for (f, bytes) in REPRODUCE_TABLES.iter().zip(&first) {
        assert!(
            &std::fs::read(out.join(f)).unwrap() == bytes,
            "{f} changed on a rerun"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Finding 6: validation gaps.

#[test]
fn train_validates_every_section_before_writing_anything() {
    let dir = scratch("validate");
    let cases = [
        (SMALL_TRAIN.replace("seeds: [0]", "seeds: []"), "seeds"),
        (
            SMALL_TRAIN.replace("td3: {", "ppo: {lr: -1}\n  td3: {"),
            "ppo.lr",
        ),
        (
            SMALL_TRAIN.replace(
                "pheromone: {evaporation: 0.5}",
                "pheromone: {evaporation: 0.5, in_reward: off}",
            ),
            "in_reward",
        ),
        (
            SMALL_TRAIN.replace(
                "pheromone: {evaporation: 0.5}",
                "pheromone: {evaporation: 0.5, in_observation: yes}",
            ),
            "in_observation",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let p = write(&dir, &format!("bad-{i}.yaml"), text);
        let out = dir.join(format!("out-{i}"));
        refused_quickly(
            &["train", p.to_str().unwrap(), "--out", out.to_str().unwrap()],
            &[key],
        );
        assert!(!out.join("run.yaml").exists(), "case {i}: run.yaml written");
    }
}

#[test]
fn a_scenario_whose_episodes_hold_no_agent_is_refused_instead_of_training_forever() {
    // Valid key by key, but every episode ends before any vehicle becomes an agent: the
    // learners would step forever waiting for agent-steps (PPO and TD3 both hung).
    let dir = scratch("no-agents");
    let cases = [
        "scenario: {kind: highway, max_agents: 5, max_steps: 1, demand: {vehicles: 5, depart_speed: 20}, blockage: {count: 0}}\n",
        "scenario: {kind: intersection, max_steps: 1}\n",
    ];
    for (i, text) in cases.iter().enumerate() {
        let p = write(&dir, &format!("none-{i}.yaml"), text);
        let out = dir.join(format!("out-{i}"));
        refused_quickly(
            &[
                "train",
                p.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--steps",
                "100",
            ],
            &["no agent appears in a whole episode", "max_steps"],
        );
    }
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_and_the_file_kept() {
    let dir = scratch("overwrite");
    let rec = write(&dir, "run.ndjson", "a recording\n");
    let cfg = write(&dir, "cfg.yaml", "scenario: {kind: highway}\n");
    let d = dir.to_str().unwrap();
    let same_rec = format!("{d}/./run.ndjson");
    let x = format!("{d}/x.ndjson");
    let cases: [(Vec<&str>, &str); 4] = [
        (
            vec!["replay", rec.to_str().unwrap(), "--html", &same_rec],
            "--html",
        ),
        (
            vec![
                "eval",
                cfg.to_str().unwrap(),
                "--policy",
                "builtin",
                "--fcd",
                cfg.to_str().unwrap(),
            ],
            "--fcd",
        ),
        (
            vec![
                "record",
                cfg.to_str().unwrap(),
                "--policy",
                "builtin",
                "--out",
                cfg.to_str().unwrap(),
            ],
            "--out",
        ),
        (
            vec![
                "record",
                cfg.to_str().unwrap(),
                "--policy",
                "builtin",
                "--out",
                &x,
                "--html",
                &x,
            ],
            "--html",
        ),
    ];
    for (args, flag) in &cases {
        refused_quickly(args, &[flag, "the same file as"]);
    }
    assert_eq!(std::fs::read_to_string(&rec).unwrap(), "a recording\n");
    assert_eq!(
        std::fs::read_to_string(&cfg).unwrap(),
        "scenario: {kind: highway}\n"
    );
    assert!(!dir.join("x.ndjson").exists());
}

#[test]
fn flags_that_would_be_ignored_or_overridden_are_refused() {
    let dir = scratch("flags");
    let d = dir.to_str().unwrap();
    let out = format!("{d}/r.ndjson");
    for (args, says) in [
        (
            vec![
                "eval",
                "configs/highway.yaml",
                "--policy",
                "builtin",
                "--checkpoint",
                d,
            ],
            "--checkpoint is for the learned policies",
        ),
        (
            vec![
                "record",
                "configs/highway.yaml",
                "--policy",
                "builtin",
                "--out",
                &out,
                "--trial",
                "vehicles=5,vehicles=6,depart_speed=3",
            ],
            "`vehicles` is given twice",
        ),
        (
            vec![
                "record",
                "configs/highway.yaml",
                "--policy",
                "builtin",
                "--out",
                &out,
                "--trial",
                "vehicles=5,,depart_speed=3",
            ],
            "an empty part",
        ),
        (
            vec![
                "record",
                "configs/highway.yaml",
                "--policy",
                "builtin",
                "--out",
                d,
            ],
            "a folder; name the file to write in it",
        ),
        (
            vec![
                "record",
                "configs/highway.yaml",
                "--policy",
                "builtin",
                "--out",
                &out,
                "--html",
                "/nonexistent-pherl-dir/p.html",
            ],
            "its folder /nonexistent-pherl-dir does not exist",
        ),
        (
            vec![
                "eval",
                "configs/highway.yaml",
                "--policy",
                "perl",
                "--checkpoint",
                "configs/highway.yaml",
            ],
            "a file; give the folder",
        ),
    ] {
        refused_quickly(&args, &[says]);
    }
    // Refused before the episode ran: no recording was written.
    assert!(!dir.join("r.ndjson").exists());
}

// ---------------------------------------------------------------------------------------
// Finding 8: damaged or crafted policy files.

/// CRC-32 (IEEE), as the checkpoint header records it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// `file` with its first f32 tensor's first value set to NaN and a matching CRC.
fn with_nan_weight(file: &[u8]) -> Vec<u8> {
    let n = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&file[8..8 + n]).unwrap();
    let (_, info) = header
        .as_object()
        .unwrap()
        .iter()
        .find(|(k, v)| *k != "__metadata__" && v["dtype"] == "F32")
        .unwrap();
    let at = 8 + n + info["data_offsets"][0].as_u64().unwrap() as usize;
    let mut out = file.to_vec();
    out[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let old = header["__metadata__"]["crc32"]
        .as_str()
        .unwrap()
        .to_string();
    let new = format!("{:08x}", crc32(&out[8 + n..]));
    let text = String::from_utf8(out[8..8 + n].to_vec())
        .unwrap()
        .replace(&old, &new);
    out[8..8 + n].copy_from_slice(text.as_bytes());
    out
}

#[test]
fn damaged_or_non_finite_policy_files_are_refused() {
    let dir = scratch("damage");
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    assert_ok(
        &pherl(&[
            "train",
            run.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "600",
        ]),
        "train",
    );
    let best = out.join("best.safetensors");
    let good = std::fs::read(&best).unwrap();

    // A flipped byte in the best policy: resume says so now, not a later eval.
    let mut bad = good.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x40;
    std::fs::write(&best, &bad).unwrap();
    let resumed = pherl(&[
        "train",
        run.to_str().unwrap(),
        "--out",
        out_s,
        "--steps",
        "900",
    ]);
    assert_refused(
        &resumed,
        &["best.safetensors", "checksum"],
        "resume with damaged best",
    );

    // NaN weights under a valid CRC: refused on load.
    std::fs::write(&best, with_nan_weight(&good)).unwrap();
    let eval = pherl(&[
        "eval",
        run.to_str().unwrap(),
        "--policy",
        "perl",
        "--checkpoint",
        out_s,
    ]);
    assert_refused(
        &eval,
        &["best.safetensors", "non-finite"],
        "eval of NaN weights",
    );
}

// ---------------------------------------------------------------------------------------
// Finding 9: a failed checkpoint write leaves no partial temp file.

#[test]
fn a_write_that_runs_out_of_space_leaves_no_temp_file_and_resume_works() {
    let dir = scratch("full");
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    // RLIMIT_FSIZE makes a write past 64 KiB fail (EFBIG) as a full disk would.
    let full = Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 128; exec \"$0\" \"$@\"")
        .arg(bin())
        .args([
            "train",
            run.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "600",
        ])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert_refused(&full, &["checkpoint"], "train on a full disk");
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "temp files left: {left:?}");
    assert_ok(
        &pherl(&[
            "train",
            run.to_str().unwrap(),
            "--out",
            out_s,
            "--steps",
            "600",
        ]),
        "train after",
    );
}

// ---------------------------------------------------------------------------------------
// Finding 6: `--steps` says what a step is and is honoured to the iteration.

/// The agent-steps of the `done:` line.
fn done_steps(out: &Output) -> u64 {
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("done: "))
        .unwrap_or_else(|| panic!("no done line: {text}"));
    line["done: ".len()..]
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

#[test]
fn steps_are_agent_steps_and_honoured_to_the_iteration() {
    let dir = scratch("steps");
    // TD3 stops at the budget: its last iteration collects only what is left (one env
    // step may hold several agents' actions, at most the 10 slots here).
    let td3 = write(&dir, "td3.yaml", SMALL_TRAIN);
    let out = pherl(&[
        "train",
        td3.to_str().unwrap(),
        "--out",
        dir.join("td3").to_str().unwrap(),
        "--steps",
        "333",
    ]);
    assert_ok(&out, "td3 --steps");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(
            "an agent-step is one action of one agent; TD3 stops at the environment step that reaches it"
        ),
        "{stdout}"
    );
    let n = done_steps(&out);
    assert!((333..333 + 10).contains(&n), "{stdout}");

    // PPO trains whole batches: it stops at the end of the batch that reaches the budget,
    // and says so, and by how much it ran past.
    let ppo = write(
        &dir,
        "ppo.yaml",
        &SMALL_TRAIN
            .replace("algorithm: td3", "algorithm: ppo")
            .replace(
                "  td3: {buffer_size: 2000, learning_starts: 200, batch_size: 32}\n",
                "  ppo: {train_batch_size: 128, minibatch_size: 64, sgd_iters: 2}\n",
            ),
    );
    let out = pherl(&[
        "train",
        ppo.to_str().unwrap(),
        "--out",
        dir.join("ppo").to_str().unwrap(),
        "--steps",
        "300",
    ]);
    assert_ok(&out, "ppo --steps");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("PPO stops at the end of the iteration (at least ppo.train_batch_size = 128 agent-steps) that reaches it"),
        "{stdout}"
    );
    let n = done_steps(&out);
    // Three batches of at least 128 (each may run past by one env step's agents).
    assert!((384..384 + 3 * 10).contains(&n), "{stdout}");
    assert!(
        stdout.contains(&format!(
            "(300 asked; the last iteration ran {} past it)",
            n - 300
        )),
        "{stdout}"
    );
}

// ---------------------------------------------------------------------------------------
// Issue 31: the last hostile inputs.

#[test]
fn reproduce_config_errors_name_the_file() {
    let dir = scratch("rep-file");
    let cases = [
        SMALL_REPRODUCE.replace("seeds: [0, 1]", "seeds: []"),
        SMALL_REPRODUCE.replace("recovery_tolerance: 0.1", "recovery_tolerance: -1"),
        SMALL_REPRODUCE.replace("max_steps: 300", "max_steps: 0"),
        SMALL_REPRODUCE.replace("total_steps: 1000", "total_steps: 0"),
    ];
    for (i, text) in cases.iter().enumerate() {
        let name = format!("bad-rep-{i}.yaml");
        let p = write(&dir, &name, text);
        for args in [
            vec!["eval", p.to_str().unwrap(), "--policy", "builtin"],
            vec![
                "reproduce",
                p.to_str().unwrap(),
                "--out",
                dir.join("o").to_str().unwrap(),
            ],
        ] {
            let (out, _) = bounded(&args, None, Duration::from_secs(20));
            assert_refused(&out, &[&name], &format!("case {i}: {args:?}"));
        }
    }
}

#[test]
fn a_lock_file_that_cannot_be_written_is_removed() {
    let dir = scratch("lock-full");
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    let rep = write(&dir, "rep.yaml", SMALL_REPRODUCE);
    for (i, (cmd, config)) in [("train", &run), ("reproduce", &rep)]
        .into_iter()
        .enumerate()
    {
        let out = dir.join(format!("out-{i}"));
        // RLIMIT_FSIZE 0: the first byte written fails (EFBIG), as on a full disk.
        let full = Command::new("sh")
            .arg("-c")
            .arg("trap '' XFSZ; ulimit -f 0; exec \"$0\" \"$@\"")
            .arg(bin())
            .args([
                cmd,
                config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .current_dir(repo_root())
            .output()
            .unwrap();
        assert_refused(&full, &["lock file"], &format!("{cmd} on a full disk"));
        assert!(
            !out.join(".pherl.lock").exists(),
            "{cmd}: an empty lock file was left"
        );
    }
}

#[test]
fn temp_files_of_a_killed_run_are_removed_by_the_next() {
    let dir = scratch("stale-tmp");
    let rep = write(&dir, "rep.yaml", SMALL_REPRODUCE);
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("runs")).unwrap();
    // The pid of a process that has ended, as a kill -9 leaves its temp files behind.
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = [
        out.join(format!(".results.tmp-{dead}-0.csv")),
        out.join(format!("runs/.perl-s0-t1.tmp-{dead}-17.json")),
        out.join(format!(".report.tmp-{dead}-3.md")),
    ];
    // A temp file of a process still running (this test) is not touched.
    let live = out.join(format!(".other.tmp-{}-0.csv", std::process::id()));
    // Not a temp file's name.
    let kept = out.join("notes.tmp-1-2.txt");
    for p in stale.iter().chain([&live, &kept]) {
        std::fs::write(p, b"half").unwrap();
    }
    assert_ok(
        &pherl(&[
            "reproduce",
            rep.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]),
        "reproduce",
    );
    for p in &stale {
        assert!(!p.exists(), "{} was left", p.display());
    }
    assert!(live.exists() && kept.exists());
}

#[test]
fn an_evaluation_too_long_to_record_is_refused_before_it_runs() {
    // Every lane blocked from the start: no vehicle ever arrives, so the episode runs to
    // `max_steps`, and an evaluation records every step (it grew past 2 GB).
    let dir = scratch("long-eval");
    let run = write(
        &dir,
        "long.yaml",
        "scenario:\n  kind: highway\n  lanes: 1\n  max_agents: 4\n  max_steps: 10000000\n  \
         demand: {vehicles: 4}\n  \
         blockage: {count: 1, start_time_min: 0, start_time_max: 0, length_min: 200, \
         length_max: 200, position_min: 500, position_max: 500}\n\
         eval:\n  seeds: [0]\n  trials: [{vehicles: 4, depart_speed: 10}]\n",
    );
    let (out, took) = bounded(
        &["eval", run.to_str().unwrap(), "--policy", "builtin"],
        None,
        Duration::from_secs(60),
    );
    assert_refused(
        &out,
        &["max_steps", "10000000"],
        "eval of a 1e7-step episode",
    );
    assert!(took < Duration::from_secs(20), "took {took:?}");
}

#[test]
fn unknown_yaml_tags_are_refused_naming_the_tag_and_the_key() {
    let dir = scratch("tags");
    let run = write(
        &dir,
        "tagged-run.yaml",
        &SMALL_TRAIN.replace("max_steps: 200", "max_steps: !foo 200"),
    );
    let out = dir.join("out");
    refused_quickly(
        &[
            "train",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["tagged-run.yaml", "!foo", "max_steps"],
    );
    assert!(!out.join("run.yaml").exists(), "a tagged config trained");
    let rep = write(
        &dir,
        "tagged-rep.yaml",
        &SMALL_REPRODUCE.replace("threads: 1", "threads: !t 1"),
    );
    refused_quickly(
        &["eval", rep.to_str().unwrap(), "--policy", "builtin"],
        &["tagged-rep.yaml", "!t", "threads"],
    );
}

#[test]
fn a_checkpoint_that_is_not_a_regular_file_is_refused_before_reading() {
    let dir = scratch("zero-ckpt");
    let run = write(&dir, "run.yaml", SMALL_TRAIN);
    // `pherl eval` of a policy file that is a symlink to an endless device.
    let ck = dir.join("ck");
    std::fs::create_dir_all(&ck).unwrap();
    std::os::unix::fs::symlink("/dev/zero", ck.join("best.safetensors")).unwrap();
    refused_quickly(
        &[
            "eval",
            run.to_str().unwrap(),
            "--policy",
            "perl",
            "--checkpoint",
            ck.to_str().unwrap(),
        ],
        &["best.safetensors", "not a regular file"],
    );
    // A resume from such a checkpoint.
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/zero", out.join("checkpoint.safetensors")).unwrap();
    refused_quickly(
        &[
            "train",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["checkpoint.safetensors", "not a regular file"],
    );
}

//! `pherl sweep` end to end: every cell runs and the summary names the best; a rerun
//! recomputes nothing; a sweep killed midway resumes without recomputing a finished
//! cell and ends with the same tables as an uninterrupted run; bad sweep files get one
//! error naming the field. (The Ray path: python/tests/test_sweep_ray.py.)

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

fn bin() -> PathBuf {
    std::env::var_os("PHERL_BIN")
        .map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pherl")), PathBuf::from)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pherl-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sweep(args: &[&Path]) -> Output {
    Command::new(bin())
        .arg("sweep")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The sweep tests' base config (shared with python/tests/test_sweep_ray.py): PERL (a
/// short TD3 training) and builtin on a small intersection.
const BASE: &str = include_str!("data/sweep-base.yaml");

fn write_sweep(dir: &Path, evaporations: &str) -> PathBuf {
    std::fs::write(dir.join("base.yaml"), BASE).unwrap();
    let file = dir.join("sweep.yaml");
    std::fs::write(
        &file,
        format!(
            "base: base.yaml\naxes:\n  - key: scenarios.*.scenario.pheromone.evaporation\n    \
             values: {evaporations}\n  - key: scenarios.intersection.scenario.pheromone.diffusion\n    \
             range: {{from: 0.25, to: 0.75, count: 2}}\n\
             report: {{metrics: [simulation_time, mean_travel_time]}}\n"
        ),
    )
    .unwrap();
    file
}

fn cells(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out.join("cells"))
        .map(|r| r.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

fn finished(out: &Path) -> Vec<PathBuf> {
    cells(out)
        .into_iter()
        .filter(|c| c.join("cell.json").is_file())
        .collect()
}

fn mtime(p: &Path) -> SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

#[test]
fn a_sweep_runs_every_cell_summarises_and_a_rerun_recomputes_nothing() {
    let dir = scratch("run");
    let file = write_sweep(&dir, "[0.25, 0.75]");
    let out = dir.join("out");
    let stdout = ok(&sweep(&[&file, Path::new("--out"), &out]));
    assert!(
        stdout.contains("4 cells (4 computed now, 0 finished before)"),
        "{stdout}"
    );
    assert_eq!(finished(&out).len(), 4);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "cell,evaporation,diffusion,scenario,profile,method,metric,mean,ci95_lo,ci95_hi,n"
    );
    // 4 cells × 2 methods × 2 metrics, every one over 2 seeds × 2 trials.
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 16);
    for r in &rows {
        assert_eq!(r[10], "4", "{r:?}");
        let (m, lo, hi): (f64, f64, f64) = (
            r[7].parse().unwrap(),
            r[8].parse().unwrap(),
            r[9].parse().unwrap(),
        );
        assert!(lo <= m && m <= hi, "{r:?}");
    }
    // The pheromone parameters do not act on builtin: one value in every cell.
    let builtin: Vec<&str> = rows
        .iter()
        .filter(|r| r[5] == "builtin" && r[6] == "simulation_time")
        .map(|r| r[7])
        .collect();
    assert!(builtin.windows(2).all(|w| w[0] == w[1]), "{builtin:?}");
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("## intersection (perl, aligned)"), "{md}");
    // PERL's training sees the pheromone parameters: every cell trained other weights
    // (its greedy policy may still act alike after so short a training).
    let mut weights: Vec<Vec<u8>> = cells(&out)
        .iter()
        .map(|c| {
            std::fs::read(
                c.join("profiles/aligned/checkpoints/intersection/perl/checkpoint.safetensors"),
            )
            .unwrap()
        })
        .collect();
    weights.sort();
    weights.dedup();
    assert_eq!(weights.len(), 4, "cells trained the same weights");
    assert!(
        md.contains("**Best:** intersection (perl, aligned): "),
        "{md}"
    );
    assert!(
        md.contains("**Best:** intersection (builtin, aligned): every cell gives simulation_time"),
        "builtin's line: {md}"
    );
    // Each metric against each axis, per method: 2 × 2 × 2 plots.
    let plots = std::fs::read_dir(out.join("plots")).unwrap().count();
    assert_eq!(plots, 8);
    assert!(
        out.join("plots/intersection-aligned-perl-mean_travel_time-vs-diffusion.svg")
            .is_file()
    );

    let before: Vec<SystemTime> = cells(&out)
        .iter()
        .map(|c| mtime(&c.join("results.csv")))
        .collect();
    let again = ok(&sweep(&[&file, Path::new("--out"), &out]));
    assert!(
        again.contains("4 cells (0 computed now, 4 finished before)"),
        "{again}"
    );
    let after: Vec<SystemTime> = cells(&out)
        .iter()
        .map(|c| mtime(&c.join("results.csv")))
        .collect();
    assert_eq!(before, after, "a finished cell was rewritten");
    assert_eq!(std::fs::read_to_string(out.join("sweep.csv")).unwrap(), csv);

    // A new axis value adds cells and reuses the old ones.
    let file = write_sweep(&dir, "[0.25, 0.75, 0.5]");
    let more = ok(&sweep(&[&file, Path::new("--out"), &out]));
    assert!(
        more.contains("6 cells (2 computed now, 4 finished before)"),
        "{more}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sweep_killed_midway_recomputes_no_finished_cell() {
    let dir = scratch("kill");
    let file = write_sweep(&dir, "[0.25, 0.5, 0.75]");
    let (killed, straight) = (dir.join("killed"), dir.join("straight"));
    // One cell at a time; killed (SIGKILL) once the first cell has finished, before the last.
    let mut child = Command::new(bin())
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&killed)
        .args(["--jobs", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while finished(&killed).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no cell finished in 120 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    assert!(
        !child.wait().unwrap().success(),
        "the sweep ended before the kill"
    );
    let done = finished(&killed);
    assert!(
        !done.is_empty() && done.len() < 6,
        "{} cells finished",
        done.len()
    );
    let stamps: Vec<(SystemTime, SystemTime)> = done
        .iter()
        .map(|c| (mtime(&c.join("results.csv")), mtime(&c.join("cell.json"))))
        .collect();
    let resumed = ok(&sweep(&[&file, Path::new("--out"), &killed]));
    let expect = format!(
        "6 cells ({} computed now, {} finished before)",
        6 - done.len(),
        done.len()
    );
    assert!(resumed.contains(&expect), "{expect}: {resumed}");
    let after: Vec<(SystemTime, SystemTime)> = done
        .iter()
        .map(|c| (mtime(&c.join("results.csv")), mtime(&c.join("cell.json"))))
        .collect();
    assert_eq!(
        stamps, after,
        "a cell finished before the kill was recomputed"
    );
    ok(&sweep(&[&file, Path::new("--out"), &straight]));
    for f in ["sweep.csv", "sweep.md", "plan.json"] {
        assert_eq!(
            std::fs::read(killed.join(f)).unwrap(),
            std::fs::read(straight.join(f)).unwrap(),
            "{f} differs between the killed-and-resumed sweep and a straight one"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_sweep_files_get_one_error_naming_the_field() {
    let dir = scratch("bad");
    std::fs::write(dir.join("base.yaml"), BASE).unwrap();
    let cases = [
        (
            "axes:\n  - {key: scenarios.*.scenario.pheromone.evaporaton, values: [0.5]}\n",
            "axis 1 (`scenarios.*.scenario.pheromone.evaporaton`) = 0.5: the base config with this override is invalid: unknown field `evaporaton`, expected one of",
        ),
        (
            "axes:\n  - {key: scenarios.highway.learn.total_steps, values: [5]}\n",
            "`scenarios.highway` matches no element of the list (it has `intersection`, or `*` for all)",
        ),
        (
            "axes:\n  - {key: seeds, values: []}\n",
            "axes[0].values = [], but must be at least one value",
        ),
        ("axes: []\n", "axes = [], but must be at least one axis"),
        (
            "axes:\n  - {key: threads, values: [1, 2]}\n",
            "the sweep sets those in every cell",
        ),
        (
            "axes:\n  - {key: seeds, values: [[0]]}\nreport: {best_by: speed}\n",
            "report.best_by = speed, but must be one of simulation_time,",
        ),
    ];
    for (k, (body, want)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{k}.yaml"));
        std::fs::write(&file, format!("base: base.yaml\n{body}")).unwrap();
        let out = sweep(&[&file, Path::new("--out"), &dir.join(format!("out{k}"))]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{body}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(
            err.contains(&format!("bad{k}.yaml")),
            "names the file: {err}"
        );
        assert!(
            !dir.join(format!("out{k}")).exists(),
            "nothing written for a bad sweep"
        );
    }
    let file = dir.join("noout.yaml");
    std::fs::write(
        &file,
        "base: base.yaml\naxes:\n  - {key: seeds, values: [[0]]}\n",
    )
    .unwrap();
    let out = sweep(&[&file]);
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("no output folder: give --out DIR or `output:`")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

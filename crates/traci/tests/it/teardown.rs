//! SUMO never outlives pherl: a process that runs an episode over TraCI (this test binary
//! again, running [`child_episode`]) is killed mid-episode (SIGKILL; SIGINT as Ctrl-C
//! sends it), and no `sumo` it started survives (`/proc` scanned for processes whose
//! parent it was or whose command line holds its unique port).
//!
//! Mid-episode, SUMO also ends by itself when the connection closes. The case that only
//! the parent-death signal covers is pherl dying while SUMO still waits for its clients
//! (start-up): the child asks for two clients, so SUMO waits for the second one however
//! long; without `PR_SET_PDEATHSIG` that SUMO survives (checked by removing it).

use crate::common::*;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use pherl_traci::process::free_port;
use pherl_traci::{Sumo, SumoOptions};

const CHILD_CFG: &str = "PHERL_TRACI_CHILD_CFG";
const CHILD_PORT: &str = "PHERL_TRACI_CHILD_PORT";
const CHILD_CLIENTS: &str = "PHERL_TRACI_CHILD_CLIENTS";

/// The killed process's work: an episode stepped slowly until it is killed. Run only by
/// [`killed`] (ignored, and without its environment it does nothing).
#[test]
#[ignore = "the child process of teardown::killed_*"]
fn child_episode() {
    let (Some(cfg), Some(port)) = (std::env::var_os(CHILD_CFG), std::env::var_os(CHILD_PORT))
    else {
        return;
    };
    let mut o = SumoOptions::new(cfg);
    o.ports = vec![port.to_str().unwrap().parse().unwrap()];
    if let Some(n) = std::env::var_os(CHILD_CLIENTS) {
        // SUMO waits for the second client: Sumo::start blocks in getVersion.
        o.num_clients = n.to_str().unwrap().parse().unwrap();
    }
    let mut sumo = Sumo::start(&o).unwrap();
    sumo.simulation_step(0.0).unwrap();
    println!("SUMO_PID {}", sumo.pid());
    let end = Instant::now() + Duration::from_secs(60);
    while Instant::now() < end {
        sumo.simulation_step(0.0).unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `/proc/PID/status`'s field `key`.
fn status_field(pid: u32, key: &str) -> Option<String> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find_map(|l| {
        l.strip_prefix(key)
            .map(|v| v.trim_start_matches(':').trim().to_string())
    })
}

/// Live (not zombie) processes whose parent is `parent` or whose command line holds
/// `--remote-port PORT`.
fn survivors(parent: u32, port: u16) -> Vec<(u32, String)> {
    let needle = format!("--remote-port\0{port}\0");
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let cmdline = String::from_utf8_lossy(&cmdline).into_owned();
        let state = status_field(pid, "State").unwrap_or_default();
        if state.starts_with('Z') || state.is_empty() {
            continue;
        }
        let ppid = status_field(pid, "PPid").and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(parent) || cmdline.contains(&needle) {
            out.push((pid, cmdline.replace('\0', " ")));
        }
    }
    out
}

/// The pid of the live `sumo` whose command line holds `--remote-port PORT`.
fn sumo_on(port: u16) -> Option<u32> {
    let needle = format!("--remote-port\0{port}\0");
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid = e.file_name().to_str()?.parse::<u32>().ok()?;
        let c = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
        String::from_utf8_lossy(&c).contains(&needle).then_some(pid)
    })
}

/// Kills (`sig`) a child running an episode, once SUMO runs (`clients` 1: mid-episode;
/// 2: while SUMO waits for its second client), and checks that SUMO is gone.
fn killed(case: &str, sig: i32, clients: u32) {
    let dir = scratch(&format!("teardown-{case}"));
    let (_, opts) = exported(&highway(2, 40), 0, &dir);
    let port = free_port().unwrap();
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    // The child takes SIGINT as Ctrl-C sends it whatever this process inherited: a shell
    // without job control starts its background jobs with SIGINT ignored, and an ignored
    // signal stays ignored across exec (the test then measured the shell, not pherl).
    // SAFETY: signal(2) between fork and exec, async-signal-safe.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let mut child = cmd
        .args([
            "--ignored",
            "--exact",
            "teardown::child_episode",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_CFG, &opts.config)
        .env(CHILD_PORT, port.to_string())
        .env(CHILD_CLIENTS, clients.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id();
    let out = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            // libtest's `test NAME ... ` precedes it on the line.
            if let Some((_, p)) = line.split_once("SUMO_PID ") {
                let _ = tx.send(p.trim().parse::<u32>().ok());
            }
        }
    });
    let sumo_pid = if clients == 1 {
        match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(Some(p)) => p,
            other => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("the child never reported a running SUMO: {other:?}");
            }
        }
    } else {
        let end = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(p) = sumo_on(port) {
                // Let the child connect and wait in getVersion.
                std::thread::sleep(Duration::from_millis(500));
                break p;
            }
            if Instant::now() >= end {
                let _ = child.kill();
                let _ = child.wait();
                panic!("no SUMO on port {port}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    // Before: SUMO runs, as the child's child, on the child's port.
    let before = survivors(pid, port);
    assert!(
        before
            .iter()
            .any(|(p, c)| *p == sumo_pid && c.contains("sumo")),
        "SUMO {sumo_pid} of child {pid} not found: {before:?}"
    );
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0);
    let status = child.wait().unwrap();
    assert!(!status.success(), "{status}");
    let end = Instant::now() + Duration::from_secs(10);
    let mut left = survivors(pid, port);
    while !left.is_empty() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(50));
        left = survivors(pid, port);
    }
    assert!(
        left.is_empty(),
        "{case}: SUMO outlived its killed parent: {left:?}"
    );
}

#[test]
fn killed_with_sigkill_mid_episode_leaves_no_sumo() {
    killed("sigkill", libc::SIGKILL, 1);
}

#[test]
fn killed_with_sigint_mid_episode_leaves_no_sumo() {
    killed("sigint", libc::SIGINT, 1);
}

#[test]
fn killed_while_sumo_waits_for_clients_leaves_no_sumo() {
    killed("starting", libc::SIGKILL, 2);
}

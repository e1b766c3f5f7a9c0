//! Bad situations against real SUMO: a refused command, a port already taken, SUMO
//! crashing or hanging mid-run, a missing config. Each is a clear error, none hangs.

use crate::common::*;

use std::net::TcpListener;
use std::time::{Duration, Instant};

use pherl_traci::process::free_port;
use pherl_traci::{Sumo, SumoOptions, TraciError};

#[test]
fn an_unknown_vehicle_is_refused_with_sumos_message() {
    let dir = scratch("refused");
    let (_, opts) = exported(&highway(2, 2), 0, &dir);
    let mut sumo = Sumo::start(&opts).unwrap();
    let e = sumo.set_speed("nobody", 3.0).unwrap_err();
    assert!(matches!(e, TraciError::Refused { .. }), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("vehicle.setSpeed") && m.contains("nobody"),
        "{m}"
    );
    // The connection is still good.
    sumo.simulation_step(0.0).unwrap();
}

#[test]
fn a_taken_port_is_refused_or_replaced() {
    let dir = scratch("port");
    let (_, mut opts) = exported(&highway(2, 2), 0, &dir);
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    opts.ports = vec![port];
    let e = Sumo::start(&opts).unwrap_err();
    assert!(
        matches!(e, TraciError::PortTaken { port: p, .. } if p == port),
        "{e}"
    );
    assert!(e.to_string().contains(&port.to_string()), "{e}");
    // With a second port to try, the second is used.
    let free = free_port().unwrap();
    opts.ports = vec![port, free];
    let mut sumo = Sumo::start(&opts).unwrap();
    assert_eq!(sumo.port(), free);
    sumo.simulation_step(0.0).unwrap();
}

#[cfg(target_os = "linux")]
fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a child we started.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0);
}

#[cfg(target_os = "linux")]
#[test]
fn sumo_crashing_mid_run_is_an_error_naming_it() {
    let dir = scratch("crash");
    let (_, opts) = exported(&highway(2, 4), 0, &dir);
    let mut sumo = Sumo::start(&opts).unwrap();
    for _ in 0..3 {
        sumo.simulation_step(0.0).unwrap();
    }
    signal(sumo.pid(), libc::SIGKILL);
    let t = Instant::now();
    let e = sumo.simulation_step(0.0).unwrap_err();
    assert!(t.elapsed() < Duration::from_secs(10));
    assert!(matches!(e, TraciError::Closed { .. }), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("simulationStep")
            && m.contains("SUMO closed the connection")
            && m.contains("signal: 9"),
        "{m}"
    );
    // Later commands fail the same way, at once.
    let e = sumo.time().unwrap_err();
    assert!(e.to_string().contains("simulation.getTime"), "{e}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_hung_sumo_times_out() {
    let dir = scratch("hang");
    let (_, mut opts) = exported(&highway(2, 4), 0, &dir);
    opts.timeout = Duration::from_secs(1);
    let mut sumo = Sumo::start(&opts).unwrap();
    sumo.simulation_step(0.0).unwrap();
    signal(sumo.pid(), libc::SIGSTOP);
    let t = Instant::now();
    let e = sumo.simulation_step(0.0).unwrap_err();
    let took = t.elapsed();
    assert!(
        took >= Duration::from_millis(900) && took < Duration::from_secs(5),
        "{took:?}"
    );
    assert!(matches!(e, TraciError::Timeout { .. }), "{e}");
    assert!(e.to_string().contains("simulationStep"), "{e}");
    // Drop kills the stopped process (SIGKILL works on a stopped one) and reaps it.
    let pid = sumo.pid();
    drop(sumo);
    assert!(
        !std::path::Path::new(&format!("/proc/{pid}")).exists(),
        "sumo {pid} survived Drop"
    );
}

#[test]
fn a_bad_config_or_a_missing_sumo_is_a_clear_error() {
    let dir = scratch("bad-config");
    let e = Sumo::start(&SumoOptions::new(dir.join("none.sumocfg"))).unwrap_err();
    assert!(e.to_string().contains("no SUMO config at"), "{e}");
    // A config SUMO cannot load: it exits, the error carries its message.
    let cfg = dir.join("bad.sumocfg");
    std::fs::write(
        &cfg,
        "<configuration><input><net-file value=\"missing.net.xml\"/></input></configuration>",
    )
    .unwrap();
    let mut o = SumoOptions::new(&cfg);
    o.connect_deadline = Duration::from_secs(20);
    let e = Sumo::start(&o).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, TraciError::Start { .. }), "{m}");
    assert!(
        m.contains("exited while starting") && m.contains("missing.net.xml"),
        "{m}"
    );
    let mut o = SumoOptions::new(&cfg);
    o.sumo = Some(dir.join("no-sumo-here"));
    let e = Sumo::start(&o).unwrap_err();
    assert!(e.to_string().contains("pip install eclipse-sumo"), "{e}");
}

#[cfg(target_os = "linux")]
#[test]
fn the_program_itself_runs_not_the_pypi_wrapper() {
    // The `sumo` on PATH from `pip install eclipse-sumo` is a Python script that runs the
    // program as its own child; killing the script would leave SUMO running.
    let found = pherl_sumo::tools::find("sumo", None).unwrap();
    let real = pherl_traci::process::real_sumo(&found);
    let head = std::fs::read(&real).unwrap();
    assert!(!head.starts_with(b"#!"), "{} is a script", real.display());
    let dir = scratch("real-program");
    let (_, opts) = exported(&highway(2, 2), 0, &dir);
    let sumo = Sumo::start(&opts).unwrap();
    let exe = std::fs::read_link(format!("/proc/{}/exe", sumo.pid())).unwrap();
    assert_eq!(exe.file_name().unwrap(), "sumo", "{}", exe.display());
}

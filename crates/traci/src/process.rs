//! Running SUMO for pherl: [`Sumo::start`] starts `sumo -c CFG --remote-port P --seed S
//! --num-clients 1` on a free loopback port, connects with retries up to a deadline,
//! checks the TraCI API version and hands out the [`Client`]; the process never outlives
//! its [`Sumo`] nor pherl.
//!
//! - `sumo` is found as the rest of pherl finds it ([`pherl_sumo::tools::find`]: an
//!   explicit path, `PATH`, `$SUMO_HOME/bin`); missing, the error says how to install it.
//!   The `sumo` that `pip install eclipse-sumo` puts on `PATH` is a Python script that
//!   runs the real program as *its* child: killing the script would leave SUMO running,
//!   so [`real_sumo`] runs the program itself (`$SUMO_HOME/bin/sumo`, or the one of the
//!   script's Python package).
//! - Port taken: an explicit port that something else listens on is refused before SUMO
//!   starts ([`TraciError::PortTaken`]); a port chosen by the OS that SUMO still finds
//!   taken (another program took it in between) is replaced by the next one.
//! - Teardown: [`Sumo::close`] asks SUMO to end (its outputs are written) and waits;
//!   `Drop` kills and reaps it. On Linux the child also gets `PR_SET_PDEATHSIG`
//!   (`SIGKILL`) before `exec`, so it dies when pherl does, however pherl dies
//!   (`SIGKILL`, a panic that aborts, Ctrl-C). The signal follows the *thread* that
//!   started SUMO: start it on a thread that lives as long as the [`Sumo`] (the main
//!   thread, a pool worker), as a thread's end kills it too. SUMO leads a process group of
//!   its own: Ctrl-C on a terminal reaches pherl only, and pherl's end ends SUMO.
//! - SUMO ending mid-run: the next command fails with [`TraciError::Closed`], which adds
//!   SUMO's exit status and the end of its output.

use std::io::Read;
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::client::Client;
use crate::error::{Result, TraciError};

/// How to run SUMO.
#[derive(Clone, Debug)]
pub struct SumoOptions {
    /// The `sumo` binary (a file, or a folder holding it); `None`: `PATH`, then
    /// `$SUMO_HOME/bin`.
    pub sumo: Option<PathBuf>,
    /// The `.sumocfg` to run.
    pub config: PathBuf,
    /// SUMO's random seed (`--seed`; taken modulo 2³¹-1, SUMO's seed is an int).
    pub seed: u64,
    /// Ports to try in order; empty: free loopback ports chosen by the OS (up to
    /// [`SumoOptions::PORT_TRIES`]).
    pub ports: Vec<u16>,
    /// `--num-clients`: 1, pherl alone (the default); more, SUMO waits for the other
    /// TraCI clients to connect before it answers pherl.
    pub num_clients: u32,
    /// More arguments for `sumo`.
    pub extra_args: Vec<String>,
    /// How long to wait for SUMO to load and accept the connection.
    pub connect_deadline: Duration,
    /// The timeout of every socket read and write once connected.
    pub timeout: Duration,
}

impl SumoOptions {
    /// How many OS-chosen ports are tried before giving up.
    pub const PORT_TRIES: usize = 5;

    /// Options for `config` with the defaults: `sumo` from `PATH`, seed 0, an OS-chosen
    /// port, 60 s to connect, 60 s per reply.
    pub fn new(config: impl Into<PathBuf>) -> SumoOptions {
        SumoOptions {
            sumo: None,
            config: config.into(),
            seed: 0,
            ports: Vec::new(),
            num_clients: 1,
            extra_args: Vec::new(),
            connect_deadline: Duration::from_secs(60),
            timeout: Duration::from_secs(60),
        }
    }
}

/// The last few KB of SUMO's stdout and stderr.
#[derive(Default)]
struct Tail(String);

const TAIL: usize = 4000;

impl Tail {
    fn push(&mut self, s: &str) {
        self.0.push_str(s);
        if self.0.len() > 2 * TAIL {
            let mut cut = self.0.len() - TAIL;
            while !self.0.is_char_boundary(cut) {
                cut += 1;
            }
            self.0.drain(..cut);
        }
    }
}

fn capture(mut r: impl Read + Send + 'static, tail: Arc<Mutex<Tail>>) {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = r.read(&mut buf) {
            if n == 0 {
                break;
            }
            if let Ok(mut t) = tail.lock() {
                t.push(&String::from_utf8_lossy(&buf[..n]));
            }
        }
    });
}

/// The child and what it printed, shared with the client's close detail.
struct Proc {
    child: Mutex<Child>,
    tail: Arc<Mutex<Tail>>,
    pid: u32,
}

impl Proc {
    fn output(&self) -> String {
        let t = self.tail.lock().map(|t| t.0.clone()).unwrap_or_default();
        let t = t.trim();
        let mut start = t.len().saturating_sub(1500);
        while !t.is_char_boundary(start) {
            start += 1;
        }
        t[start..].to_string()
    }

    /// The exit status, waiting up to `wait` for it.
    fn exited(&self, wait: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + wait;
        loop {
            if let Ok(mut c) = self.child.lock()
                && let Ok(Some(s)) = c.try_wait()
            {
                return Some(s);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// What is known of SUMO's end, for [`TraciError::Closed`].
    fn detail(&self) -> String {
        let status = match self.exited(Duration::from_secs(2)) {
            Some(s) => format!("sumo (pid {}) ended: {s}", self.pid),
            None => format!("sumo (pid {}) is still running", self.pid),
        };
        // Let the reader threads catch the last lines.
        std::thread::sleep(Duration::from_millis(50));
        let out = self.output();
        if out.is_empty() {
            format!(": {status}")
        } else {
            format!(": {status}; its last output:\n{out}")
        }
    }

    fn kill(&self) {
        if let Ok(mut c) = self.child.lock() {
            if matches!(c.try_wait(), Ok(None)) {
                kill_group(self.pid);
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

/// A running SUMO with its TraCI connection. Dereferences to the [`Client`].
pub struct Sumo {
    client: Client,
    proc: Arc<Proc>,
    port: u16,
    version: String,
}

impl std::fmt::Debug for Sumo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sumo")
            .field("pid", &self.proc.pid)
            .field("port", &self.port)
            .field("version", &self.version)
            .finish_non_exhaustive()
    }
}

impl std::ops::Deref for Sumo {
    type Target = Client;
    fn deref(&self) -> &Client {
        &self.client
    }
}

impl std::ops::DerefMut for Sumo {
    fn deref_mut(&mut self) -> &mut Client {
        &mut self.client
    }
}

/// A free loopback port (the OS's choice; free when asked, not reserved).
pub fn free_port() -> Result<u16> {
    TcpListener::bind((Ipv4Addr::LOCALHOST, 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|source| TraciError::Io {
            command: "choosing a free port".into(),
            source,
        })
}

/// Whether SUMO's output says it could not listen on its port.
fn says_port_taken(output: &str) -> bool {
    let o = output.to_ascii_lowercase();
    o.contains("address already in use") || o.contains("unable to create listening socket")
}

impl Sumo {
    /// Starts SUMO as `opts` says and connects to it.
    pub fn start(opts: &SumoOptions) -> Result<Sumo> {
        let sumo = pherl_sumo::tools::find("sumo", opts.sumo.as_deref())
            .map_err(|e| TraciError::SumoMissing(e.to_string()))?;
        let sumo = real_sumo(&sumo);
        if !opts.config.is_file() {
            return Err(TraciError::Start {
                command: sumo.display().to_string(),
                detail: format!("no SUMO config at {}", opts.config.display()),
            });
        }
        let explicit = !opts.ports.is_empty();
        let tries = if explicit {
            opts.ports.len()
        } else {
            SumoOptions::PORT_TRIES
        };
        let mut last = None;
        for k in 0..tries {
            let port = if explicit {
                let p = opts.ports[k];
                // Refused before SUMO starts: SUMO would fail, or pherl would talk to the
                // program that listens there.
                if TcpListener::bind((Ipv4Addr::LOCALHOST, p)).is_err() {
                    last = Some(TraciError::PortTaken {
                        port: p,
                        output: "another program listens there".into(),
                    });
                    continue;
                }
                p
            } else {
                free_port()?
            };
            match Sumo::start_on(&sumo, opts, port) {
                Err(e @ TraciError::PortTaken { .. }) => last = Some(e),
                other => return other,
            }
        }
        Err(last.unwrap_or_else(|| TraciError::Start {
            command: sumo.display().to_string(),
            detail: "no port to try".into(),
        }))
    }

    fn start_on(sumo: &Path, opts: &SumoOptions, port: u16) -> Result<Sumo> {
        let config = std::path::absolute(&opts.config).unwrap_or_else(|_| opts.config.clone());
        let dir = config
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let seed = (opts.seed % (i32::MAX as u64)).to_string();
        let port_s = port.to_string();
        let clients = opts.num_clients.max(1).to_string();
        let mut args: Vec<&str> = vec![
            "-c",
            config.to_str().unwrap_or_default(),
            "--remote-port",
            &port_s,
            "--seed",
            &seed,
            "--num-clients",
            &clients,
            "--no-step-log",
            "true",
        ];
        args.extend(opts.extra_args.iter().map(String::as_str));
        let command = format!("{} {}", sumo.display(), args.join(" "));
        let start_err = |detail: String| TraciError::Start {
            command: command.clone(),
            detail,
        };
        if config.to_str().is_none() {
            return Err(start_err(format!(
                "the config path {} is not UTF-8",
                config.display()
            )));
        }
        let mut cmd = Command::new(sumo);
        cmd.args(&args)
            .current_dir(&dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if std::env::var_os("SUMO_HOME").is_none()
            && let Some(bin) = sumo.parent()
            && bin.file_name().is_some_and(|n| n == "bin")
            && let Some(home) = bin.parent()
        {
            // What the PyPI wrapper would set.
            cmd.env("SUMO_HOME", home);
        }
        die_with_parent(&mut cmd);
        let mut child = cmd
            .spawn()
            .map_err(|e| start_err(format!("cannot run it: {e}")))?;
        let tail = Arc::new(Mutex::new(Tail::default()));
        if let Some(o) = child.stdout.take() {
            capture(o, tail.clone());
        }
        if let Some(e) = child.stderr.take() {
            capture(e, tail.clone());
        }
        let proc = Arc::new(Proc {
            pid: child.id(),
            child: Mutex::new(child),
            tail,
        });
        // From here every error path kills and reaps the child.
        let guard = KillOnDrop(Some(proc.clone()));
        let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
        let deadline = Instant::now() + opts.connect_deadline;
        let ended = |proc: &Proc, s: ExitStatus| {
            std::thread::sleep(Duration::from_millis(50));
            let out = proc.output();
            if says_port_taken(&out) {
                TraciError::PortTaken { port, output: out }
            } else {
                start_err(format!(
                    "sumo exited while starting ({s}); its output:\n{out}"
                ))
            }
        };
        let stream = loop {
            if let Some(s) = proc.exited(Duration::ZERO) {
                return Err(ended(&proc, s));
            }
            if let Ok(s) = TcpStream::connect_timeout(&addr, Duration::from_millis(500)) {
                break s;
            }
            if Instant::now() >= deadline {
                return Err(start_err(format!(
                    "sumo did not accept a connection on port {port} within {:?}; its output:\n{}",
                    opts.connect_deadline,
                    proc.output()
                )));
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        // SUMO accepts the connection first and answers once it has loaded the network
        // and the demand: the first reply may take up to the connect deadline.
        let left = deadline.saturating_duration_since(Instant::now());
        let mut client = Client::new(stream, left.max(opts.timeout))?;
        let version = match client.check_version() {
            Ok(v) => v,
            Err(e) => {
                // SUMO quit while loading (bad input), or could not listen and pherl
                // reached the program that took the port instead.
                if let Some(s) = proc.exited(Duration::from_millis(500)) {
                    return Err(ended(&proc, s));
                }
                return Err(e);
            }
        };
        client.set_timeout(opts.timeout)?;
        let p = proc.clone();
        client.set_close_detail(Box::new(move || p.detail()));
        std::mem::forget(guard);
        Ok(Sumo {
            client,
            proc,
            port,
            version,
        })
    }

    /// SUMO's process id.
    pub fn pid(&self) -> u32 {
        self.proc.pid
    }

    /// The remote port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// SUMO's version string (`getVersion`).
    pub fn version(&self) -> &str {
        &self.version
    }

    /// The end of SUMO's output so far.
    pub fn output(&self) -> String {
        self.proc.output()
    }

    /// Ends the run: `close` (SUMO writes its outputs and exits), then waits up to 30 s
    /// for the process (then kills it). Returns its exit status.
    pub fn close(mut self) -> Result<ExitStatus> {
        let r = self.client.close();
        let status = self.proc.exited(Duration::from_secs(30));
        self.proc.kill();
        r?;
        match status {
            Some(s) => Ok(s),
            None => Err(TraciError::Start {
                command: "close".into(),
                detail: format!(
                    "sumo (pid {}) did not exit within 30 s of `close`: killed",
                    self.proc.pid
                ),
            }),
        }
    }
}

impl Drop for Sumo {
    fn drop(&mut self) {
        self.proc.kill();
    }
}

/// The program to run for `found`: itself, unless it is a script (the PyPI wrapper),
/// then `$SUMO_HOME/bin/sumo`, else `bin/sumo` of the `sumo` package of the script's
/// Python; the script itself when neither is found.
pub fn real_sumo(found: &Path) -> PathBuf {
    let is_script = |p: &Path| {
        let mut head = [0u8; 2];
        std::fs::File::open(p)
            .and_then(|mut f| f.read_exact(&mut head))
            .map(|()| &head == b"#!")
            .unwrap_or(false)
    };
    if !is_script(found) {
        return found.to_path_buf();
    }
    let binary = |p: PathBuf| p.is_file() && !is_script(&p);
    if let Some(home) = std::env::var_os("SUMO_HOME") {
        let p = PathBuf::from(home).join("bin").join("sumo");
        if binary(p.clone()) {
            return p;
        }
    }
    // `#!/path/python3` or `#!/usr/bin/env python3`.
    let first = std::fs::read_to_string(found)
        .ok()
        .and_then(|t| {
            t.lines()
                .next()
                .map(|l| l.trim_start_matches("#!").to_string())
        })
        .unwrap_or_default();
    let words: Vec<&str> = first.split_whitespace().collect();
    let (prog, pre): (&str, &[&str]) = match words.as_slice() {
        [env, rest @ ..] if env.ends_with("/env") && !rest.is_empty() => (rest[0], &rest[1..]),
        [p, rest @ ..] => (p, rest),
        [] => return found.to_path_buf(),
    };
    let out = Command::new(prog)
        .args(pre)
        .args([
            "-c",
            "import os, sumo; print(os.path.join(os.path.dirname(sumo.__file__), 'bin', 'sumo'))",
        ])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output();
    if let Ok(o) = out
        && o.status.success()
    {
        let p = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
        if binary(p.clone()) {
            return p;
        }
    }
    found.to_path_buf()
}

/// Kills the child if start-up fails half-way.
struct KillOnDrop(Option<Arc<Proc>>);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            p.kill();
        }
    }
}

/// On Linux: the child leads a process group of its own (so that `Drop` can kill what
/// it starts in turn, should `sumo` be a wrapper after all) and gets `SIGKILL` when the
/// thread that started it ends (pherl killed, crashed or done); if pherl is already gone
/// when the child gets there, the child stops before `exec`.
#[cfg(target_os = "linux")]
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec and calls only setpgid,
    // prctl and getppid, all async-signal-safe; it allocates nothing.
    let parent = unsafe { libc::getpid() };
    unsafe {
        cmd.pre_exec(move || {
            if libc::setpgid(0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::prctl(
                libc::PR_SET_PDEATHSIG,
                libc::SIGKILL as libc::c_ulong,
                0,
                0,
                0,
            ) != 0
            {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                return Err(std::io::Error::other("pherl ended before sumo started"));
            }
            Ok(())
        });
    }
}

/// Elsewhere only `Drop` and [`Sumo::close`] end SUMO.
#[cfg(not(target_os = "linux"))]
fn die_with_parent(_cmd: &mut Command) {}

/// `SIGKILL` to the process group that SUMO leads.
#[cfg(target_os = "linux")]
fn kill_group(pid: u32) {
    if let Ok(pid) = libc::pid_t::try_from(pid) {
        // SAFETY: killpg(2) on the group our child leads (it is not reaped yet, so the
        // id is not reused).
        unsafe {
            libc::killpg(pid, libc::SIGKILL);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn kill_group(_pid: u32) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tail_keeps_the_end() {
        let mut t = Tail::default();
        for _ in 0..100 {
            t.push(&"é".repeat(100));
        }
        assert!(t.0.len() <= 2 * TAIL && t.0.len() >= TAIL);
        t.push("end");
        assert!(t.0.ends_with("end"));
    }

    #[test]
    fn port_taken_is_recognised() {
        assert!(says_port_taken(
            "Error: tcpip::Socket::accept() Unable to create listening socket: Address already in use"
        ));
        assert!(!says_port_taken("Error: Could not load net"));
    }

    #[test]
    fn a_missing_sumo_says_how_to_install() {
        let mut o = SumoOptions::new("x.sumocfg");
        o.sumo = Some(PathBuf::from("/nonexistent/sumo"));
        let e = Sumo::start(&o).unwrap_err();
        assert!(matches!(e, TraciError::SumoMissing(_)), "{e}");
        assert!(e.to_string().contains("pip install"), "{e}");
    }
}

//! One process per output folder: `pherl train` and `pherl reproduce` hold an advisory
//! lock on `OUT/.pherl.lock` while they write there, so a second process on the same
//! `--out` stops at once with an error naming the first, instead of colliding with it on
//! a shared temporary file.
//!
//! The lock is the OS's (`flock(2)`, through libc: std's `File::try_lock` needs Rust 1.89,
//! and raising the workspace's `rust-version` to it turns on newer clippy lints across
//! every crate): it is released when the process ends however it ends, kill -9
//! included, so a stale lock file never blocks the next run. The file holds the holder's
//! pid and command, for the message; where it cannot be written (a full disk), the lock
//! file this call created is removed again, so no empty one is left behind.
//!
//! Holding the lock, the process is the only pherl writing into the folder, so it then
//! removes the temporary files that killed runs left there
//! ([`pherl_util::remove_stale_temp_files`]).

use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::Path;

/// The lock file's name inside an output folder.
pub const LOCK_FILE: &str = ".pherl.lock";

/// Held while a process writes into its output folder; dropping it releases the lock.
#[derive(Debug)]
pub struct OutLock {
    _file: File,
}

/// Creates `dir` if needed and takes its lock, or fails naming the process holding it.
pub fn lock_out_dir(dir: &Path, what: &str) -> Result<OutLock> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let path = dir.join(LOCK_FILE);
    let existed = path.exists();
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("cannot open the lock file {}", path.display()))?;
    match try_lock(&file) {
        Ok(true) => {}
        Ok(false) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            bail!(
                "output folder {} is in use by another pherl process ({}); wait for it to \
                 finish or choose another --out",
                dir.display(),
                if holder.is_empty() {
                    "it is starting".to_string()
                } else {
                    holder.to_string()
                }
            );
        }
        Err(e) => {
            return Err(e).with_context(|| format!("cannot lock {}", path.display()));
        }
    }
    let me = format!("pid {}, pherl {what}", std::process::id());
    let written = file
        .set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| file.write_all(me.as_bytes()));
    if let Err(e) = written {
        if !existed {
            let _ = std::fs::remove_file(&path);
        }
        return Err(e).with_context(|| format!("cannot write the lock file {}", path.display()));
    }
    pherl_util::remove_stale_temp_files(dir).with_context(|| {
        format!(
            "cannot remove the temporary files of killed runs in {}",
            dir.display()
        )
    })?;
    Ok(OutLock { _file: file })
}

/// Takes an exclusive advisory lock without waiting: `Ok(false)` if another process holds
/// it.
#[cfg(unix)]
fn try_lock(file: &File) -> std::io::Result<bool> {
    use std::os::fd::AsRawFd;
    // SAFETY: flock on a file descriptor this function borrows for the call's duration.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.kind() == std::io::ErrorKind::WouldBlock {
        Ok(false)
    } else {
        Err(e)
    }
}

/// Elsewhere there is no lock (pherl's supported platform is Linux).
#[cfg(not(unix))]
fn try_lock(_: &File) -> std::io::Result<bool> {
    Ok(true)
}

//! One process per output folder: `pherl train` and `pherl reproduce` hold an advisory
//! lock on `OUT/.pherl.lock` while they write there, so a second process on the same
//! `--out` stops at once with an error naming the first, instead of colliding with it on
//! a shared temporary file.
//!
//! The lock is the OS's (`flock` on Linux, via `std::fs::File::try_lock`): it is released
//! when the process ends however it ends, kill -9 included, so a stale lock file never
//! blocks the next run. The file holds the holder's pid and command, for the message.

use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions, TryLockError};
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
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("cannot open the lock file {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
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
        Err(TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("cannot lock {}", path.display()));
        }
    }
    let me = format!("pid {}, pherl {what}", std::process::id());
    file.set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| file.write_all(me.as_bytes()))
        .with_context(|| format!("cannot write the lock file {}", path.display()))?;
    Ok(OutLock { _file: file })
}

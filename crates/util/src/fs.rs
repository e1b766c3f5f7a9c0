//! Atomic, durable file writes: one durability policy for the whole workspace.
//!
//! The policy, in order:
//! 1. write the content to a temporary file **in the target's folder** (same file
//!    system, so the rename is atomic), named `.{stem}.tmp-{pid}-{n}.{extension}` so
//!    that concurrent writers never share one;
//! 2. `fsync` the temporary file (its data is on disk before its name is);
//! 3. rename it over the target (readers see the old file or the new one, whole);
//! 4. `fsync` the folder, so that the rename itself survives a power cut (best effort:
//!    where a folder cannot be opened, as on Windows, this step is skipped).
//!
//! On any error the temporary file is removed and the target is untouched. Parent
//! folders are not created (callers that want them create them first).
//!
//! A process killed between steps 1 and 3 (kill -9, power cut) cannot remove its
//! temporary file; [`remove_stale_temp_files`] removes those of processes that are gone,
//! and the command line calls it on every output folder it locks.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary path beside `path` for one write: `.{stem}.tmp-{pid}-{n}.{extension}`,
/// keeping the extension (plot backends pick the image format by it).
fn temp_path(path: &Path) -> PathBuf {
    let part = |s: Option<&std::ffi::OsStr>| s.map(|s| s.to_string_lossy().into_owned());
    let stem = part(path.file_stem()).unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut name = format!(".{stem}.tmp-{}-{n}", std::process::id());
    if let Some(ext) = part(path.extension()) {
        name = format!("{name}.{ext}");
    }
    path.with_file_name(name)
}

/// The pid of `name` if it is a temporary file's name as [`temp_path`] makes them:
/// `.{stem}.tmp-{pid}-{n}` with an optional `.{extension}`.
fn temp_file_pid(name: &str) -> Option<u32> {
    let at = name.strip_prefix('.')?.rfind(".tmp-")? + 1;
    let rest = &name[at + ".tmp-".len()..];
    let (pid, rest) = rest.split_once('-')?;
    let n_end = rest.find('.').unwrap_or(rest.len());
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(pid) && digits(&rest[..n_end]) && n_end != rest.len().saturating_sub(1))
        .then(|| pid.parse().ok())
        .flatten()
}

/// Whether process `pid` may still be running: on Linux, whether `/proc/{pid}` exists;
/// where there is no `/proc`, always (nothing is removed there).
fn may_be_running(pid: u32) -> bool {
    pid == std::process::id()
        || !Path::new("/proc/self").exists()
        || Path::new(&format!("/proc/{pid}")).exists()
}

/// How deep [`remove_stale_temp_files`] looks below the folder it is given: pherl's
/// deepest output is a sweep cell's `cells/{id}/profiles/{profile}/runs/{scenario}/{method}/`,
/// seven levels down.
pub const STALE_TEMP_DEPTH: usize = 8;

/// Removes, in `dir` and its subfolders up to [`STALE_TEMP_DEPTH`] levels down (symlinks
/// are not followed), the temporary files of [`atomic_write`] left by processes that are
/// gone (killed between writing and renaming); a temporary file of a running process is
/// kept. Returns how many were removed. Call it only on a folder no other process writes
/// into (the command line holds the folder's lock).
pub fn remove_stale_temp_files(dir: &Path) -> io::Result<usize> {
    let mut removed = 0;
    let mut todo = vec![(dir.to_path_buf(), 0)];
    while let Some((d, depth)) = todo.pop() {
        for entry in std::fs::read_dir(&d)? {
            let entry = entry?;
            let kind = entry.file_type()?;
            if kind.is_dir() {
                if depth < STALE_TEMP_DEPTH {
                    todo.push((entry.path(), depth + 1));
                }
            } else if kind.is_file()
                && let Some(pid) = temp_file_pid(&entry.file_name().to_string_lossy())
                && !may_be_running(pid)
            {
                std::fs::remove_file(entry.path())?;
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// Writes `bytes` to `path` atomically and durably (see the module docs).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    atomic_write_with(
        path,
        |tmp| {
            let mut f = File::create(tmp)?;
            f.write_all(bytes)
        },
        |e| e,
    )
}

/// Like [`atomic_write`], for content that a library writes to a path itself (a plot
/// backend): `write` creates and fills the temporary file it is given, then the policy
/// continues (fsync, rename, fsync of the folder). I/O errors of those steps become `E`
/// through `io_error`; an error of `write` is returned as it is.
pub fn atomic_write_with<E>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
    io_error: impl Fn(io::Error) -> E,
) -> Result<(), E> {
    let tmp = temp_path(path);
    let result = write(&tmp).and_then(|()| finish(&tmp, path).map_err(&io_error));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Steps 2–4 of the policy for a written temporary file.
fn finish(tmp: &Path, path: &Path) -> io::Result<()> {
    File::options().write(true).open(tmp)?.sync_all()?;
    std::fs::rename(tmp, path)?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Ok(d) = File::open(dir.unwrap_or(Path::new("."))) {
        let _ = d.sync_all(); // best effort: some platforms cannot sync a folder
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pherl-util-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn the_temporary_file_is_hidden_beside_the_target_with_its_extension() {
        let t = temp_path(Path::new("out/plot.png"));
        assert_eq!(t.parent(), Some(Path::new("out")));
        let name = t.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with(".plot.tmp-") && name.ends_with(".png"),
            "{name}"
        );
        assert_ne!(
            temp_path(Path::new("out/plot.png")),
            t,
            "one name per write"
        );
    }

    #[test]
    fn writes_replaces_and_leaves_no_temp_file() {
        let d = scratch("write");
        let p = d.join("a.txt");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(entries(&d), ["a.txt"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_removes_the_temp_file() {
        let d = scratch("fail");
        let p = d.join("a.txt");
        atomic_write(&p, b"old").unwrap();
        let r: Result<(), String> = atomic_write_with(
            &p,
            |tmp| {
                std::fs::write(tmp, b"half").unwrap();
                Err("the writer failed".to_string())
            },
            |e| e.to_string(),
        );
        assert_eq!(r.unwrap_err(), "the writer failed");
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(entries(&d), ["a.txt"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn temp_names_are_recognised_and_only_theirs() {
        for target in [
            "out/plot.png",
            "out/report",
            "out/a.b.csv",
            "checkpoint.safetensors",
        ] {
            let t = temp_path(Path::new(target));
            let name = t.file_name().unwrap().to_string_lossy().into_owned();
            assert_eq!(temp_file_pid(&name), Some(std::process::id()), "{name}");
        }
        for name in [
            "results.csv",
            "notes.tmp-1-2.txt",
            ".a.tmp-x-1.csv",
            ".a.tmp-1-.csv",
            ".a.tmp-1-2.",
            ".tmp-1-2",
        ] {
            assert_eq!(temp_file_pid(name), None, "{name}");
        }
    }

    #[test]
    fn stale_temp_files_are_removed_live_ones_and_others_kept() {
        let d = scratch("stale");
        std::fs::create_dir_all(d.join("runs")).unwrap();
        // A process that has ended.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let me = std::process::id();
        for name in [
            format!(".a.tmp-{dead}-0.csv"),
            format!("runs/.b.tmp-{dead}-4"),
            format!(".c.tmp-{me}-1.csv"),
            "results.csv".to_string(),
        ] {
            std::fs::write(d.join(name), b"x").unwrap();
        }
        // Deeper than pherl writes: not looked at.
        let deep = (0..=STALE_TEMP_DEPTH).fold(d.clone(), |p, i| p.join(format!("d{i}")));
        std::fs::create_dir_all(&deep).unwrap();
        std::fs::write(deep.join(format!(".z.tmp-{dead}-0")), b"x").unwrap();
        assert_eq!(remove_stale_temp_files(&d).unwrap(), 2);
        assert_eq!(entries(&deep).len(), 1);
        std::fs::remove_dir_all(d.join("d0")).unwrap();
        assert_eq!(
            entries(&d),
            [
                format!(".c.tmp-{me}-1.csv"),
                "results.csv".into(),
                "runs".into()
            ]
        );
        assert!(entries(&d.join("runs")).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_folder_is_an_error_not_a_new_folder() {
        let d = scratch("missing");
        let e = atomic_write(&d.join("no/such/a.txt"), b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(!d.join("no").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }
}

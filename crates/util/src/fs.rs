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
    fn a_missing_folder_is_an_error_not_a_new_folder() {
        let d = scratch("missing");
        let e = atomic_write(&d.join("no/such/a.txt"), b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(!d.join("no").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }
}

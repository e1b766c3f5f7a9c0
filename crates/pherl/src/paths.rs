//! Which files a command reads and which it writes: an output that is one of the inputs,
//! or the same file as another output, is refused before anything runs (`replay run.ndjson
//! --html run.ndjson` would replace the recording with its page).

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// `(flag or what it is, path)` of each file a command reads, or of each it writes (each
/// command's `Args::files`).
pub type Files<'a> = Vec<(&'a str, &'a Path)>;

/// `(flag, path)` of an optional file flag that was given.
pub fn opt<'a>(flag: &'a str, p: &'a Option<PathBuf>) -> Option<(&'a str, &'a Path)> {
    p.as_deref().map(|p| (flag, p))
}

/// The file `p` names, as an absolute path with links resolved: itself where it exists,
/// else its folder's resolved path joined with its name; `None` where even the folder
/// cannot be resolved (the command's own error reports that path).
fn identity(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Some(c);
    }
    let name = p.file_name()?;
    folder_of(p).canonicalize().ok().map(|d| d.join(name))
}

/// The folder a file path lies in (`.` for a bare name).
fn folder_of(p: &Path) -> &Path {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Refuses an output file path that cannot be written: a folder, or a file in a folder
/// that does not exist, naming the flag.
pub fn check_output_file(flag: &str, path: &Path) -> Result<()> {
    if path.is_dir() {
        bail!(
            "{flag} {}: a folder; name the file to write in it",
            path.display()
        );
    }
    let dir = folder_of(path);
    if !dir.is_dir() {
        bail!(
            "{flag} {}: its folder {} does not exist",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Refuses an output (`(flag, path)`) that is the same file as an input or as an earlier
/// output, naming both flags.
pub fn refuse_overwriting(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<()> {
    let ins: Vec<_> = inputs.iter().map(|(f, p)| (*f, identity(p))).collect();
    let mut outs: Vec<(&str, Option<PathBuf>)> = Vec::new();
    for (flag, path) in outputs {
        let id = identity(path);
        if let Some(id) = &id {
            for (what, other) in ins.iter().chain(&outs) {
                if other.as_ref() == Some(id) {
                    bail!(
                        "{flag} {}: the same file as {what}; writing it would destroy that \
                         file, so name another",
                        path.display()
                    );
                }
            }
        }
        outs.push((flag, id));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_file_by_any_spelling_is_refused() {
        let dir = std::env::temp_dir().join(format!("pherl-paths-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let input = dir.join("run.ndjson");
        std::fs::write(&input, "x").unwrap();
        let other = dir.join("sub/../run.ndjson");
        let e = refuse_overwriting(&[("the recording", &input)], &[("--html", &other)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--html") && e.contains("the same file as the recording"),
            "{e}"
        );
        // Two outputs that do not exist yet, spelled differently.
        let (a, b) = (dir.join("out.xml"), dir.join("sub/../out.xml"));
        let e = refuse_overwriting(&[], &[("--tripinfo", &a), ("--fcd", &b)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--fcd") && e.contains("the same file as --tripinfo"),
            "{e}"
        );
        // Distinct files pass.
        let c = dir.join("page.html");
        refuse_overwriting(
            &[("the recording", &input)],
            &[("--html", &c), ("--fcd", &a)],
        )
        .unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

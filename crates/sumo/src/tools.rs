//! Finding and running SUMO's programs. A program is taken from an explicit path, else
//! from `PATH`, else from `$SUMO_HOME/bin`; a missing program is a clear error
//! ([`SumoError::ToolMissing`]) that says how to install SUMO.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Result, SumoError};

/// Locates `tool` (`sumo`, `netconvert`): `explicit` if given (a file, or a folder
/// holding it), else on `PATH`, else in `$SUMO_HOME/bin`.
pub fn find(tool: &str, explicit: Option<&Path>) -> Result<PathBuf> {
    let mut tried = Vec::new();
    if let Some(p) = explicit {
        let cand = if p.is_dir() {
            p.join(tool)
        } else {
            p.to_path_buf()
        };
        if cand.is_file() {
            return Ok(absolute(cand));
        }
        return Err(SumoError::ToolMissing {
            tool: tool.into(),
            tried: format!(" at {}", cand.display()),
        });
    }
    if let Some(path) = std::env::var_os("PATH") {
        for dir in std::env::split_paths(&path) {
            let cand = dir.join(tool);
            if cand.is_file() {
                return Ok(absolute(cand));
            }
        }
        tried.push("PATH".to_string());
    }
    if let Some(home) = std::env::var_os("SUMO_HOME") {
        let cand = PathBuf::from(home).join("bin").join(tool);
        if cand.is_file() {
            return Ok(absolute(cand));
        }
        tried.push(cand.display().to_string());
    }
    Err(SumoError::ToolMissing {
        tool: tool.into(),
        tried: if tried.is_empty() {
            String::new()
        } else {
            format!(" (looked in {})", tried.join(", "))
        },
    })
}

/// `p` from the root: the programs run in per-seed folders ([`run`]'s `dir`), where a
/// path relative to the caller's folder (`--sumo tools/sumo`) names nothing.
fn absolute(p: PathBuf) -> PathBuf {
    std::path::absolute(&p).unwrap_or(p)
}

/// `netconvert` next to a given `sumo` binary if there is one, else [`find`].
pub fn find_netconvert(sumo: Option<&Path>) -> Result<PathBuf> {
    if let Some(s) = sumo {
        let dir = if s.is_dir() { Some(s) } else { s.parent() };
        if let Some(d) = dir {
            let cand = d.join("netconvert");
            if cand.is_file() {
                return Ok(absolute(cand));
            }
        }
    }
    find("netconvert", None)
}

/// Runs `program args…` in `dir`; a non-zero exit is [`SumoError::ToolFailed`] with the
/// end of its output. Returns stdout + stderr.
pub fn run(program: &Path, args: &[&str], dir: &Path) -> Result<String> {
    let out = Command::new(program)
        .args(args)
        .current_dir(dir)
        .output()
        .map_err(|e| SumoError::io(program, e))?;
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    if !out.status.success() {
        let tail: String = {
            let t = text.trim_end();
            let start = t.len().saturating_sub(2000);
            let start = (start..t.len())
                .find(|&i| t.is_char_boundary(i))
                .unwrap_or(t.len());
            t[start..].to_string()
        };
        return Err(SumoError::ToolFailed {
            command: format!("{} {}", program.display(), args.join(" ")),
            status: out.status.to_string(),
            output: tail,
        });
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_explicit_relative_path_comes_back_absolute() {
        // Tests run in the crate's folder, where `src/tools.rs` is a file: as `--sumo
        // src/tools.rs` it must still name that file from a per-seed folder.
        let p = find("sumo", Some(Path::new("src/tools.rs"))).unwrap();
        assert!(
            p.is_absolute() && p.ends_with("src/tools.rs"),
            "{}",
            p.display()
        );
        let dir = find_netconvert(Some(Path::new("src/tools.rs")));
        // No netconvert beside it: PATH or SUMO_HOME decide, absolute either way.
        if let Ok(n) = dir {
            assert!(n.is_absolute(), "{}", n.display());
        }
    }
}

//! Writing results: every file is written atomically and durably (`pherl_util::fs`: a
//! temp file beside it, fsync, rename, fsync of the folder), so a killed run leaves the
//! old file or the new one, never half of one.
//! Also a minimal CSV writer (RFC 4180 quoting) and JSON helpers.

use crate::error::{ExperimentError, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Writes `bytes` to `path` atomically and durably (`pherl_util::atomic_write`),
/// creating parent folders.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    pherl_util::atomic_write(path, bytes).map_err(|e| ExperimentError::io(path, e))
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| ExperimentError::Corrupt {
        path: path.into(),
        reason: format!("cannot serialise: {e}"),
    })?;
    atomic_write(path, text.as_bytes())
}

/// Reads JSON written by [`write_json`].
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| ExperimentError::Corrupt {
        path: path.into(),
        reason: e.to_string(),
    })
}

/// Rows of a CSV file, built in memory and written atomically.
#[derive(Debug, Clone, Default)]
pub struct Csv {
    text: String,
}

impl Csv {
    /// A CSV with a header row.
    pub fn new<S: AsRef<str>>(header: &[S]) -> Self {
        let mut c = Csv::default();
        c.row(header);
        c
    }

    /// Appends one row.
    pub fn row<S: AsRef<str>>(&mut self, cells: &[S]) {
        let line: Vec<String> = cells.iter().map(|c| quote(c.as_ref())).collect();
        self.text.push_str(&line.join(","));
        self.text.push('\n');
    }

    /// The text so far.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        atomic_write(path, self.text.as_bytes())
    }
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A number for CSV: shortest round-trip form, empty for `None`.
pub fn num(x: Option<f64>) -> String {
    x.map(|v| format!("{v}")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = std::env::temp_dir().join(format!("pherl-exp-out-{}", std::process::id()));
        let p = dir.join("sub/a.txt");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "two");
        let names: Vec<_> = std::fs::read_dir(dir.join("sub")).unwrap().collect();
        assert_eq!(names.len(), 1);
        write_json(&dir.join("x.json"), &vec![1.5, 2.0]).unwrap();
        assert_eq!(
            read_json::<Vec<f64>>(&dir.join("x.json")).unwrap(),
            vec![1.5, 2.0]
        );
        assert!(read_json::<Vec<f64>>(&p).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn csv_quotes_when_needed() {
        let mut c = Csv::new(&["a", "b"]);
        c.row(&["x,y", "say \"hi\""]);
        assert_eq!(c.as_str(), "a,b\n\"x,y\",\"say \"\"hi\"\"\"\n");
        assert_eq!(num(Some(0.5)), "0.5");
        assert_eq!(num(None), "");
    }
}

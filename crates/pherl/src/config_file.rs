//! Reading YAML files into typed configs with one clear error naming the file.

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads and parses `path` as YAML into `T` (unknown keys are errors where `T` says so).
pub fn read_yaml<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config file {}", path.display()))?;
    serde_saphyr::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Writes `value` as YAML to `path` atomically and durably (`pherl_util::atomic_write`:
/// temp file beside it, fsync, rename, fsync of the folder), so a crash leaves the old
/// file or the new one, never half of one.
pub fn write_yaml_atomic<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_saphyr::to_string(value)
        .map_err(|e| anyhow::anyhow!("cannot serialise {}: {e}", path.display()))?;
    pherl_util::atomic_write(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

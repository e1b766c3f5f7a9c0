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

/// Writes `value` as YAML to `path` atomically (a temporary file in the same folder, then
/// a rename), so a crash leaves the old file or the new one, never half of one.
pub fn write_yaml_atomic<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_saphyr::to_string(value)
        .map_err(|e| anyhow::anyhow!("cannot serialise {}: {e}", path.display()))?;
    let tmp = path.with_extension("yaml.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

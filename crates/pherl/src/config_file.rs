//! Reading YAML config files: once, bounded in size, from a regular file or a pipe, parsed
//! with YAML 1.2 booleans only, into typed configs with one clear error naming the file.
//! The other text inputs (recordings, network and SUMO files) are read the same way, at
//! their own bound ([`read_data_text`]).
//!
//! Every subcommand reads its config through [`read_config_text`], so a character device
//! (`/dev/zero`), a directory or a socket is refused before a byte is read, a file over
//! [`MAX_CONFIG_BYTES`] is refused without reading it whole, and a pipe (`<(cat f.yaml)`,
//! `/dev/stdin`) works because the text is read exactly once. A named FIFO nobody writes
//! to reads as empty instead of blocking forever (it is opened non-blocking).
//!
//! Booleans: only `true`/`false` (any case YAML 1.2 allows) are booleans. YAML 1.1's
//! `yes`/`no`/`on`/`off`/`y`/`n` are refused for a boolean key (serde-saphyr's
//! `strict_booleans`), so `in_reward: off` is an error naming the key, never a silent
//! `false` (or, where a string is allowed, a string).
//!
//! Tags: a tag the reader does not know (`lanes: !foo 3`) is an error naming the tag,
//! with the line that holds the key (serde-saphyr's `reject_unsupported_tags`), never
//! dropped; YAML's own (`!!int`, `!!str`, ...) are allowed.

use anyhow::{Context, Result, bail};
use serde::de::DeserializeOwned;
use std::io::Read;
use std::path::Path;

/// The largest config file read (bytes); shipped configs are a few KiB.
pub const MAX_CONFIG_BYTES: u64 = 8 * 1024 * 1024;

/// The YAML options every config is parsed with (see the module doc): the env's, so that
/// every reader of pherl's configs agrees.
pub use pherl_env::yaml_options;

/// The largest recording or SUMO file read (bytes): a recording of a 100 km road over a
/// whole episode is 17 MB, a city's `.net.xml` some hundred MB.
pub const MAX_DATA_BYTES: u64 = 1 << 30;

/// Reads `path` as UTF-8 text, once: a regular file of at most [`MAX_CONFIG_BYTES`] or a
/// pipe yielding at most that much; anything else is refused.
pub fn read_config_text(path: &Path) -> Result<String> {
    read_text_bounded(path, "config file", MAX_CONFIG_BYTES)
}

/// [`read_config_text`] for the other inputs (`what`: "recording", "network", ...), up to
/// [`MAX_DATA_BYTES`]: `pherl replay /dev/zero` is refused at once instead of reading
/// until the machine runs out of memory.
pub fn read_data_text(path: &Path, what: &str) -> Result<String> {
    read_text_bounded(path, what, MAX_DATA_BYTES)
}

fn read_text_bounded(path: &Path, what: &str, max: u64) -> Result<String> {
    let cannot = || format!("cannot read {what} {}", path.display());
    let meta = std::fs::metadata(path).with_context(cannot)?;
    let kind = meta.file_type();
    let is_pipe = is_fifo(&kind);
    if !kind.is_file() && !is_pipe {
        let is = if kind.is_dir() {
            "a folder"
        } else {
            "a device or socket"
        };
        bail!(
            "cannot read {what} {}: it is {is}, not a regular file",
            path.display()
        );
    }
    if kind.is_file() && meta.len() > max {
        bail!(
            "{what} {} is {} bytes; at most {max} bytes are read",
            path.display(),
            meta.len(),
        );
    }
    let file = open(path, is_pipe).with_context(cannot)?;
    let mut bytes = Vec::new();
    read_bounded(file, max, &mut bytes).with_context(cannot)?;
    if bytes.len() as u64 > max {
        bail!(
            "{what} {} holds more than {max} bytes, the most that is read",
            path.display(),
        );
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{what} {} is not UTF-8 text (invalid byte at offset {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })
}

/// Parses `text` (read from `origin`) as YAML into `T` with [`yaml_options`].
pub fn parse_yaml<T: DeserializeOwned>(text: &str, origin: &Path) -> Result<T> {
    serde_saphyr::from_str_with_options(text, yaml_options())
        .map_err(|e| anyhow::anyhow!("{}: {e}", origin.display()))
}

/// Reads and parses `path` as YAML into `T` (unknown keys are errors where `T` says so).
pub fn read_yaml<T: DeserializeOwned>(path: &Path) -> Result<T> {
    parse_yaml(&read_config_text(path)?, path)
}

#[cfg(unix)]
fn is_fifo(kind: &std::fs::FileType) -> bool {
    std::os::unix::fs::FileTypeExt::is_fifo(kind)
}

#[cfg(not(unix))]
fn is_fifo(_: &std::fs::FileType) -> bool {
    false
}

/// Opens `path`; a pipe non-blocking, so a FIFO without a writer reads as empty.
fn open(path: &Path, is_pipe: bool) -> std::io::Result<std::fs::File> {
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    if is_pipe {
        std::os::unix::fs::OpenOptionsExt::custom_flags(&mut opts, libc::O_NONBLOCK);
    }
    #[cfg(not(unix))]
    let _ = is_pipe;
    opts.open(path)
}

/// Reads at most `max + 1` bytes; on a non-blocking pipe whose writer has not written yet,
/// waits (the writer closing its end ends the read).
fn read_bounded(file: std::fs::File, max: u64, out: &mut Vec<u8>) -> std::io::Result<()> {
    let mut limited = file.take(max + 1);
    let mut buf = [0u8; 64 * 1024];
    loop {
        match limited.read(&mut buf) {
            Ok(0) => return Ok(()),
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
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

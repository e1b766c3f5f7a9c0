//! pherl-util: the helpers every pherl crate shares, one per job, on `std` alone.
//!
//! - [`fs`]: [`atomic_write`], the one way pherl writes a file (temp file beside it,
//!   fsync, rename, fsync of the folder), so a crash leaves the old file or the new one,
//!   never half of one, and the new one survives a power cut once the call returned.
//! - [`progress`]: the [`Progress`] callback that long jobs (training, evaluation,
//!   reproduction) report to; the command line implements it (bars, lines), libraries
//!   only call it, so no library depends on a terminal crate.
//!
//! It depends on no other crate, so any crate may use it without changing the shape of
//! the dependency graph. Seeds are not here: they are part of the env API
//! (`pherl_env_api::seed`).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod fs;
pub mod progress;

pub use fs::{atomic_write, atomic_write_with, remove_stale_temp_files};
pub use progress::{NoProgress, Progress};

//! The integration tests of `pherl-traci`, against real SUMO (1.28 from PyPI, as
//! `scripts/test` installs it), in one test binary (`it`) as the repository does it.
//! They fail, never skip, when SUMO is missing.
//!
//! One file's tests: `cargo test -p pherl-traci --test it <file>::`.

mod common;

mod episode;
mod failures;
#[cfg(target_os = "linux")]
mod teardown;
mod world;

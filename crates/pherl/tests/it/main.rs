//! The integration tests of `pherl`, one module per former test file, in one test
//! binary (`it`): each test binary re-instantiates the generic code it uses at the test
//! profile's opt-level and links the whole dependency tree, so one binary pays that once
//! instead of once per file. A test that installs a `#[global_allocator]` keeps its own
//! binary (`tests/*.rs`).
//!
//! One file's tests: `cargo test -p pherl --test it <file>::`.

mod bad_inputs;
mod cli;
mod hostile;
mod kill_soak;
mod merge;
mod networks_vs_sumo;
mod signals;
mod sumo_cli;
mod sweep;

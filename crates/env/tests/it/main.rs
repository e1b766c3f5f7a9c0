//! The integration tests of `pherl-env`, one module per former test file, in one test
//! binary (`it`): each test binary re-instantiates the generic code it uses at the test
//! profile's opt-level and links the whole dependency tree, so one binary pays that once
//! instead of once per file. A test that installs a `#[global_allocator]` keeps its own
//! binary (`tests/*.rs`).
//!
//! One file's tests: `cargo test -p pherl-env --test it <file>::`.

mod common;

mod contract;
mod determinism;
mod ego;
mod highway;
mod junction;
#[path = "../support/signal_grid.rs"]
mod signal_grid;
mod signals;

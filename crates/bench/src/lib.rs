//! pherl-bench: the benchmark cases and timing harnesses, kept out of the libraries'
//! public APIs (as bevy keeps its `benches/`).
//!
//! - [`sim`]: simulator vehicle-updates per second (`pherl bench sim`, `benches/sim_step.rs`).
//! - [`env`]: environment agent-steps per second of a random policy, single and
//!   vectorised (`pherl bench env`, `benches/env_step.rs`).
//! - [`learn`]: the learners' SGD updates per second on 1 and 2 threads (`pherl bench
//!   learn`, `benches/learn.rs`), through the hooks that `pherl-learn` exposes under its
//!   `bench` feature.
//!
//! The command line and the criterion benches use the same cases, so their numbers
//! describe the same work.

#![warn(missing_docs)]

pub mod env;
pub mod learn;
pub mod sim;

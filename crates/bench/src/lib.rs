//! pherl-bench: the benchmark cases and timing harnesses, kept out of the libraries'
//! public APIs (as bevy keeps its `benches/`).
//!
//! - [`sim`]: simulator vehicle-updates per second (`pherl bench sim`, `benches/sim_step.rs`).
//! - [`env`]: environment agent-steps per second of a random policy, single and
//!   vectorised (`pherl bench env`, `benches/env_step.rs`).
//! - `benches/learn.rs`: the learners' SGD hot paths, through the hooks that
//!   `pherl-learn` exposes under its `bench` feature.
//!
//! The command line and the criterion benches use the same cases, so their numbers
//! describe the same work.

#![warn(missing_docs)]

pub mod env;
pub mod sim;

//! pherl-traci: SUMO in the loop. A TraCI client ([`client`], over the byte encoding of
//! [`wire`]), the SUMO process that serves it ([`process`]), and an exported pherl
//! episode stepped through it under SUMO's own models with every vehicle's state
//! mirrored each step ([`episode`]).
//!
//! It does not export scenarios (that is `pherl-sumo`'s [`pherl_sumo::export`]) and holds
//! no environment: it speaks to SUMO, starts it and stops it.
//!
//! # Why our own client, not `traci-rs`
//!
//! `traci-rs` 0.2.0 (crates.io, Fundació i2CAT) covers most of TraCI's domains (about
//! 7 000 lines, no dependencies), but: it is licensed EPL-2.0, a weak copyleft that the
//! workspace's `MIT OR Apache-2.0` would have to carry as an exception; its socket has no
//! read or write timeout, so a hung or stopped SUMO hangs the client (pherl needs a clear
//! error instead); and it is a young 0.x crate of one organisation. pherl needs about
//! twenty commands, so this crate writes them over `std::net` alone (about 1 000 lines
//! with tests, nothing new to build): every read and write has a timeout, every error
//! names its command, and the byte encoding is tested against bytes derived by hand from
//! the protocol (SUMO's Python `traci` package is the reference).
//!
//! # Example
//!
//! ```no_run
//! use pherl_traci::{Sumo, SumoOptions};
//! let mut sumo = Sumo::start(&SumoOptions::new("run/highway.sumocfg"))?;
//! sumo.subscribe_departed_arrived()?;
//! while sumo.min_expected()? > 0 {
//!     for s in sumo.simulation_step(0.0)? {
//!         // departed and arrived vehicles, subscribed vehicles' states
//!         let _ = s;
//!     }
//! }
//! sumo.close()?;
//! # Ok::<(), pherl_traci::TraciError>(())
//! ```

#![warn(missing_docs)]

pub mod client;
pub mod episode;
pub mod error;
pub mod process;
pub mod wire;
pub mod world;

pub use client::{Client, MIN_API_VERSION, VehicleState};
pub use error::{Result, TraciError};
pub use process::{Sumo, SumoOptions};
pub use wire::{Subscription, Value};
pub use world::{SumoWorld, WorldOptions, sumo_env};

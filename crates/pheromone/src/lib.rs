//! pherl-pheromone: application-agnostic digital pheromones (stigmergy), thesis §4.2.
//!
//! The heart of PERL: a field of one pheromone value in `[-1, 1]` per zone, updated from
//! what agents deposit, evaporating and diffusing along declared edges, read back by agents
//! through perception sets and turned into the `exp(-β·MAD)` reward.
//!
//! What it does:
//! - [`ZoneGraph`]: zones (ids, optional labels) and directed diffusion edges
//!   `influencer -> affected`, from code ([`ZoneGraphBuilder`]) or a serde [`GraphSpec`].
//! - [`Field`]: initialisation ([`Init`], §4.2.1), deposition from agent features
//!   ([`FeatureSet`], eq. 4.1, eq. 4.2, eq. 4.3), evaporation (eq. 4.4), diffusion
//!   (eq. 4.5), the update schedule (Algorithm 1 line 12), reset, and a text view (`Display`). An update
//!   allocates nothing.
//! - [`Perception`]: which zones an agent in a zone perceives (§4.2.3), with padding;
//!   [`PerceptionTable`], the same flattened for a step loop.
//! - [`mad_reward`] (§4.2.4; [`mad_reward_fixed`] for a step loop) and the metrics of
//!   §6.3: [`gini`] (eq. 6.4), [`shannon_entropy`] (eq. 6.5), [`RunningMean`],
//!   [`RateOfChange`].
//!
//! What it does not do: it knows nothing of roads, vehicles or learning. Mapping the world
//! to zones (which zone an agent is in, which features it has) and declaring the graph and
//! perception of a scenario is the caller's job (`pherl-env`). It runs no threads.
//!
//! Every fallible call returns [`PheromoneError`]; nothing panics on user input. Every
//! random draw comes from an explicit seed.
//!
//! # Example
//!
//! A 2-lane road cut into 2 segments: zone `l{lane}s{seg}`; the segment ahead influences
//! the one behind (§4.2.6); an agent perceives `[left, own, right]` with missing lanes
//! padded by its own value.
//!
//! ```
//! use pherl_pheromone::*;
//!
//! let mut b = ZoneGraph::builder();
//! let z: Vec<Vec<ZoneId>> = (0..2)
//!     .map(|lane| (0..2).map(|seg| b.zone(format!("l{lane}s{seg}"))).collect())
//!     .collect();
//! for lane in &z {
//!     b.edge(lane[1], lane[0]); // ahead -> behind
//! }
//! let graph = b.build()?;
//!
//! let perception = Perception::from_fn(&graph, 3, PadRule::Own, |zone| {
//!     let (lane, seg) = (zone.index() / 2, zone.index() % 2);
//!     let at = |l: usize| z.get(l).map(|lane| lane[seg]);
//!     [lane.checked_sub(1).and_then(at), Some(zone), at(lane + 1)]
//! })?;
//!
//! let config = FieldConfig { init: Init::Zero, ..FieldConfig::default() }; // j = k = 0.5
//! let mut field = Field::new(graph, config, 7)?;
//!
//! // Two features: speed on [0, 20] m/s and acceleration on [-4, 4] m/s², both positive.
//! let features = FeatureSet::new(vec![
//!     Feature::positive("speed", 0.0, 20.0),
//!     Feature::positive("accel", -4.0, 4.0),
//! ])?;
//! // One agent in l0s1 (zone 1), driving at full speed with zero acceleration:
//! // contribution = (1 + 0) / 2 = 0.5.
//! field.update(Deposits::features(&features, &[1], &[20.0, 0.0]))?;
//! // eq. 4.4: l0s1 = 0.5*0 + 0.5*0.5 = 0.25; eq. 4.5: l0s0 = 0.5*0 + 0.5*0.25 = 0.125.
//! assert!((field.values()[1] - 0.25).abs() < 1e-6);
//! assert!((field.values()[0] - 0.125).abs() < 1e-6);
//!
//! let mut seen = [0.0f32; 3];
//! perception.read(field.values(), ZoneId(0), &mut seen)?; // [pad=own, l0s0, l1s0]
//! assert_eq!(seen, [0.125, 0.125, 0.0]);
//! let reward = mad_reward(&seen, 1.0); // exp(-MAD), §4.2.4
//! assert!(reward > 0.9 && reward < 1.0);
//! println!("{field}");
//! # Ok::<(), PheromoneError>(())
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod error;
pub mod features;
pub mod field;
pub mod graph;
pub mod metrics;
pub mod perception;
pub mod reward;

pub use error::{PheromoneError, Result};
pub use features::{Feature, FeatureSet, Sign, min_max_to_signed, standardize};
pub use field::{Deposits, EmptyZone, Field, FieldConfig, Init, MultiInfluencer};
pub use graph::{EdgeSpec, GraphSpec, ZoneGraph, ZoneGraphBuilder, ZoneId, ZoneRef, ZonesSpec};
pub use metrics::{RateOfChange, RunningMean, field_entropy, field_gini, gini, shannon_entropy};
pub use perception::{PadRule, Perception, PerceptionSpec, PerceptionTable, RowSpec};
pub use reward::{mad, mad_reward, mad_reward_fixed};

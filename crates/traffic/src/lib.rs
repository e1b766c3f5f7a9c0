//! pherl-traffic: a native microscopic traffic simulator in the spirit of SUMO.
//!
//! Networks of edges, lanes and junctions ([`Network`]) with right of way per link and
//! static, actuated and delay-based traffic lights as SUMO describes and runs them
//! ([`signals`]; their detectors where SUMO places them); vehicles in a structure
//! of arrays; Krauss and IDM car-following ([`models`]); commanded and built-in (LC2013)
//! lane changing ([`models::lc2013`]); built-in right of way and commanded `Yield`/`Go` at
//! junctions with a rule-based safety layer ([`junction`]); routing by free-flow time
//! ([`Router`]); teleports of stuck vehicles; blockages; insertion; SUMO-tripinfo-like
//! records. Deterministic: one seeded ChaCha8 RNG, explicit
//! iteration order, no allocation per step.
//!
//! It knows nothing of pheromones or reinforcement learning: the `env` crate drives it.
//!
//! # Example
//!
//! ```
//! use pherl_traffic::*;
//!
//! // Highway of §6.4.1: 3 lanes, 1000 m, 20 m/s, a blockage on lane 1 from t = 10 s.
//! let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
//! let road = net.builtin_routes()[0].clone();
//! let lane1 = net.lane_id(road[0], 1).unwrap();
//! let mut demand = Demand::new();
//! let route = demand.add_route(road);
//! for lane in 0..3 {
//!     demand.add_flow(Departure { lane, speed: 10.0, ..Departure::new(0.0, route) }, 5, 2.0);
//! }
//! let config = SimConfig {
//!     lane_change_model: LaneChangeModel::Commanded,
//!     blockages: vec![Blockage { lane: lane1, start: 800.0, length: 200.0, from: 10.0, until: None }],
//!     ..SimConfig::default()
//! };
//! let mut sim = Simulation::new(net, demand, config).unwrap();
//! while !sim.all_arrived() && sim.time() < 3600.0 {
//!     // The env reads every running vehicle and commands it (here: keep left of lane 1).
//!     let ids: Vec<VehicleId> = sim.running_vehicles().collect();
//!     for id in ids {
//!         let view = sim.vehicle(id).unwrap();
//!         if view.lane_index == 1 && sim.can_change_lane(id, LaneChange::Left) {
//!             sim.command_lane_change(id, LaneChange::Left).unwrap();
//!         }
//!     }
//!     sim.step();
//! }
//! assert!(sim.all_arrived());
//! let trip = sim.trip(VehicleId(0)).unwrap();
//! assert!(trip.travel_time().unwrap() > 50.0);
//! ```

#![warn(missing_docs)]

pub mod blockage;
pub mod builders;
pub mod error;
pub mod geometry;
mod ids;
pub mod insertion;
pub mod junction;
pub mod models;
pub mod network;
pub mod records;
mod routing;
pub mod signals;
pub mod sim;
mod vehicles;

/// The Krauss model at its old path (`crate::krauss`), now [`models::krauss`].
pub use models::krauss;

pub use blockage::Blockage;
pub use error::{JunctionRefused, LaneChangeRefused, TrafficError};
pub use geometry::{Geometry, LANE_WIDTH, Pose};
pub use ids::{JunctionCommand, LaneChange, VehicleId};
pub use insertion::{BEST_LANE, Demand, Departure, RouteId, VehicleType, VehicleTypeId};
pub use junction::FoeFilter;
pub use models::car_following::CarFollowModel;
pub use network::{
    Connection, ConnectionDesc, ConnectionId, Edge, EdgeDesc, EdgeId, JunctionId, Lane, LaneId,
    Network, NetworkDesc, Node, NodeDesc, NodeId, RightOfWay,
};
pub use records::{PhaseTimes, StepStats, TripRecord};
pub use routing::{Router, fastest_route};
pub use signals::{
    Detectors, LaneSignalParams, LinkState, PhaseDesc, Program, ProgramKind, SignalLink,
    SignalParams, TrafficLightDesc,
};
pub use sim::{
    ConflictEvent, DEFAULT_FOE_VISIBILITY, JunctionApproach, JunctionControl, SimConfig,
    Simulation, VehicleView,
};
pub use vehicles::{LaneChangeModel, VehicleStatus};

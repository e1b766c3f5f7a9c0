//! Error types: build-time validation errors ([`TrafficError`]) and the refusals a
//! command can receive ([`LaneChangeRefused`], [`JunctionRefused`]).

use thiserror::Error;

/// Everything that can be wrong with a network, a demand, a blockage or a config.
///
/// All of these are detected when the [`crate::Network`] or the [`crate::Simulation`] is
/// built, never mid-run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrafficError {
    /// A numeric field is out of its allowed range (or not finite).
    #[error("{field} = {value} is invalid: expected {expected}")]
    InvalidValue {
        /// Which field, e.g. `edge 'e1'.length`.
        field: String,
        /// The offending value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// Two items of the same kind share an id.
    #[error("duplicate {kind} id '{id}'")]
    DuplicateId {
        /// `node` or `edge`.
        kind: &'static str,
        /// The repeated id.
        id: String,
    },
    /// A reference to a node that does not exist.
    #[error("{context}: unknown node '{node}'")]
    UnknownNode {
        /// Where the reference is.
        context: String,
        /// The missing node.
        node: String,
    },
    /// A reference to an edge that does not exist.
    #[error("{context}: unknown edge '{edge}'")]
    UnknownEdge {
        /// Where the reference is.
        context: String,
        /// The missing edge (name or index).
        edge: String,
    },
    /// A lane index that the edge does not have.
    #[error("{context}: lane index {lane} does not exist (edge has {lanes} lanes)")]
    LaneOutOfRange {
        /// Where the reference is.
        context: String,
        /// The requested lane index.
        lane: u32,
        /// How many lanes the edge has.
        lanes: u32,
    },
    /// A traffic light or per-link right-of-way entry that cannot be driven.
    #[error("{field}: {message}")]
    InvalidSignal {
        /// Which field, e.g. `traffic light 'A'.phases[1].state`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A connection whose lanes do not meet at one node.
    #[error("connection {index}: edge '{from}' does not end where edge '{to}' starts")]
    DisjointConnection {
        /// Index of the connection in the description.
        index: usize,
        /// Incoming edge.
        from: String,
        /// Outgoing edge.
        to: String,
    },
    /// A route that is empty.
    #[error("route {route} is empty")]
    EmptyRoute {
        /// Route index.
        route: usize,
    },
    /// A route through two consecutive edges that no connection joins.
    #[error("route {route}: no connection from edge '{from}' to edge '{to}'")]
    UnconnectedRoute {
        /// Route index.
        route: usize,
        /// Edge the route leaves.
        from: String,
        /// Edge the route wants to enter.
        to: String,
    },
    /// A departure or flow refers to a route that was never added.
    #[error("{context}: unknown route {route}")]
    UnknownRoute {
        /// Where the reference is.
        context: String,
        /// Route index.
        route: usize,
    },
    /// A departure or flow refers to a vehicle type that was never added.
    #[error("{context}: unknown vehicle type {vtype}")]
    UnknownVehicleType {
        /// Where the reference is.
        context: String,
        /// Type index.
        vtype: usize,
    },
    /// A lane id (global) that the network does not have, or an internal lane where a
    /// road lane is required.
    #[error("{context}: lane {lane} is not a road lane of this network")]
    UnknownLane {
        /// Where the reference is.
        context: String,
        /// The lane id.
        lane: u32,
    },
    /// A blockage that does not lie within its lane.
    #[error(
        "blockage {index}: stretch [{start}, {end}] m lies outside its lane [0, {lane_length}] m"
    )]
    BlockageOutsideLane {
        /// Blockage index.
        index: usize,
        /// Stretch start (m).
        start: f64,
        /// Stretch end (m).
        end: f64,
        /// Lane length (m).
        lane_length: f64,
    },
    /// Too many items for the id width (u32 / u16).
    #[error("too many {what}: {count} (at most {max})")]
    TooMany {
        /// What overflowed.
        what: &'static str,
        /// How many were given.
        count: usize,
        /// The maximum.
        max: usize,
    },
}

/// Why a lane-change command or query was refused. The vehicle stays in its lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum LaneChangeRefused {
    /// The vehicle is not running (not yet inserted, or arrived).
    #[error("vehicle is not running")]
    NotRunning,
    /// The vehicle's lane-change model is not `Commanded`.
    #[error("vehicle's lane changes are not commanded")]
    NotCommanded,
    /// There is no lane on that side.
    #[error("no lane on that side")]
    NoSuchLane,
    /// The vehicle is inside a junction.
    #[error("vehicle is inside a junction")]
    InJunction,
    /// The vehicle holds right of way at the junction ahead and is committed to its lane.
    #[error("vehicle is committed to the junction ahead")]
    CommittedToJunction,
    /// The target lane is closed by an active blockage beside the vehicle.
    #[error("target lane is blocked beside the vehicle")]
    Blocked,
    /// Not enough gap to the leader on the target lane.
    #[error("unsafe gap to the leader on the target lane")]
    UnsafeLeader,
    /// Not enough gap to the follower on the target lane.
    #[error("unsafe gap to the follower on the target lane")]
    UnsafeFollower,
}

/// Why a junction command or query was refused. The vehicle keeps its previous behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum JunctionRefused {
    /// The vehicle is not running.
    #[error("vehicle is not running")]
    NotRunning,
    /// The vehicle's junction control is not `Commanded`.
    #[error("vehicle's junction behaviour is not commanded")]
    NotCommanded,
    /// The vehicle's lane does not end at a junction on its route.
    #[error("no junction ahead")]
    NoJunctionAhead,
    /// The vehicle is already inside the junction (thesis §5.4.4: yielding there is illegal).
    #[error("vehicle is inside the junction")]
    InsideJunction,
    /// `Yield`: the vehicle cannot stop at the stop line with its comfortable deceleration.
    #[error("vehicle cannot stop comfortably before the stop line")]
    CannotStopComfortably,
}

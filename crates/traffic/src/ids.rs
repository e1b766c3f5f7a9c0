//! The identifiers and commands the simulator's API speaks in: vehicles, lane-change
//! directions and junction commands. A leaf: it imports nothing of the simulator, so
//! every file may name them.

use serde::{Deserialize, Serialize};

/// A vehicle: the index of its departure in the [`Demand`](crate::Demand) (stable for
/// the whole run).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct VehicleId(pub u32);

/// Direction of a lane change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneChange {
    /// To the next lane on the left (index + 1).
    Left,
    /// To the next lane on the right (index − 1).
    Right,
    /// No change.
    Stay,
}

/// A junction command for a vehicle approaching a junction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JunctionCommand {
    /// Stop at the stop line and let conflicting traffic pass.
    Yield,
    /// Take right of way (the safety layer still holds it if a conflicting movement is occupied).
    Go,
}

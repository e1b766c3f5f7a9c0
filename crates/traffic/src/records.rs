//! Outputs: per-vehicle trip records (like SUMO's tripinfo) and per-step statistics.

use serde::{Deserialize, Serialize};

use crate::ids::VehicleId;

/// Speed (m/s) below which a vehicle counts as waiting (SUMO's halting threshold).
pub const HALTING_SPEED: f64 = 0.1;

/// One vehicle's trip so far (final once it has arrived).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TripRecord {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// Scheduled departure time (s).
    pub scheduled_depart: f64,
    /// Actual insertion time (s), `None` while waiting to depart.
    pub depart: Option<f64>,
    /// Arrival time (s): end of the step in which the front reached the end of the route.
    pub arrival: Option<f64>,
    /// Accumulated time (s) at speed < 0.1 m/s.
    pub waiting_time: f64,
    /// Number of transitions into standstill (speed < 0.1 m/s).
    pub stops: u32,
    /// Time lost to driving below the vehicle's allowed speed (s): SUMO's `timeLoss`,
    /// the sum over its steps of `Δt·(v_max − v)/v_max` with `v_max` the smaller of its
    /// own and its lane's speed limit (`MSDevice_Tripinfo::notifyMove`).
    pub time_loss: f64,
    /// Number of lane changes.
    pub lane_changes: u32,
    /// Number of steps with deceleration beyond the comfortable `decel` (emergency brakes).
    pub emergency_brakes: u32,
}

impl TripRecord {
    /// Travel time `arrival − depart` (s), once arrived.
    pub fn travel_time(&self) -> Option<f64> {
        Some(self.arrival? - self.depart?)
    }
    /// Insertion delay `depart − scheduled_depart` (s), once inserted.
    pub fn depart_delay(&self) -> Option<f64> {
        Some(self.depart? - self.scheduled_depart)
    }
}

/// Statistics of the last step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepStats {
    /// Simulation time at the end of the step (s).
    pub time: f64,
    /// Vehicles running after the step.
    pub running: usize,
    /// Vehicles inserted in the step.
    pub inserted: usize,
    /// Vehicles that arrived in the step.
    pub arrived: usize,
    /// Vehicles teleported in the step (taken off the network, see `time_to_teleport`).
    pub teleports: usize,
    /// Vehicles whose departure time has come but that found no room.
    pub waiting_to_depart: usize,
    /// Mean speed of running vehicles (m/s), 0 when none.
    pub mean_speed: f64,
    /// Lane changes executed in the step (built-in and commanded).
    pub lane_changes: usize,
    /// Emergency brakes in the step.
    pub emergency_brakes: usize,
    /// Junction conflicts resolved by the safety layer in the step.
    pub conflicts: usize,
    /// Vehicle updates performed (running vehicles moved) in the step.
    pub vehicle_updates: usize,
    /// Wall time of each phase of the step (all 0 unless phase timing is on,
    /// `Simulation::set_phase_timing`). Not serialized: it differs between identical runs.
    #[serde(skip)]
    pub phase_seconds: PhaseTimes,
}

/// Wall time (s) of each phase of one step, in pipeline order (`sim/` has one file per
/// phase).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Blockages switching on.
    pub blockage_onset: f64,
    /// Insertion of due vehicles.
    pub insertion: f64,
    /// Junction requests (right of way).
    pub right_of_way: f64,
    /// Speed planning.
    pub plan: f64,
    /// Movement, lane transfers, arrivals.
    pub movement: f64,
    /// Built-in lane changes.
    pub lane_changes: f64,
    /// Counters, release of reservations, statistics.
    pub update: f64,
}

impl PhaseTimes {
    /// Phase names, in pipeline order (as [`Self::as_array`]).
    pub const NAMES: [&'static str; 7] = [
        "blockage_onset",
        "insertion",
        "right_of_way",
        "plan",
        "movement",
        "lane_changes",
        "update",
    ];

    /// The times in pipeline order.
    pub fn as_array(&self) -> [f64; 7] {
        [
            self.blockage_onset,
            self.insertion,
            self.right_of_way,
            self.plan,
            self.movement,
            self.lane_changes,
            self.update,
        ]
    }

    /// Adds `other` phase by phase.
    pub fn add(&mut self, other: &PhaseTimes) {
        self.blockage_onset += other.blockage_onset;
        self.insertion += other.insertion;
        self.right_of_way += other.right_of_way;
        self.plan += other.plan;
        self.movement += other.movement;
        self.lane_changes += other.lane_changes;
        self.update += other.update;
    }

    /// Sum over the phases.
    pub fn total(&self) -> f64 {
        self.as_array().iter().sum()
    }
}

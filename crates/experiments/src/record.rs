//! What one evaluation episode leaves behind: per-step distribution series, per-trip
//! records, disturbance onsets and field snapshots. The runner fills an
//! [`EpisodeRecord`] from the simulator; [`crate::metrics`] turns it into numbers. Nothing
//! here is estimated: every value comes from the simulator's own records.

use serde::{Deserialize, Serialize};

/// One vehicle's trip, as the simulator recorded it (SUMO tripinfo-like).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trip {
    /// Scheduled departure time (s): when the vehicle asked to be inserted.
    #[serde(default)]
    pub scheduled_depart: f64,
    /// Insertion time (s); `None` if it never entered.
    pub depart: Option<f64>,
    /// Arrival time (s); `None` if it had not arrived when the episode ended.
    pub arrival: Option<f64>,
    /// Accumulated time at standstill (s).
    pub waiting_time: f64,
    /// Transitions into standstill (halts, §6.3.6).
    pub stops: u32,
    /// Lane changes (§6.3.5).
    pub lane_changes: u32,
    /// Steps braking harder than the comfortable `decel` (the simulator's emergency brakes).
    #[serde(default)]
    pub emergency_brakes: u32,
}

impl Trip {
    /// Travel time `arrival − depart` (s), for an arrived trip.
    pub fn travel_time(&self) -> Option<f64> {
        Some(self.arrival? - self.depart?)
    }

    /// Time (s) queued before insertion by an episode ending at `end`: `depart −
    /// scheduled_depart` (SUMO's `departDelay`) for an inserted vehicle, `end −
    /// scheduled_depart` (a lower bound) for one still waiting; `None` for one not yet
    /// scheduled when the episode ended.
    pub fn depart_delay(&self, end: f64) -> Option<f64> {
        match self.depart {
            Some(d) => Some((d - self.scheduled_depart).max(0.0)),
            None if self.scheduled_depart <= end => Some(end - self.scheduled_depart),
            None => None,
        }
    }
}

/// Per-step distribution measures (§6.3.1, §6.3.2), one entry per recorded step.
///
/// Entry `t` is measured after `t` steps (entry 0 right after reset, before any action).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Gini index (eq. 6.4) of the pheromone field, values mapped to `[0, 1]`.
    pub pheromone_gini: Vec<f64>,
    /// Shannon entropy in bits (eq. 6.5) of the pheromone field.
    pub pheromone_entropy: Vec<f64>,
    /// Gini index of the agent counts per zone (0 when no agent is on the road).
    pub agent_gini: Vec<f64>,
    /// Shannon entropy of the agent counts per zone (0 when no agent is on the road).
    pub agent_entropy: Vec<f64>,
    /// Agents on the road (in any zone).
    pub agents: Vec<u32>,
}

impl Series {
    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.pheromone_gini.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.pheromone_gini.is_empty()
    }
}

/// One agent drawn in a field snapshot (Figures 6.11–6.13, 6.16–6.18).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentMark {
    /// Zone the agent is in.
    pub zone: u32,
    /// Position along the zone, 0 = its start, 1 = its end.
    pub along: f32,
    /// Action the agent chose at this step.
    pub action: u32,
}

/// The pheromone field and the agents at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Step index (0 = after reset).
    pub step: u32,
    /// Pheromone value per zone, in `[-1, 1]`.
    pub field: Vec<f32>,
    /// Agents with their chosen action.
    pub agents: Vec<AgentMark>,
}

/// Everything one episode recorded.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Simulated seconds per step.
    pub step_length: f64,
    /// Steps executed until the episode ended.
    pub steps: u32,
    /// Every inserted vehicle arrived (else the step limit cut the episode).
    pub all_arrived: bool,
    /// Per-step distribution measures (`steps + 1` entries).
    pub series: Series,
    /// One record per vehicle of the demand.
    pub trips: Vec<Trip>,
    /// Series index at which each disturbance (blockage) began: the first entry measured
    /// with the blockage in place (§6.3.4).
    pub disturbance_steps: Vec<u32>,
    /// Snapshots at the steps the config asked for.
    pub snapshots: Vec<Snapshot>,
    /// Zone labels of the field (for snapshot plots).
    pub zone_labels: Vec<String>,
    /// Action names (for snapshot legends).
    pub action_names: Vec<String>,
    /// Policy diagnostics: agent decisions with more than one legal action (0 when the
    /// simulator drives, `control: builtin`: its actions are not the policy's).
    #[serde(default)]
    pub decisions: u64,
    /// How often each action (by index) was chosen at those decisions.
    #[serde(default)]
    pub choices: Vec<u64>,
    /// The pheromone field after each recorded step (one entry per series entry), for
    /// the readings of [`crate::metrics::PheromoneScale`] other than the series' `shift`.
    #[serde(skip)]
    pub field: Vec<Vec<f32>>,
}

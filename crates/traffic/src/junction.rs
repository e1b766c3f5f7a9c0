//! Unsignalized junctions: built-in right of way (`priority` with gap acceptance,
//! `right_before_left`), per-vehicle `Yield`/`Go` commands, and the rule-based safety
//! layer (thesis §4.5) that guarantees no two vehicles occupy conflicting movements.
//! This file holds the model's rule and constants; the step's phase that serves the
//! requests is `sim/right_of_way.rs`, the API `sim/queries.rs` and `sim/commands.rs`.
//!
//! Model. A vehicle may cross a stop line only while it holds a *reservation* of its
//! connection. It requests one when it is within its decision distance
//! `v²/(2b) + v·(τ + Δt) + 2 m` of the stop line (and otherwise plans to stop there).
//! Requests of a step are served in order of estimated arrival (`d / max(v, 0.1)`, kept
//! monotone along each lane, ties by vehicle id); a request is granted when
//! 1. the rule allows it: `Go` always; `Yield` never; otherwise the built-in rule: for
//!    every connection `f` it must yield to, `f` is not occupied and the first vehicle
//!    approaching `f` is not *threatening* — it is not commanded to yield, and it either
//!    is still farther than its own decision distance by more than
//!    `max(v_f, 0.1)·(t_clear + 1 s)`, where `t_clear` is this vehicle's time to clear the
//!    junction from its current speed at full acceleration; a standing foe that has waited
//!    less long than this standing vehicle does not count (this breaks
//!    right-before-left deadlocks);
//! 2. the outgoing lane has room for the vehicle behind its last vehicle and the
//!    vehicles already committed to it (no blocking of the junction box);
//! 3. safety layer: no conflicting connection is occupied. If 1–2 hold and 3 fails, the
//!    vehicle is held and a [`ConflictEvent`](crate::sim::ConflictEvent) is reported.
//!
//! Once a vehicle of a lane is refused, the vehicles behind it on that lane are not
//! served in that step. A reservation is released when the vehicle's rear has left the
//! internal lane (or it changed to a later lane, or arrived). A vehicle holds at most one
//! reservation: with legs shorter than a vehicle's decision distance it requests the next
//! junction only once it has cleared the previous one.

/// Which approaching vehicles [`Simulation::nearest_foe`](crate::Simulation::nearest_foe)
/// counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FoeFilter {
    /// Every vehicle heading for a conflicting movement.
    Any,
    /// Only those not yet holding right of way for it (those inside always count).
    NotGranted,
}

/// Extra distance (m) added to the decision distance.
pub const DECISION_MARGIN: f64 = 2.0;
/// Extra time (s) a minor vehicle demands beyond its clearing time (gap acceptance).
pub const GAP_MARGIN: f64 = 1.0;

//! Phase 5, built-in lane changes: after movement, each vehicle under the built-in model
//! decides (LC2013-like, rules and state in [`crate::lane_change`]) and changes at once
//! when safe. Owns nothing here: the model's per-vehicle state lives in the vehicle
//! store, its scratch (`scratch`), per-edge cache (`lc`) and lane snapshots
//! (`lc_lanes`) in the simulation.
//!
//! This is the one phase that still takes the whole [`Simulation`]: the model's code in
//! `lane_change.rs` is written as methods on it (safety checks through
//! [`Simulation::fits_at`], changes through the lane-queue helpers). It reads the network,
//! the routes, the blockages, the clock and the vehicles, and writes the vehicles' lanes,
//! LC2013 state and speed advice, the lane queues and the step's lane-change count.

use super::Simulation;

/// Runs the built-in lane-change model over every multi-lane edge.
pub(crate) fn run(sim: &mut Simulation) {
    sim.lane_change_phase();
}

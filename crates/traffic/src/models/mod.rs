//! Driver models as functions of what a driver sees, apart from how the simulator
//! gathers it (SUMO's `MSLCM_*` next to `MSLaneChanger`): each takes a read-only view
//! and returns a decision the simulator applies. No model imports the simulator.

pub mod lc2013;

//! Driver models as pure functions of what a driver sees, apart from how the simulator
//! gathers it (SUMO's `MSCFModel_*` and `MSLCM_*` next to `MSLaneChanger`): no simulator
//! state, no `impl Simulation`. Car following: [`krauss`] (SUMO's default) and [`idm`],
//! behind the seam of [`car_following`]; lane changing: [`lc2013`], over a read-only view,
//! returning a decision the simulator applies. Both read a vehicle's
//! [`vehicle_type::TypeParams`].

pub mod car_following;
pub mod idm;
pub mod krauss;
pub mod lc2013;
pub mod vehicle_type;

//! Driver models as pure functions of what a driver sees: no simulator state, no
//! `impl Simulation`. Car following: [`krauss`] (SUMO's default) and [`idm`], behind the
//! seam of [`car_following`].

pub mod car_following;
pub mod idm;
pub mod krauss;

//! Driver models as pure functions of what a driver sees: no simulator state, no
//! `impl Simulation`. Car following: [`krauss`] (SUMO's default).

pub mod krauss;

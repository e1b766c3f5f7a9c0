//! The world an env reads and commands: [`World`], the seam between the scenarios'
//! observation / mask / reward / field code and whatever moves the vehicles.
//!
//! pherl's own [`Simulation`] is the default world of every env (`HighwayEnv` is
//! `HighwayEnv<Simulation>`, and so on); its implementation below only forwards to the
//! simulator's inherent methods, `#[inline]`, so the native env compiles to the same code
//! as before the seam (bit-identical results, same speed: the env is generic, never a
//! trait object). Another world — SUMO driven over TraCI, `pherl_traci::world` — mirrors
//! its vehicles into the same [`VehicleView`]s each step and executes the same commands.
//!
//! The episode is always pherl's: the env builds the native [`Simulation`] of the episode
//! (network, demand with its departure schedule, blockages, seed) and hands it to
//! [`World::begin`]; the native world *is* that simulation, another world runs the
//! episode it describes. Everything the experiments read after an episode (trip records,
//! blockages, time) comes through the world as well.
//!
//! Failures: a native world never fails. A remote one may (the process died, a read
//! timed out); it then reports [`World::failure`], the env ends the episode at once as
//! truncated (no panic, every slot finished), and the caller turns the failure into an
//! error.

use pherl_traffic::{
    Blockage, ConnectionId, FoeFilter, JunctionApproach, JunctionCommand, JunctionRefused,
    LaneChange, LaneChangeRefused, Network, Simulation, TripRecord, VehicleId, VehicleStatus,
    VehicleView,
};

/// What the scenarios read from, and command to, the simulator that moves the vehicles.
/// Vehicle ids are pherl's (vehicle `i` of the episode's demand). Every query answers for
/// the state after the last [`World::advance`] (or right after [`World::begin`]).
pub trait World: std::fmt::Debug + Send {
    /// Starts the episode `episode` describes (its network, demand, config); the native
    /// world becomes it.
    fn begin(&mut self, episode: Simulation);
    /// One step of `step_length` seconds, executing the commands given since the last.
    fn advance(&mut self);
    /// Why the world cannot go on (`None` while it can; always `None` for pherl's own).
    fn failure(&self) -> Option<&str>;

    /// Status of a vehicle (`None` for an id outside the demand).
    fn status(&self, id: VehicleId) -> Option<VehicleStatus>;
    /// A running vehicle's state (`None` unless running).
    fn vehicle(&self, id: VehicleId) -> Option<VehicleView>;
    /// Whether the vehicle has arrived.
    fn has_arrived(&self, id: VehicleId) -> bool;
    /// Whether every vehicle of the demand has arrived.
    fn all_arrived(&self) -> bool;
    /// Vehicles of the demand.
    fn vehicle_count(&self) -> usize;
    /// The trip record of a vehicle (final once it arrived).
    fn trip(&self, id: VehicleId) -> Option<TripRecord>;

    /// The episode's network.
    fn network(&self) -> &Network;
    /// The episode's blockages.
    fn blockages(&self) -> &[Blockage];
    /// Simulation time (s).
    fn time(&self) -> f64;
    /// The step Δt (s).
    fn step_length(&self) -> f64;

    /// Whether a commanded lane change in `dir` would be executed now (the action mask).
    fn can_change_lane(&self, id: VehicleId, dir: LaneChange) -> bool;
    /// Commands a lane change for the coming step.
    fn command_lane_change(
        &mut self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused>;

    /// The vehicle's relation to the junction ahead (or the one it crosses).
    fn junction_approach(&self, id: VehicleId) -> Option<JunctionApproach>;
    /// The nearest foe of the vehicle's movement within `range` m, with its distance.
    fn nearest_foe(&self, id: VehicleId, range: f64, filter: FoeFilter)
    -> Option<(VehicleId, f64)>;
    /// Whether `cmd` is legal for the vehicle now.
    fn can_command_junction(&self, id: VehicleId, cmd: JunctionCommand) -> bool;
    /// Commands the vehicle for the junction ahead.
    fn command_junction(
        &mut self,
        id: VehicleId,
        cmd: JunctionCommand,
    ) -> Result<(), JunctionRefused>;
    /// Clears its junction command (the built-in rule decides).
    fn clear_junction_command(&mut self, id: VehicleId);
    /// Vehicles holding right of way on a connection (inside or committed).
    fn connection_occupancy(&self, c: ConnectionId) -> u32;
}

impl World for Simulation {
    #[inline]
    fn begin(&mut self, episode: Simulation) {
        *self = episode;
    }
    #[inline]
    fn advance(&mut self) {
        self.step();
    }
    #[inline]
    fn failure(&self) -> Option<&str> {
        None
    }
    #[inline]
    fn status(&self, id: VehicleId) -> Option<VehicleStatus> {
        Simulation::status(self, id)
    }
    #[inline]
    fn vehicle(&self, id: VehicleId) -> Option<VehicleView> {
        Simulation::vehicle(self, id)
    }
    #[inline]
    fn has_arrived(&self, id: VehicleId) -> bool {
        Simulation::has_arrived(self, id)
    }
    #[inline]
    fn all_arrived(&self) -> bool {
        Simulation::all_arrived(self)
    }
    #[inline]
    fn vehicle_count(&self) -> usize {
        Simulation::vehicle_count(self)
    }
    #[inline]
    fn trip(&self, id: VehicleId) -> Option<TripRecord> {
        Simulation::trip(self, id)
    }
    #[inline]
    fn network(&self) -> &Network {
        Simulation::network(self)
    }
    #[inline]
    fn blockages(&self) -> &[Blockage] {
        Simulation::blockages(self)
    }
    #[inline]
    fn time(&self) -> f64 {
        Simulation::time(self)
    }
    #[inline]
    fn step_length(&self) -> f64 {
        Simulation::step_length(self)
    }
    #[inline]
    fn can_change_lane(&self, id: VehicleId, dir: LaneChange) -> bool {
        Simulation::can_change_lane(self, id, dir)
    }
    #[inline]
    fn command_lane_change(
        &mut self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused> {
        Simulation::command_lane_change(self, id, dir)
    }
    #[inline]
    fn junction_approach(&self, id: VehicleId) -> Option<JunctionApproach> {
        Simulation::junction_approach(self, id)
    }
    #[inline]
    fn nearest_foe(
        &self,
        id: VehicleId,
        range: f64,
        filter: FoeFilter,
    ) -> Option<(VehicleId, f64)> {
        Simulation::nearest_foe(self, id, range, filter)
    }
    #[inline]
    fn can_command_junction(&self, id: VehicleId, cmd: JunctionCommand) -> bool {
        Simulation::can_command_junction(self, id, cmd)
    }
    #[inline]
    fn command_junction(
        &mut self,
        id: VehicleId,
        cmd: JunctionCommand,
    ) -> Result<(), JunctionRefused> {
        Simulation::command_junction(self, id, cmd)
    }
    #[inline]
    fn clear_junction_command(&mut self, id: VehicleId) {
        Simulation::clear_junction_command(self, id);
    }
    #[inline]
    fn connection_occupancy(&self, c: ConnectionId) -> u32 {
        Simulation::connection_occupancy(self, c)
    }
}

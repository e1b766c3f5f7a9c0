//! One type for every scenario: [`ScenarioEnv`] (built by [`make_env`] from a
//! [`ScenarioConfig`]) implements [`MultiAgentEnv`] and exposes what the experiments need
//! beyond the trait: the field, zones, agent counts per zone, the simulator's trip
//! records, blockages, time, and the switch to the simulator's built-in models.
//!
//! Generic over the [`World`] that moves the vehicles (pherl's [`Simulation`] by
//! default; [`ScenarioEnv::with_world`] puts the same scenario over another, such as
//! SUMO over TraCI): everything the experiments read goes through the world.

use pherl_pheromone::Field;
use pherl_traffic::{Blockage, Simulation, TripRecord};

use crate::api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
use crate::common::EpisodeStats;
use crate::config::{Control, ScenarioConfig};
use crate::error::EnvError;
use crate::highway::HighwayEnv;
use crate::junction::JunctionEnv;
use crate::vec_env::VecEnv;
use crate::world::World;
use crate::zones::{ZoneInfo, ZoneKind};

/// Any scenario of the thesis.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // both variants are similarly large (the simulator)
pub enum ScenarioEnv<W = Simulation> {
    /// The highway (§6.4.1).
    Highway(HighwayEnv<W>),
    /// The single intersection (§6.4.2) or a grid (§6.4.3).
    Junction(JunctionEnv<W>),
}

/// Builds the scenario `cfg` describes (validating it first), reset with seed 0.
pub fn make_env(cfg: &ScenarioConfig) -> Result<ScenarioEnv, EnvError> {
    let s = cfg.scenario();
    s.validate()?;
    s.build()
}

/// `copies` independent copies of `cfg` stepped on `threads` threads, with base seed
/// `base_seed` (see [`VecEnv`]); at most [`crate::vec_env::MAX_SLOTS`] agent slots in all,
/// checked before any copy is made.
pub fn make_vec_env(
    cfg: &ScenarioConfig,
    copies: usize,
    base_seed: u64,
    threads: usize,
) -> Result<VecEnv<ScenarioEnv>, EnvError> {
    let env = make_env(cfg)?;
    let slots = env.spec().num_slots;
    crate::vec_env::check_size(copies, slots)?;
    let envs = (0..copies.max(1)).map(|_| env.clone()).collect();
    Ok(VecEnv::new(envs, base_seed, threads)?)
}

macro_rules! both {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            ScenarioEnv::Highway($e) => $body,
            ScenarioEnv::Junction($e) => $body,
        }
    };
}

impl ScenarioEnv {
    /// The simulator: vehicles, statistics of the last step, conflicts, network.
    pub fn sim(&self) -> &Simulation {
        both!(self, e => e.sim())
    }

    /// The same scenario over another world (e.g. SUMO over TraCI), not yet reset: call
    /// `reset` before the first `step` (it hands the episode to the world).
    pub fn with_world<W: World>(self, world: W) -> ScenarioEnv<W> {
        match self {
            ScenarioEnv::Highway(e) => ScenarioEnv::Highway(e.with_world(world)),
            ScenarioEnv::Junction(e) => ScenarioEnv::Junction(e.with_world(world)),
        }
    }
}

impl<W: World> ScenarioEnv<W> {
    /// The world the vehicles move in.
    pub fn world(&self) -> &W {
        both!(self, e => e.world())
    }
    /// The pheromone field: values per zone (`field().values()`), graph and labels.
    pub fn field(&self) -> &Field {
        both!(self, e => e.field())
    }
    /// The zones with their labels and geometry (lane and segment, or leg).
    pub fn zones(&self) -> &[ZoneInfo] {
        both!(self, e => e.zones())
    }
    /// Running vehicles per zone after the last step (for Gini / entropy of agents, §6.3).
    pub fn zone_agent_counts(&self) -> &[u32] {
        both!(self, e => e.zone_agent_counts())
    }
    /// Trip records of every vehicle (travel time, waiting time, stops, lane changes).
    pub fn trip_records(&self) -> impl Iterator<Item = TripRecord> + '_ {
        let w = self.world();
        (0..w.vehicle_count() as u32).filter_map(|i| w.trip(pherl_traffic::VehicleId(i)))
    }
    /// Simulation time (s).
    pub fn sim_time(&self) -> f64 {
        self.world().time()
    }
    /// The simulation step Δt (s).
    pub fn step_length(&self) -> f64 {
        self.world().step_length()
    }
    /// Vehicles in the episode's demand; vehicle ids are below it.
    pub fn vehicle_count(&self) -> usize {
        self.world().vehicle_count()
    }
    /// Whether every vehicle of the episode has arrived.
    pub fn all_arrived(&self) -> bool {
        self.world().all_arrived()
    }
    /// Why the world stopped before the end of the episode, if it did (never for pherl's
    /// simulator; SUMO may die or time out).
    pub fn world_failure(&self) -> Option<&str> {
        self.world().failure()
    }
    /// The episode's blockages (highway; empty at junctions).
    pub fn blockages(&self) -> &[Blockage] {
        self.world().blockages()
    }
    /// Earliest blockage start time (s), if any.
    pub fn blockage_start_time(&self) -> Option<f64> {
        self.blockages().iter().map(|b| b.from).reduce(f64::min)
    }
    /// Counters of the current episode (illegal actions, refused lane changes, …).
    pub fn stats(&self) -> &EpisodeStats {
        both!(self, e => e.stats())
    }
    /// Who drives.
    pub fn control(&self) -> Control {
        both!(self, e => e.control())
    }
    /// Switches between the agents and the simulator's built-in models (the "SUMO"
    /// baseline); takes effect at the next `reset`.
    pub fn set_control(&mut self, control: Control) {
        both!(self, e => e.set_control(control))
    }
    /// The ego slot, if any (see [`ScenarioEnv::set_ego`]).
    pub fn ego(&self) -> Option<usize> {
        both!(self, e => e.ego())
    }
    /// Makes slot `ego` the only agent among vehicles driven by the built-in models (the
    /// single-agent form; `None`: every slot an agent); takes effect at the next `reset`.
    /// A slot outside the demand is an [`EnvError::Invalid`] naming `ego`.
    pub fn set_ego(&mut self, ego: Option<usize>) -> Result<(), EnvError> {
        both!(self, e => e.set_ego(ego))
    }
    /// Whether the current episode is over.
    pub fn episode_done(&self) -> bool {
        both!(self, e => e.episode_done())
    }
    /// The seed the current episode was reset with.
    pub fn episode_seed(&self) -> u64 {
        both!(self, e => e.episode_seed())
    }
    /// The zone of a slot's vehicle after the last step (its last zone once arrived).
    pub fn slot_zone(&self, slot: usize) -> Option<u32> {
        both!(self, e => e.slot_zone(slot))
    }
    /// Where a slot's running vehicle is after the last step: its zone and how far along
    /// the zone (0 at its start, 1 at its end; 1 while crossing the junction a leg
    /// enters). `None` for a slot without a running vehicle.
    pub fn slot_zone_along(&self, slot: usize) -> Option<(u32, f32)> {
        let zone = self.slot_zone(slot)?;
        let sim = self.world();
        let v = sim.vehicle(pherl_traffic::VehicleId(slot as u32))?;
        let along = match &self.zones().get(zone as usize)?.kind {
            ZoneKind::LaneSegment { start, end, .. } => {
                (v.position - start) / (end - start).max(1e-9)
            }
            ZoneKind::Leg { edge, .. } => {
                if v.in_junction {
                    1.0
                } else {
                    v.position / sim.network().edge_length(*edge).max(1e-9)
                }
            }
        };
        Some((zone, (along as f32).clamp(0.0, 1.0)))
    }
    /// The vehicle of a slot (slot `i` is vehicle `i` of the demand).
    pub fn slot_vehicle(&self, slot: usize) -> pherl_traffic::VehicleId {
        pherl_traffic::VehicleId(slot as u32)
    }
}

impl<W: World> MultiAgentEnv for ScenarioEnv<W> {
    fn spec(&self) -> &EnvSpec {
        both!(self, e => e.spec())
    }
    fn reset(&mut self, seed: u64, out: &mut StepOut) {
        both!(self, e => e.reset(seed, out))
    }
    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        both!(self, e => e.step(actions, out))
    }
    fn state_space(&self) -> Option<&BoxSpace> {
        both!(self, e => e.state_space())
    }
    fn state(&self, out: &mut [f32]) {
        both!(self, e => e.state(out))
    }
}

//! The scenario env written once: [`SlotEnv`] owns the world, the agent slots (with the
//! field) and the spec, and implements `reset`, `step`, `state_space` and `state` for
//! every kind of agent; an [`AgentKind`] (the highway's lane changers, the junctions'
//! yield/go agents) adds only what is its own: the episode's simulation, how actions
//! become commands, and how a slot is observed, masked and rewarded.
//!
//! One step: the kind applies the actions (checked against the last masks by
//! the agent slots), the world advances, then the kind observes — which reads the world
//! into the slots (events, zones, deposits, the field's tick) and writes each slot's
//! observation, reward and mask.

use pherl_pheromone::Field;
use pherl_traffic::{LaneChangeModel, Simulation, VehicleId};

use crate::agents::AgentSlots;
use crate::api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
use crate::common::EpisodeStats;
use crate::config::{Control, FeatureKind};
use crate::error::EnvError;
use crate::world::World;

/// Every vehicle of `episode` but `ego` drives with the built-in models: built-in lane
/// changing, and the built-in right of way of the episode's junction rule.
fn builtin_drivers_but(episode: &mut Simulation, ego: usize) {
    for v in (0..episode.vehicle_count()).filter(|&v| v != ego) {
        let id = VehicleId(v as u32);
        episode.set_lane_change_model(id, LaneChangeModel::Builtin);
        episode.set_junction_commanded(id, false);
    }
}

/// What one kind of agent adds to [`SlotEnv`].
pub trait AgentKind: Clone + std::fmt::Debug + Send {
    /// The simulation of the episode of `seed` under `control` (the config was
    /// validated when the env was built).
    fn episode(&self, control: Control, seed: u64) -> Simulation;
    /// Clears the kind's per-episode state after the slots' reset.
    fn reset(&mut self) {}
    /// Turns the agents' actions into commands to the world (each checked against the
    /// slot's last mask by `core`).
    fn apply_actions<W: World>(&mut self, world: &mut W, core: &mut AgentSlots, actions: &[u32]);
    /// Reads the world after a step (or at reset, without `update_field`) through
    /// `core.read_sim`, and fills each reported slot's observation, reward and mask.
    fn observe<W: World>(
        &mut self,
        world: &W,
        core: &mut AgentSlots,
        spec: &EnvSpec,
        update_field: bool,
        out: &mut StepOut,
    );
}

/// A scenario of `K`'s agents as a [`MultiAgentEnv`], over pherl's simulator by default
/// or over any other [`World`] ([`SlotEnv::with_world`]).
#[derive(Debug, Clone)]
pub struct SlotEnv<K, W = Simulation> {
    pub(crate) spec: EnvSpec,
    /// The world: pherl's simulator, or another that runs the same episode.
    pub(crate) sim: W,
    /// Slots, events, deposits, field and episode counters.
    pub(crate) core: AgentSlots,
    /// What the kind of agent keeps: its network, zones, perception, per-slot state.
    pub(crate) kind: K,
}

impl<K: AgentKind> SlotEnv<K> {
    /// The env of `kind` over `sim` (its first episode's simulation, which the caller
    /// built to check the config), reset with seed 0.
    pub(crate) fn from_parts(spec: EnvSpec, core: AgentSlots, kind: K, sim: Simulation) -> Self {
        let mut env = SlotEnv {
            spec,
            sim,
            core,
            kind,
        };
        let mut out = StepOut::new(&env.spec);
        env.reset(0, &mut out);
        env
    }

    /// The simulator (trip records, time, statistics, vehicles).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }
}

impl<K: AgentKind, W: World> SlotEnv<K, W> {
    /// The same env over another world `world` (e.g. SUMO over TraCI), not yet reset:
    /// call `reset` before the first `step` (it hands the episode to the world).
    pub fn with_world<V: World>(self, world: V) -> SlotEnv<K, V> {
        SlotEnv {
            spec: self.spec,
            sim: world,
            core: self.core,
            kind: self.kind,
        }
    }
    /// The world (trip records, time, vehicles).
    pub fn world(&self) -> &W {
        &self.sim
    }
    /// The pheromone field (values per zone after the last update).
    pub fn field(&self) -> &Field {
        &self.core.field
    }
    /// Running vehicles per zone after the last step.
    pub fn zone_agent_counts(&self) -> &[u32] {
        &self.core.zone_counts
    }
    /// Counters of the current episode.
    pub fn stats(&self) -> &EpisodeStats {
        &self.core.stats
    }
    /// Who drives now.
    pub fn control(&self) -> Control {
        self.core.control
    }
    /// Switches who drives; takes effect at the next `reset`.
    pub fn set_control(&mut self, control: Control) {
        self.core.control = control;
    }
    /// The ego slot, if any (see [`SlotEnv::set_ego`]).
    pub fn ego(&self) -> Option<usize> {
        self.core.ego
    }
    /// Makes slot `ego` the only agent: its actions drive its vehicle, every other
    /// vehicle drives with the simulator's built-in models (lane changing and right of
    /// way, as under `control: builtin`) and their actions are ignored; `None`: every
    /// slot is an agent again. Observations, rewards and masks are computed for every
    /// slot as before. Takes effect at the next `reset`; a slot outside the demand is
    /// refused.
    pub fn set_ego(&mut self, ego: Option<usize>) -> Result<(), EnvError> {
        if let Some(e) = ego
            && e >= self.core.n_vehicles
        {
            return Err(EnvError::invalid(
                "ego",
                format_args!("a slot of the demand, 0..{}", self.core.n_vehicles),
                e,
            ));
        }
        self.core.ego = ego;
        Ok(())
    }
    /// The features deposited per agent.
    pub fn feature_kinds(&self) -> &[FeatureKind] {
        &self.core.feature_kinds
    }
    /// The zone of a slot's vehicle after the last step (its last zone once arrived);
    /// `None` for a slot whose vehicle has not been inserted.
    pub fn slot_zone(&self, slot: usize) -> Option<u32> {
        self.core.slot_zone(&self.sim, slot)
    }
    /// Whether the episode is over.
    pub fn episode_done(&self) -> bool {
        self.core.done
    }
    /// The seed of the current episode.
    pub fn episode_seed(&self) -> u64 {
        self.core.seed
    }
}

impl<K: AgentKind, W: World> MultiAgentEnv for SlotEnv<K, W> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, out: &mut StepOut) {
        let mut episode = self.kind.episode(self.core.control, seed);
        if let Some(ego) = self.core.ego {
            builtin_drivers_but(&mut episode, ego);
        }
        self.sim.begin(episode);
        self.core.reset(seed);
        self.kind.reset();
        self.kind
            .observe(&self.sim, &mut self.core, &self.spec, false, out);
    }

    // Generic, so instantiated in the caller's crate: kept out of the caller's loop as
    // it was when the env was not generic (inlined there, the junction env ran ~25 %
    // slower in `pherl bench env`).
    #[inline(never)]
    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        assert_eq!(actions.len(), self.spec.num_slots, "one action per slot");
        if self.core.finished(out) {
            return;
        }
        self.kind
            .apply_actions(&mut self.sim, &mut self.core, actions);
        self.sim.advance();
        self.core.stats.steps += 1;
        self.kind
            .observe(&self.sim, &mut self.core, &self.spec, true, out);
    }

    /// One pheromone value per zone (the field after the latest update), for
    /// centralised critics.
    fn state_space(&self) -> Option<&BoxSpace> {
        Some(&self.core.state_space)
    }

    fn state(&self, out: &mut [f32]) {
        self.core.state(out);
    }
}

//! Agent-slot bookkeeping shared by the scenarios: slot lives and per-step events, the
//! legality check of actions against the last mask, zone counts, the feature deposits
//! and the field tick, the end of the episode (termination / truncation) and the
//! clearing of [`StepOut`]. Each scenario keeps only what is its own (zones of a
//! vehicle, observations, masks, rewards, commands to the simulator).

use pherl_pheromone::{Deposits, FeatureSet, Field};
use pherl_traffic::{VehicleId, VehicleStatus, VehicleView};

use crate::api::{BoxSpace, EnvSpec, StepOut};
use crate::common::{EpisodeStats, SEED_FIELD, sub_seed};
use crate::config::{Control, FeatureKind};
use crate::world::World;

/// The space of the global state of a scenario over `field`: one value in `[-1, 1]` per
/// zone, named `pheromone_{zone label}` (`pheromone_{index}` for an unlabelled zone).
fn state_space(field: &Field) -> BoxSpace {
    let g = field.graph();
    let names = g
        .zones()
        .map(|z| match g.label(z) {
            Some(l) => format!("pheromone_{l}"),
            None => format!("pheromone_{}", z.index()),
        })
        .collect();
    let n = field.n_zones();
    BoxSpace {
        low: vec![-1.0; n],
        high: vec![1.0; n],
        names,
    }
}

/// Life of an agent slot within an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Slot {
    /// Its vehicle has not been inserted yet (or the slot has no vehicle).
    Pending,
    /// Its vehicle is on the road; the agent acts.
    Active,
    /// Its vehicle arrived (or the episode was cut off); the slot is finished.
    Done,
}

/// What happened to a slot in the step just executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Event {
    /// Nothing to report.
    None,
    /// It acted and is still running.
    Continued,
    /// It was inserted in this step (first observation, no reward).
    Inserted,
    /// It acted and arrived in this step.
    Arrived,
}

/// The per-slot and per-episode state every scenario keeps alike (slot `i` is vehicle
/// `i` of the demand).
#[derive(Debug, Clone)]
pub struct AgentSlots {
    /// Vehicles of the demand (slots past it stay [`Slot::Done`]).
    pub(crate) n_vehicles: usize,
    /// Step limit (truncation).
    max_steps: u32,
    pub(crate) slot: Vec<Slot>,
    pub(crate) event: Vec<Event>,
    /// Zone of each slot's vehicle after the last step (its last zone once arrived).
    pub(crate) zone: Vec<u32>,
    /// The last action mask, `action_count` per slot.
    mask: Vec<bool>,
    /// Whether the slot's last action was illegal (penalised).
    pub(crate) illegal: Vec<bool>,
    dep_zones: Vec<u32>,
    dep_values: Vec<f32>,
    /// Running vehicles per zone after the last step.
    pub(crate) zone_counts: Vec<u32>,
    pub(crate) field: Field,
    /// The global state's space: one pheromone value per zone (see [`Self::state`]).
    pub(crate) state_space: BoxSpace,
    features: FeatureSet,
    pub(crate) feature_kinds: Vec<FeatureKind>,
    pub(crate) control: Control,
    /// The one slot whose actions drive its vehicle, every other vehicle driving with
    /// the simulator's built-in models (the single-agent "ego" form); `None`: every slot
    /// (under [`Control::Agents`]).
    pub(crate) ego: Option<usize>,
    pub(crate) stats: EpisodeStats,
    pub(crate) done: bool,
    pub(crate) seed: u64,
}

impl AgentSlots {
    /// Slots of `spec` for a demand of `n_vehicles` over `n_zones` zones.
    pub(crate) fn new(
        spec: &EnvSpec,
        n_vehicles: usize,
        n_zones: usize,
        field: Field,
        features: FeatureSet,
        feature_kinds: Vec<FeatureKind>,
        control: Control,
    ) -> Self {
        let n = spec.num_slots;
        AgentSlots {
            n_vehicles,
            max_steps: spec.max_steps,
            slot: vec![Slot::Pending; n],
            event: vec![Event::None; n],
            zone: vec![0; n],
            mask: vec![false; n * spec.action_count],
            illegal: vec![false; n],
            dep_zones: Vec::with_capacity(n_vehicles),
            dep_values: Vec::with_capacity(n_vehicles * 3),
            zone_counts: vec![0; n_zones],
            state_space: state_space(&field),
            field,
            features,
            feature_kinds,
            control,
            ego: None,
            stats: EpisodeStats::default(),
            done: false,
            seed: 0,
        }
    }

    /// The global state (`MultiAgentEnv::state`): the field's value of every zone, in
    /// zone order, after the latest update. `out.len()` must be the zone count.
    pub(crate) fn state(&self, out: &mut [f32]) {
        out.copy_from_slice(self.field.values());
    }

    /// Starts the episode of `seed` (the simulator is the scenario's to rebuild).
    pub(crate) fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.field.reset(sub_seed(seed, SEED_FIELD));
        self.slot.fill(Slot::Done);
        self.slot[..self.n_vehicles].fill(Slot::Pending);
        self.mask.fill(false);
        self.illegal.fill(false);
        self.stats = EpisodeStats::default();
        self.done = false;
    }

    /// For a `step` after the end of the episode: clears the per-agent outputs, reports
    /// the episode done and returns `true` (the step is then a no-op).
    pub(crate) fn finished(&self, out: &mut StepOut) -> bool {
        if !self.done {
            return false;
        }
        out.reward.fill(0.0);
        out.terminated.fill(false);
        out.truncated.fill(false);
        out.active.fill(false);
        out.episode_done = true;
        true
    }

    /// The action slot `s` executes for its chosen `a` (one of `A` actions), counting
    /// the agent-step: `None` when the slot is not active or the builtin models drive;
    /// `neutral` (flagged illegal and counted) when `a` is out of range or masked.
    #[inline]
    pub(crate) fn checked_action<const A: usize>(
        &mut self,
        s: usize,
        a: u32,
        neutral: u32,
    ) -> Option<u32> {
        self.illegal[s] = false;
        if self.slot[s] != Slot::Active {
            return None;
        }
        self.stats.agent_steps += 1;
        if !self.drives(s) {
            return None;
        }
        if a as usize >= A || !self.mask[s * A + a as usize] {
            self.illegal[s] = true;
            self.stats.illegal_actions += 1;
            return Some(neutral);
        }
        Some(a)
    }

    /// Whether slot `s`'s actions drive its vehicle: under [`Control::Agents`], every
    /// slot, or only the ego when there is one.
    #[inline]
    pub(crate) fn drives(&self, s: usize) -> bool {
        self.control == Control::Agents && self.ego.is_none_or(|e| e == s)
    }

    /// Whether slot `s`'s last mask allows action `a` (of `A`).
    #[inline]
    pub(crate) fn allowed<const A: usize>(&self, s: usize, a: u32) -> bool {
        self.mask[s * A + a as usize]
    }

    /// Reads the world after a step (or at reset, without `update_field`): the
    /// events and slot transitions, zone counts and deposits of the running vehicles
    /// (`zone_of(s, v)` gives the zone of slot `s`'s vehicle `v` and keeps what the
    /// scenario needs of it), the field tick, the end of the episode; clears `out` and
    /// fills its episode fields. Returns whether the episode is truncated in this step
    /// (at the step limit, or because the world failed: see [`World::failure`]).
    #[inline]
    pub(crate) fn read_sim<W: World>(
        &mut self,
        sim: &W,
        update_field: bool,
        out: &mut StepOut,
        mut zone_of: impl FnMut(usize, &VehicleView) -> u32,
    ) -> bool {
        self.zone_counts.fill(0);
        self.dep_zones.clear();
        self.dep_values.clear();
        for s in 0..self.n_vehicles {
            self.event[s] = Event::None;
            if self.slot[s] == Slot::Done {
                continue;
            }
            let id = VehicleId(s as u32);
            match sim.status(id) {
                Some(VehicleStatus::Running) => {
                    let v = sim.vehicle(id).expect("running vehicle");
                    let z = zone_of(s, &v);
                    self.zone[s] = z;
                    self.zone_counts[z as usize] += 1;
                    self.dep_zones.push(z);
                    push_features(
                        &self.feature_kinds,
                        v.speed,
                        v.acceleration,
                        v.current_waiting_time,
                        &mut self.dep_values,
                    );
                    self.event[s] = if self.slot[s] == Slot::Active {
                        Event::Continued
                    } else {
                        Event::Inserted
                    };
                    self.slot[s] = Slot::Active;
                }
                Some(VehicleStatus::Arrived) => {
                    self.event[s] = if self.slot[s] == Slot::Active {
                        Event::Arrived
                    } else {
                        Event::None
                    };
                    self.slot[s] = Slot::Done;
                    self.stats.arrived += 1;
                }
                _ => {}
            }
        }
        if update_field {
            let r = self.field.tick(Deposits::features(
                &self.features,
                &self.dep_zones,
                &self.dep_values,
            ));
            debug_assert!(r.is_ok(), "{r:?}");
        }
        let all_arrived = sim.all_arrived();
        let truncating =
            !all_arrived && (self.stats.steps >= self.max_steps || sim.failure().is_some());
        self.done = all_arrived || truncating;
        out.clear();
        out.episode_done = self.done;
        out.step = self.stats.steps;
        truncating
    }

    /// The event to report for slot `s` after [`AgentSlots::read_sim`]: `None` when
    /// there is nothing to report, or when the vehicle appeared in the very last step of
    /// a truncated episode (it never acts and is not reported; its slot is finished).
    #[inline]
    pub(crate) fn report(&mut self, s: usize, truncating: bool) -> Option<Event> {
        let ev = self.event[s];
        if ev == Event::None {
            return None;
        }
        if truncating && ev == Event::Inserted {
            self.slot[s] = Slot::Done;
            return None;
        }
        Some(ev)
    }

    /// Ends the report of slot `s` (event `ev`, observation and reward written):
    /// `terminated` when it arrived, `truncated` (slot finished) when the episode is cut
    /// off, else `active`. Returns whether it acts next (then it needs a mask).
    #[inline]
    pub(crate) fn settle(
        &mut self,
        s: usize,
        ev: Event,
        truncating: bool,
        out: &mut StepOut,
    ) -> bool {
        if ev == Event::Arrived {
            out.terminated[s] = true;
            return false;
        }
        if truncating {
            out.truncated[s] = true;
            self.slot[s] = Slot::Done;
            return false;
        }
        out.active[s] = true;
        true
    }

    /// Keeps slot `s`'s mask `m` for the next action check and writes it to `out`.
    #[inline]
    pub(crate) fn set_mask<const A: usize>(&mut self, s: usize, m: &[bool; A], out: &mut StepOut) {
        self.mask[s * A..s * A + A].copy_from_slice(m);
        out.action_mask[s * A..s * A + A].copy_from_slice(m);
    }

    /// The zone of a slot's vehicle after the last step (its last zone once arrived);
    /// `None` for a slot whose vehicle has not been inserted.
    pub(crate) fn slot_zone<W: World>(&self, sim: &W, slot: usize) -> Option<u32> {
        let seen = self.slot.get(slot).is_some_and(|&s| s == Slot::Active)
            || sim.has_arrived(VehicleId(slot as u32));
        seen.then(|| self.zone[slot])
    }
}

/// Appends one agent's raw features in `kinds` order.
#[inline]
fn push_features(kinds: &[FeatureKind], speed: f64, accel: f64, wait: f64, out: &mut Vec<f32>) {
    for k in kinds {
        out.push(match k {
            FeatureKind::Speed => speed as f32,
            FeatureKind::Acceleration => accel as f32,
            FeatureKind::WaitingTime => wait as f32,
        });
    }
}

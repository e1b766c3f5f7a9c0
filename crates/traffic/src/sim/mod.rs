//! The simulation: owns the network, the vehicle store, per-lane vehicle order, the
//! junction state of the safety layer, the departure queue and the RNG, and advances
//! them by a fixed pipeline of phases per step ([`Simulation::step`]), one file each,
//! each a function whose parameters name the state it reads and writes:
//!
//! 0. `blockage_onset`: vehicles that can no longer stop before a blockage switching on
//!    may pass it (reads `Road`, `LaneQueues`; writes `VehicleStore::pass_blk`);
//! 1. `insert`: insertion of due vehicles (reads `Road`; writes `DepartQueue`,
//!    `VehicleStore`, `LaneQueues`);
//! 2. `signals`: traffic lights set the state of their links (reads the network and
//!    the clock; writes `SignalState`); then `right_of_way`: junction requests granted
//!    or held by link state and rule (reads `Road`, `LaneQueues`; writes the vehicles'
//!    reservations and `JunctionState`);
//! 3. `plan`: speed planning, Krauss against leaders, blockages, stop lines (reads
//!    `Road`, `LaneQueues`; writes `Plans`, the RNG, the vehicles' plan marks and
//!    lane-change advice);
//! 4. `movement`: movement, lane transfers, arrivals (reads `Road`, `Plans`; writes
//!    `VehicleStore`, `LaneQueues`, `JunctionState`);
//! 5. `lane_changes`: built-in lane changes, the changer asking the model
//!    (`models::lc2013`) (reads `Road`; writes `VehicleStore`, `LaneQueues`, `LcState`);
//! 6. `update`: per-vehicle counters, release of junction reservations, step
//!    statistics (reads `Road`, `LaneQueues`; writes `VehicleStore`, `JunctionState`);
//! 7. `teleport`: vehicles stuck for `time_to_teleport` s leave the network and come
//!    back further along their route (off by default); then the detectors of actuated
//!    and delay-based traffic lights note the step's vehicles (`signals::detect`; reads
//!    `VehicleStore`, `LaneQueues`; writes `SignalState`).
//!
//! `road` holds what they share read-only (`Road`: network, routes, blockages, clock)
//! and the look-ahead beyond a lane's end; `queries` the read API, `commands` the
//! commands (lane changes, junction commands). Each phase's wall
//! time is in [`StepStats::phase_seconds`] (see [`Simulation::set_phase_timing`]).
//!
//! Every loop runs in lane order then in position order (front first) or in vehicle id
//! order; no hash map is iterated; every random draw comes from the simulation's
//! ChaCha8Rng. After construction a step allocates nothing (buffers are sized up front).

/// The [`Road`] of a simulation, borrowing only the fields it names (so that a phase can
/// take it next to `&mut` borrows of other fields).
macro_rules! road {
    ($s:expr) => {
        Road {
            net: &$s.net,
            routes: &$s.routes,
            blockages: &$s.cfg.blockages,
            lane_blk: &$s.lane_blk,
            blk_sorted: &$s.blk_sorted,
            minor_vis: &$s.minor_vis,
            links: &$s.sig.link,
            dt: $s.dt,
            time: $s.time,
            max_len: $s.max_len,
        }
    };
}

mod best_lanes;
mod blockage_onset;
mod commands;
mod insert;
mod internal_junction;
mod lane_changes;
mod movement;
mod plan;
mod queries;
mod right_of_way;
pub(crate) mod road;
mod signals;
mod teleport;
mod update;

use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::blockage::Blockage;
use crate::error::TrafficError;
use crate::ids::{JunctionCommand, VehicleId};
use crate::insertion::Demand;
use crate::network::{ConnectionId, EdgeId, JunctionId, LaneId, Network, RightOfWay};
use crate::records::{PhaseTimes, StepStats};
use crate::vehicles::{LaneChangeModel, VehicleStore};

use insert::DepartQueue;
use lane_changes::LcState;
use plan::Plans;
pub(crate) use right_of_way::JunctionState;
pub(crate) use road::{LaneQueues, Road, Routes};
use signals::SignalState;
use teleport::Teleports;

/// How vehicles behave at junctions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JunctionControl {
    /// Built-in right of way with gap acceptance, by the given rule.
    Builtin(RightOfWay),
    /// Vehicles follow `Yield`/`Go` commands; a vehicle without a command for the
    /// junction ahead uses the built-in `fallback` rule.
    Commanded {
        /// Rule for vehicles without a command.
        fallback: RightOfWay,
    },
}

impl JunctionControl {
    pub(crate) fn rule(self) -> RightOfWay {
        match self {
            JunctionControl::Builtin(r) | JunctionControl::Commanded { fallback: r } => r,
        }
    }
}

/// Simulation configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Step length Δt (s), in (0, 10] (default 1).
    pub step_length: f64,
    /// Krauss dawdling σ in [0, 1] for types without their own (default 0.5; 0 = deterministic).
    pub sigma: f64,
    /// RNG seed.
    pub seed: u64,
    /// Lane-change model of every vehicle (per-vehicle override: [`Simulation::set_lane_change_model`]).
    pub lane_change_model: LaneChangeModel,
    /// Junction behaviour (per-vehicle override: [`Simulation::set_junction_commanded`]).
    pub junction_control: JunctionControl,
    /// Lane closures.
    pub blockages: Vec<Blockage>,
    /// Foe visibility distance (m, >= 0) of minor movements (default 4.5, netconvert's
    /// default): a vehicle deciding by the built-in rule on a movement that yields to
    /// another approaches as if to stop at the line until it is this close to it, so that
    /// it can always stop (SUMO `MSVehicle::planMoveInternal`, `MSLink::getFoeVisibilityDistance`).
    pub foe_visibility: f64,
    /// Per-junction foe visibility (m), by node name; overrides `foe_visibility`.
    pub junction_visibility: BTreeMap<String, f64>,
    /// Teleport a lane's front vehicle after it stood still this long (s, > 0; SUMO's
    /// `time-to-teleport`, 300 s there by default); none: never (the default here, and
    /// what the thesis scenarios' SUMO exports set).
    pub time_to_teleport: Option<f64>,
    /// Time of the first step (s, finite, >= 0; default 0): the clock starts here, as
    /// SUMO's `begin` (a `.sumocfg` of a city's morning hour starts at 57600 s, and the
    /// empty steps before it are not simulated). Departures before it are the caller's to
    /// drop, as SUMO drops them.
    pub begin: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            step_length: 1.0,
            sigma: 0.5,
            seed: 0,
            lane_change_model: LaneChangeModel::Builtin,
            junction_control: JunctionControl::Builtin(RightOfWay::Priority),
            blockages: vec![],
            foe_visibility: DEFAULT_FOE_VISIBILITY,
            junction_visibility: BTreeMap::new(),
            time_to_teleport: None,
            begin: 0.0,
        }
    }
}

/// SUMO's default foe visibility distance of a minor link (m, netconvert's `visibility`).
pub const DEFAULT_FOE_VISIBILITY: f64 = 4.5;

/// A right-of-way conflict the safety layer resolved: `vehicle` (wanting to enter by
/// `connection`) was held because `foe_vehicle` occupies the conflicting `foe_connection`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConflictEvent {
    /// Simulation time at the start of the step (s).
    pub time: f64,
    /// Junction.
    pub junction: JunctionId,
    /// The held vehicle.
    pub vehicle: VehicleId,
    /// Its movement.
    pub connection: ConnectionId,
    /// A vehicle occupying (or committed to) a conflicting movement.
    pub foe_vehicle: VehicleId,
    /// The conflicting movement.
    pub foe_connection: ConnectionId,
}

/// A snapshot of one running vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleView {
    /// The vehicle.
    pub id: VehicleId,
    /// Current lane (road or internal).
    pub lane: LaneId,
    /// Edge of the lane; for an internal lane the edge it came from.
    pub edge: EdgeId,
    /// Lane index within the edge (0 = rightmost; 0 inside a junction).
    pub lane_index: u32,
    /// Whether the vehicle is inside a junction (on an internal lane).
    pub in_junction: bool,
    /// Front position on the lane (m).
    pub position: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Acceleration in the last step (m/s²).
    pub acceleration: f64,
    /// Accumulated waiting time (s at speed < 0.1 m/s).
    pub waiting_time: f64,
    /// Current continuous waiting time (s).
    pub current_waiting_time: f64,
    /// Index of the current edge in the route.
    pub route_index: u32,
}

/// A vehicle's relation to the junction ahead of it (or the one it is crossing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JunctionApproach {
    /// The junction.
    pub junction: JunctionId,
    /// The incoming leg (edge) used.
    pub incoming_edge: EdgeId,
    /// The movement.
    pub connection: ConnectionId,
    /// Distance from the front to the stop line (m); 0 inside the junction.
    pub distance: f64,
    /// Whether the vehicle is inside the junction.
    pub inside: bool,
    /// Whether it holds right of way (a reservation of the safety layer).
    pub has_right_of_way: bool,
    /// Its current command, if any.
    pub command: Option<JunctionCommand>,
    /// The nearest vehicle approaching or inside a conflicting movement, with its
    /// distance to its stop line (0 inside), if any within `FOE_RANGE` m.
    pub nearest_foe: Option<(VehicleId, f64)>,
    /// That foe's current command.
    pub foe_command: Option<JunctionCommand>,
}

/// Range (m) within which [`JunctionApproach::nearest_foe`] looks for foes.
pub const FOE_RANGE: f64 = 100.0;

/// Running totals of the run.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counts {
    pub inserted: usize,
    pub arrived: usize,
}

/// The microscopic traffic simulation.
#[derive(Clone, Debug)]
pub struct Simulation {
    pub(crate) net: Network,
    pub(crate) cfg: SimConfig,
    pub(crate) dt: f64,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) v: VehicleStore,
    pub(crate) routes: Routes,
    /// Per lane: running vehicles, front (largest position) first.
    pub(crate) lane_q: LaneQueues,
    /// Per lane: `(start, count)` into `blk_sorted`.
    pub(crate) lane_blk: Vec<(u32, u32)>,
    /// Blockage indices grouped by lane, each group by start.
    pub(crate) blk_sorted: Vec<u32>,
    /// The junction safety layer.
    pub(crate) jn: JunctionState,
    /// Departures not yet inserted.
    pub(crate) departs: DepartQueue,
    /// The speed plans of the step.
    pub(crate) plans: Plans,
    /// The lane changer's caches, snapshots and scratch.
    pub(crate) lc: LcState,
    /// Longest vehicle of the demand (m).
    pub(crate) max_len: f64,
    /// Per connection: foe visibility (m) if it is a minor movement, else negative.
    pub(crate) minor_vis: Vec<f64>,
    /// Link states and traffic-light programs.
    pub(crate) sig: SignalState,
    /// Vehicles in teleport.
    pub(crate) tp: Teleports,
    pub(crate) counts: Counts,
    pub(crate) stats: StepStats,
    /// Whether [`Simulation::step`] measures its phases' wall time.
    pub(crate) phase_timing: bool,
    pub(crate) demand: Demand,
}

/// Lap timer of the phases (a no-op unless on).
struct Laps(Option<Instant>);

impl Laps {
    #[inline]
    fn start(on: bool) -> Self {
        Laps(on.then(Instant::now))
    }
    /// Seconds since the last lap (0 when off).
    #[inline]
    fn lap(&mut self) -> f64 {
        match &mut self.0 {
            None => 0.0,
            Some(t) => {
                let now = Instant::now();
                let d = now.duration_since(*t).as_secs_f64();
                *t = now;
                d
            }
        }
    }
}

impl Simulation {
    /// Validates `demand` and `config` against `network` and builds the simulation at time 0.
    pub fn new(
        network: Network,
        demand: Demand,
        config: SimConfig,
    ) -> Result<Simulation, TrafficError> {
        let dt = config.step_length;
        if !(dt.is_finite() && dt > 0.0 && dt <= 10.0) {
            return Err(TrafficError::InvalidValue {
                field: "step_length".into(),
                value: dt,
                expected: "in (0, 10] s",
            });
        }
        if !(config.begin.is_finite() && config.begin >= 0.0) {
            return Err(TrafficError::InvalidValue {
                field: "begin".into(),
                value: config.begin,
                expected: "a finite time >= 0 s",
            });
        }
        if !(0.0..=1.0).contains(&config.sigma) {
            return Err(TrafficError::InvalidValue {
                field: "sigma".into(),
                value: config.sigma,
                expected: "in [0, 1]",
            });
        }
        demand.validate(&network)?;
        let vis_ok = |v: f64| v.is_finite() && v >= 0.0;
        if !vis_ok(config.foe_visibility) {
            return Err(TrafficError::InvalidValue {
                field: "foe_visibility".into(),
                value: config.foe_visibility,
                expected: "a finite distance >= 0 m",
            });
        }
        let mut node_vis = vec![config.foe_visibility; network.nodes.len()];
        for (name, &v) in &config.junction_visibility {
            let node = network
                .node_by_name(name)
                .ok_or_else(|| TrafficError::UnknownNode {
                    context: "junction_visibility".into(),
                    node: name.clone(),
                })?;
            if !vis_ok(v) {
                return Err(TrafficError::InvalidValue {
                    field: format!("junction_visibility.{name}"),
                    value: v,
                    expected: "a finite distance >= 0 m",
                });
            }
            node_vis[node.0 as usize] = v;
        }
        // Minor movements (SUMO: a link without priority): those that yield to another
        // under the rule; under right-before-left every movement with a foe; under the
        // network's rule every link not in a major state (signalized links: as their
        // light says, set each step).
        let rule = config.junction_control.rule();
        let minor_vis: Vec<f64> = network
            .connections
            .iter()
            .map(|c| {
                let minor = c.yields[rule as usize].1 > 0
                    || (rule == RightOfWay::RightBeforeLeft && c.foes.1 > 0)
                    || (rule == RightOfWay::Network && !c.state.is_major());
                if minor {
                    node_vis[c.junction.0 as usize]
                } else {
                    -1.0
                }
            })
            .collect();
        for (i, b) in config.blockages.iter().enumerate() {
            b.validate(i, &network)?;
        }
        if let Some(t) = config.time_to_teleport
            && !(t.is_finite() && t > 0.0)
        {
            return Err(TrafficError::InvalidValue {
                field: "time_to_teleport".into(),
                value: t,
                expected: "> 0 s (or none: never)",
            });
        }
        let n = demand.departures.len();
        let nl = network.lanes.len();
        let jcommanded = matches!(config.junction_control, JunctionControl::Commanded { .. });
        let v = VehicleStore::new(&demand, config.sigma, config.lane_change_model, jcommanded);
        let all_dawdle = v.params.iter().all(|p| p.sigma > 0.0);
        let routes = Routes::new(&network, &demand.routes);
        // Lane capacities: no lane can hold more vehicles than fit bumper to bumper.
        let min_len = demand
            .types
            .iter()
            .map(|t| t.length)
            .fold(f64::INFINITY, f64::min)
            .max(0.1);
        let lane_q = LaneQueues::new(
            network
                .lanes
                .iter()
                .map(|l| {
                    VecDeque::with_capacity(
                        ((l.length / min_len).ceil() as usize + 2).min(n.max(1)),
                    )
                })
                .collect(),
        );
        let lc = LcState::new(&network, &lane_q, n, dt);
        let mut lane_blk = vec![(0u32, 0u32); nl];
        let mut blk_sorted = Vec::new();
        for (l, slot) in lane_blk.iter_mut().enumerate() {
            let s = blk_sorted.len() as u32;
            let mut ix: Vec<u32> = (0..config.blockages.len() as u32)
                .filter(|&b| config.blockages[b as usize].lane.0 as usize == l)
                .collect();
            ix.sort_by(|a, b| {
                config.blockages[*a as usize]
                    .start
                    .total_cmp(&config.blockages[*b as usize].start)
                    .then(a.cmp(b))
            });
            blk_sorted.extend(ix);
            *slot = (s, blk_sorted.len() as u32 - s);
        }
        let mut depart_order: Vec<u32> = (0..n as u32).collect();
        depart_order.sort_by(|a, b| {
            demand.departures[*a as usize]
                .time
                .total_cmp(&demand.departures[*b as usize].time)
                .then(a.cmp(b))
        });
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Ok(Simulation {
            dt,
            time: config.begin,
            steps: 0,
            rng,
            v,
            routes,
            lane_q,
            lane_blk,
            blk_sorted,
            jn: JunctionState::new(&network, n),
            departs: DepartQueue::new(&network, &demand, depart_order),
            plans: Plans {
                next_speed: vec![0.0; n],
                deferred: Vec::with_capacity(nl),
                all_dawdle,
                draws: Vec::with_capacity(n),
                steps_guess: vec![f64::NAN; n],
            },
            lc,
            max_len: demand.types.iter().map(|t| t.length).fold(0.0, f64::max),
            sig: SignalState::new(
                &network,
                network
                    .connections
                    .iter()
                    .map(|c| node_vis[c.junction.0 as usize])
                    .collect(),
            ),
            tp: Teleports {
                after: config.time_to_teleport,
                moving: Vec::with_capacity(n.min(1 << 12)),
                pass_at: vec![0.0; n],
                count: 0,
            },
            minor_vis,
            counts: Counts::default(),
            stats: StepStats::default(),
            phase_timing: false,
            demand,
            net: network,
            cfg: config,
        })
    }

    // ---------------------------------------------------------------- small helpers

    /// The static world and the clock, borrowed ([`Road`]).
    #[inline]
    pub(crate) fn road(&self) -> Road<'_> {
        road!(self)
    }

    #[inline]
    pub(crate) fn is_internal(&self, lane: u32) -> bool {
        lane >= self.net.road_lanes
    }

    /// Releases the vehicle's junction reservation (if any).
    pub(crate) fn release(&mut self, v: usize) {
        self.jn.release(&self.net, &mut self.v, v);
    }

    // ---------------------------------------------------------------- the step

    /// Advances the simulation by one step (Δt): the pipeline of the module doc.
    /// Allocation-free after construction.
    pub fn step(&mut self) {
        let mut laps = Laps::start(self.phase_timing);
        let mut t = PhaseTimes::default();
        self.stats = StepStats {
            time: self.time,
            ..StepStats::default()
        };
        self.jn.conflicts.clear();
        if !self.cfg.blockages.is_empty() {
            blockage_onset::run(&road!(self), &self.lane_q, &mut self.v);
        }
        t.blockage_onset = laps.lap();
        let inserted = insert::run(
            &road!(self),
            &mut self.departs,
            &mut self.v,
            &mut self.lane_q,
        );
        self.counts.inserted += inserted;
        self.stats.inserted += inserted;
        t.insertion = laps.lap();
        if !self.net.programs.is_empty() {
            signals::run(&self.net, self.time, &mut self.sig, &mut self.minor_vis);
        }
        right_of_way::run(
            &road!(self),
            self.cfg.junction_control.rule(),
            &mut self.v,
            &self.lane_q,
            &mut self.jn,
        );
        t.right_of_way = laps.lap();
        plan::run(
            &road!(self),
            &mut self.v,
            &self.lane_q,
            &mut self.plans,
            &mut self.rng,
            self.steps + 1,
        );
        t.plan = laps.lap();
        self.counts.arrived += movement::run(
            &road!(self),
            &self.plans,
            &mut self.v,
            &mut self.lane_q,
            &mut self.jn,
            &mut self.stats,
        );
        t.movement = laps.lap();
        // `begin + x` is `x` exactly when `begin` is 0.
        self.time = self.cfg.begin + (self.steps + 1) as f64 * self.dt;
        self.steps += 1;
        lane_changes::run(
            &road!(self),
            &mut self.v,
            &mut self.lane_q,
            &mut self.lc,
            &mut self.stats,
        );
        t.lane_changes = laps.lap();
        update::run(
            &road!(self),
            &mut self.v,
            &self.lane_q,
            &mut self.jn,
            &mut self.stats,
        );
        let (teleports, arrived) = teleport::run(
            &road!(self),
            &mut self.v,
            &mut self.lane_q,
            &mut self.jn,
            &mut self.tp,
        );
        self.stats.teleports = teleports;
        self.stats.arrived += arrived;
        self.counts.arrived += arrived;
        if self.sig.has_detectors() {
            signals::detect(
                &self.net,
                &self.v,
                &self.lane_q,
                self.time,
                self.dt,
                &mut self.sig,
            );
        }
        self.stats.waiting_to_depart = self.departs.waiting.len();
        self.stats.conflicts = self.jn.conflicts.len();
        t.update = laps.lap();
        self.stats.phase_seconds = t;
        debug_assert!(
            self.lane_q.consistent(),
            "the set of occupied lanes is stale"
        );
    }

    /// Whether [`Self::step`] measures the wall time of each phase into
    /// [`StepStats::phase_seconds`] (off by default, leaving them 0: the eight clock reads
    /// per step cost about 1 % of the highway case's instructions).
    pub fn set_phase_timing(&mut self, on: bool) {
        self.phase_timing = on;
    }

    /// Runs steps until every vehicle has arrived or `max_steps` steps were made; returns
    /// the number of steps made.
    pub fn run_until_all_arrived(&mut self, max_steps: u64) -> u64 {
        let mut k = 0;
        while k < max_steps && !self.all_arrived() {
            self.step();
            k += 1;
        }
        k
    }
}

//! The simulation: owns the network, the vehicle store, per-lane vehicle order, the
//! junction occupancy of the safety layer, the insertion queue and the RNG, and advances
//! them in a fixed phase order per step:
//!
//! 1. insertion of due vehicles (`insertion.rs`),
//! 2. junction requests: right of way granted or held (`junction.rs`),
//! 3. speed planning: Krauss against leaders, blockages, stop lines (`krauss.rs`),
//! 4. movement, lane transfers, arrivals,
//! 5. built-in lane changes (`lane_change.rs`),
//! 6. per-vehicle counters, release of junction reservations, step statistics.
//!
//! Every loop runs in lane order then in position order (front first) or in vehicle id
//! order; no hash map is iterated; every random draw comes from the simulation's
//! ChaCha8Rng. After construction a step allocates nothing (buffers are sized up front).

use std::collections::{BTreeMap, VecDeque};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::blockage::Blockage;
use crate::error::TrafficError;
use crate::insertion::Demand;
use crate::krauss;
use crate::network::{ConnectionId, EdgeId, JunctionId, LaneId, Network, RightOfWay};
use crate::records::{HALTING_SPEED, StepStats, TripRecord};
use crate::vehicles::{
    DEAD, EXIT, JunctionCommand, LaneChangeModel, NONE, VehicleStatus, VehicleStore,
};

/// A vehicle: the index of its departure in the [`Demand`] (stable for the whole run).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct VehicleId(pub u32);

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

/// What lies beyond the end of a vehicle's lane ([`Simulation::look_ahead`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ahead {
    /// Krauss safe speed against it.
    pub vs: f64,
    /// Bumper distance to the nearest obstacle (infinite if none within the horizon).
    pub hard: f64,
    /// The vehicle whose back is that obstacle, `NONE` for a standing one (stop line,
    /// blockage) or none.
    pub leader: u32,
    /// `(d, limit)`: entering a slower lane `d` m ahead requires a speed of at most `limit`.
    pub gate: Option<(f64, f64)>,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct Request {
    pub key: f64,
    pub v: u32,
    pub lane: u32,
    pub conn: u32,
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
    pub(crate) route_flat: Vec<u32>,
    pub(crate) route_range: Vec<(u32, u32)>,
    /// Per lane: running vehicles, front (largest position) first.
    pub(crate) lane_q: Vec<VecDeque<u32>>,
    pub(crate) lane_blk: Vec<(u32, u32)>,
    pub(crate) blk_sorted: Vec<u32>,
    // junction safety layer
    pub(crate) occ: Vec<u32>,
    pub(crate) occ_holder: Vec<u32>,
    pub(crate) pending_in: Vec<(u32, f64)>,
    pub(crate) approach_lanes: Vec<u32>,
    pub(crate) lane_held: Vec<bool>,
    pub(crate) requests: Vec<Request>,
    pub(crate) conflicts: Vec<ConflictEvent>,
    // insertion
    pub(crate) depart_order: Vec<u32>,
    pub(crate) next_depart: usize,
    pub(crate) waiting: Vec<u32>,
    pub(crate) lane_fail: Vec<bool>,
    pub(crate) dep_lane: Vec<u32>,
    pub(crate) dep_pos: Vec<f64>,
    pub(crate) dep_speed: Vec<f64>,
    // scratch
    pub(crate) next_speed: Vec<f64>,
    pub(crate) scratch: Vec<u32>,
    /// Followers planned before their leader on a later lane: (follower, leader, bumper distance).
    pub(crate) deferred: Vec<(u32, u32, f64)>,
    /// Longest vehicle of the demand (m).
    pub(crate) max_len: f64,
    /// LC2013's per-step decay factors `0.5^Δt`, `0.8^Δt`.
    pub(crate) decay: [f64; 2],
    /// Per connection: foe visibility (m) if it is a minor movement, else negative.
    pub(crate) minor_vis: Vec<f64>,
    // counters
    pub(crate) inserted: usize,
    pub(crate) arrived: usize,
    pub(crate) stats: StepStats,
    pub(crate) demand: Demand,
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
        // under the rule; under right-before-left every movement with a foe.
        let rule = config.junction_control.rule();
        let minor_vis = network
            .connections
            .iter()
            .map(|c| {
                let minor = c.yields[rule as usize].1 > 0
                    || (rule == RightOfWay::RightBeforeLeft && c.foes.1 > 0);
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
        let n = demand.departures.len();
        let nl = network.lanes.len();
        let jcommanded = matches!(config.junction_control, JunctionControl::Commanded { .. });
        let v = VehicleStore::new(&demand, config.sigma, config.lane_change_model, jcommanded);
        let mut route_flat = Vec::new();
        let mut route_range = Vec::new();
        for r in &demand.routes {
            route_range.push((route_flat.len() as u32, r.len() as u32));
            route_flat.extend(r.iter().map(|e| e.0));
        }
        // Lane capacities: no lane can hold more vehicles than fit bumper to bumper.
        let min_len = demand
            .types
            .iter()
            .map(|t| t.length)
            .fold(f64::INFINITY, f64::min)
            .max(0.1);
        let lane_q = network
            .lanes
            .iter()
            .map(|l| {
                VecDeque::with_capacity(((l.length / min_len).ceil() as usize + 2).min(n.max(1)))
            })
            .collect();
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
        let approach_lanes = (0..network.road_lanes)
            .filter(|&l| network.lanes[l as usize].out.1 > 0)
            .collect();
        let nc = network.connections.len();
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Ok(Simulation {
            dt,
            time: 0.0,
            steps: 0,
            rng,
            v,
            route_flat,
            route_range,
            lane_q,
            lane_blk,
            blk_sorted,
            occ: vec![0; nc],
            occ_holder: vec![NONE; nc],
            pending_in: vec![(0, 0.0); nl],
            approach_lanes,
            lane_held: vec![false; nl],
            requests: Vec::with_capacity(n.min(1 << 16)),
            conflicts: Vec::with_capacity(nc.max(16)),
            depart_order,
            next_depart: 0,
            waiting: Vec::with_capacity(n),
            lane_fail: vec![false; nl],
            dep_lane: demand
                .departures
                .iter()
                .map(|d| {
                    network
                        .lane_id(demand.routes[d.route.0 as usize][0], d.lane)
                        .expect("validated")
                        .0
                })
                .collect(),
            dep_pos: demand
                .departures
                .iter()
                .map(|d| d.pos.unwrap_or(f64::NAN))
                .collect(),
            dep_speed: demand.departures.iter().map(|d| d.speed).collect(),
            next_speed: vec![0.0; n],
            scratch: Vec::with_capacity(n),
            deferred: Vec::with_capacity(nl),
            max_len: demand.types.iter().map(|t| t.length).fold(0.0, f64::max),
            minor_vis,
            decay: [0.5f64.powf(dt), 0.8f64.powf(dt)],
            inserted: 0,
            arrived: 0,
            stats: StepStats::default(),
            demand,
            net: network,
            cfg: config,
        })
    }

    // ---------------------------------------------------------------- small helpers

    #[inline]
    pub(crate) fn route_edge(&self, v: usize, k: u32) -> Option<u32> {
        let (s, n) = self.route_range[self.v.route[v] as usize];
        (k < n).then(|| self.route_flat[(s + k) as usize])
    }

    /// Next connection for vehicle `v` if it were on road lane `lane` at route index `ridx`.
    #[inline]
    pub(crate) fn nc_for(&self, v: usize, lane: u32, ridx: u32) -> u32 {
        match self.route_edge(v, ridx + 1) {
            None => EXIT,
            Some(e) => self.net.find_conn(lane, e).unwrap_or(DEAD),
        }
    }

    #[inline]
    pub(crate) fn is_internal(&self, lane: u32) -> bool {
        lane >= self.net.road_lanes
    }

    /// Index in `lane_q[lane]` of the first vehicle whose position is `< pos` (vehicles
    /// before it are at or ahead of `pos`).
    #[inline]
    pub(crate) fn split_index(&self, lane: u32, pos: f64) -> usize {
        let p = &self.v.pos;
        self.lane_q[lane as usize].partition_point(|&x| p[x as usize] >= pos)
    }

    pub(crate) fn insert_sorted(&mut self, lane: u32, v: u32) {
        let p = self.v.pos[v as usize];
        let q = &self.lane_q[lane as usize];
        match q.back() {
            None => self.lane_q[lane as usize].push_back(v),
            Some(&b) if self.v.pos[b as usize] >= p => self.lane_q[lane as usize].push_back(v),
            _ => {
                let i = self.split_index(lane, p);
                self.lane_q[lane as usize].insert(i, v);
            }
        }
    }

    pub(crate) fn remove_from_lane(&mut self, v: u32) {
        let lane = self.v.lane[v as usize];
        let i = self.split_index(lane, self.v.pos[v as usize]);
        let q = &mut self.lane_q[lane as usize];
        // The vehicle sits just before the split point (ties: scan a little around it).
        let k = (0..q.len())
            .map(|d| i.saturating_sub(1 + d))
            .chain(i..q.len())
            .find(|&k| q[k] == v)
            .or_else(|| q.iter().position(|&x| x == v));
        if let Some(k) = k {
            q.remove(k);
        }
    }

    #[inline]
    pub(crate) fn active_blockages_on(
        &self,
        lane: u32,
        t: f64,
    ) -> impl Iterator<Item = &Blockage> + '_ {
        let (s, n) = self.lane_blk[lane as usize];
        self.blk_sorted[s as usize..(s + n) as usize]
            .iter()
            .map(|&b| &self.cfg.blockages[b as usize])
            .filter(move |b| b.active_at(t))
    }

    /// Nearest active blockage start ahead of `pos` on `lane` (front not yet past its start).
    #[inline]
    pub(crate) fn blockage_ahead(&self, lane: u32, pos: f64, t: f64) -> Option<f64> {
        self.active_blockages_on(lane, t)
            .map(|b| b.start)
            .find(|&s| s >= pos - 1e-9)
    }

    /// Like [`Self::blockage_ahead`] for vehicle `v`, skipping the blockage it may pass
    /// (one that switched on when it could no longer stop comfortably before it).
    #[inline]
    pub(crate) fn blockage_ahead_for(&self, v: usize, lane: u32, pos: f64) -> Option<f64> {
        let (s, n) = self.lane_blk[lane as usize];
        let t = self.time;
        let pass = self.v.pass_blk[v];
        self.blk_sorted[s as usize..(s + n) as usize]
            .iter()
            .filter(|&&b| b != pass)
            .map(|&b| &self.cfg.blockages[b as usize])
            .filter(|b| b.active_at(t) && b.start >= pos - 1e-9)
            .map(|b| b.start)
            .next()
    }

    /// Blockages switching on in this step: vehicles on their lane that can no longer
    /// stop comfortably before them may pass them (like those already inside).
    fn blockages_switching_on(&mut self) {
        let (t, dt) = (self.time, self.dt);
        for bi in 0..self.cfg.blockages.len() {
            let bl = self.cfg.blockages[bi];
            if !bl.active_at(t) || bl.active_at(t - dt) {
                continue;
            }
            let q = &self.lane_q[bl.lane.0 as usize];
            for &w in q {
                let v = w as usize;
                let d = bl.start - self.v.pos[v];
                if d < -1e-9 {
                    continue;
                }
                let (s, b) = (self.v.speed[v], self.v.decel[v]);
                let vs = krauss::stop_speed(d - self.v.min_gap[v], b, self.dt);
                if vs < s - b * dt - 1e-9 {
                    self.v.pass_blk[v] = bi as u32;
                }
            }
        }
    }

    /// Constraint from everything beyond the end of `lane` for vehicle `v` standing at
    /// `pos` there, where `nc_here` is its next connection from that lane (see [`Ahead`]).
    pub(crate) fn look_ahead(
        &self,
        v: usize,
        lane: u32,
        pos: f64,
        nc_here: u32,
        hz: f64,
        vmax_here: f64,
    ) -> Ahead {
        let (b, tau, mg, dt) = (self.v.decel[v], self.v.tau[v], self.v.min_gap[v], self.dt);
        let ib = self.v.inv_decel[v];
        let mut vs = f64::INFINITY;
        let mut hard = f64::INFINITY;
        let mut leader = NONE;
        let mut gate = None;
        let mut cur = lane;
        let mut ridx = self.v.ridx[v];
        let mut dist = self.net.lanes[lane as usize].length - pos;
        let t = self.time;
        loop {
            // A leader on a later lane may reach back onto this one by its length.
            if dist - self.max_len >= hz {
                break;
            }
            let next = if self.is_internal(cur) {
                let c = self.net.lanes[cur as usize].connection.expect("internal").0;
                ridx += 1;
                self.net.connections[c as usize].to_lane.0
            } else {
                let nc = if cur == lane {
                    nc_here
                } else {
                    self.nc_for(v, cur, ridx)
                };
                if nc == EXIT {
                    break;
                }
                if nc == DEAD || self.v.res[v] != nc || cur != self.v.lane[v] {
                    vs = vs.min(krauss::stop_speed_r(dist, b, ib, dt));
                    hard = hard.min(dist);
                    // A vehicle still leaving the movement it will take is its leader
                    // too, even while it waits at the line: it must keep its gap, so
                    // that being granted right of way never demands hard braking.
                    if nc != DEAD {
                        let via = self.net.connections[nc as usize].via.0 as usize;
                        if let Some(&last) = self.lane_q[via].back() {
                            let l = last as usize;
                            let d = dist + self.v.pos[l] - self.v.length[l];
                            vs = vs.min(krauss::safe_speed_r(
                                d - mg,
                                self.v.speed[l],
                                b,
                                self.v.decel[l],
                                ib,
                                self.v.inv_decel[l],
                                tau,
                                dt,
                            ));
                            if d < hard {
                                hard = d;
                                leader = last;
                            }
                        }
                    }
                    break;
                }
                self.net.connections[nc as usize].via.0
            };
            let nl = &self.net.lanes[next as usize];
            if nl.speed < vmax_here && gate.is_none() {
                gate = Some((dist, nl.speed));
                vs = vs.min((nl.speed * nl.speed + 2.0 * b * dist).sqrt());
            }
            if let Some(&last) = self.lane_q[next as usize].back() {
                let l = last as usize;
                let d = dist + self.v.pos[l] - self.v.length[l];
                vs = vs.min(krauss::safe_speed_r(
                    d - mg,
                    self.v.speed[l],
                    b,
                    self.v.decel[l],
                    ib,
                    self.v.inv_decel[l],
                    tau,
                    dt,
                ));
                if d < hard {
                    hard = d;
                    leader = last;
                }
                break;
            }
            if !self.is_internal(next) {
                if let Some(s) = self.blockage_ahead(next, 0.0, t) {
                    let d = dist + s;
                    vs = vs.min(krauss::stop_speed_r(d - mg, b, ib, dt));
                    hard = hard.min(d);
                    break;
                }
            }
            dist += nl.length;
            cur = next;
        }
        Ahead {
            vs,
            hard,
            leader,
            gate,
        }
    }

    // ---------------------------------------------------------------- the step

    /// Advances the simulation by one step (Δt). Allocation-free after construction.
    pub fn step(&mut self) {
        self.stats = StepStats {
            time: self.time,
            ..StepStats::default()
        };
        self.conflicts.clear();
        if !self.cfg.blockages.is_empty() {
            self.blockages_switching_on();
        }
        self.insertion_phase();
        self.junction_phase();
        self.plan_phase();
        self.move_phase();
        self.time = (self.steps + 1) as f64 * self.dt;
        self.steps += 1;
        self.lane_change_phase();
        self.update_phase();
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

    fn plan_phase(&mut self) {
        let mut ns = std::mem::take(&mut self.next_speed);
        // Owned for the loop, so that the loop writes only locals.
        let mut planned = std::mem::take(&mut self.v.planned);
        let mut advice = std::mem::take(&mut self.v.lc_advice);
        let mut hurry = std::mem::take(&mut self.v.lc_hurry);
        let mut deferred = std::mem::take(&mut self.deferred);
        deferred.clear();
        let mut rng = std::mem::replace(&mut self.rng, ChaCha8Rng::seed_from_u64(0));
        let dt = self.dt;
        let mark = self.steps + 1;
        for lane in 0..self.lane_q.len() as u32 {
            let q = &self.lane_q[lane as usize];
            if q.is_empty() {
                continue;
            }
            let ln = &self.net.lanes[lane as usize];
            let (llen, lspeed) = (ln.length, ln.speed);
            let internal = self.is_internal(lane);
            let has_blk = self.lane_blk[lane as usize].1 > 0;
            for k in 0..q.len() {
                let vi = q[k] as usize;
                let vv = &self.v;
                let (s, a, b, tau, mg) = (
                    vv.speed[vi],
                    vv.accel[vi],
                    vv.decel[vi],
                    vv.tau[vi],
                    vv.min_gap[vi],
                );
                let p = vv.pos[vi];
                let vmax = vv.vmax[vi].min(lspeed);
                let v_next = (s + a * dt).min(vmax);
                let hz = krauss::horizon(v_next, b, tau, dt, mg);
                let mut vs = f64::INFINITY;
                // `obst`: bumper distance to the nearest obstacle (it shields what lies
                // beyond); `cap`: the farthest the front may move this step (no overlap).
                let mut obst;
                let mut cap;
                let mut gate = None;
                if k > 0 {
                    let l = q[k - 1] as usize;
                    let d = vv.pos[l] - vv.length[l] - p;
                    obst = d;
                    // The leader was planned first (front first): it moves by ns[l]·Δt.
                    cap = d + ns[l] * dt;
                    if d < hz {
                        vs = krauss::safe_speed_r(
                            d - mg,
                            vv.speed[l],
                            b,
                            vv.decel[l],
                            vv.inv_decel[vi],
                            vv.inv_decel[l],
                            tau,
                            dt,
                        );
                    }
                    if !internal {
                        let nc = vv.nc[vi];
                        if nc == DEAD || (nc != EXIT && vv.res[vi] != nc) {
                            let d = llen - p;
                            if d < hz {
                                vs = vs.min(krauss::stop_speed_r(d, b, vv.inv_decel[vi], dt));
                                obst = obst.min(d);
                                cap = cap.min(d);
                            }
                        }
                    }
                } else {
                    let ah = self.look_ahead(vi, lane, p, vv.nc[vi], hz, vmax);
                    (vs, obst, gate) = (ah.vs, ah.hard, ah.gate);
                    cap = obst;
                    if ah.leader != NONE {
                        let l = ah.leader as usize;
                        if planned[l] == mark {
                            cap += ns[l] * dt;
                        } else {
                            // Not planned yet: assume it brakes comfortably at most, and
                            // check again once every vehicle is planned.
                            cap += (vv.speed[l] - vv.decel[l] * dt).max(0.0) * dt;
                            deferred.push((vi as u32, ah.leader, obst));
                        }
                    }
                }
                if has_blk {
                    // Not shielded by the leader: that one may be passing the blockage.
                    if let Some(st) = self.blockage_ahead_for(vi, lane, p) {
                        let d = st - p;
                        if d < hz.max(obst) {
                            vs = vs.min(krauss::stop_speed_r(d - mg, b, self.v.inv_decel[vi], dt));
                            cap = cap.min(d);
                        }
                    }
                }
                if !internal {
                    let nc = vv.nc[vi];
                    if nc < DEAD {
                        let vis = self.minor_vis[nc as usize];
                        let d = llen - p;
                        // Approach a minor movement slowly until within visibility of
                        // the line, unless commanded to go or unable to stop anyway.
                        if vis >= 0.0
                            && d > vis
                            && d < hz
                            && !(vv.jcommanded[vi] && vv.jcmd[vi] == Some(JunctionCommand::Go))
                            && krauss::brake_gap(s, b, 0.0, dt) < d
                        {
                            vs = vs.min(krauss::stop_speed(d, b, dt));
                        }
                    }
                }
                let v_des = krauss::desired_speed(vs, s, a, vmax, dt);
                let sigma = vv.sigma[vi];
                let mut v_d = if sigma > 0.0 {
                    krauss::dawdle(v_des, sigma, a, rng.random::<f64>(), dt)
                } else {
                    v_des
                };
                // Lane-change speed advice after dawdling, within [comfortable minimum,
                // safe maximum] (LC2013 `_patchSpeed`, which SUMO's `finalizeSpeed`
                // applies to the dawdled speed): an advised vehicle goes no faster than
                // the advice; else a blocked strategic changer or a blocking leader
                // speeds up (`(max + wanted) / 2`).
                let adv = advice[vi];
                if adv.is_finite() {
                    v_d = v_d.min(adv.max((s - b * dt).max(0.0)).min(v_des));
                } else if hurry[vi] {
                    v_d = 0.5 * (v_des + v_d);
                }
                let mut vn = krauss::finalize(v_d, v_des, s, b, dt);
                if vn * dt > cap {
                    vn = (cap / dt).max(0.0);
                }
                if let Some((gd, gl)) = gate {
                    if vn > gl && vn * dt > gd {
                        vn = gl.max(gd / dt);
                    }
                }
                ns[vi] = vn;
                planned[vi] = mark;
                advice[vi] = f64::INFINITY;
                hurry[vi] = false;
            }
        }
        // Leaders on a later lane were planned after their followers: enforce the
        // no-overlap cap against their actual plans, down each affected lane, until no
        // plan changes (plans only decrease, so this terminates).
        let mut changed = !deferred.is_empty();
        let mut rounds = 0;
        while changed && rounds <= deferred.len() {
            changed = false;
            rounds += 1;
            for &(f, l, d) in &deferred {
                let (f, l) = (f as usize, l as usize);
                let c = (d / dt + ns[l]).max(0.0);
                if ns[f] <= c {
                    continue;
                }
                ns[f] = c;
                changed = true;
                let q = &self.lane_q[self.v.lane[f] as usize];
                for k in 1..q.len() {
                    let (a, x) = (q[k - 1] as usize, q[k] as usize);
                    let c =
                        ((self.v.pos[a] - self.v.length[a] - self.v.pos[x]) / dt + ns[a]).max(0.0);
                    if ns[x] <= c {
                        break;
                    }
                    ns[x] = c;
                }
            }
        }
        self.next_speed = ns;
        self.v.planned = planned;
        self.v.lc_advice = advice;
        self.v.lc_hurry = hurry;
        self.deferred = deferred;
        self.rng = rng;
    }

    fn move_phase(&mut self) {
        let dt = self.dt;
        let mut updates = 0usize;
        let mut emergencies = 0usize;
        for lane in 0..self.lane_q.len() {
            for &v in &self.lane_q[lane] {
                let v = v as usize;
                let (s, vn) = (self.v.speed[v], self.next_speed[v]);
                self.v.acc[v] = (vn - s) / dt;
                let emergency = vn < s - self.v.decel[v] * dt - 1e-9;
                self.v.emergency[v] = emergency;
                emergencies += usize::from(emergency);
                self.v.speed[v] = vn;
                self.v.pos[v] += vn * dt;
            }
            updates += self.lane_q[lane].len();
        }
        self.stats.vehicle_updates = updates;
        self.stats.emergency_brakes = emergencies;
        for lane in 0..self.lane_q.len() as u32 {
            let llen = self.net.lanes[lane as usize].length;
            let internal = self.is_internal(lane);
            while let Some(&v) = self.lane_q[lane as usize].front() {
                let vi = v as usize;
                let p = self.v.pos[vi];
                let exits = !internal && self.v.nc[vi] == EXIT;
                if exits && p >= llen {
                    self.lane_q[lane as usize].pop_front();
                    self.arrive(vi);
                    continue;
                }
                if p <= llen {
                    break;
                }
                if !internal && (self.v.nc[vi] == DEAD || self.v.res[vi] != self.v.nc[vi]) {
                    // Defensive: never enter a junction without right of way.
                    self.v.pos[vi] = llen;
                    break;
                }
                self.lane_q[lane as usize].pop_front();
                self.advance(vi);
            }
        }
    }

    /// Carries a vehicle that has passed the end of its lane onto the following lanes.
    fn advance(&mut self, v: usize) {
        loop {
            let lane = self.v.lane[v];
            let llen = self.net.lanes[lane as usize].length;
            let internal = self.is_internal(lane);
            if !internal && self.v.nc[v] == EXIT && self.v.pos[v] >= llen {
                self.arrive(v);
                return;
            }
            if self.v.pos[v] <= llen {
                self.insert_sorted(lane, v as u32);
                return;
            }
            if internal {
                let c = self.net.lanes[lane as usize]
                    .connection
                    .expect("internal")
                    .0 as usize;
                let to = self.net.connections[c].to_lane.0;
                self.v.pos[v] -= llen;
                self.v.lane[v] = to;
                self.v.ridx[v] += 1;
                self.v.nc[v] = self.nc_for(v, to, self.v.ridx[v]);
                if self.v.pend[v] {
                    self.v.pend[v] = false;
                    let pi = &mut self.pending_in[to as usize];
                    pi.0 -= 1;
                    pi.1 = if pi.0 == 0 {
                        0.0
                    } else {
                        pi.1 - (self.v.length[v] + self.v.min_gap[v])
                    };
                }
            } else {
                let nc = self.v.nc[v];
                if nc == DEAD || self.v.res[v] != nc {
                    self.v.pos[v] = llen;
                    self.insert_sorted(lane, v as u32);
                    return;
                }
                self.v.pos[v] -= llen;
                self.v.lane[v] = self.net.connections[nc as usize].via.0;
                self.v.jcmd[v] = None;
            }
        }
    }

    fn arrive(&mut self, v: usize) {
        self.v.status[v] = VehicleStatus::Arrived;
        self.v.arrival[v] = self.time + self.dt;
        self.release(v);
        self.arrived += 1;
        self.stats.arrived += 1;
    }

    fn update_phase(&mut self) {
        let dt = self.dt;
        let mut running = 0usize;
        let mut vsum = 0.0;
        for lane in 0..self.lane_q.len() {
            let q = &self.lane_q[lane];
            running += q.len();
            for &v in q {
                let v = v as usize;
                let s = self.v.speed[v];
                vsum += s;
                if s < HALTING_SPEED {
                    self.v.wait_total[v] += dt;
                    self.v.wait_cur[v] += dt;
                    if !self.v.halting[v] {
                        self.v.stops[v] += 1;
                        self.v.halting[v] = true;
                    }
                } else {
                    self.v.wait_cur[v] = 0.0;
                    self.v.halting[v] = false;
                }
                if self.v.emergency[v] {
                    self.v.emergencies[v] += 1;
                }
            }
        }
        // Release reservations whose vehicle has left the conflict area.
        for lane in 0..self.net.road_lanes as usize {
            for k in 0..self.lane_q[lane].len() {
                let v = self.lane_q[lane][k] as usize;
                let c = self.v.res[v];
                if c == NONE {
                    continue;
                }
                let cn = &self.net.connections[c as usize];
                let here = self.v.lane[v];
                let passed = if here == cn.to_lane.0 {
                    self.v.pos[v] - self.v.length[v] >= 0.0
                } else {
                    here != cn.from_lane.0 && here != cn.via.0
                };
                if passed {
                    self.release(v);
                }
            }
        }
        self.stats.time = self.time;
        self.stats.running = running;
        self.stats.mean_speed = if running > 0 {
            vsum / running as f64
        } else {
            0.0
        };
        self.stats.waiting_to_depart = self.waiting.len();
        self.stats.conflicts = self.conflicts.len();
    }

    // ---------------------------------------------------------------- queries

    /// Simulation time (s): steps made × Δt.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps made.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Step length Δt (s).
    pub fn step_length(&self) -> f64 {
        self.dt
    }
    /// The network.
    pub fn network(&self) -> &Network {
        &self.net
    }
    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
    /// The demand the simulation was built with (types, routes, departure schedule).
    pub fn demand(&self) -> &Demand {
        &self.demand
    }
    /// Number of vehicles in the demand.
    pub fn vehicle_count(&self) -> usize {
        self.v.len()
    }
    /// Vehicles inserted so far.
    pub fn inserted(&self) -> usize {
        self.inserted
    }
    /// Vehicles arrived so far.
    pub fn arrived(&self) -> usize {
        self.arrived
    }
    /// Vehicles on the network (`inserted − arrived`).
    pub fn running(&self) -> usize {
        self.inserted - self.arrived
    }
    /// Vehicles whose departure time has come but that found no room yet.
    pub fn waiting_to_depart(&self) -> usize {
        self.waiting.len()
    }
    /// Whether every vehicle of the demand has arrived.
    pub fn all_arrived(&self) -> bool {
        self.arrived == self.v.len()
    }
    /// Statistics of the last step.
    pub fn last_step_stats(&self) -> &StepStats {
        &self.stats
    }
    /// Conflicts the junction safety layer resolved in the last step.
    pub fn conflicts(&self) -> &[ConflictEvent] {
        &self.conflicts
    }
    /// Status of a vehicle (`None` for an id outside the demand).
    pub fn status(&self, id: VehicleId) -> Option<VehicleStatus> {
        self.v.status.get(id.0 as usize).copied()
    }
    /// Whether a vehicle has arrived.
    pub fn has_arrived(&self, id: VehicleId) -> bool {
        self.status(id) == Some(VehicleStatus::Arrived)
    }
    /// Running vehicles in id order.
    pub fn running_vehicles(&self) -> impl Iterator<Item = VehicleId> + '_ {
        self.v
            .status
            .iter()
            .enumerate()
            .filter(|(_, s)| **s == VehicleStatus::Running)
            .map(|(i, _)| VehicleId(i as u32))
    }
    /// Vehicles on a lane, front first.
    pub fn lane_vehicles(&self, lane: LaneId) -> impl Iterator<Item = VehicleId> + '_ {
        self.lane_q[lane.0 as usize].iter().map(|&v| VehicleId(v))
    }
    /// Number of vehicles on a lane now.
    pub fn vehicles_on_lane(&self, lane: LaneId) -> usize {
        self.lane_q[lane.0 as usize].len()
    }
    /// Number of vehicles on an edge's lanes now (internal lanes not included).
    pub fn vehicles_on_edge(&self, edge: EdgeId) -> usize {
        let e = &self.net.edges[edge.0 as usize];
        (e.first_lane..e.first_lane + e.lane_count)
            .map(|l| self.lane_q[l as usize].len())
            .sum()
    }
    /// Mean speed of running vehicles after the last step (m/s).
    pub fn mean_speed(&self) -> f64 {
        self.stats.mean_speed
    }
    /// Snapshot of a running vehicle (`None` if not running).
    pub fn vehicle(&self, id: VehicleId) -> Option<VehicleView> {
        let v = id.0 as usize;
        if self.status(id)? != VehicleStatus::Running {
            return None;
        }
        let lane = self.v.lane[v];
        let l = &self.net.lanes[lane as usize];
        let (edge, idx) = match l.edge {
            Some(e) => (e, l.index),
            None => {
                let c = &self.net.connections[l.connection.expect("internal").0 as usize];
                (
                    self.net.lanes[c.from_lane.0 as usize].edge.expect("road"),
                    0,
                )
            }
        };
        Some(VehicleView {
            id,
            lane: LaneId(lane),
            edge,
            lane_index: idx,
            in_junction: l.edge.is_none(),
            position: self.v.pos[v],
            speed: self.v.speed[v],
            acceleration: self.v.acc[v],
            waiting_time: self.v.wait_total[v],
            current_waiting_time: self.v.wait_cur[v],
            route_index: self.v.ridx[v],
        })
    }
    /// Trip record of a vehicle (final once it has arrived).
    pub fn trip(&self, id: VehicleId) -> Option<TripRecord> {
        let v = id.0 as usize;
        if v >= self.v.len() {
            return None;
        }
        let opt = |x: f64| (!x.is_nan()).then_some(x);
        Some(TripRecord {
            vehicle: id,
            scheduled_depart: self.v.depart_time[v],
            depart: opt(self.v.depart[v]),
            arrival: opt(self.v.arrival[v]),
            waiting_time: self.v.wait_total[v],
            stops: self.v.stops[v],
            lane_changes: self.v.lane_changes[v],
            emergency_brakes: self.v.emergencies[v],
        })
    }
    /// Trip records of all vehicles, in id order.
    pub fn trip_records(&self) -> impl Iterator<Item = TripRecord> + '_ {
        (0..self.v.len() as u32).filter_map(|i| self.trip(VehicleId(i)))
    }
    /// All blockages of the run.
    pub fn blockages(&self) -> &[Blockage] {
        &self.cfg.blockages
    }
    /// Blockages active at the current time.
    pub fn active_blockages(&self) -> impl Iterator<Item = &Blockage> + '_ {
        let t = self.time;
        self.cfg.blockages.iter().filter(move |b| b.active_at(t))
    }
    /// Sets one vehicle's lane-change model (overrides the config).
    pub fn set_lane_change_model(&mut self, id: VehicleId, model: LaneChangeModel) {
        if let Some(m) = self.v.lc_model.get_mut(id.0 as usize) {
            *m = model;
        }
    }
    /// Sets whether one vehicle follows junction commands (overrides the config; an
    /// uncommanded vehicle uses the built-in rule of the config).
    pub fn set_junction_commanded(&mut self, id: VehicleId, commanded: bool) {
        if let Some(m) = self.v.jcommanded.get_mut(id.0 as usize) {
            *m = commanded;
            if !commanded {
                self.v.jcmd[id.0 as usize] = None;
            }
        }
    }
}

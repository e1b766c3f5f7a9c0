//! The read API of a simulation and the per-vehicle overrides (lane-change model,
//! junction commands): snapshots of vehicles, trips, lanes and the last step, and each
//! vehicle's relation to the junction ahead (its foes). Owns nothing.

use super::{ConflictEvent, FOE_RANGE, JunctionApproach, SimConfig, Simulation, VehicleView};
use crate::blockage::Blockage;
use crate::error::JunctionRefused;
use crate::ids::VehicleId;
use crate::insertion::Demand;
use crate::junction::FoeFilter;
use crate::network::{ConnectionId, EdgeId, JunctionId, LaneId, Network};
use crate::records::{StepStats, TripRecord};
use crate::vehicles::{DEAD, EXIT, LaneChangeModel, VehicleStatus};

impl Simulation {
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
    /// Teleports so far in the run (see [`SimConfig::time_to_teleport`]).
    pub fn teleports(&self) -> u64 {
        self.tp.count
    }
    /// The state of link (connection) `c` now: its traffic light's, or its static one.
    /// Panics on an id not from this network.
    pub fn link_state(&self, c: crate::network::ConnectionId) -> crate::signals::LinkState {
        self.sig.link[c.0 as usize]
    }
    /// The current phase of traffic light `tl` (index in
    /// [`Network::traffic_lights`]), if there is one; phases are set from the first step.
    pub fn signal_phase(&self, tl: usize) -> Option<usize> {
        self.sig.phase.get(tl).map(|&p| p as usize)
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
        self.counts.inserted
    }
    /// Vehicles arrived so far.
    pub fn arrived(&self) -> usize {
        self.counts.arrived
    }
    /// Vehicles on the network (`inserted − arrived`).
    pub fn running(&self) -> usize {
        self.counts.inserted - self.counts.arrived
    }
    /// Vehicles whose departure time has come but that found no room yet.
    pub fn waiting_to_depart(&self) -> usize {
        self.departs.waiting.len()
    }
    /// Whether every vehicle of the demand has arrived.
    pub fn all_arrived(&self) -> bool {
        self.counts.arrived == self.v.len()
    }
    /// Statistics of the last step.
    pub fn last_step_stats(&self) -> &StepStats {
        &self.stats
    }
    /// Conflicts the junction safety layer resolved in the last step.
    pub fn conflicts(&self) -> &[ConflictEvent] {
        &self.jn.conflicts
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
    /// The lanes with a vehicle on them now, in id order (cheaper than a look at every
    /// lane on a large network).
    pub fn occupied_lanes(&self) -> impl Iterator<Item = LaneId> + '_ {
        self.lane_q.occupied().map(|(l, _)| LaneId(l as u32))
    }
    /// What SUMO's lane getters report for a lane after the last step:
    /// `(vehicles, halting, total length)`: the vehicles on it (`getLastStepVehicleNumber`),
    /// those slower than 0.1 m/s (`getLastStepHaltingNumber`) and the sum of their
    /// lengths (m; `getLastStepLength` is its mean).
    pub fn lane_counts(&self, lane: LaneId) -> (u32, u32, f64) {
        let (mut n, mut halting, mut len) = (0u32, 0u32, 0.0);
        for &v in &self.lane_q[lane.0 as usize] {
            n += 1;
            halting += u32::from(self.v.speed[v as usize] < crate::records::HALTING_SPEED);
            len += self.v.length[v as usize];
        }
        (n, halting, len)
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
            time_loss: self.v.time_loss[v],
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

    // ---------------------------------------------------------------- junctions

    /// The connection vehicle `v` approaches or crosses (with whether it is inside it).
    pub(super) fn approach_conn(&self, v: usize) -> Result<(usize, bool), JunctionRefused> {
        if self.v.status.get(v) != Some(&VehicleStatus::Running) {
            return Err(JunctionRefused::NotRunning);
        }
        let lane = self.v.lane[v];
        if self.is_internal(lane) {
            return Ok((
                self.net.lanes[lane as usize]
                    .connection
                    .expect("internal")
                    .0 as usize,
                true,
            ));
        }
        let nc = self.v.nc[v];
        if nc == EXIT || nc == DEAD {
            return Err(JunctionRefused::NoJunctionAhead);
        }
        Ok((nc as usize, false))
    }

    /// The vehicle's relation to the junction ahead (or the one it is crossing); `None`
    /// if it is not running or its lane does not end at a junction on its route.
    pub fn junction_approach(&self, id: VehicleId) -> Option<JunctionApproach> {
        let v = id.0 as usize;
        let (c, inside) = self.approach_conn(v).ok()?;
        let cn = &self.net.connections[c];
        let distance = if inside {
            0.0
        } else {
            self.net.lanes[self.v.lane[v] as usize].length - self.v.pos[v]
        };
        let nearest = self.nearest_foe(id, FOE_RANGE, FoeFilter::NotGranted);
        Some(JunctionApproach {
            junction: cn.junction,
            incoming_edge: self.net.lanes[cn.from_lane.0 as usize].edge.expect("road"),
            connection: ConnectionId(c as u32),
            distance,
            inside,
            has_right_of_way: self.v.res[v] == c as u32,
            command: self.v.jcmd[v],
            nearest_foe: nearest,
            foe_command: nearest.and_then(|(w, _)| self.v.jcmd[w.0 as usize]),
        })
    }

    /// The nearest vehicle inside or approaching a movement that conflicts with the one
    /// vehicle `id` approaches (or crosses), with its distance to its stop line (0
    /// inside), if any within `range` m. A vehicle inside a conflicting movement counts at
    /// distance 0; otherwise the first vehicle on the foe movement's incoming lane that
    /// heads for it, filtered by `filter`. `None` if `id` is not running or has no
    /// junction ahead.
    pub fn nearest_foe(
        &self,
        id: VehicleId,
        range: f64,
        filter: FoeFilter,
    ) -> Option<(VehicleId, f64)> {
        let (c, _) = self.approach_conn(id.0 as usize).ok()?;
        let mut nearest: Option<(VehicleId, f64)> = None;
        let (s, n) = self.net.connections[c].foes;
        for &f in &self.net.foe_list[s as usize..(s + n) as usize] {
            let fc = &self.net.connections[f as usize];
            let cand = if let Some(&w) = self.lane_q[fc.via.0 as usize].back() {
                Some((w as usize, 0.0))
            } else {
                let from = fc.from_lane.0 as usize;
                self.lane_q[from]
                    .iter()
                    .map(|&w| w as usize)
                    .find(|&w| {
                        self.v.nc[w] == f && (filter == FoeFilter::Any || self.v.res[w] != f)
                    })
                    .map(|w| (w, self.net.lanes[from].length - self.v.pos[w]))
            };
            if let Some((w, d)) = cand {
                if d <= range && nearest.is_none_or(|(_, nd)| d < nd) {
                    nearest = Some((VehicleId(w as u32), d));
                }
            }
        }
        nearest
    }

    /// Number of vehicles holding right of way on a connection (inside or committed).
    pub fn connection_occupancy(&self, c: ConnectionId) -> u32 {
        self.jn.occ[c.0 as usize]
    }

    /// The junction at the end of the vehicle's current road lane, if any.
    pub fn next_junction(&self, id: VehicleId) -> Option<(JunctionId, EdgeId)> {
        self.junction_approach(id)
            .map(|a| (a.junction, a.incoming_edge))
    }
}

//! The read API of a simulation and the per-vehicle overrides (lane-change model,
//! junction commands): snapshots of vehicles, trips, lanes and the last step. Owns
//! nothing.

use super::{ConflictEvent, Simulation, VehicleView};
use crate::blockage::Blockage;
use crate::ids::VehicleId;
use crate::insertion::Demand;
use crate::network::{EdgeId, LaneId, Network};
use crate::records::{StepStats, TripRecord};
use crate::sim::SimConfig;
use crate::vehicles::{LaneChangeModel, VehicleStatus};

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
}

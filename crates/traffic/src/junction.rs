//! Unsignalized junctions: built-in right of way (`priority` with gap acceptance,
//! `right_before_left`), per-vehicle `Yield`/`Go` commands, and the rule-based safety
//! layer (thesis §4.5) that guarantees no two vehicles occupy conflicting movements.
//! This file holds the model and the public API; the step's phase that serves the
//! requests is `sim/right_of_way.rs`.
//!
//! Model. A vehicle may cross a stop line only while it holds a *reservation* of its
//! connection. It requests one when it is within its decision distance
//! `v²/(2b) + v·(τ + Δt) + 2 m` of the stop line (and otherwise plans to stop there).
//! Requests of a step are served in order of estimated arrival (`d / max(v, 0.1)`, kept
//! monotone along each lane, ties by vehicle id); a request is granted when
//! 1. the rule allows it: `Go` always; `Yield` never; otherwise the built-in rule: for
//!    every connection `f` it must yield to, `f` is not occupied and the first vehicle
//!    approaching `f` is not *threatening* — it is not commanded to yield, and it either
//!    is still farther than its own decision distance by more than
//!    `max(v_f, 0.1)·(t_clear + 1 s)`, where `t_clear` is this vehicle's time to clear the
//!    junction from its current speed at full acceleration; a standing foe that has waited
//!    less long than this standing vehicle does not count (this breaks
//!    right-before-left deadlocks);
//! 2. the outgoing lane has room for the vehicle behind its last vehicle and the
//!    vehicles already committed to it (no blocking of the junction box);
//! 3. safety layer: no conflicting connection is occupied. If 1–2 hold and 3 fails, the
//!    vehicle is held and a [`ConflictEvent`](crate::sim::ConflictEvent) is reported.
//!
//! Once a vehicle of a lane is refused, the vehicles behind it on that lane are not
//! served in that step. A reservation is released when the vehicle's rear has left the
//! internal lane (or it changed to a later lane, or arrived). A vehicle holds at most one
//! reservation: with legs shorter than a vehicle's decision distance it requests the next
//! junction only once it has cleared the previous one.

use crate::error::JunctionRefused;
use crate::ids::{JunctionCommand, VehicleId};
use crate::krauss;
use crate::network::{ConnectionId, EdgeId, JunctionId};
use crate::sim::{FOE_RANGE, JunctionApproach, Simulation};
use crate::vehicles::{DEAD, EXIT, VehicleStatus};

/// Which approaching vehicles [`Simulation::nearest_foe`] counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FoeFilter {
    /// Every vehicle heading for a conflicting movement.
    Any,
    /// Only those not yet holding right of way for it (those inside always count).
    NotGranted,
}

/// Extra distance (m) added to the decision distance.
pub const DECISION_MARGIN: f64 = 2.0;
/// Extra time (s) a minor vehicle demands beyond its clearing time (gap acceptance).
pub const GAP_MARGIN: f64 = 1.0;

impl Simulation {
    // ---------------------------------------------------------------- public API

    fn approach_conn(&self, v: usize) -> Result<(usize, bool), JunctionRefused> {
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

    /// Whether `cmd` is legal for the vehicle now (for action masks).
    pub fn check_junction_command(
        &self,
        id: VehicleId,
        cmd: JunctionCommand,
    ) -> Result<(), JunctionRefused> {
        let v = id.0 as usize;
        let (_, inside) = self.approach_conn(v)?;
        if !self.v.jcommanded[v] {
            return Err(JunctionRefused::NotCommanded);
        }
        if inside {
            return Err(JunctionRefused::InsideJunction);
        }
        if cmd == JunctionCommand::Yield {
            let d = self.net.lanes[self.v.lane[v] as usize].length - self.v.pos[v];
            let (s, b) = (self.v.speed[v], self.v.decel[v]);
            if krauss::stop_speed(d, b, self.dt) < s - b * self.dt - 1e-9 {
                return Err(JunctionRefused::CannotStopComfortably);
            }
        }
        Ok(())
    }

    /// Whether `cmd` is legal for the vehicle now.
    pub fn can_command_junction(&self, id: VehicleId, cmd: JunctionCommand) -> bool {
        self.check_junction_command(id, cmd).is_ok()
    }

    /// Commands a vehicle approaching a junction; the command holds until it enters the
    /// junction or is replaced. `Yield` releases right of way already granted. Refused
    /// commands change nothing.
    pub fn command_junction(
        &mut self,
        id: VehicleId,
        cmd: JunctionCommand,
    ) -> Result<(), JunctionRefused> {
        self.check_junction_command(id, cmd)?;
        let v = id.0 as usize;
        self.v.jcmd[v] = Some(cmd);
        // Only right of way for the junction ahead is given up, never that of a
        // junction whose area the vehicle's rear is still leaving.
        if cmd == JunctionCommand::Yield && self.v.res[v] == self.v.nc[v] {
            self.release(v);
        }
        Ok(())
    }

    /// Clears a vehicle's junction command (it falls back to the built-in rule).
    pub fn clear_junction_command(&mut self, id: VehicleId) {
        if let Some(c) = self.v.jcmd.get_mut(id.0 as usize) {
            *c = None;
        }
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

//! Unsignalized junctions: built-in right of way (`priority` with gap acceptance,
//! `right_before_left`), per-vehicle `Yield`/`Go` commands, and the rule-based safety
//! layer (thesis §4.5) that guarantees no two vehicles occupy conflicting movements.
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
//!    vehicle is held and a [`ConflictEvent`] is reported.
//!
//! Once a vehicle of a lane is refused, the vehicles behind it on that lane are not
//! served in that step. A reservation is released when the vehicle's rear has left the
//! internal lane (or it changed to a later lane, or arrived). A vehicle holds at most one
//! reservation: with legs shorter than a vehicle's decision distance it requests the next
//! junction only once it has cleared the previous one.

use crate::error::JunctionRefused;
use crate::krauss;
use crate::network::{ConnectionId, EdgeId, JunctionId};
use crate::sim::{ConflictEvent, FOE_RANGE, JunctionApproach, Request, Simulation, VehicleId};
use crate::vehicles::{DEAD, EXIT, JunctionCommand, NONE, VehicleStatus};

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
    #[inline]
    pub(crate) fn decision_distance(&self, v: usize) -> f64 {
        let s = self.v.speed[v];
        s * s / (2.0 * self.v.decel[v]) + s * (self.v.tau[v] + self.dt) + DECISION_MARGIN
    }

    fn clear_time(&self, v: usize, c: usize) -> f64 {
        let lane = self.v.lane[v] as usize;
        let d = self.net.lanes[lane].length - self.v.pos[v]
            + self.net.connections[c].length
            + self.v.length[v];
        let (s, a) = (self.v.speed[v], self.v.accel[v]);
        let vmax = self.v.vmax[v].min(self.net.lanes[lane].speed).max(s);
        let t_acc = (vmax - s) / a;
        let d_acc = s * t_acc + 0.5 * a * t_acc * t_acc;
        if d <= d_acc {
            ((s * s + 2.0 * a * d).sqrt() - s) / a
        } else {
            t_acc + (d - d_acc) / vmax
        }
    }

    /// First vehicle approaching connection `f` without holding it (front first), if any.
    fn first_approaching(&self, f: usize) -> Option<usize> {
        let from = self.net.connections[f].from_lane.0 as usize;
        self.lane_q[from]
            .iter()
            .map(|&w| w as usize)
            .find(|&w| self.v.nc[w] == f as u32 && self.v.res[w] != f as u32)
    }

    fn rule_allows(&self, v: usize, c: usize) -> bool {
        let rule = self.cfg.junction_control.rule() as usize;
        let (s, n) = self.net.connections[c].yields[rule];
        for &f in &self.net.yield_list[s as usize..(s + n) as usize] {
            let f = f as usize;
            if self.occ[f] > 0 {
                return false;
            }
            let Some(w) = self.first_approaching(f) else {
                continue;
            };
            if self.v.jcommanded[w] && self.v.jcmd[w] == Some(JunctionCommand::Yield) {
                continue;
            }
            let fl = self.net.connections[f].from_lane.0 as usize;
            let dw = self.net.lanes[fl].length - self.v.pos[w];
            let ddw = self.decision_distance(w);
            let threatening = dw <= ddw
                || (dw - ddw) / self.v.speed[w].max(0.1) < self.clear_time(v, c) + GAP_MARGIN;
            if !threatening {
                continue;
            }
            let standing = |x: usize| self.v.speed[x] < crate::records::HALTING_SPEED;
            let breaks_tie = standing(v)
                && standing(w)
                && (self.v.wait_cur[v] > self.v.wait_cur[w] + 1e-9
                    || (self.v.wait_cur[v] == self.v.wait_cur[w] && v < w));
            if !breaks_tie {
                return false;
            }
        }
        true
    }

    fn room_after(&self, v: usize, c: usize) -> bool {
        let to = self.net.connections[c].to_lane.0 as usize;
        let ll = self.net.lanes[to].length;
        let free = match self.lane_q[to].back() {
            Some(&l) => self.v.pos[l as usize] - self.v.length[l as usize],
            None => ll,
        } - self.pending_in[to].1;
        free >= (self.v.length[v] + self.v.min_gap[v]).min(ll)
    }

    fn grant(&mut self, v: usize, c: usize) {
        self.v.res[v] = c as u32;
        self.occ[c] += 1;
        self.occ_holder[c] = v as u32;
        let to = self.net.connections[c].to_lane.0 as usize;
        self.pending_in[to].0 += 1;
        self.pending_in[to].1 += self.v.length[v] + self.v.min_gap[v];
        self.v.pend[v] = true;
    }

    /// Releases the vehicle's reservation (if any).
    pub(crate) fn release(&mut self, v: usize) {
        let c = self.v.res[v];
        if c == NONE {
            return;
        }
        self.v.res[v] = NONE;
        self.occ[c as usize] -= 1;
        if self.v.pend[v] {
            self.v.pend[v] = false;
            let to = self.net.connections[c as usize].to_lane.0 as usize;
            let pi = &mut self.pending_in[to];
            pi.0 -= 1;
            pi.1 = if pi.0 == 0 {
                0.0
            } else {
                pi.1 - (self.v.length[v] + self.v.min_gap[v])
            };
        }
    }

    pub(crate) fn junction_phase(&mut self) {
        if self.net.connections.is_empty() {
            return;
        }
        let mut reqs = std::mem::take(&mut self.requests);
        reqs.clear();
        for &lane in &self.approach_lanes {
            let q = &self.lane_q[lane as usize];
            let ll = self.net.lanes[lane as usize].length;
            let mut floor = 0.0f64;
            for &w in q {
                let v = w as usize;
                let d = ll - self.v.pos[v];
                if d > 250.0 {
                    break;
                }
                if d > self.decision_distance(v) {
                    continue;
                }
                let nc = self.v.nc[v];
                if nc == EXIT {
                    continue;
                }
                if nc == DEAD || (self.v.res[v] != NONE && self.v.res[v] != nc) {
                    break;
                }
                if self.v.res[v] == nc {
                    continue;
                }
                if self.v.jcommanded[v] && self.v.jcmd[v] == Some(JunctionCommand::Yield) {
                    break;
                }
                let key = (d / self.v.speed[v].max(0.1)).max(floor);
                floor = key;
                reqs.push(Request {
                    key,
                    v: w,
                    lane,
                    conn: nc,
                });
            }
        }
        reqs.sort_unstable_by(|a, b| a.key.total_cmp(&b.key).then(a.v.cmp(&b.v)));
        for r in &reqs {
            if self.lane_held[r.lane as usize] {
                continue;
            }
            let (v, c) = (r.v as usize, r.conn as usize);
            let go = self.v.jcommanded[v] && self.v.jcmd[v] == Some(JunctionCommand::Go);
            let ok = (go || self.rule_allows(v, c)) && self.room_after(v, c) && {
                let (s, n) = self.net.connections[c].foes;
                match self.net.foe_list[s as usize..(s + n) as usize]
                    .iter()
                    .find(|&&f| self.occ[f as usize] > 0)
                {
                    None => true,
                    Some(&f) => {
                        self.conflicts.push(ConflictEvent {
                            time: self.time,
                            junction: self.net.connections[c].junction,
                            vehicle: VehicleId(r.v),
                            connection: ConnectionId(r.conn),
                            foe_vehicle: VehicleId(self.occ_holder[f as usize]),
                            foe_connection: ConnectionId(f),
                        });
                        false
                    }
                }
            };
            if ok {
                self.grant(v, c);
            } else {
                self.lane_held[r.lane as usize] = true;
            }
        }
        for r in &reqs {
            self.lane_held[r.lane as usize] = false;
        }
        self.requests = reqs;
    }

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
        self.occ[c.0 as usize]
    }

    /// The junction at the end of the vehicle's current road lane, if any.
    pub fn next_junction(&self, id: VehicleId) -> Option<(JunctionId, EdgeId)> {
        self.junction_approach(id)
            .map(|a| (a.junction, a.incoming_edge))
    }
}

//! Lane changing: the safety check shared by commanded and built-in changes, commanded
//! changes (executed immediately when safe, refused otherwise), and the built-in
//! rule-based model in the spirit of SUMO's LC2013 (the highway's "SUMO built-in"
//! baseline, §6.2.1).
//!
//! Safety (both kinds): the target lane must exist on the same edge, not be closed by an
//! active blockage beside the vehicle, and have a *safe gap*: the vehicle itself could
//! follow the new leader (or a blockage or stop line ahead) without braking harder than
//! its comfortable `b` (`v_safe(g − min_gap, v_l) >= v − b·Δt`), and the new follower
//! could do the same behind it. A lane change is instantaneous (no sublane dynamics).
//!
//! Built-in decision per vehicle and step, after movement, in lane then position order:
//! 1. *strategic*: if its lane is blocked ahead within [`STRATEGIC_LOOKAHEAD`] m (an active
//!    blockage, or the lane does not connect to the route's next edge), change to an
//!    adjacent lane that is not blocked (the faster first) when safe; no cooldown;
//! 2. *speed gain*: after [`LC_COOLDOWN`] s since its last change, move left if the
//!    achievable speed there (`min(v_max, v_safe to the leader there)`) exceeds the
//!    current lane's by more than `max(1, 0.1·v_max)` m/s;
//! 3. *keep right*: after [`KEEP_RIGHT_DELAY`] s since its last change, move right if the
//!    achievable speed there is at least the current one minus 0.5 m/s.
//!
//! Never into a lane that is itself blocked ahead within the strategic look-ahead.

use crate::error::LaneChangeRefused;
use crate::krauss;
use crate::sim::{Simulation, VehicleId};
use crate::vehicles::{DEAD, LaneChangeModel, NONE, VehicleStatus};

/// Direction of a lane change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneChange {
    /// To the next lane on the left (index + 1).
    Left,
    /// To the next lane on the right (index − 1).
    Right,
    /// No change.
    Stay,
}

/// Distance (m) within which a blocked lane ahead triggers a strategic change.
pub const STRATEGIC_LOOKAHEAD: f64 = 200.0;
/// Minimum time (s) between two speed-gain changes of a vehicle.
pub const LC_COOLDOWN: f64 = 3.0;
/// Minimum time (s) after a change before a keep-right change.
pub const KEEP_RIGHT_DELAY: f64 = 5.0;

impl Simulation {
    fn target_lane(&self, v: usize, dir: LaneChange) -> Result<u32, LaneChangeRefused> {
        if self.v.status.get(v) != Some(&VehicleStatus::Running) {
            return Err(LaneChangeRefused::NotRunning);
        }
        let lane = self.v.lane[v];
        if self.is_internal(lane) {
            return Err(LaneChangeRefused::InJunction);
        }
        let l = &self.net.lanes[lane as usize];
        let e = &self.net.edges[l.edge.expect("road").0 as usize];
        let idx = match dir {
            LaneChange::Stay => return Ok(lane),
            LaneChange::Left => l.index + 1,
            LaneChange::Right => l
                .index
                .checked_sub(1)
                .ok_or(LaneChangeRefused::NoSuchLane)?,
        };
        if idx >= e.lane_count {
            return Err(LaneChangeRefused::NoSuchLane);
        }
        Ok(e.first_lane + idx)
    }

    /// Full safety check of moving `v` to road lane `tl` of its edge.
    pub(crate) fn lc_safe(&self, v: usize, tl: u32) -> Result<(), LaneChangeRefused> {
        if self.v.res[v] != NONE {
            return Err(LaneChangeRefused::CommittedToJunction);
        }
        let s = self.v.speed[v];
        let min_speed = s - self.v.decel[v] * self.dt;
        match self.fits_at(v, tl, self.v.pos[v], s, min_speed, true) {
            Ok(()) => Ok(()),
            Err(true) => {
                let (p, back) = (self.v.pos[v], self.v.pos[v] - self.v.length[v]);
                if self
                    .active_blockages_on(tl, self.time)
                    .any(|b| b.start < p + self.v.min_gap[v] && b.end() > back)
                {
                    Err(LaneChangeRefused::Blocked)
                } else {
                    Err(LaneChangeRefused::UnsafeLeader)
                }
            }
            Err(false) => Err(LaneChangeRefused::UnsafeFollower),
        }
    }

    pub(crate) fn execute_lc(&mut self, v: usize, tl: u32) {
        self.remove_from_lane(v as u32);
        self.v.lane[v] = tl;
        self.v.nc[v] = self.nc_for(v, tl, self.v.ridx[v]);
        self.insert_sorted(tl, v as u32);
        self.v.lane_changes[v] += 1;
        self.v.last_lc[v] = self.time;
        self.stats.lane_changes += 1;
    }

    /// Whether a change in `dir` is possible now (for action masks); `Stay` is always
    /// possible for a running vehicle. Does not require the `Commanded` model.
    pub fn check_lane_change(
        &self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused> {
        let v = id.0 as usize;
        let tl = self.target_lane(v, dir)?;
        if dir == LaneChange::Stay {
            return Ok(());
        }
        self.lc_safe(v, tl)
    }

    /// Whether a change in `dir` is possible now.
    pub fn can_change_lane(&self, id: VehicleId, dir: LaneChange) -> bool {
        self.check_lane_change(id, dir).is_ok()
    }

    /// Commands a lane change. It is executed at once (it becomes part of the next step)
    /// when safe, and refused otherwise; the vehicle's model must be `Commanded`.
    pub fn command_lane_change(
        &mut self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused> {
        let v = id.0 as usize;
        if self
            .v
            .lc_model
            .get(v)
            .is_some_and(|m| *m != LaneChangeModel::Commanded)
        {
            return Err(LaneChangeRefused::NotCommanded);
        }
        let tl = self.target_lane(v, dir)?;
        if dir == LaneChange::Stay {
            return Ok(());
        }
        self.lc_safe(v, tl)?;
        self.execute_lc(v, tl);
        Ok(())
    }

    fn lane_blocked_ahead(&self, v: usize, lane: u32) -> bool {
        let p = self.v.pos[v];
        if self
            .blockage_ahead(lane, p, self.time)
            .is_some_and(|s| s - p < STRATEGIC_LOOKAHEAD)
        {
            return true;
        }
        self.nc_for(v, lane, self.v.ridx[v]) == DEAD
            && self.net.lanes[lane as usize].length - p < STRATEGIC_LOOKAHEAD
    }

    fn achievable(&self, v: usize, lane: u32) -> f64 {
        let p = self.v.pos[v];
        let q = &self.lane_q[lane as usize];
        let vmax = self.v.vmax[v].min(self.net.lanes[lane as usize].speed);
        let i = self.split_index(lane, p);
        let i = if i > 0 && q[i - 1] as usize == v {
            i - 1
        } else {
            i
        };
        if i == 0 {
            return vmax;
        }
        let l = q[i - 1] as usize;
        let g = self.v.pos[l] - self.v.length[l] - p - self.v.min_gap[v];
        vmax.min(krauss::safe_speed(
            g,
            self.v.speed[l],
            self.v.decel[v],
            self.v.decel[l],
            self.v.tau[v],
            self.dt,
        ))
    }

    fn try_change(&mut self, v: usize, tl: u32) -> bool {
        if self.lc_safe(v, tl).is_ok() {
            self.execute_lc(v, tl);
            true
        } else {
            false
        }
    }

    fn builtin_decide(&mut self, v: usize) {
        let lane = self.v.lane[v];
        if self.is_internal(lane) || self.v.res[v] != NONE {
            return;
        }
        let l = &self.net.lanes[lane as usize];
        let e = &self.net.edges[l.edge.expect("road").0 as usize];
        let (idx, first, n) = (l.index, e.first_lane, e.lane_count);
        let right = (idx > 0).then(|| first + idx - 1);
        let left = (idx + 1 < n).then(|| first + idx + 1);
        let ok = |t: Option<u32>| t.filter(|&t| !self.lane_blocked_ahead(v, t));
        let (right_ok, left_ok) = (ok(right), ok(left));
        if self.lane_blocked_ahead(v, lane) {
            let mut c = [right_ok, left_ok];
            if let [Some(r), Some(lf)] = c {
                if self.achievable(v, lf) > self.achievable(v, r) {
                    c = [Some(lf), Some(r)];
                }
            }
            for t in c.into_iter().flatten() {
                if self.try_change(v, t) {
                    return;
                }
            }
            return;
        }
        let since = self.time - self.v.last_lc[v];
        if since < LC_COOLDOWN {
            return;
        }
        let cur = self.achievable(v, lane);
        if let Some(t) = left_ok {
            let gain = (0.1 * self.v.vmax[v]).max(1.0);
            if self.achievable(v, t) > cur + gain && self.try_change(v, t) {
                return;
            }
        }
        if since >= KEEP_RIGHT_DELAY {
            if let Some(t) = right_ok {
                if self.achievable(v, t) >= cur - 0.5 {
                    self.try_change(v, t);
                }
            }
        }
    }

    pub(crate) fn lane_change_phase(&mut self) {
        let mut scratch = std::mem::take(&mut self.scratch);
        for ei in 0..self.net.edges.len() {
            let e = &self.net.edges[ei];
            if e.lane_count < 2 {
                continue;
            }
            scratch.clear();
            for l in e.first_lane..e.first_lane + e.lane_count {
                scratch.extend(
                    self.lane_q[l as usize]
                        .iter()
                        .copied()
                        .filter(|&v| self.v.lc_model[v as usize] == LaneChangeModel::Builtin),
                );
            }
            for &v in &scratch {
                self.builtin_decide(v as usize);
            }
        }
        self.scratch = scratch;
    }
}

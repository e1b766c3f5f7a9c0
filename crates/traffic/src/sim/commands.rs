//! The commands of the API: lane changes (executed at once when safe) and junction
//! commands (`Yield`/`Go`), each with the check that tells whether it would be taken
//! (for action masks). Owns nothing.

use super::{Road, Simulation, lane_changes};
use crate::error::{JunctionRefused, LaneChangeRefused};
use crate::ids::{JunctionCommand, LaneChange, VehicleId};
use crate::krauss;
use crate::vehicles::{LaneChangeModel, VehicleStatus};

impl Simulation {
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

    // ---------------------------------------------------------------- lane changes

    /// The road lane a change of `v` in `dir` leads to (its own for `Stay`).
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
        lane_changes::lc_safe(&self.road(), &self.v, &self.lane_q, v, tl)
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
        lane_changes::lc_safe(&self.road(), &self.v, &self.lane_q, v, tl)?;
        let (vs, lane_q, stats) = (&mut self.v, &mut self.lane_q, &mut self.stats);
        lane_changes::execute(&road!(self), vs, lane_q, stats, v, tl);
        Ok(())
    }
}

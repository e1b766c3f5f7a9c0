//! The commands of the API: lane changes (executed at once when safe) and junction
//! commands (`Yield`/`Go`), each with the check that tells whether it would be taken
//! (for action masks). Owns nothing.

use super::Simulation;
use crate::error::JunctionRefused;
use crate::ids::{JunctionCommand, VehicleId};
use crate::krauss;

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
}

//! Internal junctions: the waiting positions of turning traffic inside a junction
//! (SUMO's `cont="1"` links, [`crate::network::Connection::wait_pos`]), under
//! `RightOfWay::Network`. A vehicle on such a connection is admitted in two steps.
//!
//! 1. The way in, up to the waiting position, needs only the light (not red; yellow
//!    only when it can no longer stop) and room before the waiting position: SUMO's
//!    `MSLink::opened` opens a cont link at once (`isCont() && gUsingInternalLanes`),
//!    the foes being checked at the link out of the first internal lane. The way in
//!    takes no occupancy, so the movements it yields to keep theirs, and the vehicles
//!    behind it on a shared lane go on.
//! 2. Approaching or standing at the waiting position, it asks for the crossing: by the
//!    rule and the foes' occupancy as every request, not by the light (it is inside).
//!
//! Owns the way-in accounting (`JunctionState::entry`, the vehicles' `entry_only`) and
//! the crossing requests of the admitted vehicles.

use super::right_of_way::{JunctionState, Request, decision_distance};
use super::road::{LaneQueues, Road};
use crate::network::Network;
use crate::vehicles::VehicleStore;

impl JunctionState {
    /// Admits vehicle `v` to the way in of connection `c`.
    pub fn grant_entry(&mut self, vs: &mut VehicleStore, v: usize, c: usize) {
        vs.res[v] = c as u32;
        vs.entry_only[v] = true;
        let e = &mut self.entry[c];
        e.0 += 1;
        e.1 += vs.length[v] + vs.min_gap[v];
    }

    /// Vehicle `v`, admitted to the way in of `c`, no longer counts there (it was
    /// granted the crossing, or its admission is taken back).
    pub fn leave_entry(&mut self, vs: &mut VehicleStore, v: usize, c: usize) {
        vs.entry_only[v] = false;
        let space = vs.length[v] + vs.min_gap[v];
        let e = &mut self.entry[c];
        e.0 -= 1;
        e.1 = if e.0 == 0 { 0.0 } else { e.1 - space };
    }
}

/// Whether vehicle `v` finds room on the way in of `c`: none admitted yet, or its front
/// gets past the connection's start behind them (its back may stay on the incoming lane,
/// as SUMO's vehicle that entered the first internal lane behind a waiting one).
pub(crate) fn entry_room(net: &Network, jn: &JunctionState, c: usize) -> bool {
    let (k, space) = jn.entry[c];
    k == 0 || space < net.connections[c].wait_pos.unwrap_or(0.0)
}

/// Pushes the crossing requests of the vehicles admitted to a way in: on each
/// connection's internal lane front first, then those still on its incoming lane within
/// their decision distance of the waiting position. Each names the internal lane as its
/// lane, so that a refusal holds the ones behind it on the way in.
pub(crate) fn requests(
    road: &Road,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    jn: &JunctionState,
    reqs: &mut Vec<Request>,
) {
    let net = road.net;
    for &c in &jn.cont_conns {
        if jn.entry[c as usize].0 == 0 {
            continue;
        }
        let cn = &net.connections[c as usize];
        let wait = cn.wait_pos.unwrap_or(0.0);
        let via = cn.via.0;
        let mut floor = 0.0f64;
        let mut push = |reqs: &mut Vec<Request>, w: u32, d: f64| {
            let key = (d / vs.speed[w as usize].max(0.1)).max(floor);
            floor = key;
            reqs.push(Request {
                key,
                v: w,
                lane: via,
                conn: c,
                inside: true,
            });
        };
        let admitted = |w: u32| vs.res[w as usize] == c && vs.entry_only[w as usize];
        for &w in &lanes[via as usize] {
            if admitted(w) {
                push(reqs, w, (wait - vs.pos[w as usize]).max(0.0));
            }
        }
        let from = cn.from_lane.0 as usize;
        let ll = net.lanes[from].length;
        for &w in &lanes[from] {
            if !admitted(w) {
                continue;
            }
            let d = ll - vs.pos[w as usize] + wait;
            if d > decision_distance(vs, road.dt, w as usize) {
                break;
            }
            push(reqs, w, d);
        }
    }
}

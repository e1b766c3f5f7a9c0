//! Phase 7, teleports (SUMO's `time-to-teleport`, `MSVehicleTransfer`): the front
//! vehicle of a road lane that has stood still for `time_to_teleport` s is taken off the
//! network and moved along its route; each step it tries to re-enter at the start of
//! the next edge of its route (on the first lane that fits, lanes leading on along the
//! route first), and it passes an edge it found no room on after that edge's free-flow
//! travel time. At the end of its route it arrives. Off unless
//! [`SimConfig::time_to_teleport`](super::SimConfig::time_to_teleport) is set (SUMO's
//! default is 300 s; the thesis scenarios run without, as their SUMO exports do).
//! Reads `Road`; writes `VehicleStore`, `LaneQueues`, `JunctionState` and
//! [`Teleports`].

use super::right_of_way::JunctionState;
use super::road::{LaneQueues, Road};
use crate::vehicles::{DEAD, VehicleStatus, VehicleStore};

/// Vehicles in transfer and the run's teleport count.
#[derive(Clone, Debug, Default)]
pub(crate) struct Teleports {
    /// Standing time (s) after which a lane's front vehicle is teleported; `None`: never.
    pub after: Option<f64>,
    /// Vehicles in transfer, in the order they left the network.
    pub moving: Vec<u32>,
    /// Per vehicle: the time (s) by which it passes the edge it is trying to enter.
    pub pass_at: Vec<f64>,
    /// Teleports started in the run.
    pub count: u64,
}

/// Starts the teleports of the step and ends those that find room; returns
/// `(teleports started, vehicles arrived by teleport)`.
pub(crate) fn run(
    road: &Road,
    vs: &mut VehicleStore,
    lanes: &mut LaneQueues,
    jn: &mut JunctionState,
    tp: &mut Teleports,
) -> (usize, usize) {
    let Some(after) = tp.after else {
        return (0, 0);
    };
    let net = road.net;
    let mut started = 0;
    let road_lanes = net.road_lanes as usize;
    let mut next = lanes.next_occupied(0, road_lanes);
    while let Some(l) = next {
        next = lanes.next_occupied(l + 1, road_lanes);
        let Some(&w) = lanes[l].front() else {
            continue;
        };
        let v = w as usize;
        if vs.wait_cur[v] + 1e-9 < after {
            continue;
        }
        lanes.pop_front(l);
        jn.release(net, vs, v);
        jn.release_tail(vs, v);
        vs.status[v] = VehicleStatus::Teleporting;
        vs.ridx[v] += 1;
        vs.speed[v] = 0.0;
        vs.wait_cur[v] = 0.0;
        tp.pass_at[v] = road.time + edge_time(road, vs, v);
        tp.moving.push(w);
        tp.count += 1;
        started += 1;
    }
    if tp.moving.is_empty() {
        return (started, 0);
    }
    let mut arrived = 0;
    let mut moving = std::mem::take(&mut tp.moving);
    moving.retain(|&w| {
        let v = w as usize;
        loop {
            let Some(e) = road.routes.edge(vs.route[v], vs.ridx[v]) else {
                // The end of its route.
                vs.status[v] = VehicleStatus::Arrived;
                vs.arrival[v] = road.time;
                arrived += 1;
                return false;
            };
            if enter(road, vs, lanes, v, e) {
                return false;
            }
            if road.time + 1e-9 < tp.pass_at[v] {
                return true;
            }
            vs.ridx[v] += 1;
            tp.pass_at[v] += edge_time(road, vs, v);
        }
    });
    tp.moving = moving;
    (started, arrived)
}

/// Free-flow time (s) of vehicle `v` over its current route edge (0 past the end).
fn edge_time(road: &Road, vs: &VehicleStore, v: usize) -> f64 {
    match road.routes.edge(vs.route[v], vs.ridx[v]) {
        Some(e) => {
            let ed = &road.net.edges[e as usize];
            ed.length / ed.speed.min(vs.vmax[v]).max(0.1)
        }
        None => 0.0,
    }
}

/// Puts `v` back at the start of edge `e` (its current route edge) on the first lane
/// where it fits at rest, lanes that lead on along its route first.
fn enter(road: &Road, vs: &mut VehicleStore, lanes: &mut LaneQueues, v: usize, e: u32) -> bool {
    let net = road.net;
    let ed = &net.edges[e as usize];
    for pass in [true, false] {
        for k in 0..ed.lane_count {
            let lane = ed.first_lane + k;
            let nc = road.nc_for(vs, v, lane, vs.ridx[v]);
            if (nc != DEAD) != pass {
                continue;
            }
            let p = vs.length[v].min(net.lanes[lane as usize].length);
            if super::insert::fits_at(road, vs, lanes, v, lane, p, 0.0, 0.0, false).is_err() {
                continue;
            }
            vs.status[v] = VehicleStatus::Running;
            vs.lane[v] = lane;
            vs.nc[v] = nc;
            vs.pos[v] = p;
            vs.speed[v] = 0.0;
            vs.acc[v] = 0.0;
            lanes.insert_sorted(lane as usize, &vs.pos, v as u32);
            return true;
        }
    }
    false
}

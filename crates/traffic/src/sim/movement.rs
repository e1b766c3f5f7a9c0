//! Phase 4, movement: every running vehicle takes its planned speed and moves
//! (semi-implicit Euler); vehicles past the end of their lane are carried onto the
//! following lanes (internal lane, then the outgoing lane) or arrive at the end of their
//! route. Owns nothing; writes the vehicles' kinematics and lanes, the lane queues and,
//! for vehicles entering or leaving a junction, the junction state.

use super::plan::Plans;
use super::right_of_way::JunctionState;
use super::road::{LaneQueues, Road};
use crate::records::StepStats;
use crate::vehicles::{DEAD, EXIT, VehicleStatus, VehicleStore};

/// Moves every running vehicle by its plan (`plans.next_speed`); counts the updates,
/// emergency brakes and arrivals in `stats`. Returns the number of arrivals.
pub(crate) fn run(
    road: &Road,
    plans: &Plans,
    v: &mut VehicleStore,
    lanes: &mut LaneQueues,
    jn: &mut JunctionState,
    stats: &mut StepStats,
) -> usize {
    let dt = road.dt;
    // Δt = 1 (the default) gets its own copy of the loop, where `·Δt` and `/Δt` fold
    // away (`x·1 = x/1 = x` exactly: bit-identical).
    let (updates, emergencies) = if dt == 1.0 {
        move_all::<true>(dt, plans, v, lanes)
    } else {
        move_all::<false>(dt, plans, v, lanes)
    };
    stats.vehicle_updates = updates;
    stats.emergency_brakes = emergencies;
    let mut arrived = 0;
    // Live over the set: a vehicle carried onto a later lane is met there, as in a
    // scan of every lane.
    let mut next = lanes.next_occupied(0, lanes.len());
    while let Some(l) = next {
        let lane = l as u32;
        let llen = road.net.lanes[lane as usize].length;
        let internal = road.is_internal(lane);
        while let Some(&w) = lanes[lane as usize].front() {
            let wi = w as usize;
            let p = v.pos[wi];
            let exits = !internal && v.nc[wi] == EXIT;
            if exits && p >= llen {
                lanes.pop_front(lane as usize);
                arrive(road, v, jn, wi);
                arrived += 1;
                continue;
            }
            if p <= llen {
                break;
            }
            if !internal && (v.nc[wi] == DEAD || v.res[wi] != v.nc[wi]) {
                // Defensive: never enter a junction without right of way.
                v.pos[wi] = llen;
                break;
            }
            lanes.pop_front(lane as usize);
            arrived += usize::from(advance(road, v, lanes, jn, wi));
        }
        next = lanes.next_occupied(l + 1, lanes.len());
    }
    stats.arrived += arrived;
    arrived
}

/// Every running vehicle takes its plan and moves; returns the updates and the
/// emergency brakes. `DT1`: `dt == 1`.
#[inline(always)]
fn move_all<const DT1: bool>(
    dt: f64,
    plans: &Plans,
    v: &mut VehicleStore,
    lanes: &LaneQueues,
) -> (usize, usize) {
    let dt = if DT1 { 1.0 } else { dt };
    let mut updates = 0usize;
    let mut emergencies = 0usize;
    // Slices of one length: one check of an index covers them all.
    let n = v.params.len();
    let (par, ns) = (&v.params[..n], &plans.next_speed[..n]);
    let (acc, emg, speed, pos) = (
        &mut v.acc[..n],
        &mut v.emergency[..n],
        &mut v.speed[..n],
        &mut v.pos[..n],
    );
    for (_, q) in lanes.occupied() {
        for &w in q {
            let w = w as usize;
            assert!(w < n);
            let (s, vn) = (speed[w], ns[w]);
            acc[w] = (vn - s) / dt;
            let emergency = vn < s - par[w].decel * dt - 1e-9;
            emg[w] = emergency;
            emergencies += usize::from(emergency);
            speed[w] = vn;
            pos[w] += vn * dt;
        }
        updates += q.len();
    }
    (updates, emergencies)
}

/// Carries a vehicle that has passed the end of its lane onto the following lanes;
/// returns whether it arrived.
fn advance(
    road: &Road,
    vs: &mut VehicleStore,
    lanes: &mut LaneQueues,
    jn: &mut JunctionState,
    v: usize,
) -> bool {
    let net = road.net;
    loop {
        let lane = vs.lane[v];
        let llen = net.lanes[lane as usize].length;
        let internal = road.is_internal(lane);
        if !internal && vs.nc[v] == EXIT && vs.pos[v] >= llen {
            arrive(road, vs, jn, v);
            return true;
        }
        if vs.pos[v] <= llen {
            lanes.insert_sorted(lane as usize, &vs.pos, v as u32);
            return false;
        }
        if internal {
            let c = net.lanes[lane as usize].connection.expect("internal").0 as usize;
            let to = net.connections[c].to_lane.0;
            vs.pos[v] -= llen;
            vs.lane[v] = to;
            vs.ridx[v] += 1;
            vs.nc[v] = road.nc_for(vs, v, to, vs.ridx[v]);
            if vs.pend[v] {
                vs.pend[v] = false;
                jn.entered(to as usize, vs.length[v] + vs.min_gap[v]);
            }
        } else {
            let nc = vs.nc[v];
            if nc == DEAD || vs.res[v] != nc {
                vs.pos[v] = llen;
                lanes.insert_sorted(lane as usize, &vs.pos, v as u32);
                return false;
            }
            vs.pos[v] -= llen;
            vs.lane[v] = net.connections[nc as usize].via.0;
            vs.jcmd[v] = None;
        }
    }
}

/// Vehicle `v` reached the end of its route in this step.
fn arrive(road: &Road, vs: &mut VehicleStore, jn: &mut JunctionState, v: usize) {
    vs.status[v] = VehicleStatus::Arrived;
    vs.arrival[v] = road.time + road.dt;
    jn.release(road.net, vs, v);
    jn.release_tail(vs, v);
}

//! Phase 6, update: per-vehicle counters (waiting time, time loss, stops, emergency
//! brakes), the
//! release of junction reservations whose vehicle has left the conflict area, and the
//! step's statistics. Owns nothing.

use super::right_of_way::JunctionState;
use super::road::{LaneQueues, Road};
use crate::records::{HALTING_SPEED, StepStats};
use crate::vehicles::{NONE, VehicleStore};

/// Updates the counters of every running vehicle, releases passed reservations and
/// fills `stats` (running vehicles, mean speed).
pub(crate) fn run(
    road: &Road,
    v: &mut VehicleStore,
    lanes: &LaneQueues,
    jn: &mut JunctionState,
    stats: &mut StepStats,
) {
    let dt = road.dt;
    let mut running = 0usize;
    let mut vsum = 0.0;
    {
        // Slices of one length: one check of an index covers them all.
        let n = v.speed.len();
        let (speed, emergency, vmax) = (&v.speed[..n], &v.emergency[..n], &v.vmax[..n]);
        let time_loss = &mut v.time_loss[..n];
        let (wait_total, wait_cur, halting, stops, emergencies) = (
            &mut v.wait_total[..n],
            &mut v.wait_cur[..n],
            &mut v.halting[..n],
            &mut v.stops[..n],
            &mut v.emergencies[..n],
        );
        for (l, q) in lanes.occupied() {
            let lane = &road.net.lanes[l];
            running += q.len();
            for &w in q {
                let w = w as usize;
                assert!(w < n);
                let s = speed[w];
                vsum += s;
                let vm = vmax[w].min(lane.speed);
                if vm > 0.0 {
                    time_loss[w] += dt * (vm - s).max(0.0) / vm;
                }
                if s < HALTING_SPEED {
                    wait_total[w] += dt;
                    wait_cur[w] += dt;
                    if !halting[w] {
                        stops[w] += 1;
                        halting[w] = true;
                    }
                } else {
                    wait_cur[w] = 0.0;
                    halting[w] = false;
                }
                if emergency[w] {
                    emergencies[w] += 1;
                }
            }
        }
    }
    // Release reservations whose vehicle has left the conflict area.
    let net = road.net;
    for (_, q) in lanes.occupied_below(net.road_lanes as usize) {
        for &w in q {
            let w = w as usize;
            let c = v.res[w];
            if c == NONE {
                continue;
            }
            let cn = &net.connections[c as usize];
            let here = v.lane[w];
            let passed = if here == cn.to_lane.0 {
                v.pos[w] - v.length[w] >= 0.0
            } else {
                here != cn.from_lane.0 && here != cn.via.0
            };
            if passed {
                jn.release(net, v, w);
            }
        }
    }
    // Release the reservations held by backs that have left their junction.
    for (_, q) in lanes.occupied() {
        for &w in q {
            let w = w as usize;
            let c = v.res_tail[w];
            if c != NONE && back_passed(net, v, w, net.connections[c as usize].to_lane.0) {
                jn.release_tail(v, w);
            }
        }
    }
    stats.time = road.time;
    stats.running = running;
    stats.mean_speed = if running > 0 {
        vsum / running as f64
    } else {
        0.0
    };
}

/// Whether the back of vehicle `w` has reached road lane `to` (its front is on `to`, on
/// the internal lane of a connection from `to`, or on that connection's outgoing lane).
fn back_passed(net: &crate::network::Network, v: &VehicleStore, w: usize, to: u32) -> bool {
    let here = v.lane[w];
    let tl = net.lanes[to as usize].length;
    let front = if here == to {
        v.pos[w]
    } else if let Some(c) = net.lanes[here as usize].connection {
        let c = &net.connections[c.0 as usize];
        if c.from_lane.0 != to {
            return true;
        }
        tl + v.pos[w]
    } else {
        match (v.res[w] != NONE).then(|| &net.connections[v.res[w] as usize]) {
            Some(c) if c.from_lane.0 == to && c.to_lane.0 == here => tl + c.length + v.pos[w],
            _ => return true,
        }
    };
    front - v.length[w] >= 0.0
}

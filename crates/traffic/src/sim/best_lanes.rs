//! The best lanes of every route (SUMO's `MSVehicle::updateBestLanes`): per route edge
//! and lane of that edge, how far along the route a vehicle gets from that lane without
//! changing lanes, and the connection it takes into the next edge on the way. Owns the
//! tables ([`BestLanes`]); [`super::road::nc_for`] reads the connection, the lane
//! changer's usable distance ([`usable`]) the reach.
//!
//! SUMO walks the route's edges backward: a lane's length is its own plus the longest
//! of the lanes of the next edge it connects to (`bestConnectedNext`), so a lane that
//! leads into a lane of the next edge that does not continue the route counts only as
//! far as that lane's end, and the vehicle changes lanes early (on a long edge before a
//! short one, the only place it can). Here the same walk keeps, per lane, the last route
//! index it reaches; ties go to the first connection of the lane (the lowest target
//! lane, `Network::find_conn`), so a network where every lane continues the route
//! behaves as before.

use super::road::Routes;
use crate::models::lc2013::BEST_LANES_LOOKAHEAD;
use crate::network::Network;
use crate::vehicles::{DEAD, EXIT};

/// One lane of one route edge.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BestLane {
    /// The connection into the next route edge on the farthest-reaching continuation
    /// (`EXIT` on the last edge, `DEAD` where the lane does not continue the route).
    pub conn: u32,
    /// The last route index reached from this lane without a lane change.
    pub reach: u32,
    /// The usable distance from this lane's start ([`usable`]), static per route edge
    /// and lane, so computed once here (a vehicle waiting to depart asks for it every
    /// step, the lane changer once per edge).
    pub usable: f64,
}

/// The best lanes of every route edge: route edge `i` of the flat route list owns
/// `lanes[off[i]..][..lane_count]`.
#[derive(Clone, Debug, Default)]
pub(crate) struct BestLanes {
    pub off: Vec<u32>,
    pub lanes: Vec<BestLane>,
}

impl BestLanes {
    /// The tables of the routes `flat` / `range` (see [`super::road::Routes`]).
    pub(crate) fn build(net: &Network, flat: &[u32], range: &[(u32, u32)]) -> BestLanes {
        let mut off = vec![0u32; flat.len()];
        let mut total = 0u32;
        for (i, &e) in flat.iter().enumerate() {
            off[i] = total;
            total += net.edges[e as usize].lane_count;
        }
        let mut lanes = vec![
            BestLane {
                conn: DEAD,
                reach: 0,
                usable: 0.0,
            };
            total as usize
        ];
        for &(s, n) in range {
            if n == 0 {
                continue;
            }
            let last = (s + n - 1) as usize;
            let e = &net.edges[flat[last] as usize];
            for k in 0..e.lane_count {
                lanes[(off[last] + k) as usize] = BestLane {
                    conn: EXIT,
                    reach: n - 1,
                    usable: 0.0,
                };
            }
            for i in (s as usize..last).rev() {
                let e = &net.edges[flat[i] as usize];
                let next = &net.edges[flat[i + 1] as usize];
                for k in 0..e.lane_count {
                    let lane = e.first_lane + k;
                    let mut best = BestLane {
                        conn: DEAD,
                        reach: i as u32 - s,
                        usable: 0.0,
                    };
                    let (cs, cn) = net.lanes[lane as usize].out;
                    for &c in &net.lane_out[cs as usize..(cs + cn) as usize] {
                        let to = net.connections[c as usize].to_lane.0;
                        if net.lanes[to as usize].edge.map(|x| x.0) != Some(flat[i + 1]) {
                            continue;
                        }
                        let r = lanes[(off[i + 1] + to - next.first_lane) as usize].reach;
                        if best.conn == DEAD || r > best.reach {
                            best = BestLane {
                                conn: c,
                                reach: r,
                                usable: 0.0,
                            };
                        }
                    }
                    lanes[(off[i] + k) as usize] = best;
                }
            }
            for i in s as usize..=last {
                let e = &net.edges[flat[i] as usize];
                for k in 0..e.lane_count {
                    let b = &mut lanes[(off[i] + k) as usize];
                    let llen = net.lanes[(e.first_lane + k) as usize].length;
                    let edges = &flat[i + 1..=(s + b.reach) as usize];
                    b.usable = usable_along(net, llen, edges);
                }
            }
        }
        BestLanes { off, lanes }
    }
}

/// Usable distance of road lane `lane` at index `ridx` of route `route` when no blockage
/// ends it (the lane changer's): it counts up to the end of the last route edge it
/// reaches without a lane change (SUMO's best-lanes `length`), at most
/// [`BEST_LANES_LOOKAHEAD`]: a lane that leads into one that does not continue the route
/// ends with that one.
pub(crate) fn usable(net: &Network, routes: &Routes, route: u32, lane: u32, ridx: u32) -> f64 {
    let llen = net.lanes[lane as usize].length;
    let reach = match routes.best_lane(net, route, lane, ridx) {
        Some(b) => return b.usable,
        None if super::road::nc_for(net, routes, route, lane, ridx) == DEAD => ridx,
        None => u32::MAX,
    };
    let mut d = llen;
    let mut k = ridx + 1;
    while k <= reach {
        let Some(e) = routes.edge(route, k) else {
            break;
        };
        if d >= BEST_LANES_LOOKAHEAD {
            break;
        }
        d += net.edges[e as usize].length;
        k += 1;
    }
    d.min(BEST_LANES_LOOKAHEAD.max(llen))
}

/// The usable distance of a lane of length `llen` followed by the route edges `edges`
/// it reaches without a lane change: their lengths summed in order until the look-ahead
/// is reached, at most [`BEST_LANES_LOOKAHEAD`] (or the lane's own length). The same
/// sum, in the same order, as [`usable`]'s walk.
fn usable_along(net: &Network, llen: f64, edges: &[u32]) -> f64 {
    let mut d = llen;
    for &e in edges {
        if d >= BEST_LANES_LOOKAHEAD {
            break;
        }
        d += net.edges[e as usize].length;
    }
    d.min(BEST_LANES_LOOKAHEAD.max(llen))
}

//! Phase 2, right of way: the requests of vehicles within their decision distance of a
//! stop line are served in order of estimated arrival; each is granted a reservation of
//! its connection or held (rules: [`crate::junction`]; link states and lights:
//! [`crate::signals`]). A red or yellow light takes back the reservation of a vehicle
//! that has not entered yet and can still stop before the line. Owns the junction state of the
//! safety layer ([`JunctionState`]: occupancy of each connection, vehicles committed to
//! each outgoing lane, the requests and the conflicts of the step).

use super::ConflictEvent;
use super::road::{LaneQueues, Road};
use crate::ids::{JunctionCommand, VehicleId};
use crate::junction::GAP_MARGIN;
use crate::network::{ConnectionId, Network, RightOfWay};
use crate::signals::LinkState;
use crate::vehicles::{DEAD, EXIT, NONE, VehicleStore};

#[derive(Clone, Copy, Debug)]
pub(crate) struct Request {
    pub key: f64,
    pub v: u32,
    pub lane: u32,
    pub conn: u32,
    /// A vehicle admitted to the way in of its connection asks for the crossing
    /// ([`super::internal_junction`]).
    pub inside: bool,
}

/// The junction safety layer's state.
#[derive(Clone, Debug)]
pub(crate) struct JunctionState {
    /// Per connection: vehicles holding a reservation (inside or committed).
    pub occ: Vec<u32>,
    /// Per connection: the last vehicle granted it.
    pub occ_holder: Vec<u32>,
    /// Per lane: vehicles committed to enter it from a junction, and their length with
    /// min gaps (m).
    pub pending_in: Vec<(u32, f64)>,
    /// Per lane: a request was refused in this step (scratch, all false between steps).
    pub lane_held: Vec<bool>,
    /// The requests of the step (scratch), lane by lane in lane order.
    pub requests: Vec<Request>,
    /// The order in which they are served (scratch).
    pub order: Vec<u32>,
    /// Which were served (scratch).
    pub done: Vec<bool>,
    /// Conflicts the safety layer resolved in the step.
    pub conflicts: Vec<ConflictEvent>,
    /// Per connection: vehicles admitted to its way in only, and their length with min
    /// gaps (m) ([`super::internal_junction`]).
    pub entry: Vec<(u32, f64)>,
    /// Connections with an internal junction (`wait_pos`).
    pub cont_conns: Vec<u32>,
}

impl JunctionState {
    /// The empty state of `net` for a demand of `n` vehicles.
    pub fn new(net: &Network, n: usize) -> JunctionState {
        let (nc, nl) = (net.connections.len(), net.lanes.len());
        JunctionState {
            occ: vec![0; nc],
            occ_holder: vec![NONE; nc],
            pending_in: vec![(0, 0.0); nl],
            lane_held: vec![false; nl],
            requests: Vec::with_capacity(n.min(1 << 16)),
            order: Vec::with_capacity(n.min(1 << 16)),
            done: Vec::with_capacity(n.min(1 << 16)),
            conflicts: Vec::with_capacity(nc.max(16)),
            entry: vec![(0, 0.0); nc],
            cont_conns: (0..nc as u32)
                .filter(|&c| net.connections[c as usize].wait_pos.is_some())
                .collect(),
        }
    }

    fn grant(&mut self, net: &Network, vs: &mut VehicleStore, v: usize, c: usize) {
        vs.res[v] = c as u32;
        self.occ[c] += 1;
        self.occ_holder[c] = v as u32;
        let to = net.connections[c].to_lane.0 as usize;
        self.pending_in[to].0 += 1;
        self.pending_in[to].1 += vs.length[v] + vs.min_gap[v];
        vs.pend[v] = true;
    }

    /// Releases the vehicle's reservation (if any).
    pub fn release(&mut self, net: &Network, vs: &mut VehicleStore, v: usize) {
        let c = vs.res[v];
        if c == NONE {
            return;
        }
        vs.res[v] = NONE;
        if vs.entry_only[v] {
            self.leave_entry(vs, v, c as usize);
            return;
        }
        self.occ[c as usize] -= 1;
        if vs.pend[v] {
            vs.pend[v] = false;
            let to = net.connections[c as usize].to_lane.0 as usize;
            self.entered(to, vs.length[v] + vs.min_gap[v]);
        }
    }

    /// Releases the reservation the vehicle's back holds (if any).
    pub fn release_tail(&mut self, vs: &mut VehicleStore, v: usize) {
        let c = vs.res_tail[v];
        if c != NONE {
            vs.res_tail[v] = NONE;
            self.occ[c as usize] -= 1;
        }
    }

    /// A committed vehicle occupying `space` m entered (or no longer heads for) lane `to`.
    #[inline]
    pub fn entered(&mut self, to: usize, space: f64) {
        let pi = &mut self.pending_in[to];
        pi.0 -= 1;
        pi.1 = if pi.0 == 0 { 0.0 } else { pi.1 - space };
    }
}

/// Decision distance of vehicle `v`: `v²/(2b) + v·(τ + Δt) + DECISION_MARGIN`.
#[inline]
pub(crate) fn decision_distance(vs: &VehicleStore, dt: f64, v: usize) -> f64 {
    let s = vs.speed[v];
    s * s / (2.0 * vs.decel[v]) + s * (vs.tau[v] + dt) + crate::junction::DECISION_MARGIN
}

/// [`decision_distance`] at the speed `v` would reach in this step at full acceleration:
/// a vehicle moving up in a queue at a green light asks while it could still stop
/// after speeding up, instead of creeping to the line first (SUMO has no requests: its
/// vehicles follow their leader through an open link, `MSLink::opened`).
#[inline]
fn decision_distance_accelerating(vs: &VehicleStore, dt: f64, v: usize) -> f64 {
    let s = (vs.speed[v] + vs.accel[v] * dt).min(vs.vmax[v].max(vs.speed[v]));
    s * s / (2.0 * vs.decel[v]) + s * (vs.tau[v] + dt) + crate::junction::DECISION_MARGIN
}

/// Time for `v` to clear the junction by connection `c` from its speed at full
/// acceleration.
fn clear_time(road: &Road, vs: &VehicleStore, v: usize, c: usize) -> f64 {
    let net = road.net;
    let lane = vs.lane[v] as usize;
    // Inside (on the connection's internal lane, `super::internal_junction`), the
    // movement is what remains of that lane.
    let ahead = if road.is_internal(lane as u32) {
        0.0
    } else {
        net.connections[c].length
    };
    let d = net.lanes[lane].length - vs.pos[v] + ahead + vs.length[v];
    travel_time(road, vs, v, d)
}

/// Time for `v` to cover `d` m from its speed at full acceleration, up to its lane's
/// speed limit.
fn travel_time(road: &Road, vs: &VehicleStore, v: usize, d: f64) -> f64 {
    let lane = vs.lane[v] as usize;
    let (s, a) = (vs.speed[v], vs.accel[v]);
    let vmax = vs.vmax[v].min(road.net.lanes[lane].speed).max(s);
    let t_acc = (vmax - s) / a;
    let d_acc = s * t_acc + 0.5 * a * t_acc * t_acc;
    if d <= d_acc {
        ((s * s + 2.0 * a * d).sqrt() - s) / a
    } else {
        t_acc + (d - d_acc) / vmax
    }
}

/// First vehicle approaching connection `f` without holding it (front first), if any.
fn first_approaching(
    net: &Network,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    f: usize,
) -> Option<usize> {
    let from = net.connections[f].from_lane.0 as usize;
    lanes[from]
        .iter()
        .map(|&w| w as usize)
        .find(|&w| vs.nc[w] == f as u32 && (vs.res[w] != f as u32 || vs.entry_only[w]))
}

fn rule_allows(
    road: &Road,
    rule: RightOfWay,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    jn: &JunctionState,
    v: usize,
    c: usize,
) -> bool {
    let net = road.net;
    for &f in net.yield_slice(c, rule) {
        let f = f as usize;
        if jn.occ[f] > 0 {
            return false;
        }
        // Vehicles behind a red light will not pass (SUMO: no `willPass` approach).
        if road.links[f] == LinkState::Red {
            continue;
        }
        let Some(w) = first_approaching(net, vs, lanes, f) else {
            continue;
        };
        if vs.jcommanded[w] && vs.jcmd[w] == Some(JunctionCommand::Yield) {
            continue;
        }
        // Nor will one whose way out is full: SUMO registers its approach with
        // `willPass = false` (`MSVehicle::checkRewindLinkLanes`) and its foes ignore it.
        if rule == RightOfWay::Network && !room_after(net, vs, lanes, jn, w, f) {
            continue;
        }
        let fl = net.connections[f].from_lane.0 as usize;
        let dw = net.lanes[fl].length - vs.pos[w];
        let ddw = decision_distance(vs, road.dt, w);
        let threatening = if rule == RightOfWay::Network {
            // SUMO's `MSLink::blockedByFoe`: the foe arrives before `v` has left the
            // junction plus the minor time gap (`jmTimegapMinor`, 1 s by default); the
            // foe's arrival at full acceleration (SUMO: by its approach plan).
            travel_time(road, vs, w, dw) < clear_time(road, vs, v, c) + GAP_MARGIN
        } else {
            dw <= ddw || (dw - ddw) / vs.speed[w].max(0.1) < clear_time(road, vs, v, c) + GAP_MARGIN
        };
        if !threatening {
            continue;
        }
        let standing = |x: usize| vs.speed[x] < crate::records::HALTING_SPEED;
        let breaks_tie = standing(v)
            && standing(w)
            && (vs.wait_cur[v] > vs.wait_cur[w] + 1e-9
                || (vs.wait_cur[v] == vs.wait_cur[w] && v < w));
        if !breaks_tie {
            return false;
        }
    }
    true
}

fn room_after(
    net: &Network,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    jn: &JunctionState,
    v: usize,
    c: usize,
) -> bool {
    let to = net.connections[c].to_lane.0 as usize;
    let ll = net.lanes[to].length;
    let free = match lanes[to].back() {
        Some(&l) => vs.pos[l as usize] - vs.length[l as usize],
        None => ll,
    } - jn.pending_in[to].1;
    free >= (vs.length[v] + vs.min_gap[v]).min(ll)
}

/// Whether vehicle `v` can still brake to a stop `d` m ahead at its comfortable
/// deceleration (SUMO's test at a yellow light: `brakeGap < seen`).
#[inline]
fn can_stop(vs: &VehicleStore, dt: f64, v: usize, d: f64) -> bool {
    crate::krauss::brake_gap(vs.speed[v], vs.decel[v], 0.0, dt) < d
}

/// Distance (m) from the stop line within which a halted vehicle counts as having
/// stopped at it (stop signs, all-way stops, right turns on red).
const AT_LINE: f64 = 1.5;

/// The link's state lets vehicle `v` (on road lane `lane`) enter connection `c` now:
/// not red; yellow only when it can no longer stop; links that demand a stop (under
/// the network's rule, or a light's `s`) only once it halted at the line.
fn link_open(
    road: &Road,
    rule: RightOfWay,
    vs: &VehicleStore,
    v: usize,
    c: usize,
    lane: u32,
) -> bool {
    let state = road.links[c];
    let d = road.net.lanes[lane as usize].length - vs.pos[v];
    match state {
        LinkState::Red => false,
        LinkState::Yellow => !can_stop(vs, road.dt, v, d),
        s if s.must_stop_first()
            && (rule == RightOfWay::Network || road.net.connections[c].signal.is_some()) =>
        {
            d <= AT_LINE && vs.speed[v] < crate::records::HALTING_SPEED
        }
        _ => true,
    }
}

/// Serves one request: grants the reservation or holds the lane.
fn serve(
    road: &Road,
    rule: RightOfWay,
    vs: &mut VehicleStore,
    lanes: &LaneQueues,
    jn: &mut JunctionState,
    r: &Request,
) {
    let net = road.net;

    if jn.lane_held[r.lane as usize] {
        return;
    }
    let (v, c) = (r.v as usize, r.conn as usize);
    let go = vs.jcommanded[v] && vs.jcmd[v] == Some(JunctionCommand::Go);
    if !r.inside && !go && rule == RightOfWay::Network && net.connections[c].wait_pos.is_some() {
        // The way in to an internal junction (`super::internal_junction`).
        if link_open(road, rule, vs, v, c, r.lane)
            && super::internal_junction::entry_room(net, jn, c)
        {
            jn.grant_entry(vs, v, c);
        } else {
            jn.lane_held[r.lane as usize] = true;
        }
        return;
    }
    let ok = (r.inside || link_open(road, rule, vs, v, c, r.lane))
        && (go
            || (rule == RightOfWay::Network && road.links[c].is_major())
            || rule_allows(road, rule, vs, lanes, jn, v, c))
        && room_after(net, vs, lanes, jn, v, c)
        && {
            let (s, n) = net.connections[c].foes;
            match net.foe_list[s as usize..(s + n) as usize]
                .iter()
                .find(|&&f| jn.occ[f as usize] > 0)
            {
                None => true,
                Some(&f) => {
                    jn.conflicts.push(ConflictEvent {
                        time: road.time,
                        junction: net.connections[c].junction,
                        vehicle: VehicleId(r.v),
                        connection: ConnectionId(r.conn),
                        foe_vehicle: VehicleId(jn.occ_holder[f as usize]),
                        foe_connection: ConnectionId(f),
                    });
                    false
                }
            }
        };
    if ok {
        if vs.entry_only[v] {
            jn.leave_entry(vs, v, c);
        }
        jn.grant(net, vs, v, c);
    } else {
        jn.lane_held[r.lane as usize] = true;
    }
}

/// Serves the step's requests: grants reservations (`v.res`, `v.pend`, `jn`) or holds
/// the requesting lane, reporting conflicts in `jn.conflicts`.
pub(crate) fn run(
    road: &Road,
    rule: RightOfWay,
    vs: &mut VehicleStore,
    lanes: &LaneQueues,
    jn: &mut JunctionState,
) {
    let net = road.net;
    if net.connections.is_empty() {
        return;
    }
    let mut reqs = std::mem::take(&mut jn.requests);
    reqs.clear();
    // The occupied approach lanes (road lanes with a connection), in id order.
    for (l, q) in lanes.occupied_below(net.road_lanes as usize) {
        if net.lanes[l].out.1 == 0 {
            continue;
        }
        let lane = l as u32;
        let ll = net.lanes[lane as usize].length;
        let mut floor = 0.0f64;
        // A vehicle ahead on this lane will stop at the line (it holds no reservation
        // and asks for none in this step): none behind it may hold or take one. Under
        // the network's rule only: the thesis scenarios keep the rule their published
        // results were made with (applied there, it moves their episode lengths by up
        // to 5 %; see docs/decisions/2026-12-25-reservations-behind-a-stop.md).
        let gate_behind = rule == RightOfWay::Network;
        let mut stopping_ahead = false;
        for &w in q {
            let v = w as usize;
            let d = ll - vs.pos[v];
            if d > 250.0 {
                break;
            }
            let nc = vs.nc[v];
            if stopping_ahead {
                if vs.res[v] != NONE && vs.res[v] == nc {
                    jn.release(net, vs, v);
                }
                continue;
            }
            let dd = if rule == RightOfWay::Network {
                decision_distance_accelerating(vs, road.dt, v)
            } else {
                decision_distance(vs, road.dt, v)
            };
            if d > dd {
                stopping_ahead |= gate_behind && nc != EXIT && vs.res[v] != nc;
                continue;
            }
            if nc == EXIT {
                continue;
            }
            let r = vs.res[v];
            if r != NONE
                && r != nc
                && vs.res_tail[v] == NONE
                && net.connections[r as usize].to_lane.0 == lane
            {
                // Its front is past the junction behind it, its back is not (a lane
                // shorter than the vehicle): the back keeps that reservation while the
                // front asks for the next junction (SUMO: a vehicle approaches the next
                // link while still occupying the previous one's internal lane,
                // `MSVehicle::processLinkApproaches` and its further lanes).
                vs.res_tail[v] = r;
                vs.res[v] = NONE;
            }
            if nc == DEAD || (vs.res[v] != NONE && vs.res[v] != nc) {
                break;
            }
            if vs.res[v] == nc {
                // A light turned red or yellow: a vehicle that can still stop does.
                if !matches!(road.links[nc as usize], LinkState::Red | LinkState::Yellow)
                    || !can_stop(vs, road.dt, v, d)
                {
                    continue;
                }
                jn.release(net, vs, v);
            }
            if vs.jcommanded[v] && vs.jcmd[v] == Some(JunctionCommand::Yield) {
                break;
            }
            let key = (d / vs.speed[v].max(0.1)).max(floor);
            floor = key;
            reqs.push(Request {
                key,
                v: w,
                lane,
                conn: nc,
                inside: false,
            });
        }
    }
    if rule == RightOfWay::Network {
        super::internal_junction::requests(road, vs, lanes, jn, &mut reqs);
    }
    // Served by estimated arrival, ties by vehicle id; the requests of one lane in its
    // order (a tie may sort a vehicle before the one ahead of it: that one goes first).
    let mut order = std::mem::take(&mut jn.order);
    order.clear();
    order.extend(0..reqs.len() as u32);
    order.sort_unstable_by(|&a, &b| {
        let (a, b) = (&reqs[a as usize], &reqs[b as usize]);
        a.key.total_cmp(&b.key).then(a.v.cmp(&b.v))
    });
    let mut done = std::mem::take(&mut jn.done);
    done.clear();
    done.resize(reqs.len(), false);
    for &i in &order {
        let i = i as usize;
        if done[i] {
            continue;
        }
        let mut first = i;
        while first > 0 && !done[first - 1] && reqs[first - 1].lane == reqs[i].lane {
            first -= 1;
        }
        for k in first..=i {
            done[k] = true;
            serve(road, rule, vs, lanes, jn, &reqs[k]);
        }
    }
    jn.order = order;
    jn.done = done;
    for r in &reqs {
        jn.lane_held[r.lane as usize] = false;
    }
    jn.requests = reqs;
}

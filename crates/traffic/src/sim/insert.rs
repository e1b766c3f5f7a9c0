//! Phase 1, insertion: due departures join the waiting list, and those that find room
//! are inserted, first-come first-served per depart lane (rules: [`crate::insertion`]).
//! Owns the departure queue ([`DepartQueue`]) and the fit test shared with lane
//! changing ([`fits_at`]: leader, blockage and follower gaps at a position).

use super::road::{self, LaneQueues, Road, look_ahead_with};
use crate::insertion::{BEST_LANE, Demand};
use crate::krauss::{self, min_nn};
use crate::models::car_following::{CarFollowing, Ego, Krauss, Lead};
use crate::network::Network;
use crate::vehicles::{NONE, VehicleStatus, VehicleStore};

/// Departures not yet inserted.
#[derive(Clone, Debug)]
pub(crate) struct DepartQueue {
    /// Vehicles by departure time (ties by id).
    pub order: Vec<u32>,
    /// Index into `order` of the next departure not yet due.
    pub next: usize,
    /// Due vehicles that found no room yet, in order of their due time.
    pub waiting: Vec<u32>,
    /// Per lane: an insertion failed there in this step (scratch, all false between steps).
    pub lane_fail: Vec<bool>,
    /// Per vehicle: depart lane (`BEST_LANE`: chosen at insertion, [`best_lane`]),
    /// position (`NaN`: the vehicle's length) and speed.
    pub lane: Vec<u32>,
    pub pos: Vec<f64>,
    pub speed: Vec<f64>,
    /// The lanes marked in `lane_fail` in this step (scratch).
    pub failed: Vec<u32>,
    /// The usable distance of each lane of a depart edge ([`best_lane`]'s scratch).
    pub usable: Vec<f64>,
}

impl DepartQueue {
    /// The queue of `demand` on `net`, its departures in `order`.
    pub fn new(net: &Network, demand: &Demand, order: Vec<u32>) -> DepartQueue {
        let n = demand.departures.len();
        DepartQueue {
            order,
            next: 0,
            waiting: Vec::with_capacity(n),
            lane_fail: vec![false; net.lanes.len()],
            lane: demand
                .departures
                .iter()
                .map(|d| match d.lane {
                    BEST_LANE => BEST_LANE,
                    k => {
                        let e = demand.routes[d.route.0 as usize][0];
                        net.lane_id(e, k).expect("validated").0
                    }
                })
                .collect(),
            pos: demand
                .departures
                .iter()
                .map(|d| d.pos.unwrap_or(f64::NAN))
                .collect(),
            speed: demand.departures.iter().map(|d| d.speed).collect(),
            failed: Vec::with_capacity(net.lanes.len()),
            usable: Vec::with_capacity(
                net.edges
                    .iter()
                    .map(|e| e.lane_count as usize)
                    .max()
                    .unwrap_or(0),
            ),
        }
    }
}

/// The depart lane of vehicle `w` (`BEST_LANE`) at its front position `p` on the first
/// edge of its route: of the lanes whose usable distance along the route is the longest,
/// the one with the largest gap from `p` to its last vehicle (ties: the rightmost); none
/// with a gap: the least occupied (SUMO `MSEdge::getDepartLane`, `BEST_FREE`, and
/// `getFreeLane`).
/// `usable` is scratch (one usable distance per lane of the edge), so that a vehicle
/// waiting to depart costs no allocation and each lane's usable distance is computed once.
fn best_lane(
    road: &Road,
    v: &VehicleStore,
    lanes: &LaneQueues,
    w: usize,
    p: f64,
    usable: &mut Vec<f64>,
) -> u32 {
    let net = road.net;
    let route = v.route[w];
    let e = &net.edges[road.routes.edge(route, 0).expect("a route") as usize];
    usable.clear();
    usable.extend(
        (e.first_lane..e.first_lane + e.lane_count)
            .map(|l| super::best_lanes::usable(net, road.routes, route, l, 0)),
    );
    let best = usable.iter().copied().fold(0.0, f64::max);
    let candidates = || {
        (e.first_lane..)
            .zip(usable.iter())
            .filter(move |&(_, &u)| u >= best - 1e-9)
            .map(|(l, _)| l)
    };
    let mut by_gap = (NONE, 0.0);
    for l in candidates() {
        let len = net.lanes[l as usize].length;
        let gap = lanes[l as usize].back().map_or(len, |&b| v.pos[b as usize]) - p;
        if gap > by_gap.1 {
            by_gap = (l, gap);
        }
    }
    if by_gap.0 != NONE {
        return by_gap.0;
    }
    // No lane with a gap: the least occupied (only then is the occupancy summed).
    let mut by_occ = (e.first_lane, f64::INFINITY);
    for l in candidates() {
        let occ: f64 = lanes[l as usize]
            .iter()
            .map(|&x| v.length[x as usize] + v.min_gap[x as usize])
            .sum();
        if occ < by_occ.1 {
            by_occ = (l, occ);
        }
    }
    by_occ.0
}

/// Inserts the due vehicles that fit; returns how many were inserted.
pub(crate) fn run(
    road: &Road,
    dq: &mut DepartQueue,
    v: &mut VehicleStore,
    lanes: &mut LaneQueues,
) -> usize {
    let t = road.time;
    while dq.next < dq.order.len() {
        let w = dq.order[dq.next];
        if v.depart_time[w as usize] > t + 1e-9 {
            break;
        }
        dq.waiting.push(w);
        dq.next += 1;
    }
    if dq.waiting.is_empty() {
        return 0;
    }
    let mut inserted = 0;
    let DepartQueue {
        waiting,
        lane_fail,
        lane: dep_lane,
        pos: dep_pos,
        speed: dep_speed,
        failed,
        usable,
        ..
    } = dq;
    failed.clear();
    waiting.retain(|&w| {
        let w = w as usize;
        let lane = match dep_lane[w] {
            BEST_LANE => {
                let l = road.routes.edge(v.route[w], 0).expect("a route");
                let e = &road.net.edges[l as usize];
                let first = e.first_lane;
                // Every lane of the edge refused a vehicle in this step: whichever one
                // `best_lane` picks refuses this one too, so do not pick.
                if (first..first + e.lane_count).all(|k| lane_fail[k as usize]) {
                    return true;
                }
                let p = base_pos(road, v, w, first, dep_pos[w]);
                best_lane(road, v, lanes, w, p, usable)
            }
            l => l,
        };
        if lane_fail[lane as usize] {
            return true;
        }
        if try_insert(road, v, lanes, w, lane, dep_pos[w], dep_speed[w]) {
            inserted += 1;
            false
        } else {
            lane_fail[lane as usize] = true;
            failed.push(lane);
            true
        }
    });
    for &l in failed.iter() {
        lane_fail[l as usize] = false;
    }
    inserted
}

fn try_insert(
    road: &Road,
    v: &mut VehicleStore,
    lanes: &mut LaneQueues,
    w: usize,
    lane: u32,
    dep_pos: f64,
    s: f64,
) -> bool {
    let p = base_pos(road, v, w, lane, dep_pos);
    if fits_at(road, v, lanes, w, lane, p, s, s, false).is_err() {
        return false;
    }
    v.status[w] = VehicleStatus::Running;
    v.lane[w] = lane;
    v.ridx[w] = 0;
    v.nc[w] = road.nc_for(v, w, lane, 0);
    v.pos[w] = p;
    v.speed[w] = s;
    v.acc[w] = 0.0;
    v.depart[w] = road.time;
    lanes.insert_sorted(lane as usize, &v.pos, w as u32);
    true
}

/// The front position of `w` departing on `lane` at `dep_pos`: SUMO's `base` for
/// `NaN`, the back at the lane's start, or on a lane shorter than the vehicle the front
/// at its end (the back sticks out behind).
fn base_pos(road: &Road, v: &VehicleStore, w: usize, lane: u32, dep_pos: f64) -> f64 {
    if dep_pos.is_nan() {
        v.length[w].min(road.net.lanes[lane as usize].length)
    } else {
        dep_pos
    }
}

/// Whether follower `f` may have a vehicle at speed `s` (comfortable deceleration
/// `b_l`) `gap` m (net of `f`'s min gap) ahead: the gap is SUMO's secure gap of `f`'s
/// model ([`krauss::secure_gap`],
/// [`Idm::secure_gap`](crate::models::idm::Idm::secure_gap)) and, for Krauss, `f` need not
/// brake harder than its `decel`. `inv_b_l` is `1 / b_l`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn follower_ok(
    vs: &VehicleStore,
    dt: f64,
    f: usize,
    gap: f64,
    s: f64,
    b_l: f64,
    inv_b_l: f64,
) -> bool {
    let p = &vs.params[f];
    let (vf, bf, tf, ibf) = (vs.speed[f], p.decel, p.tau, p.inv_decel);
    if let Some(m) = vs.idm_of(f) {
        // SUMO's `isInsertionSuccess`: the follower's secure gap.
        return gap >= 0.0 && gap >= m.secure_gap(vf, s) - 1e-9;
    }
    gap >= 0.0
        && gap >= krauss::secure_gap_r(vf, s, bf, b_l, ibf, inv_b_l, tf, dt) - 1e-9
        && krauss::safe_speed_r(gap, s, bf, b_l, ibf, inv_b_l, tf, dt) >= vf - bf * dt - 1e-9
}

/// Whether a vehicle standing on `lane` with its back at `back`, speed `s` and
/// deceleration `b_l` leaves the vehicles coming from the internal lanes feeding
/// `lane` their secure gap ([`follower_ok`]; `inv_b_l = 1 / b_l`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn upstream_ok(
    road: &Road,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    lane: u32,
    back: f64,
    s: f64,
    b_l: f64,
    inv_b_l: f64,
) -> bool {
    let net = road.net;
    let (st, n) = net.lanes[lane as usize].inn;
    for &c in &net.lane_in[st as usize..(st + n) as usize] {
        let cn = &net.connections[c as usize];
        let via = cn.via.0 as usize;
        let (f, extra) = match lanes[via].front() {
            Some(&f) => (f as usize, net.lanes[via].length),
            None => match lanes[cn.from_lane.0 as usize].front() {
                Some(&f) if vs.res[f as usize] == c => (
                    f as usize,
                    net.lanes[via].length + net.lanes[cn.from_lane.0 as usize].length,
                ),
                _ => continue,
            },
        };
        let gap = back + extra - vs.pos[f] - vs.min_gap[f];
        if !follower_ok(vs, road.dt, f, gap, s, b_l, inv_b_l) {
            return false;
        }
    }
    true
}

/// Whether vehicle `v` (of length `len`, speed `s`) fits at front position `p` on
/// `lane`: leader gap (Krauss safe speed >= `min_speed`; with `secure_leader` also
/// SUMO's secure gap to a leading vehicle, as for a lane change), blockages, and the
/// follower's secure gap ([`follower_ok`]). `Err(true)`: the leader side fails,
/// `Err(false)`: the follower side. By the vehicle's car-following model.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fits_at(
    road: &Road,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    v: usize,
    lane: u32,
    p: f64,
    s: f64,
    min_speed: f64,
    secure_leader: bool,
) -> Result<(), bool> {
    match vs.idm_of(v) {
        None => fits_at_with(
            road,
            vs,
            lanes,
            v,
            lane,
            p,
            s,
            min_speed,
            secure_leader,
            Krauss,
        ),
        Some(m) => fits_at_with(road, vs, lanes, v, lane, p, s, min_speed, secure_leader, m),
    }
}

/// [`fits_at`] by model `m`.
#[allow(clippy::too_many_arguments)]
fn fits_at_with<M: CarFollowing>(
    road: &Road,
    vs: &VehicleStore,
    lanes: &LaneQueues,
    v: usize,
    lane: u32,
    p: f64,
    s: f64,
    min_speed: f64,
    secure_leader: bool,
    m: M,
) -> Result<(), bool> {
    let pv = &vs.params[v];
    let (len, mg, b, tau, dt) = (pv.length, pv.min_gap, pv.decel, pv.tau, road.dt);
    let ib = pv.inv_decel;
    let t = road.time;
    let back = p - len;
    if road
        .active_blockages_on(lane, t)
        .any(|bl| bl.start < p + mg && bl.end() > back)
    {
        return Err(true);
    }
    let q = &lanes[lane as usize];
    let i = road::split_index(q, &vs.pos, p);
    let i = if i > 0 && q[i - 1] as usize == v {
        i - 1
    } else {
        i
    };
    let ego = Ego {
        speed: s,
        decel: b,
        inv_decel: ib,
        tau,
        // Read by IDM only.
        vmax: if M::KRAUSS {
            f64::INFINITY
        } else {
            pv.vmax.min(road.net.lanes[lane as usize].speed)
        },
    };
    let lead = |l: usize| Lead {
        speed: vs.speed[l],
        decel: vs.params[l].decel,
        inv_decel: vs.params[l].inv_decel,
    };
    let secure =
        |l: usize, gap: f64| !secure_leader || gap >= m.secure_gap(&ego, &lead(l), dt) - 1e-9;
    let mut vsafe;
    if i > 0 {
        let l = q[i - 1] as usize;
        let pl = &vs.params[l];
        let d = vs.pos[l] - pl.length - p;
        if d - mg < 0.0 || !secure(l, d - mg) {
            return Err(true);
        }
        vsafe = m.insertion_follow_speed(&ego, d - mg, &lead(l), dt);
    } else {
        let nc = road.nc_for(vs, v, lane, vs.ridx[v]);
        // SUMO's insertion looks ahead by the braking distance whatever the model
        // (`MSLane::isInsertionSuccess`), IDM included.
        let hz = krauss::horizon(s.max(min_speed) + vs.accel[v] * dt, b, tau, dt, mg);
        let hz = if secure_leader {
            hz.max(krauss::brake_gap_r(s, b, ib, tau, dt) + mg)
        } else {
            hz
        };
        let ah = look_ahead_with(
            road,
            vs,
            lanes,
            v,
            lane,
            p,
            nc,
            hz,
            f64::INFINITY,
            m,
            &ego,
            true,
        );
        if ah.hard < 0.0 || (ah.leader != NONE && !secure(ah.leader as usize, ah.hard - mg)) {
            return Err(true);
        }
        vsafe = ah.vs;
    }
    if let Some(st) = road.blockage_ahead(lane, p, t) {
        // Krauss' stop speed does not constrain beyond its horizon; IDM's would, but
        // SUMO's insertion does not look that far.
        if M::KRAUSS
            || st - p < krauss::horizon(s.max(min_speed) + vs.accel[v] * dt, b, tau, dt, mg)
        {
            vsafe = min_nn(vsafe, m.stop_speed(&ego, st - p - mg, dt));
        }
    }
    if vsafe < min_speed - 1e-9 {
        return Err(true);
    }
    let j = if q.get(i).is_some_and(|&x| x as usize == v) {
        i + 1
    } else {
        i
    };
    if let Some(&f) = q.get(j) {
        let f = f as usize;
        let gap = back - vs.pos[f] - vs.min_gap[f];
        if !follower_ok(vs, dt, f, gap, s, b, ib) {
            return Err(false);
        }
    } else if !upstream_ok(road, vs, lanes, lane, back, s, b, ib) {
        return Err(false);
    }
    Ok(())
}

//! Phase 5, lane changes: SUMO's lane changer (`MSLaneChanger`). Per multi-lane edge it
//! takes the vehicles front to back, asks the model ([`crate::models::lc2013`]) and applies
//! its decisions; it owns the lane snapshots ([`LcState`]), the safety check and the change
//! (commanded changes use them too). Reads `Road`; writes `VehicleStore`, `LaneQueues`, the
//! step's lane-change count. Rationale: `docs/decisions/2026-12-25-lc2013-model.md`.

mod neighbourhood;
#[cfg(test)]
mod tests;

use super::best_lanes;
use super::insert;
use super::road::{LaneQueues, Road};
use crate::error::LaneChangeRefused;
use crate::ids::LaneChange;
use crate::models::lc2013::{self, Decision};
use crate::network::Network;
use crate::records::StepStats;
use crate::vehicles::{LaneChangeModel, NONE, VehicleStore};
use neighbourhood::Snapshots;

/// The lane changer's state: per-edge cache, lane snapshots and scratch, sized up front.
#[derive(Clone, Debug)]
pub(crate) struct LcState {
    cache: LcCache,
    /// Per road lane of a multi-lane edge, valid for the edge being decided: the
    /// snapshot of its queue, positions and occupation prefix sums; empty for others.
    lanes: Vec<LcLane>,
    /// The vehicles of the edge being decided, front to back.
    order: Vec<u32>,
    /// LC2013's per-step decay factors `0.5^Δt`, `0.8^Δt`.
    decay: [f64; 2],
    /// Scratch: the deciding vehicle's usable distance per lane of its edge.
    usable: [f64; 64],
}

impl LcState {
    /// The state for `vehicles` vehicles on `net`, whose lane queues `lane_q` are sized.
    pub(crate) fn new(net: &Network, lane_q: &LaneQueues, vehicles: usize, dt: f64) -> Self {
        // Only the lanes of multi-lane road edges are decided by the lane-change model.
        let lanes = net
            .lanes
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let multi = l
                    .edge
                    .is_some_and(|e| net.edges[e.0 as usize].lane_count >= 2);
                if multi {
                    LcLane::with_capacity(lane_q[k].capacity())
                } else {
                    LcLane::default()
                }
            })
            .collect();
        LcState {
            cache: LcCache::new(vehicles),
            lanes,
            order: Vec::with_capacity(vehicles),
            decay: [0.5f64.powf(dt), 0.8f64.powf(dt)],
            usable: [0.0; 64],
        }
    }
}

/// The lane changer's per-edge cache (valid during the decisions of one edge).
#[derive(Clone, Debug)]
struct LcCache {
    /// `(route, route index)` that `route_d` holds the distances for.
    route_key: (u32, u32),
    /// Bit `k`: lane `k` of the edge has blockages (of any time).
    blk_lanes: u64,
    /// Per lane of the edge: the usable distance without blockages (`best_lanes::usable`,
    /// a function of the lane, the route and the route index only) for `route_key`.
    route_d: [f64; 64],
    /// The merge's buffers: the edge's lane snapshots' positions and vehicles one after
    /// the other, each lane closed by −∞ and `NONE`.
    mpos: Vec<f64>,
    mids: Vec<u32>,
}

impl LcCache {
    fn new(vehicles: usize) -> Self {
        LcCache {
            route_key: (NONE, NONE),
            blk_lanes: 0,
            route_d: [0.0; 64],
            mpos: Vec::with_capacity(vehicles + 64),
            mids: Vec::with_capacity(vehicles + 64),
        }
    }
}

/// The changer's snapshot of one road lane of a multi-lane edge, valid during the
/// decisions of its edge (rebuilt at their start and after each change on the lane):
/// the hot loops read it instead of the lane's ring buffer and the vehicle store.
#[derive(Clone, Debug, Default)]
struct LcLane {
    /// The lane's queue (front first).
    ids: Vec<u32>,
    /// The positions of `ids`.
    pos: Vec<f64>,
    /// `occ[i]`: the summed length + min gap of the first `i` vehicles of the queue.
    occ: Vec<f64>,
}

impl LcLane {
    fn with_capacity(cap: usize) -> Self {
        LcLane {
            ids: Vec::with_capacity(cap),
            pos: Vec::with_capacity(cap),
            occ: Vec::with_capacity(cap + 1),
        }
    }

    /// Rebuilds the snapshot from the lane's queue: at the start of an edge's decisions
    /// and after a change, the only events in the phase that move a vehicle in a queue.
    fn rebuild(&mut self, q: &std::collections::VecDeque<u32>, vs: &VehicleStore) {
        self.ids.clear();
        self.pos.clear();
        self.occ.clear();
        // The partial sums of `Iterator::sum` over the queue front to back, from its
        // neutral element (so that each one is bit-identical to that sum).
        let mut acc: f64 = std::iter::empty::<f64>().sum();
        self.occ.push(acc);
        let (a, b) = q.as_slices();
        self.ids.extend_from_slice(a);
        self.ids.extend_from_slice(b);
        // One pass for the positions and the sums (sized first: no capacity checks).
        self.pos.resize(self.ids.len(), 0.0);
        self.occ.resize(self.ids.len() + 1, 0.0);
        for ((&w, p), o) in self.ids.iter().zip(&mut self.pos).zip(&mut self.occ[1..]) {
            *p = vs.pos[w as usize];
            acc += vs.length[w as usize] + vs.min_gap[w as usize];
            *o = acc;
        }
    }
}

/// The merge over the `lanes <= N` lanes of an edge: `mpos` / `mids` hold the lanes'
/// positions and vehicles one after the other, each lane closed by −∞, lane `k` from
/// `cur[k]` on. Emits the vehicles front to back, ties to the lowest lane. The state is
/// fixed-size arrays updated by selects (no data-dependent branch); the slots beyond
/// `lanes` stay at −∞ and are never taken (positions are finite).
#[inline(always)]
fn merge_lanes<const N: usize>(
    mpos: &[f64],
    mids: &[u32],
    lanes: usize,
    mut cur: [usize; N],
    mut emit: impl FnMut(u32),
) {
    let mut head = [f64::NEG_INFINITY; N];
    for j in 0..lanes {
        head[j] = mpos[cur[j]];
    }
    for _ in 0..mpos.len() - lanes {
        let mut k = 0;
        let mut hk = head[0];
        for (j, &h) in head.iter().enumerate().skip(1) {
            if h > hk {
                k = j;
                hk = h;
            }
        }
        let mut c = cur[0];
        for (j, &cj) in cur.iter().enumerate().skip(1) {
            if j == k {
                c = cj;
            }
        }
        emit(mids[c]);
        let h = mpos[c + 1];
        for j in 0..N {
            if j == k {
                cur[j] = c + 1;
                head[j] = h;
            }
        }
    }
}

/// Runs the built-in lane-change model over every multi-lane edge.
pub(crate) fn run(
    road: &Road,
    vs: &mut VehicleStore,
    lane_q: &mut LaneQueues,
    lc: &mut LcState,
    stats: &mut StepStats,
) {
    if vs.any_idm {
        run_with::<true>(road, vs, lane_q, lc, stats, |_, _| {});
    } else {
        run_with::<false>(road, vs, lane_q, lc, stats, |_, _| {});
    }
}

/// [`run`], showing `inspect` each vehicle's neighbourhood and decision before it is
/// applied (the reference test).
fn run_with<const IDM: bool>(
    road: &Road,
    vs: &mut VehicleStore,
    lane_q: &mut LaneQueues,
    lc: &mut LcState,
    stats: &mut StepStats,
    mut inspect: impl FnMut(&Snapshots<IDM>, &Decision),
) {
    let mut order = std::mem::take(&mut lc.order);
    // The edges with a vehicle, in id order (an edge's lanes are numbered after the
    // lanes of the edges before it): an empty edge has nothing to decide, and its
    // lanes' snapshots are read only during its own decisions. An edge's changes stay
    // on its lanes, so the next edge can be found before them.
    let net = road.net;
    let road_lanes = net.road_lanes as usize;
    let mut next = lane_q.next_occupied(0, road_lanes);
    while let Some(l) = next {
        let e = &net.edges[net.lanes[l].edge.expect("a road lane").0 as usize];
        next = lane_q.next_occupied((e.first_lane + e.lane_count) as usize, road_lanes);
        if e.lane_count < 2 {
            continue;
        }
        order.clear();
        lc.cache.route_key = (NONE, NONE);
        let (first, n) = (e.first_lane, e.lane_count);
        lc.cache.blk_lanes = (0..n)
            .filter(|&k| road.lane_blk[(first + k) as usize].1 != 0)
            .fold(0, |m, k| m | 1 << k);
        for k in first..first + n {
            lc.lanes[k as usize].rebuild(&lane_q[k as usize], vs);
        }
        // SUMO's changer takes the vehicles front to back over all lanes of the edge
        // (`MSLaneChanger::findCandidate`; ties: the rightmost lane), so that a blocking
        // follower hears of the changer ahead in the same phase: a merge of the lanes'
        // snapshots, just rebuilt, copied one after the other into `mpos` / `mids`.
        let lanes = &lc.lanes[first as usize..(first + n) as usize];
        let (mpos, mids) = (&mut lc.cache.mpos, &mut lc.cache.mids);
        mpos.clear();
        mids.clear();
        let mut cur = [0usize; 64];
        for (k, snap) in lanes.iter().enumerate() {
            cur[k] = mpos.len();
            mpos.extend_from_slice(&snap.pos);
            mpos.push(f64::NEG_INFINITY);
            mids.extend_from_slice(&snap.ids);
            mids.push(NONE);
        }
        let lc_model = &vs.lc_model;
        let emit = |w: u32| {
            if lc_model[w as usize] == LaneChangeModel::Builtin {
                order.push(w);
            }
        };
        let (mpos, mids) = (&lc.cache.mpos[..], &lc.cache.mids[..]);
        let c = cur;
        match n {
            2 => merge_lanes::<2>(mpos, mids, 2, [c[0], c[1]], emit),
            3 => merge_lanes::<3>(mpos, mids, 3, [c[0], c[1], c[2]], emit),
            4 => merge_lanes::<4>(mpos, mids, 4, [c[0], c[1], c[2], c[3]], emit),
            _ => merge_lanes::<64>(mpos, mids, n as usize, c, emit),
        }
        for &v in &order {
            vs.lc_coop[v as usize] = 0;
        }
        // Per lane of the edge: the last and the first vehicle blocked from an urgent
        // change (`lastBlocked`, `firstBlocked`), and the cursor of the split search.
        let mut blocked = [(NONE, NONE); 64];
        let mut hints = [0usize; 64];
        for &v in &order {
            let (v, edge) = (v as usize, (first, n));
            decide_and_apply(
                road,
                vs,
                lane_q,
                lc,
                stats,
                v,
                edge,
                &mut blocked,
                &mut hints,
                &mut inspect,
            );
        }
    }
    lc.order = order;
}

/// The model's decision for vehicle `v` on the edge `(first lane, lane count)`, applied;
/// nothing when it may not change now (inside a junction, or committed to one).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn decide_and_apply<const IDM: bool>(
    road: &Road,
    vs: &mut VehicleStore,
    lane_q: &mut LaneQueues,
    lc: &mut LcState,
    stats: &mut StepStats,
    v: usize,
    (first, n): (u32, u32),
    blocked: &mut [(u32, u32); 64],
    hints: &mut [usize; 64],
    inspect: &mut impl FnMut(&Snapshots<IDM>, &Decision),
) {
    let lane = vs.lane[v];
    if road.is_internal(lane) || vs.res[v] != NONE || vs.res_tail[v] != NONE {
        return;
    }
    debug_assert!((first..first + n).contains(&lane));
    // The route part of the usable distances, cached per edge for one route and route
    // index (it depends on nothing else).
    let key = (vs.route[v], vs.ridx[v]);
    if lc.cache.route_key != key {
        for k in 0..n {
            lc.cache.route_d[k as usize] =
                best_lanes::usable(road.net, road.routes, key.0, first + k, key.1);
        }
        lc.cache.route_key = key;
    }
    // The usable distances into the state's scratch (sized for 64 lanes up front).
    let usable = &mut lc.usable[..n as usize];
    fill_usable(road, vs, &lc.cache, v, first, usable);
    let lanes = &lc.lanes[first as usize..(first + n) as usize];
    let nb = Snapshots::new(
        road, vs, lane_q, lanes, blocked, hints, usable, v, first, lc.decay,
    );
    let d = lc2013::decide(&nb);
    inspect(&nb, &d);
    apply(road, vs, lane_q, lc, stats, v, first, &d, blocked);
}

/// The usable distances of `v` on the lanes of its edge (from `first`) into `out`: the
/// route part from the cache, unless a lane with blockages has one ahead.
#[inline(always)]
fn fill_usable(
    road: &Road,
    vs: &VehicleStore,
    cache: &LcCache,
    v: usize,
    first: u32,
    out: &mut [f64],
) {
    for (k, d) in out.iter_mut().enumerate() {
        *d = cache.route_d[k];
        if cache.blk_lanes & 1 << k != 0
            && let Some(b) = usable_blockage(road, vs, v, first + k as u32)
        {
            *d = b;
        }
    }
}

/// Usable distance (m) of road lane `lane` for vehicle `v` when a blockage ends it: the
/// start of the first active blockage of `lane` that `v` has not passed when it lies
/// ahead of its front; `None` otherwise (at once on a lane without blockages).
#[inline(always)]
fn usable_blockage(road: &Road, vs: &VehicleStore, v: usize, lane: u32) -> Option<f64> {
    let (s, n) = road.lane_blk[lane as usize];
    if n == 0 {
        return None;
    }
    let p = vs.pos[v];
    let pass = vs.pass_blk[v];
    let back = p - vs.length[v];
    // The first active one not passed that ends ahead of the back, by start.
    for &bi in &road.blk_sorted[s as usize..(s + n) as usize] {
        if bi == pass {
            continue;
        }
        let b = &road.blockages[bi as usize];
        if b.active_at(road.time) && b.end() > back {
            return (b.start >= p - 1e-9).then_some(b.start);
        }
    }
    None
}

/// Applies decision `d` of vehicle `v` (edge from lane `first`): its new state and speed
/// advices, its neighbours' advices, its blocked mark, and the change.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn apply(
    road: &Road,
    vs: &mut VehicleStore,
    lane_q: &mut LaneQueues,
    lc: &mut LcState,
    stats: &mut StepStats,
    v: usize,
    first: u32,
    d: &Decision,
    blocked: &mut [(u32, u32); 64],
) {
    vs.lc_state[v] = d.state;
    vs.lc_advice[v] = d.advice;
    if d.hurry {
        vs.lc_hurry[v] = true;
    }
    if let Some(a) = &d.leader {
        advise_neighbour(vs, a);
    }
    if let Some(a) = &d.follower {
        advise_neighbour(vs, a);
    }
    let from = vs.lane[v];
    if d.blocked {
        let bl = &mut blocked[(from - first) as usize];
        bl.0 = v as u32;
        if bl.1 == NONE {
            bl.1 = v as u32;
        }
    }
    let tl = match d.change {
        LaneChange::Stay => return,
        LaneChange::Left => from + 1,
        LaneChange::Right => from - 1,
    };
    execute(road, vs, lane_q, stats, v, tl);
    lc.lanes[from as usize].rebuild(&lane_q[from as usize], vs);
    lc.lanes[tl as usize].rebuild(&lane_q[tl as usize], vs);
}

/// Applies the model's advice `a` to a neighbour.
#[inline(always)]
fn advise_neighbour(vs: &mut VehicleStore, a: &lc2013::Advice) {
    let w = a.id as usize;
    vs.lc_advice[w] = vs.lc_advice[w].min(a.speed);
    if a.hurry {
        vs.lc_hurry[w] = true;
    }
    if a.coop != 0 {
        vs.lc_coop[w] = a.coop;
    }
}

/// Full safety check of moving `v` to road lane `tl` of its edge: not committed to a
/// junction, and `insert::fits_at` there at its position and speed (the changer's
/// secure gaps to the new leader and follower, `MSLaneChanger::checkChange`, with the
/// Krauss checks as the hard layer: no one brakes harder than `decel`).
pub(crate) fn lc_safe(
    road: &Road,
    vs: &VehicleStore,
    lane_q: &LaneQueues,
    v: usize,
    tl: u32,
) -> Result<(), LaneChangeRefused> {
    if vs.res[v] != NONE || vs.res_tail[v] != NONE {
        return Err(LaneChangeRefused::CommittedToJunction);
    }
    let s = vs.speed[v];
    let min_speed = s - vs.decel[v] * road.dt;
    match insert::fits_at(road, vs, lane_q, v, tl, vs.pos[v], s, min_speed, true) {
        Ok(()) => Ok(()),
        Err(true) => Err(leader_side_refusal(road, vs, v, tl)),
        Err(false) => Err(LaneChangeRefused::UnsafeFollower),
    }
}

/// [`lc_safe`]'s refusal when the leader side of `fits_at` fails: a blockage beside the
/// vehicle, else the leader.
fn leader_side_refusal(road: &Road, vs: &VehicleStore, v: usize, tl: u32) -> LaneChangeRefused {
    let (p, back) = (vs.pos[v], vs.pos[v] - vs.length[v]);
    if road
        .active_blockages_on(tl, road.time)
        .any(|b| b.start < p + vs.min_gap[v] && b.end() > back)
    {
        LaneChangeRefused::Blocked
    } else {
        LaneChangeRefused::UnsafeLeader
    }
}

/// Moves `v` to road lane `tl` of its edge at once (checked by [`lc_safe`] before).
pub(crate) fn execute(
    road: &Road,
    vs: &mut VehicleStore,
    lane_q: &mut LaneQueues,
    stats: &mut StepStats,
    v: usize,
    tl: u32,
) {
    lane_q.remove(vs.lane[v] as usize, &vs.pos, v as u32);
    vs.lane[v] = tl;
    vs.nc[v] = road.nc_for(vs, v, tl, vs.ridx[v]);
    lane_q.insert_sorted(tl as usize, &vs.pos, v as u32);
    vs.lane_changes[v] += 1;
    vs.last_lc[v] = road.time;
    // LC2013 `changed()`.
    vs.lc_state[v] = lc2013::State::default();
    stats.lane_changes += 1;
}

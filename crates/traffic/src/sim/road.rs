//! What every phase reads and no phase writes during a step: the network, the routes,
//! the blockages with their per-lane index and the clock ([`Road`]); the per-lane vehicle
//! order ([`LaneQueues`]) and its sorted-insert helpers; and the look-ahead beyond the
//! end of a vehicle's lane ([`look_ahead`]), shared by planning and insertion.

use std::collections::VecDeque;

use super::best_lanes::{BestLane, BestLanes};
use crate::blockage::Blockage;
use crate::krauss::min_nn;
use crate::models::car_following::{CarFollowing, Ego, Lead};
use crate::network::Network;
use crate::vehicles::{DEAD, EXIT, NONE, VehicleStore};

/// Per lane: the running vehicles, front (largest position) first; with the set of
/// lanes that hold any, so that the phases visit the occupied lanes only (SUMO's
/// `MSEdgeControl` keeps its active lanes for the same reason: on a city network most
/// lanes are empty at any step, and a visit to every lane in every phase was most of a
/// step's cost). Reads index it like a slice; writes go through its methods, which keep
/// the set exact. The occupied lanes are visited in index order, the order of a full
/// scan that skips the empty ones, so results do not depend on it.
#[derive(Clone, Debug)]
pub(crate) struct LaneQueues {
    queues: Vec<VecDeque<u32>>,
    /// Bit `l % 64` of word `l / 64`: lane `l`'s queue is not empty.
    occupied: Vec<u64>,
}

impl std::ops::Index<usize> for LaneQueues {
    type Output = VecDeque<u32>;
    #[inline]
    fn index(&self, lane: usize) -> &VecDeque<u32> {
        &self.queues[lane]
    }
}

impl LaneQueues {
    /// Empty queues, one per given (pre-sized) queue.
    pub fn new(queues: Vec<VecDeque<u32>>) -> LaneQueues {
        let mut occupied = vec![0u64; queues.len().div_ceil(64)];
        for (l, q) in queues.iter().enumerate() {
            if !q.is_empty() {
                occupied[l / 64] |= 1 << (l % 64);
            }
        }
        LaneQueues { queues, occupied }
    }

    /// Number of lanes.
    #[inline]
    pub fn len(&self) -> usize {
        self.queues.len()
    }

    /// The first occupied lane at or after `from` and before `end`, read from the set
    /// as it is now (a phase that moves vehicles onto later lanes meets them there, as
    /// a full scan would).
    #[inline]
    pub fn next_occupied(&self, from: usize, end: usize) -> Option<usize> {
        let mut w = from / 64;
        if w >= self.occupied.len() {
            return None;
        }
        let mut bits = self.occupied[w] & (!0u64 << (from % 64));
        loop {
            if bits != 0 {
                let l = w * 64 + bits.trailing_zeros() as usize;
                return (l < end).then_some(l);
            }
            w += 1;
            if w >= self.occupied.len() || w * 64 >= end {
                return None;
            }
            bits = self.occupied[w];
        }
    }

    /// The occupied lanes before `end` with their queues, in index order.
    #[inline]
    pub fn occupied_below(&self, end: usize) -> impl Iterator<Item = (usize, &VecDeque<u32>)> {
        let mut next = self.next_occupied(0, end);
        std::iter::from_fn(move || {
            let l = next?;
            next = self.next_occupied(l + 1, end);
            Some((l, &self.queues[l]))
        })
    }

    /// Every occupied lane with its queue, in index order.
    #[inline]
    pub fn occupied(&self) -> impl Iterator<Item = (usize, &VecDeque<u32>)> {
        self.occupied_below(self.queues.len())
    }

    /// Removes and returns the front vehicle of `lane`.
    #[inline]
    pub fn pop_front(&mut self, lane: usize) -> Option<u32> {
        let q = &mut self.queues[lane];
        let w = q.pop_front();
        if q.is_empty() {
            self.occupied[lane / 64] &= !(1 << (lane % 64));
        }
        w
    }

    /// Inserts `v` into `lane`'s queue by its position ([`insert_sorted`]).
    #[inline]
    pub fn insert_sorted(&mut self, lane: usize, pos: &[f64], v: u32) {
        insert_sorted(&mut self.queues[lane], pos, v);
        self.occupied[lane / 64] |= 1 << (lane % 64);
    }

    /// Removes `v` (at its position) from `lane`'s queue ([`remove_from_lane`]).
    pub fn remove(&mut self, lane: usize, pos: &[f64], v: u32) {
        let q = &mut self.queues[lane];
        remove_from_lane(q, pos, v);
        if q.is_empty() {
            self.occupied[lane / 64] &= !(1 << (lane % 64));
        }
    }

    /// Whether the set of occupied lanes is exact (a check for tests).
    pub fn consistent(&self) -> bool {
        self.queues
            .iter()
            .enumerate()
            .all(|(l, q)| (self.occupied[l / 64] >> (l % 64) & 1 == 1) != q.is_empty())
    }
}

/// The demand's routes, flattened: route `r` is `flat[range[r].0..][..range[r].1]`;
/// with the best lanes of each route edge (`best`).
#[derive(Clone, Debug, Default)]
pub(crate) struct Routes {
    pub flat: Vec<u32>,
    pub range: Vec<(u32, u32)>,
    pub best: BestLanes,
}

impl Routes {
    /// The routes of a demand on `net`, with their best lanes.
    pub fn new(net: &Network, routes: &[Vec<crate::network::EdgeId>]) -> Routes {
        let mut flat = Vec::new();
        let mut range = Vec::new();
        for r in routes {
            range.push((flat.len() as u32, r.len() as u32));
            flat.extend(r.iter().map(|e| e.0));
        }
        let best = BestLanes::build(net, &flat, &range);
        Routes { flat, range, best }
    }

    /// Edge `k` of route `route`, if the route is that long.
    #[inline]
    pub fn edge(&self, route: u32, k: u32) -> Option<u32> {
        let (s, n) = self.range[route as usize];
        (k < n).then(|| self.flat[(s + k) as usize])
    }

    /// The best-lanes entry of road lane `lane` at index `k` of route `route`, if the
    /// lane lies on that route edge.
    #[inline]
    pub fn best_lane(&self, net: &Network, route: u32, lane: u32, k: u32) -> Option<BestLane> {
        let (s, n) = self.range[route as usize];
        if k >= n {
            return None;
        }
        let i = (s + k) as usize;
        let e = &net.edges[self.flat[i] as usize];
        let idx = lane.wrapping_sub(e.first_lane);
        (idx < e.lane_count).then(|| self.best.lanes[(self.best.off[i] + idx) as usize])
    }
}

/// The static world of a step and its clock, borrowed from the simulation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Road<'a> {
    pub net: &'a Network,
    pub routes: &'a Routes,
    /// All blockages of the run.
    pub blockages: &'a [Blockage],
    /// Per lane: `(start, count)` into `blk_sorted`.
    pub lane_blk: &'a [(u32, u32)],
    /// Blockage indices grouped by lane, each group by start.
    pub blk_sorted: &'a [u32],
    /// Per connection: foe visibility (m) if it is a minor movement, else negative.
    pub minor_vis: &'a [f64],
    /// Per connection: its link state now (static, or its traffic light's).
    pub links: &'a [crate::signals::LinkState],
    /// Step length Δt (s).
    pub dt: f64,
    /// Simulation time (s).
    pub time: f64,
    /// Longest vehicle of the demand (m).
    pub max_len: f64,
}

impl Road<'_> {
    #[inline]
    pub fn is_internal(&self, lane: u32) -> bool {
        lane >= self.net.road_lanes
    }

    /// Next connection of vehicle `v` if it were on road lane `lane` at route index `ridx`.
    #[inline]
    pub fn nc_for(&self, vs: &VehicleStore, v: usize, lane: u32, ridx: u32) -> u32 {
        nc_for(self.net, self.routes, vs.route[v], lane, ridx)
    }

    /// Blockages of `lane` active at `t`, by start.
    #[inline]
    pub fn active_blockages_on(&self, lane: u32, t: f64) -> impl Iterator<Item = &Blockage> + '_ {
        let (s, n) = self.lane_blk[lane as usize];
        self.blk_sorted[s as usize..(s + n) as usize]
            .iter()
            .map(|&b| &self.blockages[b as usize])
            .filter(move |b| b.active_at(t))
    }

    /// Nearest active blockage start ahead of `pos` on `lane` (front not yet past its start).
    #[inline]
    pub fn blockage_ahead(&self, lane: u32, pos: f64, t: f64) -> Option<f64> {
        self.active_blockages_on(lane, t)
            .map(|b| b.start)
            .find(|&s| s >= pos - 1e-9)
    }

    /// Like [`Self::blockage_ahead`] at the current time for a vehicle that may pass
    /// blockage `pass` (one that switched on when it could no longer stop comfortably
    /// before it).
    #[inline]
    pub fn blockage_ahead_for(&self, pass: u32, lane: u32, pos: f64) -> Option<f64> {
        let (s, n) = self.lane_blk[lane as usize];
        let t = self.time;
        self.blk_sorted[s as usize..(s + n) as usize]
            .iter()
            .filter(|&&b| b != pass)
            .map(|&b| &self.blockages[b as usize])
            .filter(|b| b.active_at(t) && b.start >= pos - 1e-9)
            .map(|b| b.start)
            .next()
    }
}

/// Next connection on route `route` from road lane `lane` at route index `ridx`: the
/// one on the lane's farthest-reaching continuation ([`BestLanes`]).
#[inline]
pub(crate) fn nc_for(net: &Network, routes: &Routes, route: u32, lane: u32, ridx: u32) -> u32 {
    if let Some(b) = routes.best_lane(net, route, lane, ridx) {
        return b.conn;
    }
    match routes.edge(route, ridx + 1) {
        None => EXIT,
        Some(e) => net.find_conn(lane, e).unwrap_or(DEAD),
    }
}

/// Index in `q` of the first vehicle whose position is `< p` (vehicles before it are at
/// or ahead of `p`).
#[inline]
pub(crate) fn split_index(q: &VecDeque<u32>, pos: &[f64], p: f64) -> usize {
    q.partition_point(|&x| pos[x as usize] >= p)
}

/// Inserts `v` into `q` by its position.
#[inline]
fn insert_sorted(q: &mut VecDeque<u32>, pos: &[f64], v: u32) {
    let p = pos[v as usize];
    match q.back() {
        None => q.push_back(v),
        Some(&b) if pos[b as usize] >= p => q.push_back(v),
        _ => {
            let i = split_index(q, pos, p);
            q.insert(i, v);
        }
    }
}

/// Removes `v` (at its position) from `q`.
fn remove_from_lane(q: &mut VecDeque<u32>, pos: &[f64], v: u32) {
    let i = split_index(q, pos, pos[v as usize]);
    // The vehicle sits just before the split point (ties: scan a little around it).
    let k = (0..q.len())
        .map(|d| i.saturating_sub(1 + d))
        .chain(i..q.len())
        .find(|&k| q[k] == v)
        .or_else(|| q.iter().position(|&x| x == v));
    if let Some(k) = k {
        q.remove(k);
    }
}

/// What lies beyond the end of a vehicle's lane ([`look_ahead`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ahead {
    /// Krauss safe speed against it.
    pub vs: f64,
    /// Bumper distance to the nearest obstacle (infinite if none within the horizon).
    pub hard: f64,
    /// The vehicle whose back is that obstacle, `NONE` for a standing one (stop line,
    /// blockage) or none.
    pub leader: u32,
    /// `(d, limit)`: entering a slower lane `d` m ahead requires a speed of at most `limit`.
    pub gate: Option<(f64, f64)>,
}

/// Constraint from everything beyond the end of `lane` for vehicle `v` standing at
/// `pos` there, where `nc_here` is its next connection from that lane (see [`Ahead`]):
/// stop lines without right of way, vehicles on the internal and following lanes,
/// blockages at the start of a following lane, slower following lanes, up to the
/// horizon `hz`, by the vehicle's car-following model `m` (`ego`: what it reads of the
/// vehicle; `insertion`: for a vehicle to be inserted).
#[allow(clippy::too_many_arguments)]
pub(crate) fn look_ahead_with<M: CarFollowing>(
    road: &Road,
    vs_: &VehicleStore,
    lanes: &LaneQueues,
    v: usize,
    lane: u32,
    pos: f64,
    nc_here: u32,
    hz: f64,
    vmax_here: f64,
    m: M,
    ego: &Ego,
    insertion: bool,
) -> Ahead {
    let net = road.net;
    let (b, mg, dt) = (vs_.decel[v], vs_.min_gap[v], road.dt);
    // The last vehicle `last` of a lane starting `dist` m ahead: the distance to its
    // back and the safe speed behind it.
    let behind = |last: u32, dist: f64| {
        let l = last as usize;
        let d = dist + vs_.pos[l] - vs_.length[l];
        let lead = Lead {
            speed: vs_.speed[l],
            decel: vs_.decel[l],
            inv_decel: vs_.inv_decel[l],
        };
        let cap = if insertion {
            m.insertion_follow_speed(ego, d - mg, &lead, dt)
        } else {
            m.follow_speed(ego, d - mg, &lead, dt)
        };
        (d, cap)
    };
    // Keeps the gap to the last vehicle on lane `on` (whose start is `dist` ahead) and
    // makes it the leader if it is the nearest so far; false if the lane is empty.
    let follow_last = |on: usize, dist: f64, vs: &mut f64, hard: &mut f64, leader: &mut _| {
        let Some(&last) = lanes[on].back() else {
            return false;
        };
        let (d, cap) = behind(last, dist);
        *vs = min_nn(*vs, cap);
        if d < *hard {
            *hard = d;
            *leader = last;
        }
        true
    };
    let mut vs = f64::INFINITY;
    let mut hard = f64::INFINITY;
    let mut leader = NONE;
    let mut gate = None;
    let mut cur = lane;
    let mut ridx = vs_.ridx[v];
    let mut dist = net.lanes[lane as usize].length - pos;
    let t = road.time;
    loop {
        // A leader on a later lane may reach back onto this one by its length.
        if dist - road.max_len >= hz {
            break;
        }
        let next = if road.is_internal(cur) {
            let c = net.lanes[cur as usize].connection.expect("internal").0;
            ridx += 1;
            net.connections[c as usize].to_lane.0
        } else {
            let nc = if cur == lane {
                nc_here
            } else {
                road.nc_for(vs_, v, cur, ridx)
            };
            if nc == EXIT {
                break;
            }
            if nc == DEAD || vs_.res[v] != nc || cur != vs_.lane[v] {
                vs = min_nn(vs, m.stop_speed(ego, dist, dt));
                hard = min_nn(hard, dist);
                // A vehicle still leaving the movement it will take is its leader
                // too, even while it waits at the line: it must keep its gap, so
                // that being granted right of way never demands hard braking.
                if nc != DEAD {
                    let via = net.connections[nc as usize].via.0 as usize;
                    follow_last(via, dist, &mut vs, &mut hard, &mut leader);
                }
                break;
            }
            let cn = &net.connections[nc as usize];
            if vs_.entry_only[v] {
                // Admitted to the way in only: it stops at the internal junction
                // (`internal_junction.rs`), behind whoever is on the way in.
                let d = dist + cn.wait_pos.unwrap_or(0.0);
                vs = min_nn(vs, m.stop_speed(ego, d, dt));
                hard = min_nn(hard, d);
                follow_last(cn.via.0 as usize, dist, &mut vs, &mut hard, &mut leader);
                break;
            }
            cn.via.0
        };
        let nl = &net.lanes[next as usize];
        if nl.speed < vmax_here && gate.is_none() {
            gate = Some((dist, nl.speed));
            vs = min_nn(vs, (nl.speed * nl.speed + 2.0 * b * dist).sqrt());
        }
        if follow_last(next as usize, dist, &mut vs, &mut hard, &mut leader) {
            break;
        }
        if !road.is_internal(next) {
            if let Some(s) = road.blockage_ahead(next, 0.0, t) {
                let d = dist + s;
                vs = min_nn(vs, m.stop_speed(ego, d - mg, dt));
                hard = min_nn(hard, d);
                break;
            }
        }
        dist += nl.length;
        cur = next;
    }
    Ahead {
        vs,
        hard,
        leader,
        gate,
    }
}

#[cfg(test)]
mod tests {
    use std::collections::VecDeque;

    use proptest::prelude::*;

    use super::LaneQueues;

    proptest! {
        /// Under any sequence of inserts, removals and pops the set of occupied lanes is
        /// exact, and a walk over it meets the non-empty lanes of a full scan, in order,
        /// for any window.
        #[test]
        fn occupied_lanes_match_a_full_scan(
            lanes in 1usize..200,
            ops in proptest::collection::vec((0u8..3, 0usize..200, 0u32..50), 0..300),
            window in (0usize..200, 0usize..220),
        ) {
            let mut q = LaneQueues::new(vec![VecDeque::new(); lanes]);
            let pos: Vec<f64> = (0..50).map(|v| f64::from(v) * 3.0).collect();
            let mut on: Vec<Option<usize>> = vec![None; 50];
            for (op, lane, v) in ops {
                let lane = lane % lanes;
                match (op, on[v as usize]) {
                    (0, None) => {
                        q.insert_sorted(lane, &pos, v);
                        on[v as usize] = Some(lane);
                    }
                    (1, Some(l)) => {
                        q.remove(l, &pos, v);
                        on[v as usize] = None;
                    }
                    _ => {
                        if let Some(w) = q.pop_front(lane) {
                            on[w as usize] = None;
                        }
                    }
                }
                prop_assert!(q.consistent());
            }
            let (from, end) = window;
            let scan: Vec<usize> = (from..end.min(lanes)).filter(|&l| !q[l].is_empty()).collect();
            let mut walk = Vec::new();
            let mut next = q.next_occupied(from, end);
            while let Some(l) = next {
                walk.push(l);
                next = q.next_occupied(l + 1, end);
            }
            prop_assert_eq!(walk, scan);
            let all: Vec<usize> = (0..lanes).filter(|&l| !q[l].is_empty()).collect();
            prop_assert_eq!(q.occupied().map(|(l, _)| l).collect::<Vec<_>>(), all);
        }
    }
}

//! The two builders of a vehicle's [`Neighbourhood`]: [`Snapshots`], the changer's fast
//! one (the edge's lane snapshots and prefix sums, split cursors, cached usable
//! distances, a leader-gap shortcut of the safety check), and [`Walk`], the reference
//! that walks the lane queues. Each shortcut is exact; the test in `tests.rs` asserts
//! that both give the same answers and decisions, bit for bit.

use super::super::insert;
use super::super::road::{self, LaneQueues, Road};
use super::{LcLane, lc_safe, leader_side_refusal};
use crate::error::LaneChangeRefused;
use crate::krauss;
use crate::models::lc2013::{Car, Neighbourhood, Own};
use crate::vehicles::{NONE, VehicleStore};

/// Vehicle `w` as the model sees it; `IDM`: whether any vehicle of the run drives with
/// IDM (else every `Car::idm` is `None`, known to the compiler).
#[inline(always)]
fn car<const IDM: bool>(vs: &VehicleStore, w: usize) -> Car<'_> {
    Car {
        id: w as u32,
        pos: vs.pos[w],
        speed: vs.speed[w],
        acc: vs.acc[w],
        ty: &vs.params[w],
        idm: if IDM { vs.idm[w].as_ref() } else { None },
    }
}

/// Vehicle `v` deciding on the edge of `lanes` lanes from road lane `first`.
#[inline(always)]
fn own<'a, const IDM: bool>(
    road: &Road,
    vs: &'a VehicleStore,
    v: usize,
    first: u32,
    lanes: u32,
    decay: [f64; 2],
) -> Own<'a> {
    let lane = vs.lane[v];
    let l = &road.net.lanes[lane as usize];
    Own {
        car: car::<IDM>(vs, v),
        lane: lane - first,
        lanes,
        lane_speed: l.speed,
        lane_length: l.length,
        state: vs.lc_state[v],
        advice: vs.lc_advice[v],
        coop: vs.lc_coop[v],
        dt: road.dt,
        decay,
    }
}

/// Whether an active blockage on `lane` covers front position `p`.
#[inline]
fn closed_beside(road: &Road, lane: u32, p: f64) -> bool {
    road.lane_blk[lane as usize].1 != 0
        && road
            .active_blockages_on(lane, road.time)
            .any(|b| b.start <= p && p < b.end())
}

/// Whether follower `f` could not stay behind `v` if `v` were on its lane now.
fn follower_blocks(road: &Road, vs: &VehicleStore, v: usize, f: Option<usize>) -> bool {
    f.is_some_and(|f| {
        let gap = vs.pos[v] - vs.length[v] - vs.pos[f] - vs.min_gap[f];
        let b = vs.decel[v];
        !insert::follower_ok(vs, road.dt, f, gap, vs.speed[v], b, 1.0 / b)
    })
}

/// The blocked marks of one lane as cars.
fn blocked_cars<const IDM: bool>(
    vs: &VehicleStore,
    (last, first): (u32, u32),
) -> (Option<Car<'_>>, Option<Car<'_>>) {
    let some = |w: u32| (w != NONE).then(|| car::<IDM>(vs, w as usize));
    (some(last), some(first))
}

/// The last of `ahead` (a lane's vehicles before `v`'s split index) that is not `v`:
/// `v`'s leader there, `NONE` for none.
#[inline(always)]
fn leader_id(ahead: &[u32], v: usize) -> u32 {
    match ahead {
        [.., l] if *l as usize != v => *l,
        [.., l, _] => *l,
        _ => NONE,
    }
}

/// `road::split_index` on a lane's snapshot found from the cursor `hint` (and left
/// there): the changer takes the vehicles front to back, so the split of the next one
/// lies at or a little behind the last. Exact for any `hint` (the queue is sorted): when
/// the vehicle before it is not ahead of `p`, it falls back to the binary search.
#[inline]
pub(super) fn split_from(snap: &LcLane, p: f64, hint: &mut usize) -> usize {
    let pos = &snap.pos[..];
    let mut i = (*hint).min(pos.len());
    if i > 0 && pos[i - 1] < p {
        i = pos.partition_point(|&x| x >= p);
    } else {
        while i < pos.len() && pos[i] >= p {
            i += 1;
        }
    }
    *hint = i;
    i
}

/// The fast builder, over the changer's snapshots of the edge's lanes.
pub(super) struct Snapshots<'a, const IDM: bool> {
    pub(super) road: &'a Road<'a>,
    pub(super) vs: &'a VehicleStore,
    pub(super) lane_q: &'a LaneQueues,
    /// The snapshots of the edge's lanes (index: lane of the edge).
    pub(super) lanes: &'a [LcLane],
    pub(super) blocked: &'a [(u32, u32); 64],
    usable: &'a [f64],
    own: Own<'a>,
    pub(super) first: u32,
    /// The split indices on the lanes right of, at and left of the vehicle's.
    split: [usize; 3],
}

impl<'a, const IDM: bool> Snapshots<'a, IDM> {
    /// The neighbourhood of `v` (edge from road lane `first`, `usable` per lane), its
    /// splits found from the cursors `hints`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn new(
        road: &'a Road<'a>,
        vs: &'a VehicleStore,
        lane_q: &'a LaneQueues,
        lanes: &'a [LcLane],
        blocked: &'a [(u32, u32); 64],
        hints: &mut [usize; 64],
        usable: &'a [f64],
        v: usize,
        first: u32,
        decay: [f64; 2],
    ) -> Self {
        let n = usable.len() as u32;
        let own = own::<IDM>(road, vs, v, first, n, decay);
        let (idx, p) = (own.lane, own.car.pos);
        let mut split = [0; 3];
        for (j, k) in [idx.wrapping_sub(1), idx, idx + 1].into_iter().enumerate() {
            if k < n {
                split[j] = split_from(&lanes[k as usize], p, &mut hints[k as usize]);
            }
        }
        Snapshots {
            road,
            vs,
            lane_q,
            lanes,
            blocked,
            usable,
            own,
            first,
            split,
        }
    }

    /// `v`'s split index on lane `k` of the edge.
    #[inline(always)]
    fn split(&self, k: u32) -> usize {
        match k.wrapping_sub(self.own.lane).wrapping_add(1) {
            j @ 0..=2 => self.split[j as usize],
            _ => {
                let lane = (self.first + k) as usize;
                road::split_index(&self.lane_q[lane], &self.vs.pos, self.own.car.pos)
            }
        }
    }

    /// The deciding vehicle.
    #[inline(always)]
    pub(super) fn v(&self) -> usize {
        self.own.car.id as usize
    }

    #[inline(always)]
    fn snap(&self, k: u32) -> &LcLane {
        &self.lanes[k as usize]
    }

    #[inline(always)]
    fn follower_id(&self, k: u32) -> Option<usize> {
        let ids = &self.snap(k).ids[self.split(k)..];
        ids.iter().map(|&w| w as usize).find(|&w| w != self.v())
    }

    /// Whether the new leader's gap fails `fits_at`'s test of it in [`lc_safe`] (the
    /// same expressions of the same operands, from the snapshot of lane `k`, whose split
    /// index is the one `fits_at` finds): then `fits_at` answers `Err(true)` (every
    /// failure it finds before the follower's is that answer), and most refused changes
    /// are refused here, without the rest of the check.
    #[inline]
    fn leader_gap_fails(&self, k: u32) -> bool {
        let split = self.split(k);
        if split == 0 {
            return false;
        }
        let (vs, v) = (self.vs, self.v());
        let l = self.snap(k).ids[split - 1] as usize;
        let (pv, pl) = (&vs.params[v], &vs.params[l]);
        let gap = vs.pos[l] - pl.length - vs.pos[v] - pv.min_gap;
        let (s, vl) = (vs.speed[v], vs.speed[l]);
        let secure = || {
            let (b, bl, ib, ibl) = (pv.decel, pl.decel, pv.inv_decel, pl.inv_decel);
            gap >= krauss::secure_gap_r(s, vl, b, bl, ib, ibl, pv.tau, self.road.dt) - 1e-9
        };
        gap < 0.0 || !secure()
    }
}

impl<const IDM: bool> Neighbourhood for Snapshots<'_, IDM> {
    #[inline(always)]
    fn own(&self) -> &Own<'_> {
        &self.own
    }
    #[inline(always)]
    fn usable(&self, k: u32) -> f64 {
        self.usable[k as usize]
    }
    #[inline(always)]
    fn lane_speed(&self, k: u32) -> f64 {
        self.road.net.lanes[(self.first + k) as usize].speed
    }
    /// From the lane's prefix sums: those at the front position itself (the vehicle,
    /// ties) are not ahead.
    #[inline(always)]
    fn occupation(&self, k: u32) -> f64 {
        let (snap, p) = (self.snap(k), self.own.car.pos);
        let mut i = self.split(k);
        while i > 0 && snap.pos[i - 1] <= p {
            i -= 1;
        }
        snap.occ[i]
    }
    #[inline(always)]
    fn leader(&self, k: u32) -> Option<Car<'_>> {
        let l = leader_id(&self.snap(k).ids[..self.split(k)], self.v());
        (l != NONE).then(|| car::<IDM>(self.vs, l as usize))
    }
    #[inline(always)]
    fn follower(&self, k: u32) -> Option<Car<'_>> {
        self.follower_id(k).map(|f| car::<IDM>(self.vs, f))
    }
    #[inline(always)]
    fn closed_beside(&self, k: u32) -> bool {
        closed_beside(self.road, self.first + k, self.own.car.pos)
    }
    #[inline(always)]
    fn blocked(&self, k: u32) -> (Option<Car<'_>>, Option<Car<'_>>) {
        blocked_cars::<IDM>(self.vs, self.blocked[k as usize])
    }
    #[inline(always)]
    fn check(&self, k: u32) -> Result<(), LaneChangeRefused> {
        let (tl, v) = (self.first + k, self.v());
        // (The shortcut repeats Krauss' test: an IDM vehicle's is its own secure gap.)
        if self.vs.res[v] == NONE && self.vs.idm_of(v).is_none() && self.leader_gap_fails(k) {
            // `lc_safe`'s answer without the rest of `fits_at`.
            return Err(leader_side_refusal(self.road, self.vs, self.v(), tl));
        }
        lc_safe(self.road, self.vs, self.lane_q, self.v(), tl)
    }
    fn follower_blocks(&self, k: u32) -> bool {
        follower_blocks(self.road, self.vs, self.v(), self.follower_id(k))
    }
}

/// The reference builder: every answer from its definition, over the lane queues and
/// the vehicle store (linear walks, no cache, the full safety check).
#[cfg(test)]
pub(super) struct Walk<'a, const IDM: bool> {
    road: &'a Road<'a>,
    vs: &'a VehicleStore,
    lane_q: &'a LaneQueues,
    blocked: &'a [(u32, u32); 64],
    own: Own<'a>,
    v: usize,
    first: u32,
}

#[cfg(test)]
impl<'a, const IDM: bool> Walk<'a, IDM> {
    /// The neighbourhood of `v` on the edge of `lanes` lanes from road lane `first`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        road: &'a Road<'a>,
        vs: &'a VehicleStore,
        lane_q: &'a LaneQueues,
        blocked: &'a [(u32, u32); 64],
        v: usize,
        first: u32,
        lanes: u32,
        decay: [f64; 2],
    ) -> Self {
        let own = own::<IDM>(road, vs, v, first, lanes, decay);
        Walk {
            road,
            vs,
            lane_q,
            blocked,
            own,
            v,
            first,
        }
    }

    /// Vehicle `w` as the model sees it.
    fn car(&self, w: usize) -> Car<'_> {
        car::<IDM>(self.vs, w)
    }

    /// The queue of lane `k` of the edge, front first.
    fn queue(&self, k: u32) -> impl Iterator<Item = usize> + '_ {
        self.lane_q[(self.first + k) as usize]
            .iter()
            .map(|&w| w as usize)
    }

    /// Those of lane `k` at or ahead of the vehicle's front (before its split index).
    fn at_or_ahead(&self, k: u32) -> impl Iterator<Item = usize> + '_ {
        let p = self.own.car.pos;
        self.queue(k).take_while(move |&w| self.vs.pos[w] >= p)
    }

    fn follower_id(&self, k: u32) -> Option<usize> {
        let p = self.own.car.pos;
        let mut behind = self.queue(k).skip_while(|&w| self.vs.pos[w] >= p);
        behind.find(|&w| w != self.v)
    }
}

#[cfg(test)]
impl<const IDM: bool> Neighbourhood for Walk<'_, IDM> {
    fn own(&self) -> &Own<'_> {
        &self.own
    }
    fn usable(&self, k: u32) -> f64 {
        let (vs, v, lane) = (self.vs, self.v, self.first + k);
        super::usable_blockage(self.road, vs, v, lane).unwrap_or_else(|| {
            super::super::best_lanes::usable(
                self.road.net,
                self.road.routes,
                vs.route[v],
                lane,
                vs.ridx[v],
            )
        })
    }
    fn lane_speed(&self, k: u32) -> f64 {
        self.road.net.lanes[(self.first + k) as usize].speed
    }
    fn occupation(&self, k: u32) -> f64 {
        let p = self.own.car.pos;
        let ahead = self.queue(k).take_while(|&w| self.vs.pos[w] > p);
        ahead.map(|w| self.vs.length[w] + self.vs.min_gap[w]).sum()
    }
    fn leader(&self, k: u32) -> Option<Car<'_>> {
        let l = self.at_or_ahead(k).filter(|&w| w != self.v).last();
        l.map(|l| self.car(l))
    }
    fn follower(&self, k: u32) -> Option<Car<'_>> {
        self.follower_id(k).map(|f| self.car(f))
    }
    fn closed_beside(&self, k: u32) -> bool {
        let p = self.own.car.pos;
        self.road
            .active_blockages_on(self.first + k, self.road.time)
            .any(|b| b.start <= p && p < b.end())
    }
    fn blocked(&self, k: u32) -> (Option<Car<'_>>, Option<Car<'_>>) {
        blocked_cars::<IDM>(self.vs, self.blocked[k as usize])
    }
    fn check(&self, k: u32) -> Result<(), LaneChangeRefused> {
        lc_safe(self.road, self.vs, self.lane_q, self.v, self.first + k)
    }
    fn follower_blocks(&self, k: u32) -> bool {
        follower_blocks(self.road, self.vs, self.v, self.follower_id(k))
    }
}

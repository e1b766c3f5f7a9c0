//! Lane changing: the safety check shared by commanded and built-in changes, commanded
//! changes (executed immediately when safe, refused otherwise), and the built-in
//! rule-based model in the spirit of SUMO's LC2013 (the highway's "SUMO built-in"
//! baseline, §6.2.1).
//!
//! Safety (both kinds): the target lane must exist on the same edge, not be closed by an
//! active blockage beside the vehicle, and have a *safe gap*: the vehicle itself could
//! follow the new leader (or a blockage or stop line ahead) without braking harder than
//! its comfortable `b` (`v_safe(g − min_gap, v_l) >= v − b·Δt`), and the new follower
//! could do the same behind it. A lane change is instantaneous (no sublane dynamics).
//!
//! Safety follows SUMO's lane changer (`MSLaneChanger::checkChange`): the net gap to the
//! new leader must be at least the changer's secure gap (`MSCFModel::getSecureGap`,
//! [`krauss::secure_gap`]) and the net gap behind it at least the new follower's; on
//! top, the Krauss checks above stay as the hard layer (no change may force anyone to
//! brake harder than `decel`).
//!
//! Built-in decision per vehicle and step, after movement, front to back over the edge:
//! the structure of SUMO's LC2013 (`MSLCM_LC2013::_wantsChange`) where it matters for
//! straight multi-lane roads with closures (the constants are LC2013's):
//! 1. *strategic*: a lane's usable distance is measured from the start of its edge to its
//!    first closure (an active blockage not yet passed, or the end of a lane that does
//!    not continue the route), else to the end of the route (at most 3000 m, SUMO's
//!    best-lanes look-ahead). If a neighbour lane is better, the change is *urgent* once
//!    `(usable − pos − occupation ahead on the best lane) / lanes to cross < laDist`, where
//!    `laDist = lookAheadSpeed · 10 s · (2 to the left) + 2 · (length + min gap)` and the
//!    look-ahead speed follows the speed up at once and down with memory 0.9/s
//!    (`LOOK_AHEAD_SPEED_MEMORY`). An urgent changer that is blocked (both sides checked,
//!    as `MSLaneChanger::checkChange` flags them) plans a speed that stops before the end
//!    of the usable space and keeps to the advices it already got (`informLeader`). Blocked
//!    by the new leader, it *overtakes* it when faster, with the time and the space
//!    (`overtakeDistance`: to its front plus its secure gap) before the end, and not on
//!    the right of an uncongested road (`avoidOvertakeRight`, `MSVehicle::congested`:
//!    60 km/h): the leader is asked not to speed up, the changer speeds up and does not
//!    inform its follower. Else it falls in behind: at least 7/3.6 m/s², at most `decel`,
//!    spread over the remaining seconds `(usable − pos) / lookAheadSpeed / lanes / 2`,
//!    towards `max(v − decel·Δt, followSpeed)` against the leader's next gap and speed
//!    (braking by at least 1 m/s²), while that leader speeds up (`LCA_AMBLOCKINGLEADER`).
//!    Not blocked by the leader, it keeps the follow speed behind it. The new follower,
//!    when it blocks (`informFollower`, `LCA_AMBLOCKINGFOLLOWER`), brakes just enough to
//!    be safe behind the changer in the next step when braking opens the gap now (SUMO's
//!    `vsafe`, computed twice), by its `decel` when that opens it in time, slows down
//!    towards `HELP_OVERTAKE` when it may not overtake a right-changer on the right, else
//!    (on a lane longer than 200 m) slows down to the changer's speed + 10 km/h, so that a
//!    later follower is slow enough to let it in, or lets it pass; a follower that does
//!    not block is kept from closing the gap. A blocking follower also changes away in
//!    the changer's direction when that is not inconvenient (`amBlockingFollowerPlusNB`,
//!    cooperative), and a slow vehicle (below `decel` m/s) keeps a gap behind a vehicle
//!    blocked from changing into its lane (`slowDownForBlocked`, `lastBlocked` /
//!    `firstBlocked`). These speed advices apply in the next step to the dawdled speed,
//!    within `[v − decel·Δt, safe speed]`; without an advice a blocked strategic changer
//!    and a blocking leader speed up to `(max + dawdled) / 2` (`MSLCM_LC2013::_patchSpeed`).
//!    The vehicles of an edge are taken front to back over all its lanes
//!    (`MSLaneChanger::findCandidate`), so that followers hear of changers ahead in the
//!    same phase. The best lane off a closed one is SUMO's (`MSVehicle::updateBestLanes`):
//!    the nearest best lane when all lie to the left, else the leftmost. Non-urgent: a
//!    change towards the best lane is taken when it does not cost speed; a lane closed
//!    beside the vehicle is not considered at all (SUMO asks the model only about allowed
//!    lanes); no overtaking on the right of an uncongested road (VARIANT_20): a slower
//!    leader on the left caps the speed and, shortly before it would force braking, adds
//!    to the wish to change left.
//! 2. *speed gain*: `speedGainProbability` accumulates `Δt · relGain` with
//!    `relGain = (v_neigh − v_this) / max(v_neigh, 10)` from the anticipated safe speeds on
//!    both lanes, decays by `0.5^Δt` (`0.8^Δt` at equal speeds) while this lane is
//!    better; left when it exceeds 0.2, right when below −2 (`myChangeProbThreshold*`),
//!    and only with `usable_neigh / max(v, 0.1) > 20 s`.
//! 3. *keep right*: `keepRightProbability` decreases by
//!    `Δt · 2 · (fullSpeedDrivingSeconds / acceptanceTime) / 5` with
//!    `acceptanceTime = 7 · max(1, v)` and the seconds it could drive at full speed on the
//!    right lane (up to its end, or up to a slower leader there keeping its secure gap);
//!    right when below −2.
//! 4. never into a lane from which the best lane could not be regained in time
//!    (`currentDistDisallows(neighLeftPlace, |bestLaneOffset| + 2, laDist)`), also from
//!    a best lane into a worse one (so not into a lane that closes within about
//!    2 · laDist); a change between two best lanes counts as one towards the best lane
//!    (SUMO sets `bestLaneOffset` to its direction) and is exempt; both probabilities
//!    reset after a change.
//!
//! The phase reads, per edge, snapshots of its lanes' queues (`LcLane`: vehicles,
//! positions, occupation prefix sums, rebuilt after each change) and a cache of the
//! route part of the usable distances (`LcCache`); each shortcut is exact (comments
//! say why), so the decisions are those of the plain computation, bit for bit.
//!
//! Not modelled: sublane dynamics, the speed adjustments of a blocked cooperative change
//! (`_patchSpeed`'s `LCA_COOPERATIVE` branch), the occupation of lanes beyond the edge,
//! the reservation for unseen blockers when crossing several lanes (`myLeadingBlockerLength`), the keep-right rule
//! against slower vehicle types, overtaking a blocker that has been standing for long.

use crate::error::LaneChangeRefused;
use crate::ids::{LaneChange, VehicleId};
use crate::krauss;
use crate::sim::Simulation;
use crate::vehicles::{LaneChangeModel, NONE, VehicleStatus};

/// LC2013 `LOOK_FORWARD` (s): strategic look-ahead time at the look-ahead speed.
pub const LOOK_FORWARD: f64 = 10.0;
/// LC2013 `LOOK_AHEAD_SPEED_MEMORY` (per s).
pub const LOOK_AHEAD_SPEED_MEMORY: f64 = 0.9;
/// LC2013 `myChangeProbThresholdLeft` (`0.2 / lcSpeedGain`, lcSpeedGain = 1).
pub const SPEED_GAIN_THRESHOLD_LEFT: f64 = 0.2;
/// LC2013 `myChangeProbThresholdRight` (`0.2 / lcSpeedGainRight / lcSpeedGain`, 0.1, 1).
pub const SPEED_GAIN_THRESHOLD_RIGHT: f64 = 2.0;
/// LC2013 `KEEP_RIGHT_TIME` (s).
pub const KEEP_RIGHT_TIME: f64 = 5.0;
/// LC2013 `URGENCY`.
pub const URGENCY: f64 = 2.0;
/// LC2013 `MIN_FALLBEHIND` (m/s²): least deceleration to fall in behind a new leader.
pub const MIN_FALLBEHIND: f64 = 7.0 / 3.6;
/// LC2013 `RELGAIN_NORMALIZATION_MIN_SPEED` (m/s).
pub const RELGAIN_NORMALIZATION_MIN_SPEED: f64 = 10.0;
/// LC2013 `HELP_OVERTAKE` (m/s).
pub const HELP_OVERTAKE: f64 = 10.0 / 3.6;
/// LC2013 `MAX_ONRAMP_LENGTH` (m).
pub const MAX_ONRAMP_LENGTH: f64 = 200.0;
/// SUMO's `POSITION_EPS` (m).
pub const POSITION_EPS: f64 = 0.1;
/// LC2013 `myCooperativeParam` (lcCooperative, default 1).
pub const COOPERATIVE_PARAM: f64 = 1.0;
/// SUMO's best-lanes look-ahead (m): usable distance of a lane that continues the route.
pub const BEST_LANES_LOOKAHEAD: f64 = 3000.0;

/// The lane changer's per-edge cache (valid during the decisions of one edge).
#[derive(Clone, Debug)]
pub(crate) struct LcCache {
    /// `(route, route index)` that `route_d` holds the distances for.
    route_key: (u32, u32),
    /// Bit `k`: lane `k` of the edge has blockages (of any time).
    blk_lanes: u64,
    /// Per lane of the edge: [`Simulation::usable_route`] for `route_key`.
    route_d: [f64; 64],
    /// The merge's buffers: the edge's lane snapshots' positions and vehicles one after
    /// the other, each lane closed by −∞ and `NONE`.
    mpos: Vec<f64>,
    mids: Vec<u32>,
}

impl LcCache {
    /// A cache for up to `vehicles` vehicles on an edge (no allocation in the phase).
    pub(crate) fn new(vehicles: usize) -> Self {
        LcCache {
            route_key: (NONE, NONE),
            blk_lanes: 0,
            route_d: [0.0; 64],
            mpos: Vec::with_capacity(vehicles + 64),
            mids: Vec::with_capacity(vehicles + 64),
        }
    }
}

/// The merge of [`Simulation::lane_change_phase`] over the `lanes <= N` lanes of an
/// edge: `mpos` / `mids` hold the lanes' positions and vehicles one after the other,
/// each lane closed by −∞, lane `k` from `cur[k]` on. Emits the vehicles front to back,
/// ties to the lowest lane. The state is fixed-size arrays updated by selects (no
/// data-dependent branch, and for a few lanes all of it in registers); the slots beyond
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

/// `x / d as f64`, bit for bit, without the division for `d` = 1, 2, 4 (the usual lane
/// counts): dividing by 1 is the identity and by a power of two an exact scaling, the
/// same correctly rounded value as the product with its reciprocal (the divisions sit
/// on the hot path's critical chains).
#[inline(always)]
fn div_count(x: f64, d: u64) -> f64 {
    match d {
        1 => x,
        2 => x * 0.5,
        4 => x * 0.25,
        _ => x / d as f64,
    }
}

/// The lane changer's snapshot of one road lane of a multi-lane edge, valid during the
/// decisions of its edge (rebuilt at their start and after each change on the lane,
/// [`Simulation::rebuild_lane`]): the hot loops read it instead of the ring buffer of
/// the lane's queue and the scattered positions of the vehicle store.
#[derive(Clone, Debug, Default)]
pub(crate) struct LcLane {
    /// The lane's queue (front first).
    ids: Vec<u32>,
    /// The positions of `ids`.
    pos: Vec<f64>,
    /// `occ[i]`: the summed length + min gap of the first `i` vehicles of the queue
    /// (the occupation ahead, [`Simulation::occupation`]).
    occ: Vec<f64>,
}

impl LcLane {
    /// A snapshot for queues of up to `cap` vehicles (no allocation in the phase).
    pub(crate) fn with_capacity(cap: usize) -> Self {
        LcLane {
            ids: Vec::with_capacity(cap),
            pos: Vec::with_capacity(cap),
            occ: Vec::with_capacity(cap + 1),
        }
    }
}

impl Simulation {
    fn target_lane(&self, v: usize, dir: LaneChange) -> Result<u32, LaneChangeRefused> {
        if self.v.status.get(v) != Some(&VehicleStatus::Running) {
            return Err(LaneChangeRefused::NotRunning);
        }
        let lane = self.v.lane[v];
        if self.is_internal(lane) {
            return Err(LaneChangeRefused::InJunction);
        }
        let l = &self.net.lanes[lane as usize];
        let e = &self.net.edges[l.edge.expect("road").0 as usize];
        let idx = match dir {
            LaneChange::Stay => return Ok(lane),
            LaneChange::Left => l.index + 1,
            LaneChange::Right => l
                .index
                .checked_sub(1)
                .ok_or(LaneChangeRefused::NoSuchLane)?,
        };
        if idx >= e.lane_count {
            return Err(LaneChangeRefused::NoSuchLane);
        }
        Ok(e.first_lane + idx)
    }

    /// Full safety check of moving `v` to road lane `tl` of its edge.
    pub(crate) fn lc_safe(&self, v: usize, tl: u32) -> Result<(), LaneChangeRefused> {
        if self.v.res[v] != NONE || self.v.res_tail[v] != NONE {
            return Err(LaneChangeRefused::CommittedToJunction);
        }
        let s = self.v.speed[v];
        let min_speed = s - self.v.decel[v] * self.dt;
        match self.fits_at(v, tl, self.v.pos[v], s, min_speed, true) {
            Ok(()) => Ok(()),
            Err(true) => Err(self.leader_side_refusal(v, tl)),
            Err(false) => Err(LaneChangeRefused::UnsafeFollower),
        }
    }

    /// [`Self::lc_safe`]'s refusal when the leader side of `fits_at` fails: a blockage
    /// beside the vehicle, else the leader.
    fn leader_side_refusal(&self, v: usize, tl: u32) -> LaneChangeRefused {
        let (p, back) = (self.v.pos[v], self.v.pos[v] - self.v.length[v]);
        if self
            .active_blockages_on(tl, self.time)
            .any(|b| b.start < p + self.v.min_gap[v] && b.end() > back)
        {
            LaneChangeRefused::Blocked
        } else {
            LaneChangeRefused::UnsafeLeader
        }
    }

    pub(crate) fn execute_lc(&mut self, v: usize, tl: u32) {
        self.remove_from_lane(v as u32);
        self.v.lane[v] = tl;
        self.v.nc[v] = self.nc_for(v, tl, self.v.ridx[v]);
        self.insert_sorted(tl, v as u32);
        self.v.lane_changes[v] += 1;
        self.v.last_lc[v] = self.time;
        // LC2013 `changed()`.
        self.v.spg[v] = 0.0;
        self.v.krp[v] = 0.0;
        self.v.la_speed[v] = 0.0;
        self.stats.lane_changes += 1;
    }

    /// Whether a change in `dir` is possible now (for action masks); `Stay` is always
    /// possible for a running vehicle. Does not require the `Commanded` model.
    pub fn check_lane_change(
        &self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused> {
        let v = id.0 as usize;
        let tl = self.target_lane(v, dir)?;
        if dir == LaneChange::Stay {
            return Ok(());
        }
        self.lc_safe(v, tl)
    }

    /// Whether a change in `dir` is possible now.
    pub fn can_change_lane(&self, id: VehicleId, dir: LaneChange) -> bool {
        self.check_lane_change(id, dir).is_ok()
    }

    /// Commands a lane change. It is executed at once (it becomes part of the next step)
    /// when safe, and refused otherwise; the vehicle's model must be `Commanded`.
    pub fn command_lane_change(
        &mut self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused> {
        let v = id.0 as usize;
        if self
            .v
            .lc_model
            .get(v)
            .is_some_and(|m| *m != LaneChangeModel::Commanded)
        {
            return Err(LaneChangeRefused::NotCommanded);
        }
        let tl = self.target_lane(v, dir)?;
        if dir == LaneChange::Stay {
            return Ok(());
        }
        self.lc_safe(v, tl)?;
        self.execute_lc(v, tl);
        Ok(())
    }

    /// Usable distance (m) of road lane `lane` for vehicle `v`, from the start of the
    /// lane: to the first active blockage it has not passed, to the end of the lane if it
    /// does not continue the route, else to the end of the route (capped). This is the
    /// first case: the start of the first active blockage of `lane` that `v` has not
    /// passed when it lies ahead of its front; `None` otherwise (at once on a lane
    /// without blockages). The others: [`Self::usable_route`].
    #[inline(always)]
    fn usable_blockage(&self, v: usize, lane: u32) -> Option<f64> {
        let (s, n) = self.lane_blk[lane as usize];
        if n == 0 {
            return None;
        }
        let p = self.v.pos[v];
        let pass = self.v.pass_blk[v];
        let t = self.time;
        let back = p - self.v.length[v];
        // The first active one not passed that ends ahead of the back, by start.
        for &bi in &self.blk_sorted[s as usize..(s + n) as usize] {
            if bi == pass {
                continue;
            }
            let b = &self.cfg.blockages[bi as usize];
            if b.active_at(t) && b.end() > back {
                return (b.start >= p - 1e-9).then_some(b.start);
            }
        }
        None
    }

    /// Rebuilds the phase's snapshot of road lane `lane` ([`LcLane`]) from its queue: at
    /// the start of an edge's decisions and after a change, the only events in the
    /// phase that move a vehicle in a queue (positions do not change in the phase).
    fn rebuild_lane(&mut self, lane: u32) {
        let snap = &mut self.lc_lanes[lane as usize];
        let q = &self.lane_q[lane as usize];
        snap.ids.clear();
        snap.pos.clear();
        snap.occ.clear();
        // The partial sums of `Iterator::sum` over the queue front to back, from its
        // neutral element (so that each one is bit-identical to that sum).
        let mut acc: f64 = std::iter::empty::<f64>().sum();
        snap.occ.push(acc);
        let (a, b) = q.as_slices();
        snap.ids.extend_from_slice(a);
        snap.ids.extend_from_slice(b);
        // One pass for the positions and the sums (sized first: no capacity checks).
        let v = &self.v;
        snap.pos.resize(snap.ids.len(), 0.0);
        snap.occ.resize(snap.ids.len() + 1, 0.0);
        for ((&w, p), o) in snap.ids.iter().zip(&mut snap.pos).zip(&mut snap.occ[1..]) {
            *p = v.pos[w as usize];
            acc += v.length[w as usize] + v.min_gap[w as usize];
            *o = acc;
        }
    }

    /// Brutto occupation (m) of `lane` ahead of front position `p`: the vehicles there
    /// with their min gaps (SUMO's best-lanes `occupation` as the lane changer sees it:
    /// `dens`, accumulated over the vehicles already taken front to back, plus the
    /// continuation's `nextOccupation`; on one edge, the vehicles ahead). `split` is
    /// `split_index(lane, p)`; the sum over the vehicles strictly ahead comes from the
    /// lane's prefix sums ([`LcLane::occ`], valid during the edge's decisions).
    fn occupation(&self, lane: u32, p: f64, split: usize) -> f64 {
        let snap = &self.lc_lanes[lane as usize];
        // Those at `p` itself (the vehicle, ties) are not ahead: the queue is sorted.
        let mut i = split;
        while i > 0 && snap.pos[i - 1] <= p {
            i -= 1;
        }
        snap.occ[i]
    }

    /// `split_index(lane, p)` found from the cursor `hint` into the lane's queue (and
    /// left there): the phase takes the vehicles front to back, so the split of the next
    /// one lies at or a little behind the last. Exact for any `hint` (the queue is
    /// sorted): when the vehicle before it is not ahead of `p`, it falls back to the
    /// binary search.
    #[inline]
    fn split_from(&self, lane: u32, p: f64, hint: &mut usize) -> usize {
        // The snapshot's positions are those of the queue's vehicles, in its order.
        let pos = &self.lc_lanes[lane as usize].pos[..];
        let mut i = (*hint).min(pos.len());
        if i > 0 && pos[i - 1] < p {
            // `road::split_index`, on the snapshot.
            i = pos.partition_point(|&x| x >= p);
        } else {
            while i < pos.len() && pos[i] >= p {
                i += 1;
            }
        }
        *hint = i;
        i
    }

    /// Leader and follower of `v` on `lane` (as if it were there): indices into the
    /// store; `split` is `split_index(lane, pos of v)`.
    fn neighbours(&self, v: usize, lane: u32, split: usize) -> (Option<usize>, Option<usize>) {
        let q = &self.lc_lanes[lane as usize].ids[..];
        let i = split;
        let lead = (0..i).rev().map(|k| q[k] as usize).find(|&w| w != v);
        let follow = (i..q.len()).map(|k| q[k] as usize).find(|&w| w != v);
        (lead, follow)
    }

    /// Leader of `v` on `lane` (as if it were there): [`Self::neighbours`]'s first half,
    /// without the scan for the follower; `split` as there.
    #[inline]
    fn leader_on(&self, v: usize, lane: u32, split: usize) -> Option<usize> {
        let q = &self.lc_lanes[lane as usize].ids[..];
        (0..split).rev().map(|k| q[k] as usize).find(|&w| w != v)
    }

    /// Anticipated safe speed of `v` on `lane` (LC2013 `anticipateFollowSpeed`, not
    /// accelerating leaders): against the leader there, or the lane's usable end;
    /// `split` as in [`Self::neighbours`].
    fn achievable(&self, v: usize, lane: u32, usable: f64, split: usize) -> f64 {
        let p = self.v.pos[v];
        let (b, tau, dt) = (self.v.decel[v], self.v.tau[v], self.dt);
        let vmax = self.v.vmax[v].min(self.net.lanes[lane as usize].speed);
        // Nothing beyond the horizon of vmax can constrain it (either horizon: both lie
        // a metre beyond, see `krauss::horizon_r`; this one without a division).
        let hz = krauss::horizon_r(vmax, self.v.inv_decel[v], tau, dt, 0.0);
        let mut x = vmax;
        if usable - p < hz {
            x = x.min(krauss::stop_speed_r(usable - p, b, self.v.inv_decel[v], dt).max(0.0));
        }
        if let Some(l) = self.leader_on(v, lane, split) {
            let g = self.v.pos[l] - self.v.length[l] - p - self.v.min_gap[v];
            if g >= hz
                || krauss::safe_speed_at_least(x, g, self.v.speed[l], b, self.v.decel[l], tau, dt)
            {
                return x;
            }
            x = x.min(krauss::safe_speed_r(
                g,
                self.v.speed[l],
                b,
                self.v.decel[l],
                self.v.inv_decel[v],
                self.v.inv_decel[l],
                tau,
                dt,
            ));
        }
        x
    }

    /// A change of `v` to `tl` when [`Self::lc_safe`] (`split`: `v`'s split index on
    /// `tl`).
    fn try_change(&mut self, v: usize, tl: u32, split: usize) -> Result<(), LaneChangeRefused> {
        if self.v.res[v] == NONE && self.leader_gap_fails(v, tl, split) {
            // `lc_safe`'s answer without the rest of `fits_at`.
            return Err(self.leader_side_refusal(v, tl));
        }
        let from = self.v.lane[v];
        self.lc_safe(v, tl)?;
        self.execute_lc(v, tl);
        self.rebuild_lane(from);
        self.rebuild_lane(tl);
        Ok(())
    }

    /// Whether the new leader's gap fails `fits_at`'s test of it in [`Self::lc_safe`]
    /// (the same expressions of the same operands, from the phase's snapshot of `tl`,
    /// whose split index `split` is the one `fits_at` finds): then `fits_at` answers
    /// `Err(true)` (every failure it finds before the follower's is that answer), and
    /// most refused changes are refused here, without the rest of the check.
    fn leader_gap_fails(&self, v: usize, tl: u32, split: usize) -> bool {
        if split == 0 {
            return false;
        }
        let l = self.lc_lanes[tl as usize].ids[split - 1] as usize;
        let (pv, pl) = (&self.v.params[v], &self.v.params[l]);
        let d = self.v.pos[l] - pl.length - self.v.pos[v];
        let gap = d - pv.min_gap;
        let (s, vl) = (self.v.speed[v], self.v.speed[l]);
        let secure = || {
            gap >= krauss::secure_gap_r(
                s,
                vl,
                pv.decel,
                pl.decel,
                pv.inv_decel,
                pl.inv_decel,
                pv.tau,
                self.dt,
            ) - 1e-9
        };
        gap < 0.0 || !secure()
    }

    /// Speed advice for vehicle `w` in the next step (the lowest one wins).
    fn advise(&mut self, w: usize, speed: f64) {
        let a = &mut self.v.lc_advice[w];
        *a = a.min(speed.max(0.0));
    }

    /// Whether an active blockage on `lane` covers front position `p`.
    #[inline]
    fn closed_beside(&self, lane: u32, p: f64) -> bool {
        self.lane_blk[lane as usize].1 != 0
            && self
                .active_blockages_on(lane, self.time)
                .any(|b| b.start <= p && p < b.end())
    }

    /// `MSVehicle::congested`: below 60 km/h, or on a road limited below 60.1 km/h, where
    /// overtaking on the right is allowed (SUMO's `lanechange.overtake-right` is false).
    fn congested(&self, v: usize) -> bool {
        self.v.speed[v] < 60.0 / 3.6 || self.net.lanes[self.v.lane[v] as usize].speed < 60.1 / 3.6
    }

    /// LC2013's `informLeader` / `informFollower` for an urgent change of `v` to `tl`
    /// that was refused, with `remaining` seconds and `left_space` m left for it
    /// (`split`: `v`'s split index on `tl`).
    #[allow(clippy::too_many_arguments)]
    fn cooperate(
        &mut self,
        v: usize,
        tl: u32,
        split: usize,
        refused: LaneChangeRefused,
        remaining: f64,
        left_space: f64,
    ) {
        let (s, b, tau, dt) = (self.v.speed[v], self.v.decel[v], self.v.tau[v], self.dt);
        // The reciprocal decelerations for krauss' `_r` forms, bit-identical to the plain
        // ones (one or two divisions fewer each).
        let ib = self.v.inv_decel[v];
        let left = tl > self.v.lane[v];
        let (lead, follow) = self.neighbours(v, tl, split);
        // The blocked flags of `MSLaneChanger::checkChange`: both sides are checked (the
        // safety check stops at the first failing one).
        let by_leader = refused == LaneChangeRefused::UnsafeLeader;
        let by_follower = refused == LaneChangeRefused::UnsafeFollower
            || (by_leader
                && follow.is_some_and(|f| {
                    let gap = self.v.pos[v] - self.v.length[v] - self.v.pos[f] - self.v.min_gap[f];
                    !self.follower_ok(f, gap, s, b)
                }));
        // Blocked and strategic: speed up unless advised otherwise (`_patchSpeed`).
        self.v.lc_hurry[v] = true;
        // `informLeader`: the planned speed stops before the end of the usable space and
        // keeps to the advices `v` already got in this phase (those it can follow).
        let mut planned = s.min(krauss::stop_speed_r(left_space, b, ib, dt));
        let adv = self.v.lc_advice[v];
        if adv.is_finite() && adv >= s - b * dt {
            planned = planned.min(adv);
        }
        if let Some(l) = lead {
            let gap = self.v.pos[l] - self.v.length[l] - self.v.pos[v] - self.v.min_gap[v];
            let (vl, bl) = (self.v.speed[l], self.v.decel[l]);
            // The leader's speed next step, assuming it brakes by at least 1 m/s².
            let next_vl = (vl - (-self.v.acc[l]).max(1.0) * dt).max(0.0);
            let next_gap = gap + (next_vl - planned) * dt;
            let ibl = self.v.inv_decel[l];
            let target = ((s - b * dt).max(0.0)).max(krauss::safe_speed_r(
                next_gap, next_vl, b, bl, ib, ibl, tau, dt,
            ));
            if by_leader {
                // Overtake the new leader or fall in behind it? (`overtakeDistance`: to
                // its front, then its secure gap behind `v`.)
                let overtake_dist = (gap
                    + self.v.length[l]
                    + self.v.min_gap[l]
                    + self.v.length[v]
                    + krauss::secure_gap_r(vl, s, bl, b, ibl, ib, self.v.tau[l], dt))
                .max(0.0);
                let dv = planned - vl;
                let overtake_time = if dv > 0.0 {
                    overtake_dist / dv
                } else {
                    remaining + 1.0
                };
                let cannot = dv < 0.0
                    // No overtaking on the right on an uncongested road
                    // (`avoidOvertakeRight`, noOvertakeLCLeft).
                    || (left && !self.congested(v))
                    || left_space - krauss::brake_gap_r(s, b, ib, tau, dt) < overtake_dist
                    || remaining < overtake_time;
                if !cannot {
                    // Overtaking: the leader should not accelerate; `v` speeds up
                    // (`_patchSpeed`) and does not inform its follower.
                    self.advise(l, vl);
                    return;
                }
                // Fall in behind it: it speeds up to let `v` in (`LCA_AMBLOCKINGLEADER`),
                // `v` slows down smoothly towards the speed that follows it next step
                // (never below the comfortable minimum).
                self.v.lc_hurry[l] = true;
                if target < s {
                    let decel = b.min(MIN_FALLBEHIND.max((s - target) / remaining));
                    planned = planned.min((s - decel * dt).max(0.0));
                    self.advise(v, planned);
                } else {
                    // The leader is fast enough anyway.
                    self.advise(v, target);
                }
            } else {
                // Not blocked by it: stay far enough behind it.
                self.advise(v, target);
                planned = planned.min(target);
            }
        }
        // `informFollower`.
        let Some(f) = follow else {
            return;
        };
        let (vf, bf, tf) = (self.v.speed[f], self.v.decel[f], self.v.tau[f]);
        let ibf = self.v.inv_decel[f];
        let gap = self.v.pos[v] - self.v.length[v] - self.v.pos[f] - self.v.min_gap[f];
        let planned = planned.max(0.0);
        let follow_speed = |g: f64| krauss::safe_speed_r(g, planned, bf, b, ibf, ib, tf, dt);
        if !by_follower {
            // Blocked by the leader only: keep the follower from closing the gap.
            let vsafe1 = follow_speed(gap + planned * dt);
            self.advise(f, follow_speed(gap + (planned - vsafe1) * dt));
            return;
        }
        // The follower is asked to help (`LCA_AMBLOCKINGFOLLOWER`): it may also make
        // room by changing away in the same direction (`_wantsChange`, cooperative).
        self.v.lc_coop[f] = if left { 1 } else { -1 };
        if planned - vf >= HELP_OVERTAKE {
            let need = krauss::secure_gap_r(vf, planned, bf, b, ibf, ib, tf, dt);
            if (need - gap) / remaining < planned - vf {
                // Fast enough to cut in: the follower need not accelerate.
                self.advise(f, planned - HELP_OVERTAKE);
                return;
            }
        }
        let new_speed = (vf - bf * dt).max(0.0);
        let new_speed_1s = (vf - bf).max(0.0);
        let dv = planned - new_speed_1s;
        let decel_gap = gap + dv;
        let secure = krauss::secure_gap_r(new_speed_1s, planned, bf, b, ibf, ib, tf, dt);
        if decel_gap > 0.0 && decel_gap >= secure {
            // Braking could open the gap: only as hard as needed to be safe behind the
            // changer in the next step (an upper bound on that speed, computed twice, as
            // SUMO does).
            let vsafe1 = new_speed.max(follow_speed(gap + planned * dt));
            let vsafe = new_speed.max(follow_speed(gap + (planned - vsafe1) * dt));
            self.advise(f, vsafe);
        } else if dv > 0.0 && dv * remaining > secure - decel_gap + 0.1 {
            // Braking by its decel once opens the gap in time: it helps.
            self.advise(f, new_speed);
        } else if !left && !self.congested(f) {
            // The follower may not overtake `v` on the right (`avoidOvertakeRight`): it
            // slows down behind it.
            self.advise(f, new_speed.max(HELP_OVERTAKE));
        } else {
            let mut vhelp = vf.max(s + HELP_OVERTAKE);
            let long_lane = self.net.lanes[self.v.lane[v] as usize].length > MAX_ONRAMP_LENGTH;
            if vf > s && (!left || long_lane) {
                // Let the follower slow down so that a later one may be slow enough to
                // help.
                vhelp = new_speed.max(s + HELP_OVERTAKE);
                if (vf - s) / bf < remaining {
                    self.advise(f, vhelp);
                    return;
                }
            }
            self.advise(f, vhelp);
            // It is supposed to overtake: slow down smoothly to allow it.
            let over = gap
                + self.v.length[v]
                + self.v.min_gap[v]
                + self.v.length[f]
                + krauss::secure_gap_r(planned, vhelp, b, bf, ib, ibf, tau, dt);
            self.advise(v, (vhelp - over / remaining).max(s - b * dt));
        }
    }

    /// LC2013 `slowDownForBlocked`: a slow vehicle (below `decel` m/s) behind a vehicle
    /// `w` that is blocked from an urgent change (on the lane it would change to) keeps
    /// a gap behind it, to let it in.
    fn slow_down_for_blocked(&mut self, v: usize, w: u32) {
        if w == NONE || w as usize == v {
            return;
        }
        let w = w as usize;
        if self.v.speed[v] >= self.v.decel[v] {
            return;
        }
        let gap = self.v.pos[w] - self.v.length[w] - self.v.pos[v] - self.v.min_gap[v];
        if gap > POSITION_EPS {
            let (b, tau, dt) = (self.v.decel[v], self.v.tau[v], self.dt);
            let vs = krauss::safe_speed_r(
                gap - POSITION_EPS,
                self.v.speed[w],
                b,
                self.v.decel[w],
                self.v.inv_decel[v],
                self.v.inv_decel[w],
                tau,
                dt,
            );
            self.advise(v, vs);
        }
    }

    /// `blocked`: per lane of the edge (index), the last and the first vehicle blocked
    /// from an urgent change in this phase (`MSLaneChanger`'s `lastBlocked`,
    /// `firstBlocked`).
    ///
    /// `hints`: per lane of the edge (index), the cursor of [`Self::split_from`].
    ///
    /// `first`, `n`: the first lane and the lane count of the edge being decided (`v`'s).
    fn builtin_decide(
        &mut self,
        v: usize,
        (first, n): (u32, u32),
        blocked: &mut [(u32, u32); 64],
        hints: &mut [usize; 64],
    ) {
        let lane = self.v.lane[v];
        if self.is_internal(lane) || self.v.res[v] != NONE || self.v.res_tail[v] != NONE {
            return;
        }
        debug_assert!((first..first + n).contains(&lane));
        // The usable distances of the edge's lanes; those without a blockage ahead from
        // the cache of the edge's route distances (valid for one route and route index:
        // `usable_route` depends on nothing else).
        let key = (self.v.route[v], self.v.ridx[v]);
        if self.lc.route_key != key {
            for k in 0..n {
                self.lc.route_d[k as usize] = self.usable_route(v, first + k);
            }
            self.lc.route_key = key;
        }
        // On the stack; a small array for the usual few lanes (zeroing 64 would cost more
        // than the rest of the set-up).
        if n <= 8 {
            let mut usable = [0.0; 8];
            self.fill_usable(v, first, &mut usable[..n as usize]);
            self.builtin_decide_with(v, first, blocked, hints, &usable[..n as usize]);
        } else {
            let mut usable = [0.0; 64];
            self.fill_usable(v, first, &mut usable[..n as usize]);
            self.builtin_decide_with(v, first, blocked, hints, &usable[..n as usize]);
        }
    }

    /// The usable distances of `v` on the lanes of its edge (from `first`) into `out`:
    /// the route part from the cache, unless a lane with blockages has one ahead.
    #[inline(always)]
    fn fill_usable(&self, v: usize, first: u32, out: &mut [f64]) {
        for (k, d) in out.iter_mut().enumerate() {
            *d = self.lc.route_d[k];
            if self.lc.blk_lanes & 1 << k != 0 {
                if let Some(b) = self.usable_blockage(v, first + k as u32) {
                    *d = b;
                }
            }
        }
    }

    /// [`Self::builtin_decide`] given the usable distance of each lane of the edge.
    fn builtin_decide_with(
        &mut self,
        v: usize,
        first: u32,
        blocked: &mut [(u32, u32); 64],
        hints: &mut [usize; 64],
        usable: &[f64],
    ) {
        let lane = self.v.lane[v];
        let dt = self.dt;
        let s = self.v.speed[v];
        // Look-ahead speed: up at once, down with memory.
        let la = &mut self.v.la_speed[v];
        if s > *la {
            *la = s;
        } else {
            let m = 1.0 - (1.0 - LOOK_AHEAD_SPEED_MEMORY) * dt;
            *la = (m * *la + (1.0 - m) * s).max(0.0);
        }
        let la_speed = self.v.la_speed[v];
        // The lanes of an edge are numbered from its first one (`target_lane`).
        let (idx, n) = (lane - first, usable.len() as u32);
        let p = self.v.pos[v];
        let lwg = self.v.length[v] + self.v.min_gap[v];
        let usable = |k: u32| usable[k as usize];
        // `v`'s split index on its lane: nothing moves in the queues before a change,
        // after which `v` decides no more.
        let own_split = self.split_from(lane, p, &mut hints[idx as usize]);
        let cur_d = usable(idx);
        // Best lanes: the farthest usable ones. Off them, SUMO's choice
        // (`MSVehicle::updateBestLanes`): the nearest best lane when all lie to the left,
        // else the leftmost one (a closed middle lane is left to the left).
        let best_d = (0..n).map(usable).fold(cur_d, f64::max);
        let is_best = |k: u32| usable(k) >= best_d - 1e-9;
        let best = if is_best(idx) {
            idx
        } else {
            let lo = (0..n).find(|&k| is_best(k)).unwrap_or(idx);
            let hi = (0..n).rev().find(|&k| is_best(k)).unwrap_or(idx);
            if lo > idx { lo } else { hi }
        };
        let best_off = best as i64 - idx as i64;
        let mut this_v: Option<f64> = None;
        // The occupation ahead on `v`'s lane, the same for both directions.
        let mut own_occ: Option<f64> = None;
        // The two directions, right first (`MSLaneChanger` asks the model about the
        // right neighbour first), as one body expanded twice with a constant `right`: each
        // copy is specialised (its branches on the direction fold away) and keeps fewer
        // values alive than a loop over both would. `break 'dir` ends a direction.
        macro_rules! decide_dir {
            ($right:expr) => {
                'dir: {
                    let right: bool = $right;
                    let nk = if right {
                        match idx.checked_sub(1) {
                            Some(k) => k,
                            None => break 'dir,
                        }
                    } else if idx + 1 < n {
                        idx + 1
                    } else {
                        break 'dir;
                    };
                    let tl = first + nk;
                    // A lane closed beside the vehicle is not considered at all (SUMO closes the
                    // lane's edge piece: `MSLaneChanger::change` asks the model only about lanes
                    // that allow the vehicle).
                    if self.closed_beside(tl, p) {
                        break 'dir;
                    }
                    let tl_split = self.split_from(tl, p, &mut hints[nk as usize]);
                    let (last_b, first_b) = blocked[nk as usize];
                    // (Both are `NONE` until a vehicle on that lane is blocked, and only a slow
                    // vehicle slows down for them.)
                    if last_b != NONE && self.v.speed[v] < self.v.decel[v] {
                        self.slow_down_for_blocked(v, last_b);
                        if first_b != last_b {
                            self.slow_down_for_blocked(v, first_b);
                        }
                    }
                    let neigh_d = usable(nk);
                    let la_dist =
                        la_speed * LOOK_FORWARD * if right { 1.0 } else { 2.0 } + 2.0 * lwg;
                    let to_best = (right && best_off < 0) || (!right && best_off > 0);
                    if to_best {
                        let bl = first + best;
                        let bl_split = if bl == tl {
                            tl_split
                        } else {
                            self.split_index(bl, p)
                        };
                        let usable = cur_d - p - self.occupation(bl, p, bl_split);
                        let lanes = best_off.unsigned_abs();
                        if div_count(usable, lanes) < la_dist {
                            // Urgent strategic change.
                            match self.try_change(v, tl, tl_split) {
                                Ok(()) => return,
                                Err(r) => {
                                    let remaining =
                                        (div_count((cur_d - p) / la_speed.max(1e-6), lanes)
                                            / URGENCY)
                                            .max(dt);
                                    self.cooperate(v, tl, tl_split, r, remaining, cur_d - p);
                                    let bl = &mut blocked[idx as usize];
                                    bl.0 = v as u32;
                                    if bl.1 == NONE {
                                        bl.1 = v as u32;
                                    }
                                    return;
                                }
                            }
                        }
                    }
                    // Not urgent. No overtaking on the right of an uncongested road (VARIANT_20,
                    // noOvertakeRight): a slower leader on the left lane caps the speed (advice)
                    // and, shortly before it would have to brake for it, adds an impulse to
                    // change left behind it.
                    let mut this_cap = f64::INFINITY;
                    let mut avoid_overtake_right = false;
                    if !right && !self.congested(v) {
                        if let Some(nl) = self.leader_on(v, tl, tl_split) {
                            let (b, tau) = (self.v.decel[v], self.v.tau[v]);
                            let vmax = self.v.vmax[v].min(self.net.lanes[lane as usize].speed);
                            let nl_vmax = self.v.vmax[nl].min(self.net.lanes[tl as usize].speed);
                            let (vl, bl) = (self.v.speed[nl], self.v.decel[nl]);
                            let dv = (vmax - nl_vmax).max(s - vl);
                            if dv > 0.0 {
                                let g = self.v.pos[nl] - self.v.length[nl] - p - self.v.min_gap[v];
                                let v_max_decel = (s - b * dt).max(0.0);
                                let (ib, ibl) = (self.v.inv_decel[v], self.v.inv_decel[nl]);
                                let v_follow = krauss::safe_speed_r(g, vl, b, bl, ib, ibl, tau, dt);
                                let mut v_safe = if v_follow >= v_max_decel {
                                    v_follow
                                } else {
                                    v_max_decel.max(vl - HELP_OVERTAKE)
                                };
                                if self.v.spg[v] < SPEED_GAIN_THRESHOLD_LEFT {
                                    v_safe = v_safe.max(vl);
                                }
                                this_cap = v_safe;
                                self.advise(v, v_safe);
                                let v_future =
                                    krauss::safe_speed_r(g - dv * 8.0, vl, b, bl, ib, ibl, tau, dt);
                                if v_future < v_safe {
                                    self.v.spg[v] +=
                                        dt * dv / vmax.max(RELGAIN_NORMALIZATION_MIN_SPEED);
                                    avoid_overtake_right = true;
                                }
                            }
                        }
                    }
                    // SUMO counts a change between two best lanes as one towards the best lane
                    // (`_wantsChange`: `bestLaneOffset = prebOffset` when both offsets are 0): it
                    // is never urgent, but the return checks below do not apply to it.
                    let both_best = best_off == 0 && is_best(nk);
                    if !to_best && !both_best {
                        // Could it come back in time? (`currentDistDisallows(neighLeftPlace,
                        // |bestLaneOffset| + 2, laDist)`, and on a best lane `neighLeftPlace · 2 <
                        // laDist`.) From a best lane (offset 0) that is the first test with 2: no
                        // change into a lane that closes within 2 · laDist (to the left at 20 m/s,
                        // 830 m) plus the jam.
                        let max_jam = self.occupation(tl, p, tl_split).max(
                            *own_occ.get_or_insert_with(|| self.occupation(lane, p, own_split)),
                        );
                        let left_place = (neigh_d - p - max_jam).max(0.0);
                        if div_count(left_place, best_off.unsigned_abs() + 2) < la_dist
                            || (best_off == 0 && left_place * 2.0 < la_dist)
                        {
                            break 'dir;
                        }
                    }
                    // The same for both directions (nothing it reads changes in between).
                    let this_v = this_v
                        .get_or_insert_with(|| self.achievable(v, lane, cur_d, own_split))
                        .min(this_cap);
                    let neigh_v = self.achievable(v, tl, neigh_d, tl_split);
                    // Make room for a blocked strategic changer behind which `v` is the blocking
                    // follower, by changing away in the changer's direction, unless inconvenient
                    // (`amBlockingFollowerPlusNB`, cooperative; inconvenience from the opposite
                    // speed-gain wish or a slower neighbour lane).
                    if self.v.lc_coop[v] == if right { -1 } else { 1 } {
                        let spg = self.v.spg[v];
                        let wish = if right {
                            spg / SPEED_GAIN_THRESHOLD_RIGHT
                        } else {
                            -spg / SPEED_GAIN_THRESHOLD_LEFT
                        };
                        let slower = if this_v == 0.0 {
                            0.0
                        } else {
                            (this_v - neigh_v) / this_v.max(neigh_v)
                        };
                        let inconvenient = wish.max(slower).min(1.0) > COOPERATIVE_PARAM;
                        let lanes = (best_off.unsigned_abs() + 1) as f64;
                        if !inconvenient && (to_best || both_best || neigh_d / lanes > la_dist) {
                            if self.try_change(v, tl, tl_split).is_ok() {
                                return;
                            }
                            break 'dir;
                        }
                    }
                    let rel = (neigh_v - this_v) / neigh_v.max(RELGAIN_NORMALIZATION_MIN_SPEED);
                    let vmax = self.v.vmax[v].min(self.net.lanes[lane as usize].speed);
                    let spg = &mut self.v.spg[v];
                    let mut want = false;
                    if right {
                        if this_v - 5.0 / 3.6 > neigh_v {
                            if *spg < 0.0 {
                                *spg *= self.decay[0];
                            }
                        } else {
                            if *spg < 0.0 || rel > 0.0 {
                                *spg -= dt * rel;
                            }
                            // Keep right.
                            let (b, tau) = (self.v.decel[v], self.v.tau[v]);
                            let road_factor = vmax / self.net.lanes[lane as usize].speed;
                            let acceptance = 7.0 * road_factor * s.max(1.0);
                            let ib = self.v.inv_decel[v];
                            let mut gap =
                                (neigh_d - krauss::brake_gap_r(vmax, b, ib, tau, dt)).max(0.0);
                            let mut secs = acceptance.min(gap / vmax);
                            if let Some(nl) = self.leader_on(v, tl, tl_split) {
                                let vl = self.v.speed[nl];
                                if vl < vmax {
                                    let g =
                                        self.v.pos[nl] - self.v.length[nl] - p - self.v.min_gap[v];
                                    let (bl, ibl) = (self.v.decel[nl], self.v.inv_decel[nl]);
                                    let sg =
                                        krauss::secure_gap_r(vmax, vl, b, bl, ib, ibl, tau, dt);
                                    gap = gap.min(g - sg).max(0.0);
                                    secs = secs.min(gap / (vmax - vl));
                                }
                            }
                            let dp =
                                SPEED_GAIN_THRESHOLD_RIGHT * (secs / acceptance) / KEEP_RIGHT_TIME;
                            self.v.krp[v] -= dt * dp;
                            want = self.v.krp[v] < -SPEED_GAIN_THRESHOLD_RIGHT;
                        }
                        let spg = self.v.spg[v];
                        want |= spg < -SPEED_GAIN_THRESHOLD_RIGHT && neigh_d / s.max(0.1) > 20.0;
                        want |= to_best && rel >= 0.0 && spg < 0.0;
                    } else {
                        if this_v > neigh_v {
                            if *spg > 0.0 {
                                *spg *= self.decay[0];
                            }
                        } else if this_v == neigh_v {
                            if *spg > 0.0 {
                                *spg *= self.decay[1];
                            }
                        } else {
                            *spg += dt * rel;
                        }
                        let spg = *spg;
                        want = spg > SPEED_GAIN_THRESHOLD_LEFT
                            && (rel > 1e-9 || avoid_overtake_right)
                            && neigh_d / s.max(0.1) > 20.0;
                        want |= to_best && rel >= 0.0 && spg > 0.0;
                    }
                    if want && self.try_change(v, tl, tl_split).is_ok() {
                        return;
                    }
                }
            };
        }
        decide_dir!(true);
        decide_dir!(false);
    }

    pub(crate) fn lane_change_phase(&mut self) {
        let mut scratch = std::mem::take(&mut self.scratch);
        // The edges with a vehicle, in id order (an edge's lanes are numbered after the
        // lanes of the edges before it): an empty edge has nothing to decide, and its
        // lanes' snapshots are read only during its own decisions. An edge's changes
        // stay on its lanes, so the next edge can be found before them.
        let road_lanes = self.net.road_lanes as usize;
        let mut next = self.lane_q.next_occupied(0, road_lanes);
        while let Some(l) = next {
            let ei = self.net.lanes[l].edge.expect("a road lane").0 as usize;
            let e = &self.net.edges[ei];
            next = self
                .lane_q
                .next_occupied((e.first_lane + e.lane_count) as usize, road_lanes);
            if e.lane_count < 2 {
                continue;
            }
            scratch.clear();
            self.lc.route_key = (NONE, NONE);
            let (first, n) = (e.first_lane, e.lane_count);
            self.lc.blk_lanes = (0..n)
                .filter(|&k| self.lane_blk[(first + k) as usize].1 != 0)
                .fold(0, |m, k| m | 1 << k);
            for k in 0..n {
                self.rebuild_lane(first + k);
            }
            // SUMO's changer takes the vehicles front to back over all lanes of the edge
            // (`MSLaneChanger::findCandidate`: the frontmost next vehicle of any lane;
            // ties: the rightmost lane), so that a blocking follower hears of the changer
            // ahead in the same phase. A merge of the lanes' queues (front first).
            // Over the lanes' snapshots, just rebuilt (the same vehicles and positions),
            // copied one after the other into `mpos` / `mids`, each lane closed by −∞:
            // `head[k]` is the position at lane `k`'s cursor `cur[k]`, −∞ once the lane is
            // taken in full. Positions are finite, so the first lane with the largest
            // head is the frontmost next vehicle of a lane not yet taken in full, ties to
            // the rightmost, as in the merge over the queues (without a branch on the
            // data: a select per lane, and one buffer for all lanes).
            let lanes = &self.lc_lanes[first as usize..(first + n) as usize];
            let (mpos, mids) = (&mut self.lc.mpos, &mut self.lc.mids);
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
            let lc_model = &self.v.lc_model;
            let emit = |w: u32| {
                if lc_model[w as usize] == LaneChangeModel::Builtin {
                    scratch.push(w);
                }
            };
            let (mpos, mids) = (&self.lc.mpos[..], &self.lc.mids[..]);
            let c = cur;
            match n {
                2 => merge_lanes::<2>(mpos, mids, 2, [c[0], c[1]], emit),
                3 => merge_lanes::<3>(mpos, mids, 3, [c[0], c[1], c[2]], emit),
                4 => merge_lanes::<4>(mpos, mids, 4, [c[0], c[1], c[2], c[3]], emit),
                _ => merge_lanes::<64>(mpos, mids, n as usize, c, emit),
            }
            for &v in &scratch {
                self.v.lc_coop[v as usize] = 0;
            }
            let mut blocked = [(NONE, NONE); 64];
            let mut hints = [0usize; 64];
            for &v in &scratch {
                self.builtin_decide(v as usize, (first, n), &mut blocked, &mut hints);
            }
        }
        self.scratch = scratch;
    }
}

#[cfg(test)]
mod tests {
    use crate::blockage::Blockage;
    use crate::insertion::{Demand, Departure};
    use crate::network::Network;
    use crate::sim::{SimConfig, Simulation};

    /// The phase's shortcuts against their definitions on a busy 3-lane road: the
    /// occupation from the prefix sums equals the walk over the vehicles ahead (bit for
    /// bit), and the split index from any cursor equals the binary search.
    #[test]
    fn occupation_and_split_shortcuts_are_exact() {
        let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
        let road = net.builtin_routes()[0].clone();
        let lane1 = net.lane_id(road[0], 1).unwrap();
        let mut d = Demand::new();
        let r = d.add_route(road);
        for k in 0..90u32 {
            d.add_departure(Departure {
                lane: k % 3,
                speed: 10.0,
                ..Departure::new(0.5 * k as f64, r)
            });
        }
        let cfg = SimConfig {
            seed: 3,
            blockages: vec![Blockage {
                lane: lane1,
                start: 700.0,
                length: 300.0,
                from: 5.0,
                until: None,
            }],
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(net, d, cfg).unwrap();
        let lanes: Vec<u32> = (0..3).map(|k| sim.net.edges[0].first_lane + k).collect();
        let mut checked = 0;
        for _ in 0..80 {
            sim.step();
            for &l in &lanes {
                sim.rebuild_lane(l);
            }
            let ps: Vec<f64> = lanes
                .iter()
                .flat_map(|&l| {
                    sim.lane_q[l as usize]
                        .iter()
                        .map(|&w| sim.v.pos[w as usize])
                })
                .chain([0.0, 2000.0])
                .collect();
            for &l in &lanes {
                let q = &sim.lane_q[l as usize];
                for &p in &ps {
                    let walk: f64 = q
                        .iter()
                        .take_while(|&&w| sim.v.pos[w as usize] > p)
                        .map(|&w| sim.v.length[w as usize] + sim.v.min_gap[w as usize])
                        .sum();
                    let split = sim.split_index(l, p);
                    assert_eq!(sim.occupation(l, p, split).to_bits(), walk.to_bits());
                    for h in 0..=q.len() + 1 {
                        let mut hint = h;
                        assert_eq!(sim.split_from(l, p, &mut hint), split);
                        assert_eq!(hint, split);
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}

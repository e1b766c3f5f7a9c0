//! The built-in lane-change model, SUMO's LC2013 (`MSLCM_LC2013::_wantsChange`) where it
//! matters for multi-lane roads with closures: [`decide`] is a pure function of a
//! vehicle's [`Neighbourhood`] returning its [`Decision`]; the lane changer
//! (`sim/lane_changes`) gathers the one and applies the other. The rules, their
//! constants and what is not modelled: `docs/decisions/2026-12-25-lc2013-model.md`.

mod cooperate;
mod follow;
mod view;

pub use view::{Advice, Car, Decision, Neighbourhood, Own, State};

use crate::ids::LaneChange;
use crate::krauss;
use cooperate::{cooperate, slow_down_for_blocked};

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

/// `x / d as f64`, bit for bit, without the division for `d` = 1, 2, 4 (the usual lane
/// counts): dividing by 1 is the identity and by a power of two an exact scaling.
#[inline(always)]
fn div_count(x: f64, d: u64) -> f64 {
    match d {
        1 => x,
        2 => x * 0.5,
        4 => x * 0.25,
        _ => x / d as f64,
    }
}

/// `MSVehicle::congested`: below 60 km/h, or on a road limited below 60.1 km/h, where
/// overtaking on the right is allowed.
#[inline]
pub(super) fn congested(speed: f64, lane_speed: f64) -> bool {
    speed < 60.0 / 3.6 || lane_speed < 60.1 / 3.6
}

/// The best lanes of the edge for the vehicle (`MSVehicle::updateBestLanes`).
struct Best {
    /// Usable distance of its own lane.
    cur_d: f64,
    /// The farthest usable distance.
    best_d: f64,
    /// Lane offset to the best lane (`bestLaneOffset`).
    off: i64,
}

impl Best {
    fn is_best<N: Neighbourhood>(&self, nb: &N, k: u32) -> bool {
        nb.usable(k) >= self.best_d - 1e-9
    }
}

/// Best lanes: the farthest usable ones. Off them, SUMO's choice: the nearest best lane
/// when all lie to the left, else the leftmost one (a closed middle lane is left to the
/// left).
#[inline(always)]
fn best_lanes<N: Neighbourhood>(nb: &N) -> Best {
    let (idx, n) = (nb.own().lane, nb.own().lanes);
    let cur_d = nb.usable(idx);
    let best_d = (0..n).map(|k| nb.usable(k)).fold(cur_d, f64::max);
    let mut b = Best {
        cur_d,
        best_d,
        off: 0,
    };
    let best = if b.is_best(nb, idx) {
        idx
    } else {
        let lo = (0..n).find(|&k| b.is_best(nb, k)).unwrap_or(idx);
        let hi = (0..n).rev().find(|&k| b.is_best(nb, k)).unwrap_or(idx);
        if lo > idx { lo } else { hi }
    };
    b.off = best as i64 - idx as i64;
    b
}

/// Values computed at most once per decision, shared by both directions.
#[derive(Default)]
struct Memo {
    /// The occupation ahead on the vehicle's own lane.
    own_occ: Option<f64>,
    /// The anticipated speed on its own lane.
    this_v: Option<f64>,
}

/// LC2013's decision for one vehicle: the two directions, right first (`MSLaneChanger`
/// asks about the right neighbour first); the first change taken ends it.
#[inline(always)]
pub fn decide<N: Neighbourhood>(nb: &N) -> Decision {
    let o = nb.own();
    let mut d = Decision {
        change: LaneChange::Stay,
        state: o.state,
        advice: o.advice,
        hurry: false,
        blocked: false,
        leader: None,
        follower: None,
    };
    // Look-ahead speed: up at once, down with memory.
    let s = o.car.speed;
    if s > d.state.look_ahead_speed {
        d.state.look_ahead_speed = s;
    } else {
        let m = 1.0 - (1.0 - LOOK_AHEAD_SPEED_MEMORY) * o.dt;
        d.state.look_ahead_speed = (m * d.state.look_ahead_speed + (1.0 - m) * s).max(0.0);
    }
    let best = best_lanes(nb);
    let mut memo = Memo::default();
    if !consider::<true, N>(nb, &best, &mut memo, &mut d) {
        consider::<false, N>(nb, &best, &mut memo, &mut d);
    }
    d
}

/// One direction (`RIGHT` a constant, so each copy is specialised): whether it ended the
/// decision (a change, or an urgent change refused).
#[inline(always)]
fn consider<const RIGHT: bool, N: Neighbourhood>(
    nb: &N,
    best: &Best,
    memo: &mut Memo,
    d: &mut Decision,
) -> bool {
    let o = nb.own();
    let (idx, n) = (o.lane, o.lanes);
    let nk = if RIGHT {
        match idx.checked_sub(1) {
            Some(k) => k,
            None => return false,
        }
    } else if idx + 1 < n {
        idx + 1
    } else {
        return false;
    };
    let dir = if RIGHT {
        LaneChange::Right
    } else {
        LaneChange::Left
    };
    // A lane closed beside the vehicle is not considered at all (SUMO asks the model
    // only about lanes that allow the vehicle).
    if nb.closed_beside(nk) {
        return false;
    }
    slow_down_for_blocked(nb, nk, d);
    let (p, s) = (o.car.pos, o.car.speed);
    let lwg = o.car.ty.length + o.car.ty.min_gap;
    let neigh_d = nb.usable(nk);
    let la_dist =
        d.state.look_ahead_speed * LOOK_FORWARD * if RIGHT { 1.0 } else { 2.0 } + 2.0 * lwg;
    let to_best = (RIGHT && best.off < 0) || (!RIGHT && best.off > 0);
    if to_best && let Some(remaining) = strategic(nb, best, la_dist, d.state.look_ahead_speed) {
        match nb.check(nk) {
            Ok(()) => d.change = dir,
            Err(r) => {
                cooperate::<RIGHT, N>(nb, nk, r, remaining, best.cur_d - p, d);
                d.blocked = true;
            }
        }
        return true;
    }
    // Not urgent. No overtaking on the right of an uncongested road.
    let (this_cap, avoid_overtake_right) = if !RIGHT && !congested(s, o.lane_speed) {
        keep_behind_slower_left(nb, nk, d)
    } else {
        (f64::INFINITY, false)
    };
    // SUMO counts a change between two best lanes as one towards the best lane
    // (`bestLaneOffset = prebOffset` when both offsets are 0): never urgent, but exempt
    // from the return check.
    let both_best = best.off == 0 && best.is_best(nb, nk);
    if !to_best && !both_best && current_dist_disallows(nb, nk, best, la_dist, memo) {
        return false;
    }
    let this_v = match memo.this_v {
        Some(x) => x,
        None => *memo.this_v.insert(achievable(nb, idx, best.cur_d)),
    }
    .min(this_cap);
    let neigh_v = achievable(nb, nk, neigh_d);
    if o.coop == if RIGHT { -1 } else { 1 } {
        let lanes = (best.off.unsigned_abs() + 1) as f64;
        let convenient = !inconvenient::<RIGHT>(d.state.speed_gain, this_v, neigh_v);
        if convenient && (to_best || both_best || neigh_d / lanes > la_dist) {
            if nb.check(nk).is_ok() {
                d.change = dir;
                return true;
            }
            return false;
        }
    }
    let rel = (neigh_v - this_v) / neigh_v.max(RELGAIN_NORMALIZATION_MIN_SPEED);
    let want = if RIGHT {
        let mut want = false;
        if this_v - 5.0 / 3.6 > neigh_v {
            if d.state.speed_gain < 0.0 {
                d.state.speed_gain *= o.decay[0];
            }
        } else {
            if d.state.speed_gain < 0.0 || rel > 0.0 {
                d.state.speed_gain -= o.dt * rel;
            }
            want = keep_right(nb, nk, neigh_d, d);
        }
        let spg = d.state.speed_gain;
        want |= spg < -SPEED_GAIN_THRESHOLD_RIGHT && neigh_d / s.max(0.1) > 20.0;
        want | (to_best && rel >= 0.0 && spg < 0.0)
    } else {
        speed_gain_left(
            o,
            this_v,
            neigh_v,
            rel,
            avoid_overtake_right,
            neigh_d,
            to_best,
            d,
        )
    };
    if want && nb.check(nk).is_ok() {
        d.change = dir;
        return true;
    }
    false
}

/// The strategic part: a change towards the best lane is urgent once
/// `(usable − pos − occupation ahead on the best lane) / lanes to cross < laDist`;
/// then the seconds left for it (`remaining`), else `None`.
#[inline(always)]
fn strategic<N: Neighbourhood>(nb: &N, best: &Best, la_dist: f64, la_speed: f64) -> Option<f64> {
    let o = nb.own();
    let p = o.car.pos;
    let bl = (o.lane as i64 + best.off) as u32;
    let usable = best.cur_d - p - nb.occupation(bl);
    let lanes = best.off.unsigned_abs();
    (div_count(usable, lanes) < la_dist)
        .then(|| (div_count((best.cur_d - p) / la_speed.max(1e-6), lanes) / URGENCY).max(o.dt))
}

/// Could the vehicle come back to the best lane in time from lane `nk`?
/// (`currentDistDisallows(neighLeftPlace, |bestLaneOffset| + 2, laDist)`, and on a best
/// lane `neighLeftPlace · 2 < laDist`: no change into a lane that closes within about
/// 2 · laDist plus the jam.)
#[inline(always)]
fn current_dist_disallows<N: Neighbourhood>(
    nb: &N,
    nk: u32,
    best: &Best,
    la_dist: f64,
    memo: &mut Memo,
) -> bool {
    let o = nb.own();
    let own_occ = match memo.own_occ {
        Some(x) => x,
        None => *memo.own_occ.insert(nb.occupation(o.lane)),
    };
    let max_jam = nb.occupation(nk).max(own_occ);
    let left_place = (nb.usable(nk) - o.car.pos - max_jam).max(0.0);
    div_count(left_place, best.off.unsigned_abs() + 2) < la_dist
        || (best.off == 0 && left_place * 2.0 < la_dist)
}

/// `amBlockingFollowerPlusNB`'s inconvenience of making room by changing away: the
/// opposite speed-gain wish or a slower neighbour lane.
#[inline(always)]
fn inconvenient<const RIGHT: bool>(spg: f64, this_v: f64, neigh_v: f64) -> bool {
    let wish = if RIGHT {
        spg / SPEED_GAIN_THRESHOLD_RIGHT
    } else {
        -spg / SPEED_GAIN_THRESHOLD_LEFT
    };
    let slower = if this_v == 0.0 {
        0.0
    } else {
        (this_v - neigh_v) / this_v.max(neigh_v)
    };
    wish.max(slower).min(1.0) > COOPERATIVE_PARAM
}

/// Anticipated safe speed on lane `k` with usable distance `usable` (LC2013
/// `anticipateFollowSpeed`, not accelerating leaders): against the leader there, or the
/// lane's usable end.
#[inline(always)]
fn achievable<N: Neighbourhood>(nb: &N, k: u32, usable: f64) -> f64 {
    let c = &nb.own().car;
    let (p, b, ib, tau, dt) = (c.pos, c.ty.decel, c.ty.inv_decel, c.ty.tau, nb.own().dt);
    let vmax = c.ty.vmax.min(nb.lane_speed(k));
    // Nothing beyond the horizon of vmax can constrain it (`krauss::horizon_r`).
    let hz = krauss::horizon_r(vmax, ib, tau, dt, 0.0);
    let mut x = vmax;
    if usable - p < hz {
        x = x.min(krauss::stop_speed_r(usable - p, b, ib, dt).max(0.0));
    }
    if let Some(l) = nb.leader(k) {
        let g = l.pos - l.ty.length - p - c.ty.min_gap;
        if g >= hz || krauss::safe_speed_at_least(x, g, l.speed, b, l.ty.decel, tau, dt) {
            return x;
        }
        x = x.min(krauss::safe_speed_r(
            g,
            l.speed,
            b,
            l.ty.decel,
            ib,
            l.ty.inv_decel,
            tau,
            dt,
        ));
    }
    x
}

/// No overtaking on the right of an uncongested road (VARIANT_20, noOvertakeRight): a
/// slower leader on the left lane `nk` caps the speed (advice) and, shortly before it
/// would have to brake for it, adds an impulse to change left behind it. Returns the
/// cap and whether the impulse was added.
#[inline(always)]
fn keep_behind_slower_left<N: Neighbourhood>(nb: &N, nk: u32, d: &mut Decision) -> (f64, bool) {
    let o = nb.own();
    let c = &o.car;
    let Some(nl) = nb.leader(nk) else {
        return (f64::INFINITY, false);
    };
    let (s, b, dt) = (c.speed, c.ty.decel, o.dt);
    let vmax = c.ty.vmax.min(o.lane_speed);
    let nl_vmax = nl.ty.vmax.min(nb.lane_speed(nk));
    let vl = nl.speed;
    let dv = (vmax - nl_vmax).max(s - vl);
    if dv <= 0.0 || dv.is_nan() {
        return (f64::INFINITY, false);
    }
    let g = nl.pos - nl.ty.length - c.pos - c.ty.min_gap;
    let v_max_decel = (s - b * dt).max(0.0);
    let v_follow = follow::follow_speed(c, s, g, vl, &nl, vmax, dt);
    let mut v_safe = if v_follow >= v_max_decel {
        v_follow
    } else {
        v_max_decel.max(vl - HELP_OVERTAKE)
    };
    if d.state.speed_gain < SPEED_GAIN_THRESHOLD_LEFT {
        v_safe = v_safe.max(vl);
    }
    d.advise(v_safe);
    let v_future = follow::follow_speed(c, s, g - dv * 8.0, vl, &nl, vmax, dt);
    let impulse = v_future < v_safe;
    if impulse {
        d.state.speed_gain += dt * dv / vmax.max(RELGAIN_NORMALIZATION_MIN_SPEED);
    }
    (v_safe, impulse)
}

/// Keep right: `keepRightProbability` decreases by the seconds the vehicle could drive
/// at full speed on the right lane `nk` (to its usable end, or up to a slower leader
/// there at its secure gap) over the acceptance time; whether it now wants to change.
#[inline(always)]
fn keep_right<N: Neighbourhood>(nb: &N, nk: u32, neigh_d: f64, d: &mut Decision) -> bool {
    let o = nb.own();
    let c = &o.car;
    let (b, tau, ib, dt) = (c.ty.decel, c.ty.tau, c.ty.inv_decel, o.dt);
    let vmax = c.ty.vmax.min(o.lane_speed);
    let road_factor = vmax / o.lane_speed;
    let acceptance = 7.0 * road_factor * c.speed.max(1.0);
    let mut gap = (neigh_d - krauss::brake_gap_r(vmax, b, ib, tau, dt)).max(0.0);
    let mut secs = acceptance.min(gap / vmax);
    if let Some(nl) = nb.leader(nk) {
        let vl = nl.speed;
        if vl < vmax {
            let g = nl.pos - nl.ty.length - c.pos - c.ty.min_gap;
            let sg = follow::secure_gap(c, vmax, vl, &nl, dt);
            gap = gap.min(g - sg).max(0.0);
            secs = secs.min(gap / (vmax - vl));
        }
    }
    let dp = SPEED_GAIN_THRESHOLD_RIGHT * (secs / acceptance) / KEEP_RIGHT_TIME;
    d.state.keep_right -= dt * dp;
    d.state.keep_right < -SPEED_GAIN_THRESHOLD_RIGHT
}

/// Speed gain to the left: `speedGainProbability` accumulates `Δt · relGain`, decays
/// while this lane is faster (`0.8^Δt` at equal speeds); left above its threshold, with
/// a real gain (or the no-overtaking-right impulse) and 20 s of usable road.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn speed_gain_left(
    o: &Own,
    this_v: f64,
    neigh_v: f64,
    rel: f64,
    avoid_overtake_right: bool,
    neigh_d: f64,
    to_best: bool,
    d: &mut Decision,
) -> bool {
    let spg = &mut d.state.speed_gain;
    if this_v > neigh_v {
        if *spg > 0.0 {
            *spg *= o.decay[0];
        }
    } else if this_v == neigh_v {
        if *spg > 0.0 {
            *spg *= o.decay[1];
        }
    } else {
        *spg += o.dt * rel;
    }
    let spg = *spg;
    let want = spg > SPEED_GAIN_THRESHOLD_LEFT
        && (rel > 1e-9 || avoid_overtake_right)
        && neigh_d / o.car.speed.max(0.1) > 20.0;
    want || (to_best && rel >= 0.0 && spg > 0.0)
}

//! LC2013's cooperation around a blocked urgent change: the changer informs its new
//! leader and follower (`informLeader`, `informFollower`), and a slow vehicle keeps a gap
//! behind a blocked one (`slowDownForBlocked`).

use super::follow;
use super::view::advise;
use super::*;
use crate::error::LaneChangeRefused;

/// LC2013 `slowDownForBlocked`: a slow vehicle (below `decel` m/s) behind a vehicle that
/// is blocked from an urgent change on lane `nk` keeps a gap behind it, to let it in.
#[inline(always)]
pub(super) fn slow_down_for_blocked<N: Neighbourhood>(nb: &N, nk: u32, d: &mut Decision) {
    let c = &nb.own().car;
    // (Only a slow vehicle slows down for them.)
    if c.speed >= c.ty.decel {
        return;
    }
    let (last, first) = nb.blocked(nk);
    let Some(last) = last else {
        return;
    };
    keep_gap_behind(nb, last, d);
    if let Some(first) = first
        && first.id != last.id
    {
        keep_gap_behind(nb, first, d);
    }
}

/// [`slow_down_for_blocked`] for one blocked vehicle `w`.
fn keep_gap_behind<N: Neighbourhood>(nb: &N, w: Car, d: &mut Decision) {
    let c = &nb.own().car;
    if w.id == c.id {
        return;
    }
    let gap = w.pos - w.ty.length - c.pos - c.ty.min_gap;
    if gap > POSITION_EPS {
        let o = nb.own();
        let des = c.ty.vmax.min(o.lane_speed);
        let vs = follow::follow_speed(c, c.speed, gap - POSITION_EPS, w.speed, &w, des, o.dt);
        d.advise(vs);
    }
}

/// LC2013's `informLeader` / `informFollower` for an urgent change to lane `nk` that was
/// refused (`refused`), with `remaining` seconds and `left_space` m left for it.
pub(super) fn cooperate<const RIGHT: bool, N: Neighbourhood>(
    nb: &N,
    nk: u32,
    refused: LaneChangeRefused,
    remaining: f64,
    left_space: f64,
    d: &mut Decision,
) {
    let o = nb.own();
    let c = &o.car;
    let (s, b, dt) = (c.speed, c.ty.decel, o.dt);
    let left = !RIGHT;
    let (lead, follow) = (nb.leader(nk), nb.follower(nk));
    // The blocked flags of `MSLaneChanger::checkChange`: both sides are checked.
    let by_leader = refused == LaneChangeRefused::UnsafeLeader;
    let by_follower = refused == LaneChangeRefused::UnsafeFollower
        || (by_leader && follow.is_some() && nb.follower_blocks(nk));
    d.hurry = true;
    // `informLeader`: the planned speed stops before the end of the usable space and
    // keeps to the advices the vehicle already got in this phase (those it can follow).
    let des = c.ty.vmax.min(o.lane_speed);
    let mut planned = s.min(follow::stop_speed(c, left_space, des, dt));
    let adv = d.advice;
    if adv.is_finite() && adv >= s - b * dt {
        planned = planned.min(adv);
    }
    if let Some(l) = lead {
        match inform_leader(o, &l, by_leader, planned, remaining, left_space, left, d) {
            Some(p) => planned = p,
            None => return,
        }
    }
    if let Some(f) = follow {
        inform_follower(nb, nk, &f, by_follower, planned, remaining, left, d);
    }
}

/// `informLeader` with leader `l`: overtake it or fall in behind it (blocked by it), or
/// stay behind it. The planned speed for [`inform_follower`], `None` when overtaking
/// (the follower is not informed then).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn inform_leader(
    o: &Own,
    l: &Car,
    by_leader: bool,
    mut planned: f64,
    remaining: f64,
    left_space: f64,
    left: bool,
    d: &mut Decision,
) -> Option<f64> {
    let c = &o.car;
    let (s, b, tau, dt, ib) = (c.speed, c.ty.decel, c.ty.tau, o.dt, c.ty.inv_decel);
    let gap = l.pos - l.ty.length - c.pos - c.ty.min_gap;
    let vl = l.speed;
    // The leader's speed next step, assuming it brakes by at least 1 m/s².
    let next_vl = (vl - (-l.acc).max(1.0) * dt).max(0.0);
    let next_gap = gap + (next_vl - planned) * dt;
    let des = c.ty.vmax.min(o.lane_speed);
    let v_follow = follow::follow_speed(c, s, next_gap, next_vl, l, des, dt);
    let target = ((s - b * dt).max(0.0)).max(v_follow);
    if !by_leader {
        // Not blocked by it: stay far enough behind it.
        d.advise(target);
        return Some(planned.min(target));
    }
    // Overtake the new leader or fall in behind it? (`overtakeDistance`: to its front,
    // then its secure gap behind the vehicle.)
    let overtake_dist =
        (gap + l.ty.length + l.ty.min_gap + c.ty.length + follow::secure_gap(l, vl, s, c, dt))
            .max(0.0);
    let dv = planned - vl;
    let overtake_time = if dv > 0.0 {
        overtake_dist / dv
    } else {
        remaining + 1.0
    };
    let cannot = dv < 0.0
        // No overtaking on the right on an uncongested road (`avoidOvertakeRight`).
        || (left && !congested(s, o.lane_speed))
        || left_space - krauss::brake_gap_r(s, b, ib, tau, dt) < overtake_dist
        || remaining < overtake_time;
    let mut a = Advice::to(l.id);
    if !cannot {
        // Overtaking: the leader should not accelerate; the vehicle speeds up
        // (`_patchSpeed`) and does not inform its follower.
        advise(&mut a, vl);
        d.leader = Some(a);
        return None;
    }
    // Fall in behind it: it speeds up to let the vehicle in (`LCA_AMBLOCKINGLEADER`),
    // the vehicle slows down smoothly towards the speed that follows it next step.
    a.hurry = true;
    d.leader = Some(a);
    if target < s {
        let decel = b.min(MIN_FALLBEHIND.max((s - target) / remaining));
        planned = planned.min((s - decel * dt).max(0.0));
        d.advise(planned);
    } else {
        // The leader is fast enough anyway.
        d.advise(target);
    }
    Some(planned)
}

/// `informFollower` with follower `f` on lane `nk`: keep it from closing the gap, or
/// (when it blocks, `LCA_AMBLOCKINGFOLLOWER`) ask it to brake, to let the vehicle pass,
/// or to change away.
#[allow(clippy::too_many_arguments)]
fn inform_follower<N: Neighbourhood>(
    nb: &N,
    nk: u32,
    f: &Car,
    by_follower: bool,
    planned: f64,
    remaining: f64,
    left: bool,
    d: &mut Decision,
) {
    let o = nb.own();
    let c = &o.car;
    let (s, b, dt) = (c.speed, c.ty.decel, o.dt);
    let (vf, bf) = (f.speed, f.ty.decel);
    let gap = c.pos - c.ty.length - f.pos - f.ty.min_gap;
    let planned = planned.max(0.0);
    let des_f = f.ty.vmax.min(nb.lane_speed(nk));
    let follow_speed = |g: f64| follow::follow_speed(f, vf, g, planned, c, des_f, dt);
    let mut a = Advice::to(f.id);
    if !by_follower {
        // Blocked by the leader only: keep the follower from closing the gap.
        let vsafe1 = follow_speed(gap + planned * dt);
        advise(&mut a, follow_speed(gap + (planned - vsafe1) * dt));
        d.follower = Some(a);
        return;
    }
    // The follower may also make room by changing away in the same direction.
    a.coop = if left { 1 } else { -1 };
    if planned - vf >= HELP_OVERTAKE {
        let need = follow::secure_gap(f, vf, planned, c, dt);
        if (need - gap) / remaining < planned - vf {
            // Fast enough to cut in: the follower need not accelerate.
            advise(&mut a, planned - HELP_OVERTAKE);
            d.follower = Some(a);
            return;
        }
    }
    let new_speed = (vf - bf * dt).max(0.0);
    let new_speed_1s = (vf - bf).max(0.0);
    let dv = planned - new_speed_1s;
    let decel_gap = gap + dv;
    let secure = follow::secure_gap(f, new_speed_1s, planned, c, dt);
    if decel_gap > 0.0 && decel_gap >= secure {
        // Braking could open the gap: only as hard as needed to be safe behind the
        // vehicle in the next step (computed twice, as SUMO does).
        let vsafe1 = new_speed.max(follow_speed(gap + planned * dt));
        let vsafe = new_speed.max(follow_speed(gap + (planned - vsafe1) * dt));
        advise(&mut a, vsafe);
    } else if dv > 0.0 && dv * remaining > secure - decel_gap + 0.1 {
        // Braking by its decel once opens the gap in time: it helps.
        advise(&mut a, new_speed);
    } else if !left && !congested(vf, nb.lane_speed(nk)) {
        // It may not overtake the vehicle on the right: it slows down behind it.
        advise(&mut a, new_speed.max(HELP_OVERTAKE));
    } else {
        let mut vhelp = vf.max(s + HELP_OVERTAKE);
        let long_lane = o.lane_length > MAX_ONRAMP_LENGTH;
        if vf > s && (!left || long_lane) {
            // Let the follower slow down so that a later one may be slow enough to help.
            vhelp = new_speed.max(s + HELP_OVERTAKE);
            if (vf - s) / bf < remaining {
                advise(&mut a, vhelp);
                d.follower = Some(a);
                return;
            }
        }
        advise(&mut a, vhelp);
        // It is supposed to overtake: slow down smoothly to allow it.
        let over = gap
            + c.ty.length
            + c.ty.min_gap
            + f.ty.length
            + follow::secure_gap(c, planned, vhelp, f, dt);
        d.advise((vhelp - over / remaining).max(s - b * dt));
    }
    d.follower = Some(a);
}

//! Phase 3, speed planning: every running vehicle's speed for this step, in lane order
//! and front first, by its car-following model (`models/`: Krauss, IDM; generic over
//! [`CarFollowing`], chosen once per vehicle) against its leader or what lies beyond its
//! lane ([`look_ahead`]), blockages, stop lines without right of way and the slow
//! approach to a minor movement; dawdling draws from the simulation's RNG; then the
//! lane-change speed advice and the hard no-overlap cap. Owns the plans ([`Plans`]).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::road::{LaneQueues, Road, look_ahead_with};
use crate::ids::JunctionCommand;
use crate::krauss::{self, max_nn, min_nn};
use crate::models::car_following::{CarFollowing, Ego, Krauss, Lead};
use crate::models::idm::Idm;
use crate::vehicles::{DEAD, EXIT, NONE, VehicleStore};

/// The speed plans of a step.
#[derive(Clone, Debug)]
pub(crate) struct Plans {
    /// Per vehicle: the speed planned for this step (valid where `v.planned` is the
    /// step's mark).
    pub next_speed: Vec<f64>,
    /// Followers planned before their leader on a later lane: (follower, leader, bumper
    /// distance).
    pub deferred: Vec<(u32, u32, f64)>,
    /// Whether every vehicle dawdles (`σ > 0`): then each running vehicle takes one draw
    /// in planning order, and the step's draws are made ahead of the loop into `draws`.
    pub all_dawdle: bool,
    /// The step's dawdling draws in planning order (where `all_dawdle`).
    pub draws: Vec<f64>,
    /// Per vehicle: the step count of its last safe speed behind a leader on its lane
    /// (NaN for none), the guess that `krauss::safe_speed_dt1_given_bg_guess` tries
    /// first. A hint only: the plans do not depend on it.
    pub steps_guess: Vec<f64>,
}

/// Plans every running vehicle's speed (`plans`), marking it planned (`v.planned =
/// mark`) and consuming its lane-change advice (`v.lc_advice`, `v.lc_hurry`).
pub(crate) fn run(
    road: &Road,
    v: &mut VehicleStore,
    lanes: &LaneQueues,
    plans: &mut Plans,
    rng: &mut ChaCha8Rng,
    mark: u64,
) {
    let Plans {
        next_speed: ns,
        deferred,
        all_dawdle,
        draws,
        steps_guess,
    } = plans;
    // Every vehicle dawdling, the loop draws once per running vehicle in its order: the
    // same draws, in the same order, made here in one tight loop (the generator's state
    // after planning is the same), out of the planning loop's body.
    draws.clear();
    if *all_dawdle {
        let count: usize = lanes.occupied().map(|(_, q)| q.len()).sum();
        draws.extend((0..count).map(|_| rng.random::<f64>()));
    }
    let pre: &[f64] = draws;
    // Owned for the loop, so that the loop writes only locals.
    let mut planned = std::mem::take(&mut v.planned);
    let mut advice = std::mem::take(&mut v.lc_advice);
    let mut hurry = std::mem::take(&mut v.lc_hurry);
    deferred.clear();
    let vv: &VehicleStore = v;
    let dt = road.dt;
    {
        let mut out = Out {
            ns,
            planned: &mut planned,
            advice: &mut advice,
            hurry: &mut hurry,
            deferred,
            guess: steps_guess,
        };
        // Δt = 1 (the default) gets its own copy of the loop, where every `·Δt` and
        // `/Δt` folds away (`x·1 = x/1 = x` exactly: bit-identical), and so do the tests
        // of `Δt` inside the Krauss functions.
        // A run with IDM vehicles gets a copy that asks each vehicle for its model (IDM
        // does not dawdle, so not every vehicle dawdles there).
        match (dt == 1.0, *all_dawdle, vv.any_idm) {
            (true, true, false) => {
                plan_lanes::<true, true, false>(road, vv, lanes, &mut out, rng, pre, mark)
            }
            (true, false, false) => {
                plan_lanes::<true, false, false>(road, vv, lanes, &mut out, rng, pre, mark)
            }
            (false, true, false) => {
                plan_lanes::<false, true, false>(road, vv, lanes, &mut out, rng, pre, mark)
            }
            (false, false, false) => {
                plan_lanes::<false, false, false>(road, vv, lanes, &mut out, rng, pre, mark)
            }
            (true, _, true) => {
                plan_lanes::<true, false, true>(road, vv, lanes, &mut out, rng, pre, mark)
            }
            (false, _, true) => {
                plan_lanes::<false, false, true>(road, vv, lanes, &mut out, rng, pre, mark)
            }
        }
    }
    let par = &vv.params;
    // Leaders on a later lane were planned after their followers: enforce the
    // no-overlap cap against their actual plans, down each affected lane, until no
    // plan changes (plans only decrease, so this terminates).
    let mut changed = !deferred.is_empty();
    let mut rounds = 0;
    while changed && rounds <= deferred.len() {
        changed = false;
        rounds += 1;
        for &(f, l, d) in deferred.iter() {
            let (f, l) = (f as usize, l as usize);
            let c = (d / dt + ns[l]).max(0.0);
            if ns[f] <= c {
                continue;
            }
            ns[f] = c;
            changed = true;
            let q = &lanes[vv.lane[f] as usize];
            for k in 1..q.len() {
                let (a, x) = (q[k - 1] as usize, q[k] as usize);
                let c = ((vv.pos[a] - par[a].length - vv.pos[x]) / dt + ns[a]).max(0.0);
                if ns[x] <= c {
                    break;
                }
                ns[x] = c;
            }
        }
    }
    v.planned = planned;
    v.lc_advice = advice;
    v.lc_hurry = hurry;
}

/// What the planning loop writes.
struct Out<'a> {
    ns: &'a mut [f64],
    planned: &'a mut [u64],
    advice: &'a mut [f64],
    hurry: &'a mut [bool],
    deferred: &'a mut Vec<(u32, u32, f64)>,
    guess: &'a mut [f64],
}

/// The vehicle just planned, as the leader of the next one in its lane: what the
/// follower reads of it, carried in registers instead of loaded again by index.
#[derive(Clone, Copy)]
struct Leader {
    /// Position of its back (`pos − length`).
    back: f64,
    speed: f64,
    decel: f64,
    inv_decel: f64,
    /// Its plan for this step.
    next: f64,
    /// At `Δt = 1`: its braking distance at its own deceleration
    /// (`krauss::leader_brake_gap_dt1`), the one a follower braking no harder needs.
    bg: f64,
}

/// What the planning loop reads and writes, for [`plan_vehicle`]: slices of one
/// length `n` (one check of an index covers them all).
struct Cx<'a, 'o> {
    road: &'a Road<'a>,
    vv: &'a VehicleStore,
    lanes: &'a LaneQueues,
    par: &'a [crate::vehicles::Params],
    sp: &'a [f64],
    ps: &'a [f64],
    ncs: &'a [u32],
    rs: &'a [u32],
    ns: &'o mut [f64],
    planned: &'o mut [u64],
    advice: &'o mut [f64],
    hurry: &'o mut [bool],
    guess: &'o mut [f64],
    deferred: &'o mut Vec<(u32, u32, f64)>,
    rng: &'o mut ChaCha8Rng,
    draw: std::slice::Iter<'a, f64>,
    mark: u64,
    dt: f64,
    n: usize,
}

/// The lane being planned.
#[derive(Clone, Copy)]
struct LaneCx {
    lane: u32,
    llen: f64,
    lspeed: f64,
    internal: bool,
    has_blk: bool,
}

/// The planning loop over every lane (see [`run`]); `DT1`: `road.dt == 1`; `PRE`: the
/// dawdling draws were made ahead, in `pre` (else they are drawn from `rng` here);
/// `MIXED`: some vehicles follow IDM (else all follow Krauss).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn plan_lanes<const DT1: bool, const PRE: bool, const MIXED: bool>(
    road: &Road,
    vv: &VehicleStore,
    lanes: &LaneQueues,
    out: &mut Out,
    rng: &mut ChaCha8Rng,
    pre: &[f64],
    mark: u64,
) {
    let net = road.net;
    let dt = if DT1 { 1.0 } else { road.dt };
    let n = vv.params.len();
    let mut cx = Cx {
        road,
        vv,
        lanes,
        par: &vv.params[..n],
        sp: &vv.speed[..n],
        ps: &vv.pos[..n],
        ncs: &vv.nc[..n],
        rs: &vv.res[..n],
        ns: &mut out.ns[..n],
        planned: &mut out.planned[..n],
        advice: &mut out.advice[..n],
        hurry: &mut out.hurry[..n],
        guess: &mut out.guess[..n],
        deferred: &mut *out.deferred,
        rng,
        draw: pre.iter(),
        mark,
        dt,
        n,
    };
    for (l, q) in lanes.occupied() {
        let lane = l as u32;
        let ln = &net.lanes[lane as usize];
        let lx = LaneCx {
            lane,
            llen: ln.length,
            lspeed: ln.speed,
            internal: road.is_internal(lane),
            has_blk: road.lane_blk[lane as usize].1 > 0,
        };
        // The queue's two halves in order (cheaper than `q[k]`, which wraps each index).
        let (front, back) = q.as_slices();
        let mut it = front.iter().chain(back);
        let Some(&first) = it.next() else {
            continue;
        };
        // The front vehicle looks beyond the lane (its own copy of the body, so that
        // the loop below holds no call of the look-ahead: its values stay in registers).
        let mut lead = plan_any::<DT1, PRE, MIXED>(&mut cx, lx, first as usize, None);
        for &w in it {
            lead = plan_any::<DT1, PRE, MIXED>(&mut cx, lx, w as usize, Some(lead));
        }
    }
}

/// [`plan_vehicle`] with the vehicle's model: Krauss unless `MIXED` and the vehicle
/// follows IDM.
#[inline(always)]
fn plan_any<const DT1: bool, const PRE: bool, const MIXED: bool>(
    cx: &mut Cx,
    lx: LaneCx,
    vi: usize,
    lead: Option<Leader>,
) -> Leader {
    if MIXED {
        if let Some(m) = cx.vv.idm[vi] {
            return plan_idm::<DT1, PRE>(cx, lx, vi, lead, m);
        }
    }
    plan_vehicle::<DT1, PRE, Krauss>(cx, lx, vi, lead, Krauss)
}

/// [`plan_vehicle`] for an IDM vehicle, out of line (the Krauss loop stays small).
#[inline(never)]
fn plan_idm<const DT1: bool, const PRE: bool>(
    cx: &mut Cx,
    lx: LaneCx,
    vi: usize,
    lead: Option<Leader>,
    m: Idm,
) -> Leader {
    plan_vehicle::<DT1, PRE, Idm>(cx, lx, vi, lead, m)
}

/// Plans vehicle `vi` of lane `lx` by model `m` behind `lead` (the vehicle planned just
/// before it on its lane; `None` for the lane's front vehicle, which looks beyond the
/// lane); returns it as the next one's leader.
#[inline(always)]
fn plan_vehicle<const DT1: bool, const PRE: bool, M: CarFollowing>(
    cx: &mut Cx,
    lx: LaneCx,
    vi: usize,
    lead: Option<Leader>,
    m: M,
) -> Leader {
    let Cx {
        road,
        vv,
        lanes,
        par,
        sp,
        ps,
        ncs,
        rs,
        ns,
        planned,
        advice,
        hurry,
        guess,
        deferred,
        rng,
        draw,
        mark,
        dt,
        n,
    } = cx;
    let (road, vv, lanes, par, sp, ps, ncs, rs) = (*road, *vv, *lanes, *par, *sp, *ps, *ncs, *rs);
    let (mark, dt, n) = (*mark, if DT1 { 1.0 } else { *dt }, *n);
    let LaneCx {
        lane,
        llen,
        lspeed,
        internal,
        has_blk,
    } = lx;
    assert!(vi < n);
    let pv = &par[vi];
    let (s, a, b, tau, mg) = (sp[vi], pv.accel, pv.decel, pv.tau, pv.min_gap);
    let ib = pv.inv_decel;
    let p = ps[vi];
    let vmax = min_nn(pv.vmax, lspeed);
    let v_next = min_nn(s + a * dt, vmax);
    let ego = Ego {
        speed: s,
        decel: b,
        inv_decel: ib,
        tau,
        vmax,
    };
    let hz = m.horizon(&ego, krauss::horizon_r(v_next, ib, tau, dt, mg));
    // A road lane's end within the horizon: a stop line may constrain (the tests
    // below that need it are pure, so testing the distance first changes nothing).
    let d_end = llen - p;
    let near_end = !internal && d_end < hz;
    let mut vs = f64::INFINITY;
    // `obst`: bumper distance to the nearest obstacle (it shields what lies
    // beyond); `cap`: the farthest the front may move this step (no overlap).
    let mut obst;
    let mut cap;
    let mut gate = None;
    if let Some(ld) = lead {
        let d = ld.back - p;
        obst = d;
        // The leader was planned first (front first): it moves by its plan·Δt.
        cap = d + ld.next * dt;
        if d < hz {
            // A follower braking no harder than its leader: `max(b, b_l) = b_l`
            // and `min(1/b, 1/b_l) = 1/b_l` (equal values where `b = b_l`), so
            // the leader's braking distance is the one it computed for itself.
            vs = if !M::KRAUSS {
                let l = Lead {
                    speed: ld.speed,
                    decel: ld.decel,
                    inv_decel: ld.inv_decel,
                };
                m.follow_speed(&ego, d - mg, &l, dt)
            } else if DT1 && b <= ld.decel {
                let (v, k) =
                    krauss::safe_speed_dt1_given_bg_guess(d - mg, ld.bg, b, ib, tau, guess[vi]);
                guess[vi] = k;
                v
            } else {
                krauss::safe_speed_r_inline(
                    d - mg,
                    ld.speed,
                    b,
                    ld.decel,
                    ib,
                    ld.inv_decel,
                    tau,
                    dt,
                )
            };
        }
        if near_end {
            let nc = ncs[vi];
            if nc == DEAD || (nc != EXIT && rs[vi] != nc) {
                vs = min_nn(vs, m.stop_speed(&ego, d_end, dt));
                obst = min_nn(obst, d_end);
                cap = min_nn(cap, d_end);
            }
        }
    } else {
        let ah = look_ahead_with(
            road, vv, lanes, vi, lane, p, ncs[vi], hz, vmax, m, &ego, false,
        );
        (vs, obst, gate) = (ah.vs, ah.hard, ah.gate);
        cap = obst;
        if ah.leader != NONE {
            let l = ah.leader as usize;
            if planned[l] == mark {
                cap += ns[l] * dt;
            } else {
                // Not planned yet: assume it brakes comfortably at most, and
                // check again once every vehicle is planned.
                cap += (sp[l] - par[l].decel * dt).max(0.0) * dt;
                deferred.push((vi as u32, ah.leader, obst));
            }
        }
    }
    if internal && vv.entry_only[vi] {
        // Admitted to the way in only: it stops at the internal junction
        // (`internal_junction.rs`).
        let net = road.net;
        let c = net.lanes[lane as usize]
            .connection
            .map_or(0, |c| c.0 as usize);
        let d = (net.connections[c].wait_pos.unwrap_or(llen) - p).max(0.0);
        vs = min_nn(vs, m.stop_speed(&ego, d, dt));
        obst = min_nn(obst, d);
        cap = min_nn(cap, d);
    }
    if has_blk {
        // Not shielded by the leader: that one may be passing the blockage.
        if let Some(st) = road.blockage_ahead_for(vv.pass_blk[vi], lane, p) {
            let d = st - p;
            if d < max_nn(hz, obst) {
                vs = min_nn(vs, m.stop_speed(&ego, d - mg, dt));
                cap = min_nn(cap, d);
            }
        }
    }
    if near_end {
        let nc = ncs[vi];
        if nc < DEAD {
            let vis = road.minor_vis[nc as usize];
            // Approach a minor movement slowly until within visibility of the
            // line, unless commanded to go or unable to stop anyway.
            if vis >= 0.0
                && d_end > vis
                && !(vv.jcommanded[vi] && vv.jcmd[vi] == Some(JunctionCommand::Go))
                && krauss::brake_gap(s, b, 0.0, dt) < d_end
            {
                vs = min_nn(vs, m.stop_speed(&ego, d_end, dt));
            }
        }
    }
    let idm = m.as_idm();
    if let Some(idm) = idm {
        // IDM's free-road term (SUMO's `freeSpeed` towards the lane's limit at each link
        // passed), no lower than its comfortable minimum.
        let free = idm.free_speed(s, d_end, vmax, vmax, dt);
        vs = min_nn(vs, max_nn(free, idm.min_next_speed(s, dt) - 1e-3));
    }
    let v_des = krauss::desired_speed(vs, s, a, vmax, dt);
    let sigma = pv.sigma;
    let mut v_d = if sigma > 0.0 {
        let r = if PRE {
            // One draw per running vehicle was made.
            *draw.next().expect("a draw per vehicle")
        } else {
            rng.random::<f64>()
        };
        krauss::dawdle(v_des, sigma, a, r, dt)
    } else {
        v_des
    };
    // Lane-change speed advice after dawdling, within [comfortable minimum,
    // safe maximum] (LC2013 `_patchSpeed`, which SUMO's `finalizeSpeed`
    // applies to the dawdled speed): an advised vehicle goes no faster than
    // the advice; else a blocked strategic changer or a blocking leader
    // speeds up (`(max + wanted) / 2`).
    // Both are consumed (reset) here; written only where set, the common case
    // being neither.
    let (adv, h) = (advice[vi], hurry[vi]);
    if adv != f64::INFINITY {
        advice[vi] = f64::INFINITY;
    }
    if h {
        hurry[vi] = false;
    }
    if adv != f64::INFINITY && adv.is_finite() {
        v_d = min_nn(v_d, min_nn(max_nn(adv, (s - b * dt).max(0.0)), v_des));
    } else if h {
        v_d = 0.5 * (v_des + v_d);
    }
    let mut vn = match idm {
        None => krauss::finalize(v_d, v_des, s, b, dt),
        // SUMO's `finalizeSpeed` with IDM's comfortable minimum (no dawdling).
        Some(idm) => max_nn(v_d, min_nn(idm.min_next_speed(s, dt), v_des)),
    };
    if vn * dt > cap {
        vn = (cap / dt).max(0.0);
    }
    if let Some((gd, gl)) = gate {
        if vn > gl && vn * dt > gd {
            vn = max_nn(gl, gd / dt);
        }
    }
    ns[vi] = vn;
    planned[vi] = mark;
    Leader {
        back: p - pv.length,
        speed: s,
        decel: b,
        inv_decel: ib,
        next: vn,
        bg: if DT1 {
            krauss::leader_brake_gap_dt1(s, b, ib)
        } else {
            0.0
        },
    }
}

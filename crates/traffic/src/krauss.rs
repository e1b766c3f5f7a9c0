//! Krauss car-following (SUMO's default model), as pure functions.
//!
//! Equations (SUMO `MSCFModel_Krauss::followSpeed` / `stopSpeed` / `dawdle2` /
//! `patchSpeedBeforeLC`, with the semi-implicit Euler update that SUMO uses by default):
//!
//! 1. Safe speed (SUMO `MSCFModel::maximumSafeFollowSpeed`): the largest speed from which
//!    the vehicle can still stop behind a leader that starts braking now, braking in
//!    discrete steps of `b·Δt` after a reaction time `τ`:
//!    `v_safe = stop(g + brake_gap(v_l, max(b, b_l), 0), τ)`, where `g` is the net gap
//!    (leader back − own front − own `min_gap`), `v_l`, `b_l` the leader's speed and
//!    comfortable deceleration, and `stop(h, t)` SUMO's `maximumSafeStopSpeedEuler`:
//!    with `n = ⌊½ − (t − ½·sqrt(Δt² + 4·(Δt·(2h/(bΔt) − t) + t²)))/Δt⌋` full braking
//!    steps covering `n(n−1)/2·bΔt² + n·bΔt·t`, the rest `r` is spread over
//!    `n·Δt + t`: `stop = n·b·Δt + r`. For a standing obstacle (stop line, blockage) SUMO's
//!    `stopSpeed` uses the headway `t = Δt` (so a vehicle reaches a stop line instead of
//!    creeping towards it). This replaced KraussOrig1's closed form
//!    `−bτ + sqrt((bτ)² + v_l² + 2bg)`, which assumes the leader brakes at the
//!    follower's own `b`: with a leader braking harder, it let followers into gaps that
//!    then demanded more than `b` (measured: the built-in driver's property test).
//!    A reaction time below the step is raised to `Δt` here and in the secure gap: the
//!    discrete scheme holds a speed for a whole step before braking (SUMO warns about
//!    `tau < step-length` and resolves the consequences with its emergency deceleration).
//! 2. Desired speed: `v_des = min(v_safe, v + a·Δt, v_max)` with `v_max` the smaller of
//!    the vehicle's and the lane's maximum speed (SUMO `maxNextSpeed`, `finalizeSpeed`).
//! 3. Dawdling (SUMO `dawdle2`, `r ~ U[0, 1)`):
//!    `v_dawdle = max(0, v_des − σ·v_des·r·Δt)` if `v_des < a` (SUMO compares the speed
//!    with the acceleration value, kept as is), else `max(0, v_des − σ·a·r·Δt)`.
//! 4. Lower bound (SUMO `finalizeSpeed`: `vMin = min(minNextSpeed, vMax)`):
//!    `v_new = max(v_dawdle, min(max(0, v − b·Δt), v_des))` — dawdling never brakes
//!    harder than `b`, safety always wins.
//! 5. Position (semi-implicit Euler, SUMO default): `x_new = x + v_new·Δt`.
//!
//! On top of Krauss the simulator applies a hard cap so that no overlap is possible:
//! `v_new·Δt <= d + v_l,new·Δt` for a leader (`d` the bumper distance, `v_l,new` the
//! leader's speed planned for the same step: the leader moves too), `v_new·Δt <= d` for a
//! standing obstacle (stop line, blockage). Whenever `v_new < v − b·Δt` the step is
//! counted as an *emergency brake*; the built-in driver never needs one (lane changes and
//! insertions keep SUMO's secure gaps, [`secure_gap`]), so it is a safety net, not the
//! normal way of slowing down.
//!
//! 6. Braking distance (SUMO `MSCFModel::brakeGapEuler`, semi-implicit Euler): braking
//!    at `b` from `v` in steps of `b·Δt` covers `Δt·(n·v − b·Δt·n(n+1)/2)` with
//!    `n = ⌊v/(b·Δt)⌋`, plus `v·τ` for the reaction time.
//! 7. Secure gap (SUMO `MSCFModel::getSecureGap`): the net gap a follower at `v` needs
//!    behind a leader at `v_l` that may brake at `b_l`:
//!    `max(0, brake_gap(v, b, τ) − brake_gap(v_l, max(b, b_l), 0))` — about `v·τ` at
//!    equal speeds. SUMO's lane changer (`MSLaneChanger::checkChange`) requires it on
//!    both sides of a change (LC2013's safety factor is 1), and insertion
//!    (`MSLane::isInsertionSuccess`) behind a new follower.

/// `a.min(b)` for a non-NaN `a`, bit-identical to it wherever `f64::min` is specified,
/// and `a` for equal operands (signed zeros: `f64::min(0.0, -0.0)` may return either,
/// this always returns `a`), without `f64::min`'s NaN test of `a` (one `minsd` instead
/// of five instructions). Every `a` the simulator passes is finite or infinite, never NaN.
#[inline(always)]
pub(crate) fn min_nn(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// `a.max(b)` for a non-NaN `a`, bit-identical to it (see [`min_nn`]).
#[inline(always)]
pub(crate) fn max_nn(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// SUMO's `maximumSafeStopSpeedEuler`: the speed from which braking at `b` in steps of
/// `b·Δt` after the headway `t` stops within `gap` (module doc, eq. 1).
#[inline]
pub fn max_safe_stop_speed(gap: f64, b: f64, t: f64, dt: f64) -> f64 {
    if dt == 1.0 {
        return max_safe_stop_speed_dt1(gap, b, t);
    }
    max_safe_stop_speed_any(gap, b, t, dt)
}

/// [`max_safe_stop_speed`] for any `Δt`.
#[inline(always)]
fn max_safe_stop_speed_any(gap: f64, b: f64, t: f64, dt: f64) -> f64 {
    let g = gap - 1e-6;
    if g < 0.0 {
        return 0.0;
    }
    let bs = b * dt;
    // ⌊x⌋ for x >= 0 by truncation (a cast, not a libm call: this is the hot path).
    let n = ((0.5 - (t - 0.5 * (dt * dt + 4.0 * (dt * (2.0 * g / bs - t) + t * t)).sqrt()) / dt)
        .max(0.0) as u64) as f64;
    let h = 0.5 * n * (n - 1.0) * bs * dt + n * bs * t;
    let r = (g - h) / (n * dt + t);
    (n * bs + r).max(0.0)
}

/// [`max_safe_stop_speed`] at `Δt = 1` with the factors and divisors `Δt` left out
/// (`x·1 = x / 1 = x` exactly in IEEE arithmetic, so the result is bit-identical; a
/// division and several products fewer on the hot path).
#[inline(always)]
fn max_safe_stop_speed_dt1(gap: f64, b: f64, t: f64) -> f64 {
    let g = gap - 1e-6;
    if g < 0.0 {
        return 0.0;
    }
    let n = ((0.5 - (t - 0.5 * (1.0 + 4.0 * ((2.0 * g / b - t) + t * t)).sqrt())).max(0.0) as u64)
        as f64;
    let h = 0.5 * n * (n - 1.0) * b + n * b * t;
    let r = (g - h) / (n + t);
    (n * b + r).max(0.0)
}

/// `x` truncated towards zero, for `x` in `(−1, 2⁶³)`; `−2⁶³` for NaN and for values
/// beyond the `i64` range. On x86-64 this is the single `cvttsd2si`, whose result for
/// those is defined (`i64::MIN`), instead of Rust's saturating `as i64` (which adds the
/// range and NaN tests, eight instructions more). [`floor_if_clear`] (which answers
/// every `x < 1e-9` itself) gives the same answer either way: for a NaN or an
/// out-of-range `x` both leave `x − n` NaN or far outside `(1e-9, 1 − 1e-9)`, where the
/// exact path decides.
#[inline(always)]
fn trunc_or_nan_sentinel(x: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvttsd_si64, _mm_set_sd};
        // SAFETY: SSE2 is part of the x86-64 baseline (always enabled on this target);
        // the instruction is defined for every input.
        unsafe { _mm_cvttsd_si64(_mm_set_sd(x)) as f64 }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        (x.max(0.0) as i64) as f64
    }
}

/// `⌊x⌋` for the result of a computation that approximates `x` to far better than
/// `1e-9`: `None` when `approx` lies within `1e-9` of an integer, where the exact
/// computation must decide; except near `0`: every caller's exact path truncates `x`
/// towards zero (negative values to `0`), which gives `0` for any `x` in `(−1, 1)`, so
/// `approx < 1e-9` answers `0` at once (a standing leader and a gap of about zero: the
/// common case in a queue, which took the exact path before).
#[inline(always)]
fn floor_if_clear(approx: f64) -> Option<f64> {
    if approx < 1e-9 {
        return Some(0.0);
    }
    let n = trunc_or_nan_sentinel(approx);
    let frac = approx - n;
    (frac > 1e-9 && frac < 1.0 - 1e-9).then_some(n)
}

/// `⌊a/b⌋` (by truncation, `a/b >= 0`) where [`floor_if_clear`] cannot decide: out of
/// line and cold, so that the compiler does not compute the division ahead of the test
/// on every call (it did: a division and twenty instructions per safe speed).
#[cold]
#[inline(never)]
fn exact_floor_div(a: f64, b: f64) -> f64 {
    ((a / b) as u64) as f64
}

/// The real number whose floor is the count of full braking steps in
/// [`max_safe_stop_speed_dt1`], given `q = 2·gap/b` (SUMO's expression, `Δt = 1`).
#[inline(always)]
fn stop_steps_y(q: f64, t: f64) -> f64 {
    0.5 - (t - 0.5 * (1.0 + 4.0 * ((q - t) + t * t)).sqrt())
}

/// Twice [`stop_steps_y`]`(2·g·inv_b, t)`, bit for bit, in fewer dependent operations:
/// the products by 2, 4 and ½ there are exact (powers of two: no rounding, and no
/// overflow or underflow for the gaps, decelerations and headways `t >= 1` passed here),
/// so they move onto the operands that do not depend on `g` (`8·inv_b`, `4·t`, `4·t²`,
/// `2·t`) and out of the chain from `g` to the step count: with `s` the square root,
/// `4·((2g·inv_b − t) + t²) = (g·8inv_b − 4t) + 4t²` and `2·(½ − (t − ½s)) = 1 − (2t − s)`,
/// each rounding the same exact value as its original, scaled.
#[inline(always)]
fn stop_steps_2y(g: f64, inv_b: f64, t: f64) -> f64 {
    let s = (((g * (8.0 * inv_b) - 4.0 * t) + 4.0 * (t * t)) + 1.0).sqrt();
    1.0 - (2.0 * t - s)
}

/// [`floor_if_clear`]`(z / 2)` for `z` twice a step count's real number (as
/// [`stop_steps_2y`] gives it), without the halving on the way to the count: `⌊z/2⌋ =
/// ⌊⌊z⌋/2⌋` (a shift of the truncated integer) for `z >= 0`; the tests compare the
/// halved values (exact), so they decide as [`floor_if_clear`] does. For a NaN or an
/// out-of-range `z` the truncation's sentinel, halved, still leaves `z/2 − n` far
/// outside `(1e-9, 1 − 1e-9)`: the exact path decides, as there.
#[inline(always)]
fn floor_half_if_clear(z: f64) -> Option<f64> {
    if z < 2.0 * 1e-9 {
        return Some(0.0);
    }
    let n = trunc_half_or_nan_sentinel(z);
    let frac = 0.5 * z - n;
    (frac > 1e-9 && frac < 1.0 - 1e-9).then_some(n)
}

/// `⌊z⌋ / 2` rounded down, as [`trunc_or_nan_sentinel`] truncates (its sentinel halved
/// for a NaN or an out-of-range `z`).
#[inline(always)]
fn trunc_half_or_nan_sentinel(z: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvttsd_si64, _mm_set_sd};
        // SAFETY: as in `trunc_or_nan_sentinel`.
        unsafe { (_mm_cvttsd_si64(_mm_set_sd(z)) >> 1) as f64 }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        ((z.max(0.0) as i64) >> 1) as f64
    }
}

/// The step count of [`max_safe_stop_speed_dt1`] by SUMO's division, where
/// [`floor_if_clear`] cannot decide (cold and out of line, see [`exact_floor_div`]).
#[cold]
#[inline(never)]
fn exact_stop_steps(g: f64, b: f64, t: f64) -> f64 {
    (stop_steps_y(2.0 * g / b, t).max(0.0) as u64) as f64
}

/// [`max_safe_stop_speed_dt1`] given `inv_b = 1/b`: the step count `n` is an integer
/// found through a square root; it is taken from the product with the reciprocal unless
/// that lies within `1e-9` of an integer, where the exact division decides. The result
/// is bit-identical (only `n` could differ, and it cannot); one division fewer.
#[inline(always)]
fn max_safe_stop_speed_dt1_r(gap: f64, b: f64, inv_b: f64, t: f64) -> f64 {
    let g = gap - 1e-6;
    if g < 0.0 {
        return 0.0;
    }
    let n = match floor_half_if_clear(stop_steps_2y(g, inv_b, t)) {
        Some(n) => n,
        None => exact_stop_steps(g, b, t),
    };
    let h = 0.5 * n * (n - 1.0) * b + n * b * t;
    let r = (g - h) / (n + t);
    (n * b + r).max(0.0)
}

/// [`safe_speed`] for a vehicle whose reciprocal deceleration `inv_b = 1/b` (and the
/// leader's `inv_b_l = 1/b_l`) is known: bit-identical, with two divisions fewer at
/// `Δt = 1` (the hot path of the plan and lane-change phases).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn safe_speed_r(
    gap: f64,
    v_l: f64,
    b: f64,
    b_l: f64,
    inv_b: f64,
    inv_b_l: f64,
    tau: f64,
    dt: f64,
) -> f64 {
    safe_speed_r_inline(gap, v_l, b, b_l, inv_b, inv_b_l, tau, dt)
}

/// [`safe_speed_r`], always inlined: for the planning loop, where a constant `Δt = 1`
/// folds its test of `Δt` away (and a call would spill the loop's registers).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn safe_speed_r_inline(
    gap: f64,
    v_l: f64,
    b: f64,
    b_l: f64,
    inv_b: f64,
    inv_b_l: f64,
    tau: f64,
    dt: f64,
) -> f64 {
    if dt != 1.0 {
        return safe_speed(gap, v_l, b, b_l, tau, dt);
    }
    if gap < 0.0 {
        return 0.0;
    }
    // brake_gap(v_l, max(b, b_l), 0, 1); 1/max(b, b_l) = min(1/b, 1/b_l) (rounding is
    // monotone).
    let bg = leader_brake_gap_dt1(v_l, max_nn(b, b_l), min_nn(inv_b, inv_b_l));
    safe_speed_dt1_given_bg(gap, bg, b, inv_b, tau)
}

/// The leader's braking distance in [`safe_speed_r`] at `Δt = 1`:
/// `brake_gap(v_l, bl, 0, 1)` given `inv_bl = 1/bl` (bit-identical to it, see
/// [`brake_gap_r`]). It depends on the leader alone when `bl` is the leader's own
/// deceleration (a follower braking no harder), so the planning loop computes it in
/// the leader's own iteration, off the follower's chain of dependent operations.
#[inline(always)]
pub(crate) fn leader_brake_gap_dt1(v_l: f64, bl: f64, inv_bl: f64) -> f64 {
    if v_l <= 0.0 {
        0.0
    } else {
        let n = match floor_if_clear(v_l * inv_bl) {
            Some(n) => n,
            None => exact_floor_div(v_l, bl),
        };
        (n * v_l - bl * n * (n + 1.0) / 2.0) + v_l * 0.0
    }
}

/// [`safe_speed_r`] at `Δt = 1` given the leader's braking distance `bg`
/// ([`leader_brake_gap_dt1`] with `bl = max(b, b_l)`): the same operations in the same
/// order.
#[inline(always)]
pub(crate) fn safe_speed_dt1_given_bg(gap: f64, bg: f64, b: f64, inv_b: f64, tau: f64) -> f64 {
    if gap < 0.0 {
        return 0.0;
    }
    max_safe_stop_speed_dt1_r(gap + bg, b, inv_b, tau.max(1.0))
}

/// Relative margin by which a gap must lie inside the range of a guessed step count
/// ([`safe_speed_dt1_given_bg_guess`]).
const GUESS_MARGIN: f64 = 1e-4;
/// Bound on a guessed step count plus the headway, for which a guess is tried.
const GUESS_MAX: f64 = 1000.0;

/// The step count of [`max_safe_stop_speed_dt1_r`]`(g + 1e-6, b, 1/b, t)` where it is
/// the guess `k` or next to it and certain, decided without its square root (`None`
/// otherwise, and for a NaN `k`).
///
/// SUMO's real number `y = ½ − t + ½·sqrt(1 + 4·(2g/b − t + t²))`, whose floor is the
/// count, is at least `x` exactly where `2g/b >= x·(x + 2t − 1)` (`x >= 0`, `t >= 1`).
/// So `2g/b` in `[x₀·(x₀ + 2t − 1), x₁·(x₁ + 2t − 1)]` with `x₀ = n·(1 + 1e-4)`,
/// `x₁ = n + 1 − 1e-4` puts `y` within `[n + 1e-4·n, n + 1 − 1e-4]` (for `n = 0` the
/// lower end is `0`, and `y >= 0` holds anyway). Rounding moves these products,
/// `2g·(1/b)` and the computed `y` by far less than `1e-9` for `n + t <= 1000`
/// (relative errors of a few units in the last place against a relative margin of at
/// least `1e-4/n`), so the computed `y` is then clear of the integers by more than
/// `1e-9` below `n + 1` and at or above `n` (within `1e-9` of `0` only where `n = 0`,
/// which answers `0` as well): the count is `n` by the reciprocal path and by the exact
/// division alike. The candidate `n` is `k`, or `k ± 1` where `2g/b` lies beyond `k`'s
/// range (chosen without a branch, so that the count is known a few operations after
/// the gap).
#[inline(always)]
fn step_count_near(g: f64, inv_b: f64, t: f64, k: f64) -> Option<f64> {
    let q = g * (2.0 * inv_b);
    let c = 2.0 * t - 1.0;
    let lo = |n: f64| {
        let x = n + n * GUESS_MARGIN;
        x * (x + c)
    };
    let hi = |n: f64| {
        let x = n + (1.0 - GUESS_MARGIN);
        x * (x + c)
    };
    // `k + (up − down)`, exact; the selects compile to masks (no branch, no integer
    // round trip).
    let up = if q > hi(k) { 1.0 } else { 0.0 };
    let down = if q < lo(k) { 1.0 } else { 0.0 };
    let n = k + (up - down);
    (k + t <= GUESS_MAX - 1.0 && q >= lo(n) && q <= hi(n)).then_some(n)
}

/// [`safe_speed_dt1_given_bg`] given a guess `k` of its step count (the vehicle's count
/// of the last step; NaN for none): bit-identical, and where the count is the guess or
/// next to it ([`step_count_near`]) the square root, the truncation and their tests are left out of
/// the chain from the gap to the speed (the count's products are then known ahead).
/// Returns the safe speed and its step count (the next guess).
#[inline(always)]
pub(crate) fn safe_speed_dt1_given_bg_guess(
    gap: f64,
    bg: f64,
    b: f64,
    inv_b: f64,
    tau: f64,
    k: f64,
) -> (f64, f64) {
    if gap < 0.0 {
        return (0.0, k);
    }
    let t = tau.max(1.0);
    let g = (gap + bg) - 1e-6;
    if g < 0.0 {
        return (0.0, k);
    }
    let n = match step_count_near(g, inv_b, t, k) {
        Some(n) => n,
        None => match floor_half_if_clear(stop_steps_2y(g, inv_b, t)) {
            Some(n) => n,
            None => exact_stop_steps(g, b, t),
        },
    };
    // The operations of `max_safe_stop_speed_dt1_r`, in its order.
    let h = 0.5 * n * (n - 1.0) * b + n * b * t;
    let r = (g - h) / (n + t);
    ((n * b + r).max(0.0), n)
}

/// [`stop_speed`] given `inv_b = 1/b` (bit-identical, see [`safe_speed_r`]).
#[inline]
pub fn stop_speed_r(gap: f64, b: f64, inv_b: f64, dt: f64) -> f64 {
    if dt != 1.0 {
        return stop_speed(gap, b, dt);
    }
    max_safe_stop_speed_dt1_r(gap, b, inv_b, 1.0)
}

/// Safe speed for net gap `gap` behind a leader at `v_l` that brakes at `b_l`, for a
/// vehicle with deceleration `b` and reaction time `tau` (SUMO
/// `maximumSafeFollowSpeed`, module doc, eq. 1).
#[inline]
pub fn safe_speed(gap: f64, v_l: f64, b: f64, b_l: f64, tau: f64, dt: f64) -> f64 {
    if gap < 0.0 {
        return 0.0;
    }
    max_safe_stop_speed(
        gap + brake_gap(v_l, max_nn(b, b_l), 0.0, dt),
        b,
        max_nn(tau, dt),
        dt,
    )
}

/// Whether `safe_speed(gap, v_l, b, b_l, tau, dt) >= v` holds for certain, decided by
/// bounds without a division or a root (the hot paths skip the safe speed when it
/// cannot constrain): the stopping distance from `v` that `max_safe_stop_speed` inverts
/// is at most `v·t + v²/(2b)`, and the leader's `brake_gap(v_l, b')` at least
/// `v_l²/(2b') − v_l·Δt/2`; so `gap + v_l²/(2b') − v_l·Δt/2 >= v·t + v²/(2b) + 0.01` m
/// suffices (multiplied through by `2·b·b'`). A `false` says nothing.
#[inline]
pub fn safe_speed_at_least(
    v: f64,
    gap: f64,
    v_l: f64,
    b: f64,
    b_l: f64,
    tau: f64,
    dt: f64,
) -> bool {
    let bl = max_nn(b, b_l);
    let t = max_nn(tau, dt);
    gap >= 0.0 && 2.0 * b * bl * (gap - 0.5 * v_l * dt - v * t - 0.01) + b * v_l * v_l >= bl * v * v
}

/// Safe speed for a standing obstacle `gap` m ahead (SUMO `MSCFModel_Krauss::stopSpeed`:
/// headway Δt).
#[inline]
pub fn stop_speed(gap: f64, b: f64, dt: f64) -> f64 {
    max_safe_stop_speed(gap, b, dt, dt)
}

/// Desired speed (eq. 2): `min(v_safe, v + a·Δt, v_max)`.
#[inline]
pub fn desired_speed(v_safe: f64, v: f64, a: f64, v_max: f64, dt: f64) -> f64 {
    min_nn(min_nn(v_safe, v + a * dt), v_max)
}

/// Dawdled speed (eq. 3) for a uniform draw `r` in [0, 1).
#[inline]
pub fn dawdle(v_des: f64, sigma: f64, a: f64, r: f64, dt: f64) -> f64 {
    if v_des < a {
        (v_des - sigma * v_des * r * dt).max(0.0)
    } else {
        (v_des - sigma * a * r * dt).max(0.0)
    }
}

/// Final speed (eq. 4): dawdling bounded below by the comfortable deceleration.
#[inline]
pub fn finalize(v_dawdle: f64, v_des: f64, v: f64, b: f64, dt: f64) -> f64 {
    max_nn(v_dawdle, min_nn((v - b * dt).max(0.0), v_des))
}

/// Distance (m) beyond which no obstacle can constrain a vehicle whose next speed is at
/// most `v_next` (`safe_speed(g, 0) >= v_next` and `stop_speed(g) >= v_next` for every
/// `g` beyond it).
#[inline]
pub fn horizon(v_next: f64, b: f64, tau: f64, dt: f64, min_gap: f64) -> f64 {
    v_next * v_next / (2.0 * b) + v_next * (tau + dt) + min_gap + 1.0
}

/// [`horizon`] given `inv_b = 1/b` (no division). It may differ from [`horizon`] in the
/// last bit; both lie a metre beyond the distance where an obstacle stops constraining,
/// so either gives the same plans.
#[inline]
pub fn horizon_r(v_next: f64, inv_b: f64, tau: f64, dt: f64, min_gap: f64) -> f64 {
    v_next * v_next * (0.5 * inv_b) + v_next * (tau + dt) + min_gap + 1.0
}

/// Braking distance from `v` at deceleration `b` plus `v·τ` (module doc, eq. 6).
#[inline]
pub fn brake_gap(v: f64, b: f64, tau: f64, dt: f64) -> f64 {
    if v <= 0.0 {
        return 0.0;
    }
    if dt == 1.0 {
        // Δt = 1 without the identities (bit-identical, see `max_safe_stop_speed_dt1`).
        let n = ((v / b) as u64) as f64;
        return (n * v - b * n * (n + 1.0) / 2.0) + v * tau;
    }
    brake_gap_any(v, b, tau, dt)
}

/// [`brake_gap`] given `inv_b = 1/b`: at `Δt = 1` the step count comes from the product
/// with the reciprocal unless that lies within `1e-9` of an integer (bit-identical, one
/// division fewer; see [`safe_speed_r`]).
#[inline]
pub fn brake_gap_r(v: f64, b: f64, inv_b: f64, tau: f64, dt: f64) -> f64 {
    if dt != 1.0 {
        return brake_gap(v, b, tau, dt);
    }
    if v <= 0.0 {
        return 0.0;
    }
    let n = match floor_if_clear(v * inv_b) {
        Some(n) => n,
        None => exact_floor_div(v, b),
    };
    (n * v - b * n * (n + 1.0) / 2.0) + v * tau
}

/// [`secure_gap`] given the reciprocal decelerations (bit-identical, see [`brake_gap_r`];
/// `1/max(b, b_l) = min(1/b, 1/b_l)`, rounding being monotone).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn secure_gap_r(
    v: f64,
    v_l: f64,
    b: f64,
    b_l: f64,
    inv_b: f64,
    inv_b_l: f64,
    tau: f64,
    dt: f64,
) -> f64 {
    (brake_gap_r(v, b, inv_b, max_nn(tau, dt), dt)
        - brake_gap_r(v_l, max_nn(b, b_l), min_nn(inv_b, inv_b_l), 0.0, dt))
    .max(0.0)
}

/// [`brake_gap`] for any `Δt` (and `v > 0`).
#[inline(always)]
fn brake_gap_any(v: f64, b: f64, tau: f64, dt: f64) -> f64 {
    let red = b * dt;
    let n = ((v / red) as u64) as f64;
    dt * (n * v - red * n * (n + 1.0) / 2.0) + v * tau
}

/// Secure net gap of a follower (`v`, `b`, `τ`) behind a leader (`v_l`, `b_l`) (module
/// doc, eq. 7).
#[inline]
pub fn secure_gap(v: f64, v_l: f64, b: f64, b_l: f64, tau: f64, dt: f64) -> f64 {
    (brake_gap(v, b, max_nn(tau, dt), dt) - brake_gap(v_l, max_nn(b, b_l), 0.0, dt)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform draws in [0, 1) from a xorshift64 generator seeded with `x` (small and
    /// deterministic, no dependency).
    fn uniform(mut x: u64) -> impl FnMut() -> f64 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn safe_speed_by_hand() {
        // 20 m behind a leader at 20 m/s: g + 40 = 60 m = 5 steps of braking
        // (16+12+8+4+0 = 40 m... from 20: 0.5·5·4·4 + 5·4·1 = 60): exactly 20 m/s.
        assert!((safe_speed(20.0, 20.0, 4.0, 4.0, 1.0, 1.0) - 20.0).abs() < 1e-5);
        // A leader braking at 8 m/s² stops within brake_gap(20, 8) = 12 + 4 = 16 m:
        // h = 36 m; from 15 m/s: 15 (reaction) + 11 + 7 + 3 = 36.
        assert!((safe_speed(20.0, 20.0, 4.0, 8.0, 1.0, 1.0) - 15.0).abs() < 1e-5);
        assert_eq!(safe_speed(-0.1, 20.0, 4.0, 4.0, 1.0, 1.0), 0.0);
        // Each result stops within the gap plus the leader's braking distance: reaction
        // τ at x, then steps of b·Δt.
        for &(g, vl, b, bl) in &[
            (10.0, 5.0, 4.0, 4.0),
            (3.0, 0.5, 4.5, 7.5),
            (100.0, 0.0, 4.0, 4.0),
        ] {
            let x = safe_speed(g, vl, b, bl, 1.0, 1.0);
            let (mut v, mut d) = (x - b, x);
            while v > 0.0 {
                d += v;
                v -= b;
            }
            assert!(
                d <= g + brake_gap(vl, b.max(bl), 0.0, 1.0) + 1e-6,
                "{g} {vl}"
            );
            assert!(x > 0.0);
        }
    }

    #[test]
    fn min_nn_and_max_nn_are_bit_identical_to_min_and_max() {
        let xs = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-300,
            4.5,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for &a in xs.iter().filter(|a| !a.is_nan()) {
            for &b in &xs {
                if a == b {
                    // Equal operands, signed zeros included: both keep `a`. (`f64::min`
                    // leaves the sign of a zero result for (0, −0) unspecified, and the
                    // optimiser folds it either way: `cargo test --release` gave −0.)
                    assert_eq!(min_nn(a, b).to_bits(), a.to_bits(), "min {a} {b}");
                    assert_eq!(max_nn(a, b).to_bits(), a.to_bits(), "max {a} {b}");
                    continue;
                }
                assert_eq!(min_nn(a, b).to_bits(), a.min(b).to_bits(), "min {a} {b}");
                assert_eq!(max_nn(a, b).to_bits(), a.max(b).to_bits(), "max {a} {b}");
            }
        }
    }

    #[test]
    fn stop_speed_reaches_line() {
        assert_eq!(stop_speed(0.0, 4.0, 1.0), 0.0);
        assert!((stop_speed(2.0, 4.0, 1.0) - 2.0).abs() < 1e-5);
        // Δt = 0.1: n = 2 full steps of 0.4 m/s (0.12 m), r = 0.08/0.3: 1.0667 m/s, and
        // 1.0667·0.1 + 0.6667·0.1 + 0.2667·0.1 = 0.2 m.
        assert!((stop_speed(0.2, 4.0, 0.1) - (0.8 + 0.08 / 0.3)).abs() < 1e-4);
        // 12 m: 0.5·n(n−1)·4 + 4n ≤ 12 → n = 2 (4 + 8 = 12), r = 0: 8 m/s.
        assert!((stop_speed(12.0, 4.0, 1.0) - 8.0).abs() < 1e-5);
    }

    #[test]
    fn horizon_is_unconstraining() {
        let (b, tau, dt) = (4.0, 1.0, 1.0);
        for v in [0.0, 5.0, 20.0, 40.0] {
            let h = horizon(v, b, tau, dt, 2.5);
            assert!(safe_speed(h - 2.5, 0.0, b, b, tau, dt) >= v);
            assert!(stop_speed(h - 2.5, b, dt) >= v);
            let hr = horizon_r(v, 1.0 / b, tau, dt, 2.5);
            assert!((hr - h).abs() <= 1e-12 * h.max(1.0));
        }
        // Just inside the horizon's metre of margin nothing constrains either.
        for b in [0.7, 2.6, 4.0, 4.5, 7.5, 9.0] {
            for v in [0.0, 0.3, 5.0, 13.9, 20.0, 40.0] {
                let h = horizon_r(v, 1.0 / b, tau, dt, 2.5) - 0.9;
                assert!(safe_speed(h - 2.5, 0.0, b, b, tau, dt) >= v, "{b} {v}");
                assert!(stop_speed(h - 2.5, b, dt) >= v, "{b} {v}");
            }
        }
    }

    #[test]
    fn brake_and_secure_gaps() {
        // 20 m/s at 4 m/s² and Δt = 1: 16 + 12 + 8 + 4 = 40 m, plus 20 m reaction.
        assert!((brake_gap(20.0, 4.0, 1.0, 1.0) - 60.0).abs() < 1e-12);
        assert!((brake_gap(20.0, 4.0, 0.0, 1.0) - 40.0).abs() < 1e-12);
        // 18 m/s: 14 + 10 + 6 + 2 = 32 m.
        assert!((brake_gap(18.0, 4.0, 0.0, 1.0) - 32.0).abs() < 1e-12);
        assert_eq!(brake_gap(0.0, 4.0, 1.0, 1.0), 0.0);
        // Equal speeds: v·τ; a slower follower needs nothing.
        assert!((secure_gap(20.0, 20.0, 4.0, 4.0, 1.0, 1.0) - 20.0).abs() < 1e-12);
        assert!((secure_gap(20.0, 18.0, 4.0, 4.0, 1.0, 1.0) - 28.0).abs() < 1e-12);
        assert_eq!(secure_gap(5.0, 20.0, 4.0, 4.0, 1.0, 1.0), 0.0);
        // A follower at its secure gap need not brake (Krauss keeps its speed).
        for &(v, vl) in &[(20.0, 20.0), (20.0, 15.0), (12.0, 8.0)] {
            let g = secure_gap(v, vl, 4.0, 4.0, 1.0, 1.0);
            assert!(
                safe_speed(g, vl, 4.0, 4.0, 1.0, 1.0) >= v - 1e-5,
                "{v} {vl}"
            );
        }
    }

    #[test]
    fn dt1_paths_are_bit_identical() {
        // Gaps, speeds, decelerations and headways over the ranges the simulator uses.
        let mut u = uniform(0x9e37_79b9_7f4a_7c15);
        for _ in 0..200_000 {
            let (g, v, b, t) = (u() * 200.0 - 1.0, u() * 40.0, 0.5 + u() * 9.0, u() * 3.0);
            assert_eq!(
                max_safe_stop_speed(g, b, t, 1.0).to_bits(),
                max_safe_stop_speed_any(g, b, t, 1.0).to_bits(),
                "{g} {b} {t}"
            );
            assert_eq!(
                brake_gap(v, b, t, 1.0).to_bits(),
                brake_gap_any(v, b, t, 1.0).to_bits(),
                "{v} {b} {t}"
            );
        }
    }

    #[test]
    fn reciprocal_paths_are_bit_identical() {
        let mut u = uniform(0x1234_5678_9abc_def1);
        let decels: [f64; 10] = [4.5, 4.0, 7.5, 3.0, 9.0, 2.6, 1.0, 0.7, 5.5, 6.1];
        for i in 0..3_000_000u32 {
            let b = if i % 2 == 0 {
                decels[(u() * 10.0) as usize]
            } else {
                0.5 + u() * 9.0
            };
            let b_l = if i % 3 == 0 {
                b
            } else {
                decels[(u() * 10.0) as usize]
            };
            let tau: f64 = [1.0, 0.5, 1.5, 2.0][(u() * 4.0) as usize];
            let bl = b.max(b_l);
            // Leader speeds on and near the integer boundaries of brake_gap's count.
            let v_l = match i % 4 {
                0 => (u() * 10.0).floor() * bl,
                1 => (u() * 10.0).floor() * bl * (1.0 + (u() - 0.5) * 1e-12),
                2 => 0.0,
                _ => u() * 40.0,
            };
            // Gaps on and near the boundaries of the step count n.
            let t = tau.max(1.0);
            let n = (u() * 12.0).floor();
            let bg = brake_gap(v_l, bl, 0.0, 1.0);
            let h = 0.5 * n * (n - 1.0) * b + n * b * t + 1e-6 - bg;
            let gap = match i % 5 {
                0 => h,
                1 => h * (1.0 + (u() - 0.5) * 1e-12),
                2 => h + (u() - 0.5) * 1e-6,
                3 => u() * 200.0 - 1.0,
                _ => u() * 5.0,
            };
            let (ib, ibl) = (1.0 / b, 1.0 / b_l);
            assert_eq!(
                safe_speed_r(gap, v_l, b, b_l, ib, ibl, tau, 1.0).to_bits(),
                safe_speed(gap, v_l, b, b_l, tau, 1.0).to_bits(),
                "{gap} {v_l} {b} {b_l} {tau}"
            );
            assert_eq!(
                stop_speed_r(gap, b, ib, 1.0).to_bits(),
                stop_speed(gap, b, 1.0).to_bits(),
                "{gap} {b}"
            );
            // Follower speeds on and near the integer boundaries too.
            let v = match i % 3 {
                0 => (u() * 10.0).floor() * b * (1.0 + (u() - 0.5) * 1e-12),
                1 => (u() * 10.0).floor() * b,
                _ => u() * 40.0,
            };
            assert_eq!(
                secure_gap_r(v, v_l, b, b_l, ib, ibl, tau, 1.0).to_bits(),
                secure_gap(v, v_l, b, b_l, tau, 1.0).to_bits(),
                "{v} {v_l} {b} {b_l} {tau}"
            );
            if i % 16 == 0 {
                assert_eq!(
                    secure_gap_r(v, v_l, b, b_l, ib, ibl, tau, 0.5).to_bits(),
                    secure_gap(v, v_l, b, b_l, tau, 0.5).to_bits()
                );
                assert_eq!(
                    safe_speed_r(gap, v_l, b, b_l, ib, ibl, tau, 0.5).to_bits(),
                    safe_speed(gap, v_l, b, b_l, tau, 0.5).to_bits()
                );
            }
        }
    }

    #[test]
    fn reciprocal_paths_are_bit_identical_near_zero() {
        // Where `floor_if_clear` answers 0 below 1e-9: leaders all but standing, gaps
        // of about the 1e-6 m that the stop speed leaves out.
        let tiny = [0.0, 1e-300, 1e-15, 1e-12, 1e-10, 4e-9, 5e-9, 1e-8];
        for b in [0.7, 2.6, 4.0, 4.5, 7.5, 9.0] {
            for b_l in [0.7, 4.5, 9.0] {
                for &vl in &tiny {
                    for &e in &tiny {
                        for gap in [1e-6 + e, 1e-6 - e, e, 1e-6 + e * 1e6] {
                            let (ib, ibl) = (1.0 / b, 1.0 / b_l);
                            assert_eq!(
                                safe_speed_r(gap, vl, b, b_l, ib, ibl, 1.0, 1.0).to_bits(),
                                safe_speed(gap, vl, b, b_l, 1.0, 1.0).to_bits(),
                                "{gap} {vl} {b} {b_l}"
                            );
                            assert_eq!(
                                stop_speed_r(gap, b, ib, 1.0).to_bits(),
                                stop_speed(gap, b, 1.0).to_bits()
                            );
                        }
                        assert_eq!(
                            brake_gap_r(vl + e, b, 1.0 / b, 1.0, 1.0).to_bits(),
                            brake_gap(vl + e, b, 1.0, 1.0).to_bits()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn guessed_step_counts_are_bit_identical() {
        // `safe_speed_dt1_given_bg_guess` against `safe_speed` (SUMO's divisions) for a
        // follower braking no harder than its leader, with guesses of the step count
        // right, one and two off, far off, out of range and NaN, at gaps on, near and
        // away from the count's boundaries, decelerations and headways of every kind.
        let mut u = uniform(0x9e37_79b9_7f4a_7c15);
        let decels: [f64; 10] = [4.5, 4.0, 7.5, 3.0, 9.0, 2.6, 1.0, 0.7, 5.5, 6.1];
        let mut fast = 0u32;
        for i in 0..2_000_000u32 {
            let b = if i % 2 == 0 {
                decels[(u() * 10.0) as usize]
            } else {
                0.3 + u() * 9.0
            };
            let b_l = if i % 3 == 0 { b } else { b + u() * 5.0 };
            let tau: f64 = match i % 5 {
                0 => 1.0,
                1 => 0.5,
                2 => 1.5,
                3 => 1.0 + u() * 3.0,
                _ => [2.0, 999.5, 1200.0][(u() * 3.0) as usize],
            };
            let v_l = match i % 4 {
                0 => (u() * 10.0).floor() * b_l,
                1 => u() * 40.0,
                2 => 0.0,
                _ => u() * 5.0,
            };
            let t = tau.max(1.0);
            let n = (u() * 14.0).floor();
            let bg = leader_brake_gap_dt1(v_l, b_l, 1.0 / b_l);
            // The gap (before `min_gap`) whose `g` is the lower end of count `n`.
            let h = 0.5 * n * (n - 1.0) * b + n * b * t + 1e-6 - bg;
            let gap = match i % 6 {
                0 => h,
                1 => h * (1.0 + (u() - 0.5) * 1e-12),
                2 => h + (u() - 0.5) * 1e-3,
                3 => h * (1.0 + (u() - 0.5) * 4e-4),
                4 => u() * 300.0 - 1.0,
                _ => u() * 5.0,
            };
            let g = (gap + bg) - 1e-6;
            // The true count (where there is one), and guesses around it.
            let kt = if g >= 0.0 {
                exact_stop_steps(g, b, t)
            } else {
                n
            };
            let k = match i % 7 {
                0 | 1 => kt,
                2 => kt + 1.0,
                3 => (kt - 1.0).max(0.0),
                4 => kt + 2.0,
                5 => (u() * 1100.0).floor(),
                _ => f64::NAN,
            };
            let want = safe_speed(gap, v_l, b, b_l, tau, 1.0);
            let (got, kn) = safe_speed_dt1_given_bg_guess(gap, bg, b, 1.0 / b, tau, k);
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "{gap} {v_l} {b} {b_l} {tau} {k}"
            );
            if gap >= 0.0 && g >= 0.0 {
                // The count returned is the one the speed was computed with.
                assert_eq!(
                    kn.to_bits(),
                    exact_stop_steps(g, b, t).to_bits(),
                    "{gap} {b} {tau} {k}"
                );
                fast += u32::from(step_count_near(g, 1.0 / b, t, k).is_some());
            }
        }
        // The guesses are taken often enough for the test to mean something.
        assert!(fast > 300_000, "{fast}");
    }

    #[test]
    fn safe_speed_bound_is_sound() {
        let mut u = uniform(0x2545_f491_4f6c_dd1d);
        let mut hits = 0;
        for _ in 0..1_000_000 {
            let (vl, b, bl, tau) = (u() * 40.0, 0.5 + u() * 9.0, 0.5 + u() * 9.0, u() * 3.0);
            let v = u() * 40.0;
            let dt = [1.0, 0.5, 0.1, 2.0][(u() * 4.0) as usize];
            // Gaps around the bound's threshold.
            let t = tau.max(dt);
            let thr = v * t + v * v / (2.0 * b) - vl * vl / (2.0 * b.max(bl)) + 0.5 * vl * dt;
            let g = thr + (u() - 0.5) * 2.0;
            if safe_speed_at_least(v, g, vl, b, bl, tau, dt) {
                hits += 1;
                assert!(
                    safe_speed(g, vl, b, bl, tau, dt) >= v,
                    "{v} {g} {vl} {b} {bl} {tau} {dt}"
                );
            }
        }
        assert!(hits > 100_000);
    }

    #[test]
    fn dawdle_bounds() {
        assert_eq!(dawdle(20.0, 0.5, 4.0, 0.0, 1.0), 20.0);
        assert!((dawdle(20.0, 0.5, 4.0, 0.999_999, 1.0) - 18.0).abs() < 1e-5);
        assert!((dawdle(2.0, 0.5, 4.0, 0.5, 1.0) - 1.5).abs() < 1e-12);
        assert_eq!(finalize(0.0, 10.0, 12.0, 4.0, 1.0), 8.0);
        assert_eq!(finalize(0.0, 3.0, 12.0, 4.0, 1.0), 3.0);
    }
}

//! The fast Krauss forms, bit-identical to the reference equations of
//! [`super`](crate::models::krauss): each names the reference it reproduces, and the tests
//! (`fast/tests.rs`) drive both and compare the bits. What makes them faster:
//! - `_r`: the reciprocal decelerations `1/b` are known, so a step count is taken from a
//!   product instead of a division, unless the product lies within `1e-9` of an integer,
//!   where the division decides ([`floor_if_clear`] and its family);
//! - `_dt1`: at `Δt = 1` the factors and divisors `Δt` are left out (`x·1 = x/1 = x`
//!   exactly in IEEE arithmetic);
//! - `_inline`: always inlined, for the planning loop, where a constant `Δt = 1` folds
//!   the tests of `Δt` away;
//! - `_given_bg`: the leader's braking distance is computed in the leader's own iteration;
//! - `_guess`: the step count of the last step is tried first, without the square root.

use super::{brake_gap, max_nn, min_nn, safe_speed, stop_speed};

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
/// [`max_safe_stop_speed`](super::max_safe_stop_speed) at `Δt = 1`, given
/// `q = 2·gap/b` (SUMO's expression).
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

/// The step count of [`max_safe_stop_speed`](super::max_safe_stop_speed) at `Δt = 1` by
/// SUMO's division, where
/// [`floor_if_clear`] cannot decide (cold and out of line, see [`exact_floor_div`]).
#[cold]
#[inline(never)]
fn exact_stop_steps(g: f64, b: f64, t: f64) -> f64 {
    (stop_steps_y(2.0 * g / b, t).max(0.0) as u64) as f64
}

/// [`max_safe_stop_speed`](super::max_safe_stop_speed) at `Δt = 1` given `inv_b = 1/b`.
/// The factors and divisors `Δt` are left out (`x·1 = x/1 = x` exactly in IEEE
/// arithmetic); the step count `n`, an integer found through a square root, is taken from
/// the product with the reciprocal unless that lies within `1e-9` of an integer, where
/// the exact division decides. The result is bit-identical (only `n` could differ, and it
/// cannot); a division and several products fewer.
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

/// [`horizon`](super::horizon) given `inv_b = 1/b` (no division). It may differ from it in the
/// last bit; both lie a metre beyond the distance where an obstacle stops constraining,
/// so either gives the same plans.
#[inline]
pub fn horizon_r(v_next: f64, inv_b: f64, tau: f64, dt: f64, min_gap: f64) -> f64 {
    v_next * v_next * (0.5 * inv_b) + v_next * (tau + dt) + min_gap + 1.0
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

/// [`secure_gap`](super::secure_gap) given the reciprocal decelerations (bit-identical, see [`brake_gap_r`];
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

#[cfg(test)]
mod tests;

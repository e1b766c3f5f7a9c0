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
//!
//! This file holds the equations as SUMO writes them, the reference; [`fast`] holds the
//! bit-identical forms the hot paths call (reciprocal decelerations, `Δt = 1`, the
//! leader's braking distance known ahead, a guessed step count), each naming the
//! reference it reproduces; its tests drive both and compare the bits. They are
//! re-exported here, so that callers name `krauss::safe_speed_r` beside
//! `krauss::safe_speed`.

pub mod fast;

pub use fast::{brake_gap_r, horizon_r, safe_speed_r, secure_gap_r, stop_speed_r};
pub(crate) use fast::{leader_brake_gap_dt1, safe_speed_dt1_given_bg_guess, safe_speed_r_inline};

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
    let g = gap - 1e-6;
    if g < 0.0 {
        return 0.0;
    }
    let bs = b * dt;
    // ⌊x⌋ for x >= 0 by truncation (a cast, not a libm call).
    let n = ((0.5 - (t - 0.5 * (dt * dt + 4.0 * (dt * (2.0 * g / bs - t) + t * t)).sqrt()) / dt)
        .max(0.0) as u64) as f64;
    let h = 0.5 * n * (n - 1.0) * bs * dt + n * bs * t;
    let r = (g - h) / (n * dt + t);
    (n * bs + r).max(0.0)
}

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

/// Braking distance from `v` at deceleration `b` plus `v·τ` (module doc, eq. 6).
#[inline]
pub fn brake_gap(v: f64, b: f64, tau: f64, dt: f64) -> f64 {
    if v <= 0.0 {
        return 0.0;
    }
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

//! Krauss car-following (SUMO's default model), as pure functions.
//!
//! Equations (SUMO `MSCFModel_KraussOrig1::vsafe` and `MSCFModel_Krauss::dawdle2` /
//! `patchSpeedBeforeLC`, with the semi-implicit Euler update that SUMO uses by default):
//!
//! 1. Safe speed (Krauss 1998, eq. in §2.2; SUMO `vsafe`):
//!    `v_safe = v_l + (g − v_l·τ) / ((v̄ + v_l)/(2b) + τ)`, which with `v̄ = v_safe`
//!    (SUMO's choice) has the closed form
//!    `v_safe = −b·τ + sqrt((b·τ)² + v_l² + 2·b·g)`,
//!    where `g` is the net gap (leader back − own front − own `min_gap`), `v_l` the
//!    leader's speed, `b` the own comfortable deceleration, `τ` the reaction time.
//!    For a standing obstacle (`v_l = 0`) with `g < 0.01` it is 0, and with
//!    `g <= b·Δt` it is `min(b·Δt, g/Δt)` (SUMO workaround #2310, so that a vehicle
//!    reaches a stop line instead of creeping towards it forever).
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
//! On top of Krauss the simulator applies a hard cap `v_new <= d/Δt` (`d` the bumper
//! distance to the nearest obstacle) so that no overlap is possible even after an
//! obstacle appears suddenly (a blockage switching on). Whenever `v_new < v − b·Δt` the
//! step is counted as an *emergency brake* (documented exception to the decel bound).

/// Krauss safe speed for net gap `gap` to an obstacle moving at `v_l` (see module doc, eq. 1).
#[inline]
pub fn safe_speed(gap: f64, v_l: f64, b: f64, tau: f64, dt: f64) -> f64 {
    if v_l == 0.0 {
        if gap < 0.01 {
            return 0.0;
        }
        if gap <= b * dt {
            return (b * dt).min(gap / dt);
        }
    }
    let bt = b * tau;
    let arg = bt * bt + v_l * v_l + 2.0 * b * gap;
    if arg <= bt * bt {
        return 0.0;
    }
    (arg.sqrt() - bt).max(0.0)
}

/// Desired speed (eq. 2): `min(v_safe, v + a·Δt, v_max)`.
#[inline]
pub fn desired_speed(v_safe: f64, v: f64, a: f64, v_max: f64, dt: f64) -> f64 {
    v_safe.min(v + a * dt).min(v_max)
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
    v_dawdle.max((v - b * dt).max(0.0).min(v_des))
}

/// Distance (m) beyond which no obstacle can constrain a vehicle whose next speed is at
/// most `v_next` (`v_safe(g, 0) >= v_next` for every `g` beyond it).
#[inline]
pub fn horizon(v_next: f64, b: f64, tau: f64, dt: f64, min_gap: f64) -> f64 {
    v_next * v_next / (2.0 * b) + v_next * (tau + dt) + min_gap + 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_matches_krauss_fixed_point() {
        // v_safe = v_l + (g - v_l τ)/((v_safe + v_l)/(2b) + τ) must hold.
        for &(g, vl) in &[(10.0, 5.0), (50.0, 20.0), (3.0, 0.5), (100.0, 0.0)] {
            let (b, tau) = (4.0, 1.0);
            let vs = safe_speed(g, vl, b, tau, 1.0);
            let rhs = vl + (g - vl * tau) / ((vs + vl) / (2.0 * b) + tau);
            assert!((vs - rhs).abs() < 1e-9, "{vs} vs {rhs}");
        }
    }

    #[test]
    fn stop_workaround_reaches_line() {
        assert_eq!(safe_speed(0.005, 0.0, 4.0, 1.0, 1.0), 0.0);
        assert_eq!(safe_speed(2.0, 0.0, 4.0, 1.0, 1.0), 2.0);
        assert!((safe_speed(0.2, 0.0, 4.0, 1.0, 0.1) - 0.4).abs() < 1e-12);
    }

    #[test]
    fn horizon_is_unconstraining() {
        let (b, tau, dt) = (4.0, 1.0, 1.0);
        for v in [0.0, 5.0, 20.0, 40.0] {
            let h = horizon(v, b, tau, dt, 2.5);
            assert!(safe_speed(h - 2.5, 0.0, b, tau, dt) >= v);
        }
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

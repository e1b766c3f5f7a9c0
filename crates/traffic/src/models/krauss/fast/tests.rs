//! Bit-identity of each fast Krauss form against its reference: property tests over the
//! ranges the simulator uses, and seeded loops that aim at the boundaries of the step
//! counts (where the fast forms hand over to the exact divisions).

use proptest::prelude::*;

use super::*;
use crate::models::krauss::{brake_gap, max_safe_stop_speed, safe_speed, secure_gap, stop_speed};

/// Decelerations (m/s²): SUMO's defaults per vehicle class, and anything in between.
fn decel() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::sample::select(vec![4.5, 4.0, 7.5, 3.0, 9.0, 2.6, 1.0, 0.7, 5.5, 6.1]),
        0.3..9.5f64,
    ]
}

/// Reaction times (s), below and above the step.
fn tau() -> impl Strategy<Value = f64> {
    prop_oneof![prop::sample::select(vec![1.0, 0.5, 1.5, 2.0]), 0.0..3.0f64]
}

/// Steps (s), mostly the default `Δt = 1` that has the fast forms.
fn step() -> impl Strategy<Value = f64> {
    prop::sample::select(vec![1.0, 1.0, 0.5, 0.1, 0.25, 2.0])
}

/// Speeds (m/s): on a step count's boundary (`k·b`), next to it, standing, or anywhere.
fn speed(b: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        (0u32..12).prop_map(move |k| f64::from(k) * b),
        ((0u32..12), -1e-9..1e-9f64).prop_map(move |(k, e)| f64::from(k) * b * (1.0 + e)),
        Just(0.0),
        0.0..45.0f64,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// `safe_speed_r` and `safe_speed_r_inline` reproduce `safe_speed`.
    #[test]
    fn safe_speed_r_is_safe_speed(
        (b, b_l) in (decel(), decel()),
        tau in tau(),
        dt in step(),
        (v_l, gap) in (0.0..45.0f64, -1.0..250.0f64),
    ) {
        let want = safe_speed(gap, v_l, b, b_l, tau, dt).to_bits();
        let (ib, ibl) = (1.0 / b, 1.0 / b_l);
        prop_assert_eq!(safe_speed_r(gap, v_l, b, b_l, ib, ibl, tau, dt).to_bits(), want);
        prop_assert_eq!(safe_speed_r_inline(gap, v_l, b, b_l, ib, ibl, tau, dt).to_bits(), want);
    }

    /// `leader_brake_gap_dt1` reproduces `brake_gap(v, b, 0, 1)`, and `brake_gap_r`
    /// reproduces `brake_gap` at every step.
    #[test]
    fn brake_gaps_r_are_brake_gap(
        (b, v) in decel().prop_flat_map(|b| (Just(b), speed(b))),
        tau in tau(),
        dt in step(),
    ) {
        prop_assert_eq!(
            leader_brake_gap_dt1(v, b, 1.0 / b).to_bits(),
            brake_gap(v, b, 0.0, 1.0).to_bits()
        );
        prop_assert_eq!(
            brake_gap_r(v, b, 1.0 / b, tau, dt).to_bits(),
            brake_gap(v, b, tau, dt).to_bits()
        );
    }

    /// `safe_speed_dt1_given_bg` with the leader's braking distance from
    /// `leader_brake_gap_dt1` reproduces `safe_speed` at `Δt = 1`.
    #[test]
    fn given_bg_is_safe_speed(
        (b, b_l) in (decel(), decel()),
        tau in tau(),
        v_l in 0.0..45.0f64,
        gap in -1.0..250.0f64,
    ) {
        let bg = leader_brake_gap_dt1(v_l, max_nn(b, b_l), min_nn(1.0 / b, 1.0 / b_l));
        prop_assert_eq!(
            safe_speed_dt1_given_bg(gap, bg, b, 1.0 / b, tau).to_bits(),
            safe_speed(gap, v_l, b, b_l, tau, 1.0).to_bits()
        );
    }

    /// `safe_speed_dt1_given_bg_guess` reproduces `safe_speed` for a follower braking no
    /// harder than its leader, whatever the guess.
    #[test]
    fn guess_is_safe_speed(
        (b, extra) in (decel(), 0.0..5.0f64),
        tau in tau(),
        v_l in 0.0..45.0f64,
        gap in -1.0..250.0f64,
        guess in prop_oneof![(0u32..40).prop_map(f64::from), Just(f64::NAN), Just(1e6)],
    ) {
        let b_l = b + extra;
        let bg = leader_brake_gap_dt1(v_l, b_l, 1.0 / b_l);
        let (got, _) = safe_speed_dt1_given_bg_guess(gap, bg, b, 1.0 / b, tau, guess);
        prop_assert_eq!(got.to_bits(), safe_speed(gap, v_l, b, b_l, tau, 1.0).to_bits());
    }

    /// `stop_speed_r` reproduces `stop_speed`, and `max_safe_stop_speed_dt1_r` reproduces
    /// `max_safe_stop_speed` at `Δt = 1` (headways of at least a step).
    #[test]
    fn stop_speeds_r_are_stop_speed(
        b in decel(),
        t in 1.0..4.0f64,
        dt in step(),
        gap in -1.0..250.0f64,
    ) {
        prop_assert_eq!(stop_speed_r(gap, b, 1.0 / b, dt).to_bits(), stop_speed(gap, b, dt).to_bits());
        prop_assert_eq!(
            max_safe_stop_speed_dt1_r(gap, b, 1.0 / b, t).to_bits(),
            max_safe_stop_speed(gap, b, t, 1.0).to_bits()
        );
    }

    /// `secure_gap_r` reproduces `secure_gap`.
    #[test]
    fn secure_gap_r_is_secure_gap(
        (b, v) in decel().prop_flat_map(|b| (Just(b), speed(b))),
        (b_l, v_l) in decel().prop_flat_map(|b| (Just(b), speed(b))),
        tau in tau(),
        dt in step(),
    ) {
        prop_assert_eq!(
            secure_gap_r(v, v_l, b, b_l, 1.0 / b, 1.0 / b_l, tau, dt).to_bits(),
            secure_gap(v, v_l, b, b_l, tau, dt).to_bits()
        );
    }

    /// The `floor_if_clear` family: an answer is the floor (of `x`, of `z/2`); the
    /// doubled step count's real number is the plain one's, doubled, bit for bit.
    #[test]
    fn floors_if_clear_are_floors(
        x in prop_oneof![0.0..1e4f64, (0u32..1000).prop_map(f64::from), -1.0..1.0f64],
        (g, b, t) in (0.0..500.0f64, decel(), 1.0..4.0f64),
    ) {
        if let Some(n) = floor_if_clear(x) {
            prop_assert_eq!(n, x.max(0.0).floor());
        }
        if let Some(n) = floor_half_if_clear(x) {
            prop_assert_eq!(n, (0.5 * x).max(0.0).floor());
        }
        let ib = 1.0 / b;
        prop_assert_eq!(
            stop_steps_2y(g, ib, t).to_bits(),
            (2.0 * stop_steps_y(2.0 * g * ib, t)).to_bits()
        );
    }
}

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

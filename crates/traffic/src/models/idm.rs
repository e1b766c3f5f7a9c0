//! The Intelligent Driver Model as SUMO runs it (`MSCFModel_IDM`, semi-implicit Euler),
//! as pure functions of one vehicle type's parameters ([`Idm`]).
//!
//! SUMO's `_v`: from the speed `v`, in `k` internal iterations of `Δt/k` (SUMO's
//! `stepping`, default 0.25 s: `k = max(1, ⌊Δt/stepping + ½⌋)`), with the leader held at
//! its speed `v_l`:
//!
//! - desired gap `s* = max(0, v·T + v·(v − v_l)/(2·sqrt(a·b)))` (plus the min gap where
//!   the gap counts it),
//! - acceleration `a·(1 − (v/v₀)^δ − (s*/g)²)` with `g >= 0.001` m,
//! - `v ← max(0, v + acc·Δt/k)`, `g ← g − max(0, (v − v_l)·Δt/k)`.
//!
//! `followSpeed` counts the min gap in both gaps; `stopSpeed` does not, answers `0` below
//! 1 cm and hands a standing vehicle that the formula would leave standing to Krauss'
//! stop speed (so that stops can be reached); `freeSpeed` is `_v` with no leader
//! (gap 10⁶ m at the speed limit) below the limit; `getSecureGap` is `s*` without the min
//! gap; `insertionFollowSpeed` takes the depart speed where the gap is at least `s*`, else
//! `followSpeed`, iterated while it still falls by 1 m/s or more. IDM does not dawdle, and
//! its comfortable minimum speed may brake by `max(b, min(emergency b, 1.5 m/s²))`.

use super::krauss;

/// SUMO's `NUMERICAL_EPS`.
const NUMERICAL_EPS: f64 = 0.001;

/// The IDM parameters of a vehicle type, with the derived values SUMO keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Idm {
    /// Maximum acceleration `a` (m/s²).
    pub accel: f64,
    /// Comfortable deceleration `b` (m/s²).
    pub decel: f64,
    /// Desired time headway `T` (s): the vehicle type's `tau`.
    pub headway: f64,
    /// Standstill gap (m).
    pub min_gap: f64,
    /// Acceleration exponent `δ` (SUMO default 4).
    pub delta: f64,
    /// SUMO's `stepping` (s): the internal step, `Δt` divided into
    /// `max(1, ⌊Δt/stepping + ½⌋)` iterations.
    pub stepping: f64,
    /// `2·sqrt(a·b)`.
    two_sqrt_ab: f64,
}

impl Idm {
    /// The model for a vehicle type (`accel`, `decel`, `tau`, `min_gap`, `delta`),
    /// integrating in steps of about `stepping` s. Values are checked by the vehicle
    /// type's validation (positive, `delta > 0`, `stepping > 0`).
    pub fn new(accel: f64, decel: f64, tau: f64, min_gap: f64, delta: f64, stepping: f64) -> Idm {
        Idm {
            accel,
            decel,
            headway: tau,
            min_gap,
            delta,
            stepping,
            two_sqrt_ab: 2.0 * (accel * decel).sqrt(),
        }
    }

    /// SUMO's `myIterations` at step `dt`.
    pub fn iterations(&self, dt: f64) -> u32 {
        ((dt / self.stepping + 0.5) as u32).max(1)
    }

    /// SUMO's `_v`: the speed after one step from `speed` behind a leader at `pred_speed`
    /// `gap` m ahead (module doc), towards the desired speed `des_speed`.
    pub fn speed_after(
        &self,
        gap: f64,
        speed: f64,
        pred_speed: f64,
        des_speed: f64,
        respect_min_gap: bool,
        dt: f64,
    ) -> f64 {
        let n = self.iterations(dt);
        let k = f64::from(n);
        let mut v = speed;
        let mut g = if respect_min_gap {
            gap + self.min_gap
        } else {
            gap
        };
        for _ in 0..n {
            let dv = v - pred_speed;
            let mut s = (v * self.headway + v * dv / self.two_sqrt_ab).max(0.0);
            if respect_min_gap {
                s += self.min_gap;
            }
            g = g.max(NUMERICAL_EPS);
            let acc = self.accel
                * (1.0 - (v / des_speed.max(NUMERICAL_EPS)).powf(self.delta) - (s * s) / (g * g));
            v = (v + acc * dt / k).max(0.0);
            g -= ((v - pred_speed) * dt / k).max(0.0);
        }
        v.max(0.0)
    }

    /// SUMO's `followSpeed`: the speed behind a leader at `pred_speed`, `gap` m ahead net
    /// of the min gap.
    pub fn follow_speed(
        &self,
        speed: f64,
        gap: f64,
        pred_speed: f64,
        des_speed: f64,
        dt: f64,
    ) -> f64 {
        self.speed_after(gap, speed, pred_speed, des_speed, true, dt)
    }

    /// SUMO's `stopSpeed`: the speed towards a standing obstacle `gap` m ahead.
    pub fn stop_speed(&self, speed: f64, gap: f64, des_speed: f64, dt: f64) -> f64 {
        if gap < 0.01 {
            return 0.0;
        }
        let v = self.speed_after(gap, speed, 0.0, des_speed, false, dt);
        if gap > 0.0 && speed < NUMERICAL_EPS && v < NUMERICAL_EPS {
            // Stops must be reachable: Krauss' stop speed (headway Δt).
            return krauss::stop_speed(gap, self.decel, dt);
        }
        v
    }

    /// SUMO's `freeSpeed`: the speed on a free road towards the limit `max_speed`, which
    /// holds from `seen` m ahead (accelerating below it, braking above it).
    pub fn free_speed(
        &self,
        speed: f64,
        seen: f64,
        max_speed: f64,
        des_speed: f64,
        dt: f64,
    ) -> f64 {
        let sec_gap = self.secure_gap(max_speed, 0.0);
        let mut v = if speed <= max_speed {
            self.speed_after(1e6, speed, max_speed, des_speed, false, dt)
        } else {
            self.speed_after(seen.max(sec_gap), speed, 0.0, des_speed, false, dt)
        };
        if seen < sec_gap {
            v = v.min(max_speed);
        }
        v
    }

    /// SUMO's `getSecureGap`: the desired dynamic gap `s*` (without the min gap).
    pub fn secure_gap(&self, speed: f64, leader_speed: f64) -> f64 {
        (speed * self.headway + speed * (speed - leader_speed) / self.two_sqrt_ab).max(0.0)
    }

    /// SUMO's `insertionFollowSpeed`: the speed at which a vehicle wanting `speed` may be
    /// inserted `gap` m (net of the min gap) behind a leader at `pred_speed`.
    pub fn insertion_follow_speed(
        &self,
        speed: f64,
        gap: f64,
        pred_speed: f64,
        des_speed: f64,
        dt: f64,
    ) -> f64 {
        let mut speed = speed;
        // SUMO recurses; each round lowers the speed by at least 1 m/s.
        loop {
            let s =
                (speed * self.headway + speed * (speed - pred_speed) / self.two_sqrt_ab).max(0.0);
            if gap >= s {
                return speed;
            }
            let speed2 = self.follow_speed(speed, gap, pred_speed, des_speed, dt);
            let speed3 = self.follow_speed(speed2, gap, pred_speed, des_speed, dt);
            if speed2 - speed3 < 1.0 {
                return speed2;
            }
            speed = speed2;
        }
    }

    /// SUMO's `minNextSpeed`: the lowest speed it brakes to comfortably, braking by
    /// `max(b, min(emergency b, 1.5))` (SUMO's emergency deceleration, 9 m/s² for a car by
    /// default, is taken to be at least 1.5 m/s²).
    pub fn min_next_speed(&self, speed: f64, dt: f64) -> f64 {
        (speed - self.decel.max(1.5) * dt).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SUMO's passenger defaults (accel 2.6, decel 4.5, tau 1, minGap 2.5), δ = 4,
    /// stepping 0.25 at Δt = 1 (4 iterations).
    fn car() -> Idm {
        Idm::new(2.6, 4.5, 1.0, 2.5, 4.0, 0.25)
    }

    #[test]
    fn iterations_follow_sumo_stepping() {
        assert_eq!(car().iterations(1.0), 4);
        assert_eq!(car().iterations(0.1), 1);
        assert_eq!(Idm::new(2.6, 4.5, 1.0, 2.5, 4.0, 0.3).iterations(1.0), 3);
        assert_eq!(Idm::new(2.6, 4.5, 1.0, 2.5, 4.0, 2.0).iterations(1.0), 1);
    }

    #[test]
    fn free_road_acceleration_by_hand() {
        // From standing, one iteration of Δt = 1 with no leader: a·(1 − 0 − 0) = 2.6.
        let one = Idm::new(2.6, 4.5, 1.0, 2.5, 4.0, 1.0);
        assert!((one.free_speed(0.0, 1e9, 30.0, 30.0, 1.0) - 2.6).abs() < 1e-9);
        // At 15 of 30 m/s: a·(1 − 1/16 − s*²/10¹²), s* = 15 + 15·(15 − 30)/(2·sqrt(11.7)) > 0.
        let s: f64 = 15.0 + 15.0 * (15.0 - 30.0) / (2.0 * 11.7f64.sqrt());
        let want = 15.0 + 2.6 * (1.0 - 1.0 / 16.0 - s.max(0.0).powi(2) / 1e12);
        assert!((one.free_speed(15.0, 1e9, 30.0, 30.0, 1.0) - want).abs() < 1e-12);
        // At the desired speed it stays there; above the limit it brakes.
        let c = car();
        assert!((c.free_speed(30.0, 1e9, 30.0, 30.0, 1.0) - 30.0).abs() < 1e-6);
        assert!(c.free_speed(33.0, 1e9, 30.0, 30.0, 1.0) < 33.0);
    }

    #[test]
    fn follow_speed_by_hand() {
        // Four iterations of SUMO's `_v`, written out for 20 m/s, 30 m net behind a
        // leader at 15 m/s (desired speed 30).
        let c = car();
        let (mut v, mut g) = (20.0f64, 30.0 + 2.5);
        for _ in 0..4 {
            let s = (v + v * (v - 15.0) / (2.0 * (2.6f64 * 4.5).sqrt())).max(0.0) + 2.5;
            let acc = 2.6 * (1.0 - (v / 30.0).powf(4.0) - (s * s) / (g * g));
            v = (v + acc / 4.0).max(0.0);
            g -= (v - 15.0).max(0.0) / 4.0;
        }
        assert_eq!(
            c.follow_speed(20.0, 30.0, 15.0, 30.0, 1.0).to_bits(),
            v.to_bits()
        );
        assert!(v < 20.0, "closing in fast: it brakes ({v})");
    }

    #[test]
    fn equilibrium_gap_keeps_speed() {
        // At equal speeds the steady gap is (s0 + v·T)/sqrt(1 − (v/v0)^δ): the speed holds.
        let c = car();
        let (v, v0) = (20.0f64, 30.0);
        let g = (2.5 + v) / (1.0 - (v / v0).powi(4)).sqrt() - 2.5;
        assert!((c.follow_speed(v, g, v, v0, 1.0) - v).abs() < 1e-3);
        // Closer: it brakes; farther: it accelerates.
        assert!(c.follow_speed(v, g - 5.0, v, v0, 1.0) < v);
        assert!(c.follow_speed(v, g + 5.0, v, v0, 1.0) > v);
    }

    #[test]
    fn stop_speed_reaches_stops() {
        let c = car();
        assert_eq!(c.stop_speed(10.0, 0.005, 30.0, 1.0), 0.0);
        // Standing 5 m before a stop it creeps on (s* = 0 at speed 0); 2 cm before it,
        // IDM's own answer is 0 and Krauss' stop speed takes over.
        assert!(c.stop_speed(0.0, 5.0, 30.0, 1.0) > 0.0);
        let krauss = krauss::stop_speed(0.02, 4.5, 1.0);
        assert!(krauss > 0.0);
        assert_eq!(c.stop_speed(0.0, 0.02, 30.0, 1.0), krauss);
        // Far from a stop it accelerates.
        assert!(c.stop_speed(10.0, 500.0, 30.0, 1.0) > 10.0);
        // Fast and near: it brakes hard.
        assert!(c.stop_speed(20.0, 30.0, 30.0, 1.0) < 20.0 - 4.0);
    }

    #[test]
    fn secure_and_insertion_gaps() {
        let c = car();
        assert_eq!(c.secure_gap(20.0, 20.0), 20.0);
        assert_eq!(c.secure_gap(0.0, 20.0), 0.0);
        assert_eq!(c.secure_gap(10.0, 30.0), 0.0);
        // A gap of at least s* admits the wanted speed; a short one a lower speed.
        assert_eq!(c.insertion_follow_speed(20.0, 25.0, 20.0, 30.0, 1.0), 20.0);
        let v = c.insertion_follow_speed(20.0, 5.0, 0.0, 30.0, 1.0);
        assert!((0.0..20.0).contains(&v), "{v}");
        assert_eq!(c.min_next_speed(10.0, 1.0), 5.5);
        assert_eq!(c.min_next_speed(1.0, 1.0), 0.0);
    }
}

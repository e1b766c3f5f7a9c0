//! The car-following seam: a vehicle type's model ([`CarFollowModel`], SUMO's
//! `carFollowModel`) and what the simulator's stages ask of it ([`CarFollowing`]),
//! implemented by [`Krauss`] (the reference equations and their fast forms, `krauss.rs`)
//! and by [`Idm`] (`idm.rs`). The stages are generic over the trait, so a Krauss-only run
//! compiles to the Krauss code alone; a vehicle's model is chosen once per vehicle.

use serde::{Deserialize, Serialize};

use super::idm::Idm;
use super::krauss;

/// A vehicle type's car-following model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CarFollowModel {
    /// SUMO's default Krauss model (with dawdling `sigma`).
    #[default]
    Krauss,
    /// SUMO's `IDM` (no dawdling): acceleration exponent `delta` (SUMO default 4) and
    /// internal step `stepping` (s, SUMO default 0.25).
    Idm {
        /// Acceleration exponent `δ`, > 0.
        delta: f64,
        /// Internal integration step (s), > 0.
        stepping: f64,
    },
}

impl CarFollowModel {
    /// SUMO's IDM with its default `delta` (4) and `stepping` (0.25 s).
    pub const IDM: CarFollowModel = CarFollowModel::Idm {
        delta: 4.0,
        stepping: 0.25,
    };

    /// SUMO's name of the model (`carFollowModel`).
    pub fn sumo_name(&self) -> &'static str {
        match self {
            CarFollowModel::Krauss => "Krauss",
            CarFollowModel::Idm { .. } => "IDM",
        }
    }
}

/// What car following reads of the vehicle that follows.
#[derive(Clone, Copy, Debug)]
pub struct Ego {
    /// Its speed (m/s; for insertion: the speed it would be inserted at).
    pub speed: f64,
    /// Its comfortable deceleration (m/s²) and `1 / decel`.
    pub decel: f64,
    /// `1 / decel`.
    pub inv_decel: f64,
    /// Its reaction time (Krauss) or desired headway (IDM) (s).
    pub tau: f64,
    /// Its desired speed on its lane (m/s).
    pub vmax: f64,
}

/// A leader as its follower sees it.
#[derive(Clone, Copy, Debug)]
pub struct Lead {
    /// Its speed (m/s).
    pub speed: f64,
    /// Its comfortable deceleration (m/s²).
    pub decel: f64,
    /// `1 / decel`.
    pub inv_decel: f64,
}

/// A car-following model as the simulator's stages use it; gaps are net of the
/// follower's min gap.
pub trait CarFollowing: Copy {
    /// Whether this is Krauss, whose planning loop keeps fast paths of its own.
    const KRAUSS: bool;
    /// The safe speed behind `lead`, `gap` m ahead.
    fn follow_speed(&self, ego: &Ego, gap: f64, lead: &Lead, dt: f64) -> f64;
    /// The speed at which `ego` may be inserted `gap` m behind `lead`.
    fn insertion_follow_speed(&self, ego: &Ego, gap: f64, lead: &Lead, dt: f64) -> f64;
    /// The safe speed towards a standing obstacle `gap` m ahead.
    fn stop_speed(&self, ego: &Ego, gap: f64, dt: f64) -> f64;
    /// The gap `ego` needs behind `lead` (SUMO's `getSecureGap`).
    fn secure_gap(&self, ego: &Ego, lead: &Lead, dt: f64) -> f64;
    /// The distance within which obstacles may constrain, given Krauss' horizon.
    fn horizon(&self, ego: &Ego, krauss_horizon: f64) -> f64;
    /// The IDM parameters, for IDM (its free-road term and comfortable minimum).
    fn as_idm(&self) -> Option<Idm>;
}

/// SUMO's Krauss model ([`krauss`]).
#[derive(Clone, Copy, Debug)]
pub struct Krauss;

impl CarFollowing for Krauss {
    const KRAUSS: bool = true;

    #[inline(always)]
    fn follow_speed(&self, ego: &Ego, gap: f64, lead: &Lead, dt: f64) -> f64 {
        krauss::safe_speed_r(
            gap,
            lead.speed,
            ego.decel,
            lead.decel,
            ego.inv_decel,
            lead.inv_decel,
            ego.tau,
            dt,
        )
    }

    #[inline(always)]
    fn insertion_follow_speed(&self, ego: &Ego, gap: f64, lead: &Lead, dt: f64) -> f64 {
        self.follow_speed(ego, gap, lead, dt)
    }

    #[inline(always)]
    fn stop_speed(&self, ego: &Ego, gap: f64, dt: f64) -> f64 {
        krauss::stop_speed_r(gap, ego.decel, ego.inv_decel, dt)
    }

    #[inline(always)]
    fn secure_gap(&self, ego: &Ego, lead: &Lead, dt: f64) -> f64 {
        krauss::secure_gap_r(
            ego.speed,
            lead.speed,
            ego.decel,
            lead.decel,
            ego.inv_decel,
            lead.inv_decel,
            ego.tau,
            dt,
        )
    }

    #[inline(always)]
    fn horizon(&self, _: &Ego, krauss_horizon: f64) -> f64 {
        krauss_horizon
    }

    #[inline(always)]
    fn as_idm(&self) -> Option<Idm> {
        None
    }
}

impl CarFollowing for Idm {
    const KRAUSS: bool = false;

    fn follow_speed(&self, ego: &Ego, gap: f64, lead: &Lead, dt: f64) -> f64 {
        Idm::follow_speed(self, ego.speed, gap, lead.speed, ego.vmax, dt)
    }

    fn insertion_follow_speed(&self, ego: &Ego, gap: f64, lead: &Lead, dt: f64) -> f64 {
        Idm::insertion_follow_speed(self, ego.speed, gap, lead.speed, ego.vmax, dt)
    }

    fn stop_speed(&self, ego: &Ego, gap: f64, dt: f64) -> f64 {
        Idm::stop_speed(self, ego.speed, gap, ego.vmax, dt)
    }

    fn secure_gap(&self, ego: &Ego, lead: &Lead, _: f64) -> f64 {
        Idm::secure_gap(self, ego.speed, lead.speed)
    }

    /// IDM's gap term `(s*/g)²` never vanishes: within ten desired gaps to a standing
    /// obstacle at the desired speed it exceeds 1 % of `a` (SUMO looks at least one lane
    /// beyond the current one).
    fn horizon(&self, ego: &Ego, krauss_horizon: f64) -> f64 {
        let v = ego.vmax.max(ego.speed);
        krauss_horizon.max(10.0 * Idm::secure_gap(self, v, 0.0) + self.min_gap)
    }

    fn as_idm(&self) -> Option<Idm> {
        Some(*self)
    }
}

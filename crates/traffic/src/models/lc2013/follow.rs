//! What LC2013 asks of a vehicle's own car-following model (SUMO's
//! `getCarFollowModel().followSpeed / stopSpeed / getSecureGap`): Krauss' reference forms,
//! or IDM's for a vehicle that drives with IDM ([`Car::idm`]). The anticipated speeds of
//! `anticipateFollowSpeed` are the model-free `maximumSafeFollowSpeed` in SUMO too and stay
//! Krauss' forms for every vehicle; `brakeGap` is the model-free one.

use super::view::Car;
use crate::krauss;

/// `c`'s `followSpeed` at its speed `speed` behind a leader `l`, `gap` m ahead (net of
/// `c`'s min gap) at `lead_speed`; `des` is `c`'s desired speed on its lane (IDM).
#[inline(always)]
pub(super) fn follow_speed(
    c: &Car,
    speed: f64,
    gap: f64,
    lead_speed: f64,
    l: &Car,
    des: f64,
    dt: f64,
) -> f64 {
    match c.idm {
        None => krauss::safe_speed_r(
            gap,
            lead_speed,
            c.ty.decel,
            l.ty.decel,
            c.ty.inv_decel,
            l.ty.inv_decel,
            c.ty.tau,
            dt,
        ),
        Some(m) => m.follow_speed(speed, gap, lead_speed, des, dt),
    }
}

/// `c`'s secure gap at speed `speed` behind `l` at `lead_speed` (SUMO's `getSecureGap`).
#[inline(always)]
pub(super) fn secure_gap(c: &Car, speed: f64, lead_speed: f64, l: &Car, dt: f64) -> f64 {
    match c.idm {
        None => krauss::secure_gap_r(
            speed,
            lead_speed,
            c.ty.decel,
            l.ty.decel,
            c.ty.inv_decel,
            l.ty.inv_decel,
            c.ty.tau,
            dt,
        ),
        Some(m) => m.secure_gap(speed, lead_speed),
    }
}

/// `c`'s `stopSpeed` at its speed towards a standing obstacle `gap` m ahead.
#[inline(always)]
pub(super) fn stop_speed(c: &Car, gap: f64, des: f64, dt: f64) -> f64 {
    match c.idm {
        None => krauss::stop_speed_r(gap, c.ty.decel, c.ty.inv_decel, dt),
        Some(m) => m.stop_speed(c.speed, gap, des, dt),
    }
}

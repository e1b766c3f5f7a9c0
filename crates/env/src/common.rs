//! Pieces shared by the scenarios: seeds, feature sets, vehicle types
//! and per-episode counters (the slot bookkeeping is in `agents`).

use pherl_pheromone::{Feature, FeatureSet};
use pherl_traffic::VehicleType;

use crate::config::{FeatureKind, VehicleConfig};
use crate::error::EnvError;

/// Independent sub-seeds of an episode seed (SplitMix64 of `seed` and `stream`):
/// 1 = simulator, 2 = blockages, 3 = field init, 4 = depart lanes.
///
/// Pinned by `sub_seeds_are_pinned` below: a change would change every result.
pub(crate) fn sub_seed(seed: u64, stream: u64) -> u64 {
    pherl_env_api::splitmix64(
        seed ^ stream
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0x6A09_E667_F3BC_C909),
    )
}

pub(crate) const SEED_SIM: u64 = 1;
pub(crate) const SEED_BLOCKAGE: u64 = 2;
pub(crate) const SEED_FIELD: u64 = 3;
pub(crate) const SEED_LANES: u64 = 4;

/// The feature set of §4.2.5 for `kinds`, bounds from the vehicle parameters.
pub(crate) fn feature_set(
    kinds: &[FeatureKind],
    v: &VehicleConfig,
    wait_max: f32,
) -> Result<FeatureSet, EnvError> {
    let f = kinds
        .iter()
        .map(|k| match k {
            FeatureKind::Speed => Feature::positive("speed", 0.0, v.max_speed as f32),
            FeatureKind::Acceleration => {
                Feature::positive("acceleration", -(v.decel as f32), v.accel as f32)
            }
            FeatureKind::WaitingTime => Feature::negative("waiting_time", 0.0, wait_max),
        })
        .collect();
    Ok(FeatureSet::new(f)?)
}

pub(crate) fn vehicle_type(v: &VehicleConfig) -> VehicleType {
    VehicleType {
        length: v.length,
        min_gap: v.min_gap,
        max_speed: v.max_speed,
        accel: v.accel,
        decel: v.decel,
        tau: v.tau,
        sigma: None,
        car_follow: v.car_follow_model(),
    }
}

/// Counters of the current episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EpisodeStats {
    /// Steps executed.
    pub steps: u32,
    /// Agent-steps: actions taken by active agents.
    pub agent_steps: u64,
    /// Intended illegal actions (masked ones and the joint junction rules), penalised.
    pub illegal_actions: u64,
    /// Of those, joint junction conflicts (both go, or both yield at an empty junction;
    /// counted once per agent).
    pub joint_illegal_actions: u64,
    /// Commanded lane changes the simulator refused as unsafe (executed as stay, not
    /// penalised unless `mask_unsafe_lane_changes`).
    pub refused_lane_changes: u64,
    /// Vehicles that arrived.
    pub arrived: u32,
}

#[cfg(test)]
mod tests {
    #[test]
    fn sub_seeds_are_pinned() {
        assert_eq!(super::sub_seed(42, 1), 0xF2E1_7A9D_BCB8_B5FC);
    }
}

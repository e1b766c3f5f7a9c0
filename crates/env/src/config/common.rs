//! What every scenario config shares: who drives, vehicle parameters, deposited
//! features, the pheromone section (Tables 6.5, 6.9, 6.13 and the two switches of Table
//! 4.1), and the checks of the step limit, step length and reward weights.

use pherl_pheromone::{EmptyZone, FieldConfig, Init, MultiInfluencer, PadRule};
use pherl_traffic::CarFollowModel;
use serde::{Deserialize, Serialize};

use super::check::{Check, Range};
use crate::error::EnvError;

/// Who drives the vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// The agents' actions (lane changes on the highway, yield / go at junctions).
    #[default]
    Agents,
    /// The simulator's built-in models (the thesis's "SUMO" baseline, §6.2.1): built-in
    /// lane changing on the highway, built-in right of way at junctions. Actions are
    /// ignored (and never penalised); observations, pheromones and rewards are computed
    /// as usual.
    Builtin,
}

/// Vehicle parameters (Tables 6.2/6.7/6.11: `v_max` 20 m/s, ±4 m/s²; the rest are the
/// simulator's SUMO-like passenger-car defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Maximum speed and road speed limit (m/s), in (0, 100]. Default 20.
    pub max_speed: f64,
    /// Maximum acceleration (m/s²), in (0, 20]. Default 4.
    pub accel: f64,
    /// Comfortable deceleration (m/s²), in (0, 20]. Default 4.
    pub decel: f64,
    /// Length (m), in (0, 50]. Default 5 (§6.4: "approximately 5 meters").
    pub length: f64,
    /// Standstill gap (m), in [0, 50]. Default 2.5 (SUMO).
    pub min_gap: f64,
    /// Krauss reaction time τ (s), in (0, 10]. Default 1 (SUMO).
    pub tau: f64,
    /// Krauss dawdling σ, in [0, 1]. Default 0.5 (SUMO); 0 makes driving deterministic.
    /// IDM does not dawdle.
    pub sigma: f64,
    /// Car-following model, `Krauss` (default) or `IDM` (SUMO's `carFollowModel`).
    #[serde(skip_serializing_if = "CarFollowName::is_krauss")]
    pub car_follow_model: CarFollowName,
    /// IDM's acceleration exponent δ, in (0, 100]. Default 4 (SUMO).
    #[serde(skip_serializing_if = "is_default_delta")]
    pub delta: f64,
    /// IDM's internal step (s), in (0, 10]. Default 0.25 (SUMO's `stepping`).
    #[serde(skip_serializing_if = "is_default_stepping")]
    pub stepping: f64,
}

/// A car-following model by SUMO's name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CarFollowName {
    /// SUMO's default Krauss model.
    #[default]
    Krauss,
    /// The Intelligent Driver Model.
    #[serde(rename = "IDM")]
    Idm,
}

impl CarFollowName {
    fn is_krauss(&self) -> bool {
        *self == CarFollowName::Krauss
    }
}

fn is_default_delta(x: &f64) -> bool {
    *x == 4.0
}

fn is_default_stepping(x: &f64) -> bool {
    *x == 0.25
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            max_speed: 20.0,
            accel: 4.0,
            decel: 4.0,
            length: 5.0,
            min_gap: 2.5,
            tau: 1.0,
            sigma: 0.5,
            car_follow_model: CarFollowName::Krauss,
            delta: 4.0,
            stepping: 0.25,
        }
    }
}

/// A per-agent feature deposited into the field (§4.2.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// Speed on `[0, max_speed]`, counts positively.
    Speed,
    /// Acceleration on `[-decel, accel]`, counts positively.
    Acceleration,
    /// Current continuous waiting time (s at speed < 0.1 m/s, SUMO's `getWaitingTime`) on
    /// `[0, waiting_time_max]`, counts negatively (§4.2.5).
    WaitingTime,
}

/// Pheromone parameters (Tables 6.5, 6.9, 6.13) and the two switches of Table 4.1.
///
/// `evaporation`, `diffusion`, `update_every`, `init`, `empty_zone` and
/// `multi_influencer` are `pherl_pheromone`'s [`FieldConfig`], spelled out flat here (serde
/// cannot flatten under `deny_unknown_fields`); their defaults and checks are
/// `FieldConfig`'s ([`field_config`](Self::field_config)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PheromoneConfig {
    /// Pheromones in the observation (Table 4.1 method 3). Default true.
    pub in_observation: bool,
    /// The `exp(-β·MAD)` term in the reward (Table 4.1 method 4). Default true.
    /// IRL (§6.2.3) is both switches off.
    pub in_reward: bool,
    /// MAD multiplier β, in [0, 100]. Default 1.
    pub beta: f32,
    /// Evaporation factor j (eq. 4.4), in [0, 1]. Default 0.5.
    pub evaporation: f32,
    /// Diffusion factor k (eq. 4.5), in [0, 1]. Default 0.5.
    pub diffusion: f32,
    /// Field update every this many steps (Algorithm 1 line 12), at least 1. Default 1.
    pub update_every: u32,
    /// Initial values (§4.2.1): `random` (U[-1, 1), see `pherl_pheromone::Init`),
    /// `zero`, or `{values: [...]}` one per zone. Default random.
    pub init: Init,
    /// What evaporation does in an empty zone. Default `evaporate` (towards 0).
    pub empty_zone: EmptyZone,
    /// How several influencers of one zone combine (grid). Default mean of influencers.
    pub multi_influencer: MultiInfluencer,
    /// What a perceived zone that does not exist reads as (edge lanes, exit legs).
    /// Default `own` (the agent's own zone value).
    pub pad: PadRule,
    /// Deposited features; `null` = the scenario's (§6.4: speed + acceleration on the
    /// highway; speed + acceleration + waiting time at junctions).
    pub features: Option<Vec<FeatureKind>>,
    /// Upper bound (s) of the waiting-time feature, in (0, 1e6]. Default 100 (SUMO's
    /// waiting-time memory).
    pub waiting_time_max: f32,
}

impl Default for PheromoneConfig {
    fn default() -> Self {
        let f = FieldConfig::default();
        PheromoneConfig {
            in_observation: true,
            in_reward: true,
            beta: 1.0,
            evaporation: f.evaporation,
            diffusion: f.diffusion,
            update_every: f.update_every,
            init: f.init,
            empty_zone: f.empty_zone,
            multi_influencer: f.multi_influencer,
            pad: PadRule::default(),
            features: None,
            waiting_time_max: 100.0,
        }
    }
}

impl PheromoneConfig {
    /// The field's parameters.
    pub fn field_config(&self) -> FieldConfig {
        FieldConfig {
            evaporation: self.evaporation,
            diffusion: self.diffusion,
            update_every: self.update_every,
            init: self.init.clone(),
            empty_zone: self.empty_zone,
            multi_influencer: self.multi_influencer,
        }
    }
}

impl VehicleConfig {
    pub(crate) fn validate(&self, c: &Check) -> Result<(), EnvError> {
        c.f64("max_speed", self.max_speed, Range::above(0.0, 100.0))?;
        c.f64("accel", self.accel, Range::above(0.0, 20.0))?;
        c.f64("decel", self.decel, Range::above(0.0, 20.0))?;
        c.f64("length", self.length, Range::above(0.0, 50.0))?;
        c.f64("min_gap", self.min_gap, Range::closed(0.0, 50.0))?;
        c.f64("tau", self.tau, Range::above(0.0, 10.0))?;
        c.f64("sigma", self.sigma, Range::closed(0.0, 1.0))?;
        c.f64("delta", self.delta, Range::above(0.0, 100.0))?;
        c.f64("stepping", self.stepping, Range::above(0.0, 10.0).note("s"))
    }

    /// The simulator's car-following model of these parameters.
    pub(crate) fn car_follow_model(&self) -> CarFollowModel {
        match self.car_follow_model {
            CarFollowName::Krauss => CarFollowModel::Krauss,
            CarFollowName::Idm => CarFollowModel::Idm {
                delta: self.delta,
                stepping: self.stepping,
            },
        }
    }
}

impl PheromoneConfig {
    /// Checks every value; `n_zones` is the scenario's zone count (for `init.values`).
    pub(crate) fn validate(&self, c: &Check, n_zones: usize) -> Result<(), EnvError> {
        c.f32("beta", self.beta, Range::closed(0.0, 100.0))?;
        self.field_config()
            .validate_keys(n_zones)
            .map_err(|(key, e)| c.fail_because(&key, e))?;
        c.f64(
            "waiting_time_max",
            f64::from(self.waiting_time_max),
            Range::above(0.0, 1e6).note("s"),
        )?;
        if let PadRule::Value(x) = self.pad {
            c.f32("pad.value", x, Range::closed(-1.0, 1.0))?;
        }
        if let Some(f) = &self.features {
            if f.is_empty() {
                return Err(c.fail(
                    "features",
                    "a non-empty list of speed | acceleration | waiting_time",
                    "[]",
                ));
            }
            for (i, a) in f.iter().enumerate() {
                if f[..i].contains(a) {
                    return Err(c.fail(
                        &format!("features[{i}]"),
                        "listed once",
                        format!("{a:?} twice"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A named set of reward weights (a documented alternative, never a silent change):
/// applied to a scenario config by [`ScenarioConfig::apply_reward_profile`]
/// (crate::ScenarioConfig).
///
/// - `as_printed` (default): the weights as the thesis prints them (eq. 6.6 on the
///   highway, eq. 6.7 / eq. 6.8 at junctions); the config is left as it is.
/// - `aligned`: every step costs. At junctions the step penalty is −1, eq. 6.6's value,
///   instead of eq. 6.7's −0.1: as printed, `exp(−β·MAD) − 0.1 > 0` for every MAD below
///   2.3, so a moving junction agent earns reward for every step it lingers (measured:
///   TD3-PERL learns to yield until the step limit). On the highway the MAD term is
///   weighted ½: as printed, `exp(−β·MAD) − 1` is −0.06 to −0.08 per step at the usual
///   MADs, so PERL's time signal is 12–18× weaker than IRL's −1; weighted ½, a step costs
///   at least 0.5 whatever the field (finishing earlier is always better, PERL's time
///   signal is at least half IRL's) while equalising the field still earns up to 0.5 per
///   step — the largest weight that keeps the time penalty dominant by a margin equal to
///   the MAD term's own range.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum RewardProfile {
    /// The thesis's weights as printed.
    #[default]
    AsPrinted,
    /// Junction step penalty −1 (eq. 6.6); highway MAD term weighted ½.
    Aligned,
}

impl RewardProfile {
    /// Every profile.
    pub const ALL: [RewardProfile; 2] = [RewardProfile::AsPrinted, RewardProfile::Aligned];

    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            RewardProfile::AsPrinted => "as_printed",
            RewardProfile::Aligned => "aligned",
        }
    }

    /// The junction step penalty under `aligned` (eq. 6.6's).
    pub const ALIGNED_JUNCTION_STEP_PENALTY: f32 = -1.0;
    /// The highway MAD weight under `aligned`.
    pub const ALIGNED_HIGHWAY_MAD_WEIGHT: f32 = 0.5;
}

pub(crate) fn check_reward_value(c: &Check, key: &str, v: f32) -> Result<(), EnvError> {
    c.f32(key, v, Range::closed(-1e6, 1e6))
}

pub(crate) fn check_common(c: &Check, max_steps: u32, step_length: f64) -> Result<(), EnvError> {
    c.u32("max_steps", max_steps, 1, 10_000_000, "")?;
    c.f64(
        "step_length",
        step_length,
        Range::above(0.0, 10.0).note("s"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pheromone_defaults_are_the_fields_and_its_checks_name_the_key() {
        let p = PheromoneConfig::default();
        assert_eq!(p.field_config(), FieldConfig::default());
        assert_eq!(
            (p.beta, p.pad, p.waiting_time_max),
            (1.0, PadRule::Own, 100.0)
        );
        let c = Check::new("x.pheromone");
        let bad = PheromoneConfig {
            init: Init::Values(vec![0.0, 2.0]),
            ..PheromoneConfig::default()
        };
        let e = bad.validate(&c, 2).unwrap_err().to_string();
        assert!(e.starts_with("x.pheromone.init.values[1]: "), "{e}");
        let bad = PheromoneConfig {
            update_every: 0,
            ..PheromoneConfig::default()
        };
        let e = bad.validate(&c, 2).unwrap_err().to_string();
        assert!(e.starts_with("x.pheromone.update_every: "), "{e}");
    }
}

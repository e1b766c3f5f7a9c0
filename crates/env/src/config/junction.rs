//! The junction configs: the single intersection (§6.4.2, Tables 6.7, 6.9; reward
//! eq. 6.7) and the grid (§6.4.3, Tables 6.11, 6.13; reward eq. 6.8), their shared demand,
//! junction rules and reward weights, and their [`Scenario`] registrations.
//!
//! The intersection stays its own config rather than a 1×1 grid: the grid builder names
//! and orders the legs differently (`r0_0`… against `west_in`…, so zone ids, labels and
//! the field's random initialisation would change), diffuses by another rule, and the
//! scenario id, report table and thesis learner key on the kind.

use serde::{Deserialize, Serialize};

use super::check::{Check, Range, fmt_num};
use super::common::{
    Control, PheromoneConfig, RewardProfile, VehicleConfig, check_common, check_reward_value,
};
use super::{KindInfo, Scenario};
use crate::error::EnvError;

/// Reward weights at junctions, eq. 6.7, eq. 6.8.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JunctionRewardConfig {
    /// Added in the step in which the agent reaches the end of its route. Default +5.
    pub arrival_bonus: f32,
    /// Added for every step after which the agent is at rest. Default −0.5.
    pub at_rest_penalty: f32,
    /// Speed (m/s) below which the agent is at rest, in [0, max_speed]. Default 0.1
    /// (SUMO's halting threshold).
    pub rest_speed: f32,
    /// Added for every step after which the agent has not reached the end. Default −0.1.
    pub step_penalty: f32,
    /// Added for each intended illegal action. Default −0.5.
    pub illegal_penalty: f32,
    /// Weight of the `exp(−β·MAD)` term, in [0, 100]. Default 1 (as printed).
    pub mad_weight: f32,
}

impl Default for JunctionRewardConfig {
    fn default() -> Self {
        JunctionRewardConfig {
            arrival_bonus: 5.0,
            at_rest_penalty: -0.5,
            rest_speed: 0.1,
            step_penalty: -0.1,
            illegal_penalty: -0.5,
            mad_weight: 1.0,
        }
    }
}

/// Demand at junctions: one flow per route (2 at the single intersection, `rows + cols`
/// in a grid), departing at the start of its first leg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JunctionDemandConfig {
    /// Vehicles per flow, in [1, max_agents_per_flow]. Default 100.
    pub vehicles_per_flow: u32,
    /// Insertion speed (m/s), in [0, max_speed]. Default 20.
    pub depart_speed: f64,
    /// Time (s) between two departures of the same flow, in (0, 3600]. Default 2.
    pub headway: f64,
}

impl Default for JunctionDemandConfig {
    fn default() -> Self {
        JunctionDemandConfig {
            vehicles_per_flow: 100,
            depart_speed: 20.0,
            headway: 2.0,
        }
    }
}

/// Parameters of the junction booleans and the joint illegal-action rules (§5.4.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JunctionRulesConfig {
    /// A vehicle on a conflicting movement is a *foe* ("has foes", Table 6.8) when it is
    /// inside the junction or at most this far (m) from its stop line, in (0, 100].
    /// Default 50 = the stopping distance `v_max² / (2 b)` at 20 m/s and 4 m/s².
    pub foe_range: f64,
}

impl Default for JunctionRulesConfig {
    fn default() -> Self {
        JunctionRulesConfig { foe_range: 50.0 }
    }
}

/// Single intersection (§6.4.2, Tables 6.7, 6.9; reward eq. 6.7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntersectionConfig {
    /// Length of each leg (m), in [20, 10000]. Default 100.
    pub leg_length: f64,
    /// Agent slots per incoming leg, in [1, 100000]. Default 100 (Table 6.7).
    pub max_agents_per_flow: u32,
    /// Step limit (truncation), in [1, 1e7]. Default 3600.
    pub max_steps: u32,
    /// Simulation step (s), in (0, 10]. Default 1.
    pub step_length: f64,
    /// Who drives. Default the agents.
    pub control: Control,
    /// Vehicle parameters.
    pub vehicle: VehicleConfig,
    /// Demand.
    pub demand: JunctionDemandConfig,
    /// Junction booleans and joint illegal-action rules.
    pub junction: JunctionRulesConfig,
    /// Pheromones (Table 6.9).
    pub pheromone: PheromoneConfig,
    /// Reward weights (eq. 6.7).
    pub reward: JunctionRewardConfig,
}

impl Default for IntersectionConfig {
    fn default() -> Self {
        IntersectionConfig {
            leg_length: 100.0,
            max_agents_per_flow: 100,
            max_steps: 3600,
            step_length: 1.0,
            control: Control::Agents,
            vehicle: VehicleConfig::default(),
            demand: JunctionDemandConfig::default(),
            junction: JunctionRulesConfig::default(),
            pheromone: PheromoneConfig::default(),
            reward: JunctionRewardConfig::default(),
        }
    }
}

/// Grid of intersections (§6.4.3, Tables 6.11, 6.13; reward eq. 6.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// Rows of intersections, in [1, 32]. Default 2.
    pub rows: u32,
    /// Columns of intersections, in [1, 32]. Default 2.
    pub cols: u32,
    /// Length of each leg (m), in [20, 10000]. Default 100.
    pub leg_length: f64,
    /// Agent slots per flow (one flow per row and per column), in [1, 100000].
    /// Default 100 (Table 6.11).
    pub max_agents_per_flow: u32,
    /// Step limit (truncation), in [1, 1e7]. Default 3600.
    pub max_steps: u32,
    /// Simulation step (s), in (0, 10]. Default 1.
    pub step_length: f64,
    /// Who drives. Default the agents.
    pub control: Control,
    /// Vehicle parameters.
    pub vehicle: VehicleConfig,
    /// Demand.
    pub demand: JunctionDemandConfig,
    /// Junction booleans and joint illegal-action rules.
    pub junction: JunctionRulesConfig,
    /// Pheromones (Table 6.13).
    pub pheromone: PheromoneConfig,
    /// Reward weights (eq. 6.8).
    pub reward: JunctionRewardConfig,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            rows: 2,
            cols: 2,
            leg_length: 100.0,
            max_agents_per_flow: 100,
            max_steps: 3600,
            step_length: 1.0,
            control: Control::Agents,
            vehicle: VehicleConfig::default(),
            demand: JunctionDemandConfig::default(),
            junction: JunctionRulesConfig::default(),
            pheromone: PheromoneConfig::default(),
            reward: JunctionRewardConfig::default(),
        }
    }
}

impl JunctionRewardConfig {
    pub(crate) fn validate(&self, c: &Check, max_speed: f64) -> Result<(), EnvError> {
        check_reward_value(c, "arrival_bonus", self.arrival_bonus)?;
        check_reward_value(c, "at_rest_penalty", self.at_rest_penalty)?;
        check_reward_value(c, "step_penalty", self.step_penalty)?;
        check_reward_value(c, "illegal_penalty", self.illegal_penalty)?;
        c.f64(
            "mad_weight",
            f64::from(self.mad_weight),
            Range::closed(0.0, 100.0),
        )?;
        c.f64(
            "rest_speed",
            f64::from(self.rest_speed),
            Range::closed(0.0, max_speed).note("vehicle.max_speed"),
        )
    }
}

/// The parts of the intersection and grid configs that behave alike.
pub(crate) struct JunctionParts<'a> {
    pub leg_length: f64,
    pub max_agents_per_flow: u32,
    pub max_steps: u32,
    pub step_length: f64,
    pub vehicle: &'a VehicleConfig,
    pub demand: &'a JunctionDemandConfig,
    pub junction: &'a JunctionRulesConfig,
    pub pheromone: &'a PheromoneConfig,
    pub reward: &'a JunctionRewardConfig,
}

/// `parts()` of the junction configs: the same fields by name in each (kept as separate
/// structs so that each YAML section stays flat with `deny_unknown_fields`).
macro_rules! impl_junction_parts {
    ($($t:ty),*) => {$(
        impl $t {
            pub(crate) fn parts(&self) -> JunctionParts<'_> {
                JunctionParts {
                    leg_length: self.leg_length,
                    max_agents_per_flow: self.max_agents_per_flow,
                    max_steps: self.max_steps,
                    step_length: self.step_length,
                    vehicle: &self.vehicle,
                    demand: &self.demand,
                    junction: &self.junction,
                    pheromone: &self.pheromone,
                    reward: &self.reward,
                }
            }
        }
    )*};
}

impl_junction_parts!(IntersectionConfig, GridConfig);

pub(crate) fn validate_junction(
    prefix: &str,
    p: &JunctionParts,
    n_zones: usize,
) -> Result<(), EnvError> {
    let c = Check::new(prefix);
    c.f64(
        "leg_length",
        p.leg_length,
        Range::closed(20.0, 10_000.0).note("m"),
    )?;
    c.u32("max_agents_per_flow", p.max_agents_per_flow, 1, 100_000, "")?;
    check_common(&c, p.max_steps, p.step_length)?;
    p.vehicle.validate(&Check::new(&c.sub("vehicle")))?;
    if p.vehicle.length > p.leg_length {
        return Err(c.fail("vehicle.length", "at most the leg length", p.vehicle.length));
    }
    let ds = c.sub("demand");
    let d = Check::new(&ds);
    d.u32(
        "vehicles_per_flow",
        p.demand.vehicles_per_flow,
        1,
        p.max_agents_per_flow,
        &format!("{prefix}.max_agents_per_flow"),
    )?;
    d.f64(
        "depart_speed",
        p.demand.depart_speed,
        Range::closed(0.0, p.vehicle.max_speed).note("vehicle.max_speed"),
    )?;
    d.f64(
        "headway",
        p.demand.headway,
        Range::above(0.0, 3600.0).note("s"),
    )?;
    Check::new(&c.sub("junction")).f64(
        "foe_range",
        p.junction.foe_range,
        Range::above(0.0, pherl_traffic::sim::FOE_RANGE).note("m"),
    )?;
    p.pheromone
        .validate(&Check::new(&c.sub("pheromone")), n_zones)?;
    p.reward
        .validate(&Check::new(&c.sub("reward")), p.vehicle.max_speed)
}

impl IntersectionConfig {
    /// Checks every value (keys prefixed `intersection.`).
    pub fn validate(&self) -> Result<(), EnvError> {
        validate_junction("intersection", &self.parts(), 4)
    }
}

impl GridConfig {
    /// Number of legs (zones): `rows·(cols+1) + cols·(rows+1)` (12 for 2×2).
    pub fn n_zones(&self) -> usize {
        let (r, c) = (self.rows as usize, self.cols as usize);
        r * (c + 1) + c * (r + 1)
    }

    /// Checks every value (keys prefixed `grid.`).
    pub fn validate(&self) -> Result<(), EnvError> {
        let c = Check::new("grid");
        c.u32("rows", self.rows, 1, 32, "")?;
        c.u32("cols", self.cols, 1, 32, "")?;
        validate_junction("grid", &self.parts(), self.n_zones())
    }
}

/// How the experiments report a junction scenario.
pub(crate) const JUNCTION_INFO: KindInfo = KindInfo {
    demand_unit: "vehicles per flow",
    lane_changes: false,
    disturbances: false,
    lane_zones: false,
};

impl IntersectionConfig {
    /// How the experiments report the intersection.
    pub const INFO: KindInfo = JUNCTION_INFO;
}

impl GridConfig {
    /// How the experiments report the grid.
    pub const INFO: KindInfo = JUNCTION_INFO;
}

/// [`Scenario`] for the junction configs, whose fields of the same name behave alike.
macro_rules! impl_junction_scenario {
    ($t:ty, $build:expr, |$c:ident| $id:expr) => {
        impl Scenario for $t {
            fn validate(&self) -> Result<(), EnvError> {
                <$t>::validate(self)
            }
            fn max_steps(&self) -> u32 {
                self.max_steps
            }
            fn control(&self) -> Control {
                self.control
            }
            fn set_control(&mut self, control: Control) {
                self.control = control;
            }
            fn pheromone(&self) -> &PheromoneConfig {
                &self.pheromone
            }
            fn pheromone_mut(&mut self) -> &mut PheromoneConfig {
                &mut self.pheromone
            }
            fn set_demand(&mut self, vehicles: u32, depart_speed: f64) {
                self.demand.vehicles_per_flow = vehicles;
                self.demand.depart_speed = depart_speed;
            }
            fn demand(&self) -> (u32, f64) {
                (self.demand.vehicles_per_flow, self.demand.depart_speed)
            }
            fn reserve_slots(&mut self, vehicles: u32) {
                self.max_agents_per_flow = self.max_agents_per_flow.max(vehicles);
            }
            fn vehicle(&self) -> &VehicleConfig {
                &self.vehicle
            }
            fn vehicle_mut(&mut self) -> &mut VehicleConfig {
                &mut self.vehicle
            }
            fn layout_id(&self) -> String {
                let $c = self;
                $id
            }
            fn build(&self) -> Result<crate::ScenarioEnv, EnvError> {
                Ok(crate::ScenarioEnv::Junction($build(self)?))
            }
            fn apply_reward_profile(&mut self, profile: RewardProfile) {
                if profile == RewardProfile::Aligned {
                    self.reward.step_penalty = RewardProfile::ALIGNED_JUNCTION_STEP_PENALTY;
                }
            }
        }
    };
}

impl_junction_scenario!(IntersectionConfig, crate::JunctionEnv::intersection, |c| {
    format!(
        "intersection-{}m-{}a",
        fmt_num(c.leg_length),
        c.max_agents_per_flow
    )
});

impl_junction_scenario!(GridConfig, crate::JunctionEnv::grid, |c| {
    format!(
        "grid-{}x{}-{}m-{}a",
        c.rows,
        c.cols,
        fmt_num(c.leg_length),
        c.max_agents_per_flow
    )
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_thesis_tables() {
        let j = IntersectionConfig::default();
        assert_eq!((j.leg_length, j.max_agents_per_flow), (100.0, 100));
        let r = &j.reward;
        assert_eq!(
            (
                r.arrival_bonus,
                r.at_rest_penalty,
                r.step_penalty,
                r.illegal_penalty
            ),
            (5.0, -0.5, -0.1, -0.5)
        );
        let g = GridConfig::default();
        assert_eq!((g.rows, g.cols, g.n_zones()), (2, 2, 12));
        j.validate().unwrap();
        g.validate().unwrap();
    }
}

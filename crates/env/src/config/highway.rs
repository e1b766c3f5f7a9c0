//! The highway's config (§6.4.1, Tables 6.2, 6.4, 6.5; reward eq. 6.6): road, demand,
//! blockages, reward weights, and its [`Scenario`] registration.

use serde::{Deserialize, Serialize};

use super::check::{Check, Range, fmt_num};
use super::common::{
    Control, PheromoneConfig, RewardProfile, VehicleConfig, check_common, check_reward_value,
};
use super::{KindInfo, Scenario};
use crate::error::EnvError;

/// Reward weights of the highway, eq. 6.6.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HighwayRewardConfig {
    /// Added for every step after which the agent has not reached the end. Default −1.
    pub step_penalty: f32,
    /// Added for each intended illegal action. Default −0.1.
    pub illegal_penalty: f32,
    /// Weight of the `exp(−β·MAD)` term, in [0, 100]. Default 1 (as printed).
    pub mad_weight: f32,
}

impl Default for HighwayRewardConfig {
    fn default() -> Self {
        HighwayRewardConfig {
            step_penalty: -1.0,
            illegal_penalty: -0.1,
            mad_weight: 1.0,
        }
    }
}

/// How departing highway vehicles are spread over the lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepartLanes {
    /// Vehicle `i` departs on lane `i mod lanes`, at `(i div lanes) · headway`.
    #[default]
    RoundRobin,
    /// As round robin in time, but each vehicle's lane is drawn uniformly from the
    /// episode's seed.
    Random,
}

/// Highway demand (§6.4 "Varying parameters": vehicle count and insertion speed vary
/// across trials).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HighwayDemandConfig {
    /// Vehicles in the episode, in [1, max_agents]. Default 100.
    pub vehicles: u32,
    /// Insertion speed (m/s), in [0, max_speed]. Default 20.
    pub depart_speed: f64,
    /// Time (s) between two departures on the same lane, in (0, 3600]. Default 2.
    pub headway: f64,
    /// Lane assignment. Default round robin.
    pub depart_lanes: DepartLanes,
}

impl Default for HighwayDemandConfig {
    fn default() -> Self {
        HighwayDemandConfig {
            vehicles: 100,
            depart_speed: 20.0,
            headway: 2.0,
            depart_lanes: DepartLanes::RoundRobin,
        }
    }
}

/// Which end of the blockage Table 6.4's "location in lane" gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlockageAnchor {
    /// The location is the blockage's downstream end (SUMO's convention: a position is
    /// that of the front): it spans `[location - size, location]`. Default.
    #[default]
    End,
    /// The location is the blockage's upstream start: it spans `[location, location + size]`,
    /// clipped at the road's end (at least 1 m kept).
    Start,
}

/// Blockages of the highway (Table 6.4), drawn from the episode's seed.
///
/// Reading of Table 6.4 "Duration (10, UNTIL END)": the duration is drawn uniformly from
/// `[duration_min, T_end − start]`, `T_end = max_steps · step_length` the episode's
/// time limit — at least 10 s, at most until the end of the episode. The start time is
/// "randomly selected" (§6.4.1) without a stated range; we draw it from
/// `[start_time_min, start_time_max]` = [10, 60] s by default, so that it falls while
/// the first vehicles (at 20 m/s, 37.5 s to 750 m) are on the road.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlockageConfig {
    /// Number of blockages per episode, in [0, 16]. Default 1.
    pub count: u32,
    /// Smallest size (m), in (0, road length]. Default 200.
    pub length_min: f64,
    /// Largest size (m), in [length_min, road length]. Default 300.
    pub length_max: f64,
    /// Smallest location (m from the road start), in [0, road length]. Default 750.
    pub position_min: f64,
    /// Largest location (m), in [position_min, road length]. Default 1000.
    pub position_max: f64,
    /// Which end the location gives. Default the downstream end.
    pub anchor: BlockageAnchor,
    /// Earliest start time (s), in [0, episode time limit). Default 10.
    pub start_time_min: f64,
    /// Latest start time (s), in [start_time_min, episode time limit). Default 60.
    pub start_time_max: f64,
    /// Shortest duration (s), > 0. Default 10.
    pub duration_min: f64,
    /// Longest duration (s), ≥ duration_min; `null` = until the end of the episode.
    /// Default null.
    pub duration_max: Option<f64>,
}

impl Default for BlockageConfig {
    fn default() -> Self {
        BlockageConfig {
            count: 1,
            length_min: 200.0,
            length_max: 300.0,
            position_min: 750.0,
            position_max: 1000.0,
            anchor: BlockageAnchor::End,
            start_time_min: 10.0,
            start_time_max: 60.0,
            duration_min: 10.0,
            duration_max: None,
        }
    }
}

/// Highway scenario (§6.4.1, Tables 6.2, 6.4, 6.5; reward eq. 6.6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HighwayConfig {
    /// Road length (m), in [10, 100000]. Default 1000 (Table 6.2: 1000 or 1500).
    pub length: f64,
    /// Number of lanes, in [1, 16]. Default 3 (Table 6.2: 2, 3 or 5).
    pub lanes: u32,
    /// Zones per lane (§4.2.2), in [1, 1000]. Default 4 (Table 6.5).
    pub zones_per_lane: u32,
    /// Agent slots: the most vehicles an episode may hold, in [1, 100000]. Default 100
    /// (Table 6.2: 20 or 100).
    pub max_agents: u32,
    /// Step limit of an episode (truncation), in [1, 1e7]. Default 3600 (§6.4).
    pub max_steps: u32,
    /// Simulation step (s), in (0, 10]. Default 1.
    pub step_length: f64,
    /// Mask (and penalise) lane changes the simulator's safety check would refuse, not
    /// only those into a wall. Default true: §5.4.3 masks every action the simulator
    /// cannot execute ("prevention of execution ... while also penalizing the agent for
    /// intending to do so"). With false, an unsafe change is silently not executed (the
    /// rule-based safety layer of §4.5) without penalty: measured, 41–47 % of agent-steps
    /// then are refused no-ops and greedy PPO policies deadlock behind the blockage.
    pub mask_unsafe_lane_changes: bool,
    /// Who drives. Default the agents.
    pub control: Control,
    /// Vehicle parameters.
    pub vehicle: VehicleConfig,
    /// Demand.
    pub demand: HighwayDemandConfig,
    /// Blockages (Table 6.4).
    pub blockage: BlockageConfig,
    /// Pheromones (Table 6.5).
    pub pheromone: PheromoneConfig,
    /// Reward weights (eq. 6.6).
    pub reward: HighwayRewardConfig,
}

impl Default for HighwayConfig {
    fn default() -> Self {
        HighwayConfig {
            length: 1000.0,
            lanes: 3,
            zones_per_lane: 4,
            max_agents: 100,
            max_steps: 3600,
            step_length: 1.0,
            mask_unsafe_lane_changes: true,
            control: Control::Agents,
            vehicle: VehicleConfig::default(),
            demand: HighwayDemandConfig::default(),
            blockage: BlockageConfig::default(),
            pheromone: PheromoneConfig::default(),
            reward: HighwayRewardConfig::default(),
        }
    }
}

impl HighwayRewardConfig {
    pub(crate) fn validate(&self, c: &Check) -> Result<(), EnvError> {
        check_reward_value(c, "step_penalty", self.step_penalty)?;
        check_reward_value(c, "illegal_penalty", self.illegal_penalty)?;
        c.f64(
            "mad_weight",
            f64::from(self.mad_weight),
            Range::closed(0.0, 100.0),
        )
    }
}

impl HighwayConfig {
    /// Number of zones: `lanes × zones_per_lane`.
    pub fn n_zones(&self) -> usize {
        self.lanes as usize * self.zones_per_lane as usize
    }

    /// Checks every value (keys prefixed `highway.`).
    pub fn validate(&self) -> Result<(), EnvError> {
        let c = Check::new("highway");
        c.f64(
            "length",
            self.length,
            Range::closed(10.0, 100_000.0).note("m"),
        )?;
        c.u32("lanes", self.lanes, 1, 16, "")?;
        c.u32("zones_per_lane", self.zones_per_lane, 1, 1000, "")?;
        c.u32("max_agents", self.max_agents, 1, 100_000, "")?;
        check_common(&c, self.max_steps, self.step_length)?;
        self.vehicle.validate(&Check::new(&c.sub("vehicle")))?;
        if self.vehicle.length > self.length {
            return Err(c.fail(
                "vehicle.length",
                "at most the road length",
                self.vehicle.length,
            ));
        }
        let ds = c.sub("demand");
        let d = Check::new(&ds);
        let n = &self.demand;
        d.u32(
            "vehicles",
            n.vehicles,
            1,
            self.max_agents,
            "highway.max_agents",
        )?;
        d.f64(
            "depart_speed",
            n.depart_speed,
            Range::closed(0.0, self.vehicle.max_speed).note("vehicle.max_speed"),
        )?;
        d.f64("headway", n.headway, Range::above(0.0, 3600.0).note("s"))?;
        let bs = c.sub("blockage");
        let b = Check::new(&bs);
        let k = &self.blockage;
        let l = self.length;
        b.u32("count", k.count, 0, 16, "")?;
        if k.count > 0 {
            b.f64(
                "length_min",
                k.length_min,
                Range::above(0.0, l).note("road length"),
            )?;
            b.f64(
                "length_max",
                k.length_max,
                Range::closed(k.length_min, l).note("length_min to road length"),
            )?;
            b.f64(
                "position_min",
                k.position_min,
                Range::closed(0.0, l).note("road length"),
            )?;
            b.f64(
                "position_max",
                k.position_max,
                Range::closed(k.position_min, l).note("position_min to road length"),
            )?;
            let t_end = f64::from(self.max_steps) * self.step_length;
            b.f64(
                "start_time_min",
                k.start_time_min,
                Range::below(0.0, t_end).note("episode time limit"),
            )?;
            b.f64(
                "start_time_max",
                k.start_time_max,
                Range::below(k.start_time_min, t_end).note("start_time_min to episode time limit"),
            )?;
            b.f64(
                "duration_min",
                k.duration_min,
                Range::above(0.0, 1e9).note("s"),
            )?;
            if let Some(m) = k.duration_max {
                b.f64(
                    "duration_max",
                    m,
                    Range::closed(k.duration_min, 1e9)
                        .note("duration_min or more; null = until the end"),
                )?;
            }
        }
        self.pheromone
            .validate(&Check::new(&c.sub("pheromone")), self.n_zones())?;
        self.reward.validate(&Check::new(&c.sub("reward")))
    }
}

impl HighwayConfig {
    /// How the experiments report the highway.
    pub const INFO: KindInfo = KindInfo {
        demand_unit: "vehicles",
        lane_changes: true,
        disturbances: true,
        lane_zones: true,
    };
}

impl Scenario for HighwayConfig {
    fn validate(&self) -> Result<(), EnvError> {
        HighwayConfig::validate(self)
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
        self.demand.vehicles = vehicles;
        self.demand.depart_speed = depart_speed;
    }
    fn demand(&self) -> (u32, f64) {
        (self.demand.vehicles, self.demand.depart_speed)
    }
    fn reserve_slots(&mut self, vehicles: u32) {
        self.max_agents = self.max_agents.max(vehicles);
    }
    fn vehicle(&self) -> &VehicleConfig {
        &self.vehicle
    }
    fn vehicle_mut(&mut self) -> &mut VehicleConfig {
        &mut self.vehicle
    }
    fn layout_id(&self) -> String {
        format!(
            "highway-{}l-{}m-{}z-{}a",
            self.lanes,
            fmt_num(self.length),
            self.zones_per_lane,
            self.max_agents
        )
    }
    fn build(&self) -> Result<crate::ScenarioEnv, EnvError> {
        Ok(crate::ScenarioEnv::Highway(crate::HighwayEnv::new(self)?))
    }
    fn apply_reward_profile(&mut self, profile: RewardProfile) {
        if profile == RewardProfile::Aligned {
            self.reward.mad_weight = RewardProfile::ALIGNED_HIGHWAY_MAD_WEIGHT;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_thesis_tables() {
        let h = HighwayConfig::default();
        assert_eq!(
            (h.length, h.lanes, h.zones_per_lane, h.max_agents),
            (1000.0, 3, 4, 100)
        );
        assert_eq!(
            (h.vehicle.max_speed, h.vehicle.accel, h.vehicle.decel),
            (20.0, 4.0, 4.0)
        );
        assert_eq!(
            (
                h.blockage.count,
                h.blockage.length_min,
                h.blockage.length_max
            ),
            (1, 200.0, 300.0)
        );
        assert_eq!(
            (h.blockage.position_min, h.blockage.position_max),
            (750.0, 1000.0)
        );
        assert_eq!(
            (
                h.pheromone.beta,
                h.pheromone.evaporation,
                h.pheromone.diffusion,
                h.pheromone.update_every
            ),
            (1.0, 0.5, 0.5, 1)
        );
        assert_eq!(
            (h.reward.step_penalty, h.reward.illegal_penalty),
            (-1.0, -0.1)
        );
        assert_eq!(h.max_steps, 3600);
        h.validate().unwrap();
    }
}

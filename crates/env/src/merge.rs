//! A merge (not in the thesis; the worked example of `docs/EXTENDING.md`): two
//! single-lane roads, the main road `main_in` (priority) and the ramp `ramp_in`, join
//! at node `M` into one lane `main_out`. Agents choose `yield` or `go` for the merge
//! ahead, exactly as at the intersection (it is a [`JunctionEnv`]: the booleans of Table
//! 6.8, masks, joint rules, rewards eq. 6.7); the two movements conflict because they
//! merge into the same lane. Zones: one per leg; an incoming leg perceives `[own, the
//! other incoming leg, main_out, pad]` and diffuses into `main_out`.
//!
//! Its keys are the intersection's ([`IntersectionConfig`]), prefixed `merge.` in errors.
//!
//! ```yaml
//! kind: merge
//! leg_length: 100
//! demand: {vehicles_per_flow: 20, depart_speed: 15}
//! ```

use pherl_traffic::Network;
use pherl_traffic::builders::{CROSSING_LENGTH, MAJOR_PRIORITY, MINOR_PRIORITY};
use pherl_traffic::network::{ConnectionDesc, EdgeDesc, EdgeId, NetworkDesc, NodeDesc};
use serde::{Deserialize, Serialize};

use crate::ScenarioEnv;
use crate::config::{
    Control, IntersectionConfig, JUNCTION_INFO, KindInfo, PheromoneConfig, RewardProfile, Scenario,
    ScenarioConfig, VehicleConfig, validate_junction,
};
use crate::error::EnvError;
use crate::junction::JunctionEnv;
use crate::zones::LegDiffusion;

/// The merge's config: the intersection's keys on the merge's network.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct MergeConfig(pub IntersectionConfig);

impl MergeConfig {
    /// How the experiments report the merge: as a junction.
    pub const INFO: KindInfo = JUNCTION_INFO;

    /// Checks every value (keys prefixed `merge.`).
    pub fn validate(&self) -> Result<(), EnvError> {
        validate_junction("merge", &self.0.parts(), 3)
    }
}

/// The merge network of `leg_length` m legs at `speed` m/s, with its two routes
/// `[main_in, main_out]`, `[ramp_in, main_out]`.
pub fn network(leg_length: f64, speed: f64) -> Result<(Network, Vec<Vec<EdgeId>>), EnvError> {
    let l = leg_length;
    let node = |id: &str, x: f64, y: f64| NodeDesc {
        id: id.into(),
        x,
        y,
    };
    let edge = |id: &str, from: &str, to: &str, priority: i32| EdgeDesc {
        id: id.into(),
        from: from.into(),
        to: to.into(),
        length: l,
        speed,
        lanes: 1,
        priority,
        source_lane_offset: 0,
    };
    let conn = |from: &str| ConnectionDesc {
        from: from.into(),
        from_lane: 0,
        to: "main_out".into(),
        to_lane: 0,
        length: Some(CROSSING_LENGTH),
        ..ConnectionDesc::new(from, 0, "main_out", 0)
    };
    // The ramp comes in from the lower left at 30°.
    let (rx, ry) = (-l * 0.75_f64.sqrt(), -l * 0.5);
    let desc = NetworkDesc {
        nodes: vec![
            node("A", -l, 0.0),
            node("R", rx, ry),
            node("M", 0.0, 0.0),
            node("E", l, 0.0),
        ],
        edges: vec![
            edge("main_in", "A", "M", MAJOR_PRIORITY),
            edge("ramp_in", "R", "M", MINOR_PRIORITY),
            edge("main_out", "M", "E", MAJOR_PRIORITY),
        ],
        connections: vec![conn("main_in"), conn("ramp_in")],
        traffic_lights: vec![],
    };
    let net = Network::from_desc(&desc)?;
    let id = |n: &str| net.edge_by_name(n).expect("declared above");
    let routes = vec![
        vec![id("main_in"), id("main_out")],
        vec![id("ramp_in"), id("main_out")],
    ];
    Ok((net, routes))
}

/// The [`Scenario`] methods a wrapper config forwards unchanged to the config in its field
/// `$f` (all but `validate`, `layout_id` and `build`, which differ).
macro_rules! forward_scenario_to_inner {
    ($f:tt) => {
        fn max_steps(&self) -> u32 {
            self.$f.max_steps()
        }
        fn control(&self) -> Control {
            self.$f.control()
        }
        fn set_control(&mut self, control: Control) {
            self.$f.set_control(control);
        }
        fn pheromone(&self) -> &PheromoneConfig {
            self.$f.pheromone()
        }
        fn pheromone_mut(&mut self) -> &mut PheromoneConfig {
            self.$f.pheromone_mut()
        }
        fn set_demand(&mut self, vehicles: u32, depart_speed: f64) {
            self.$f.set_demand(vehicles, depart_speed);
        }
        fn demand(&self) -> (u32, f64) {
            self.$f.demand()
        }
        fn reserve_slots(&mut self, vehicles: u32) {
            self.$f.reserve_slots(vehicles);
        }
        fn apply_reward_profile(&mut self, profile: RewardProfile) {
            self.$f.apply_reward_profile(profile);
        }
        fn vehicle(&self) -> &VehicleConfig {
            self.$f.vehicle()
        }
        fn vehicle_mut(&mut self) -> &mut VehicleConfig {
            self.$f.vehicle_mut()
        }
    };
}

impl Scenario for MergeConfig {
    fn validate(&self) -> Result<(), EnvError> {
        MergeConfig::validate(self)
    }
    forward_scenario_to_inner!(0);
    fn layout_id(&self) -> String {
        format!(
            "merge-{}m-{}a",
            crate::config::fmt_num(self.0.leg_length),
            self.0.max_agents_per_flow
        )
    }
    fn build(&self) -> Result<ScenarioEnv, EnvError> {
        let c = &self.0;
        let (net, routes) = network(c.leg_length, c.vehicle.max_speed)?;
        Ok(ScenarioEnv::Junction(JunctionEnv::build(
            ScenarioConfig::Merge(self.clone()),
            net,
            routes,
            &c.parts(),
            c.control,
            LegDiffusion::IncomingToOutgoing,
        )?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MultiAgentEnv, StepOut, make_env};

    #[test]
    fn the_ramp_perceives_the_main_road_and_both_flows_arrive() {
        let cfg = ScenarioConfig::from_yaml_str(
            "kind: merge\nmax_agents_per_flow: 10\ndemand: {vehicles_per_flow: 10}\n",
        )
        .unwrap();
        assert_eq!(cfg.scenario_id(), "merge-100m-10a-perl");
        let mut env = make_env(&cfg).unwrap();
        let labels: Vec<&str> = env.zones().iter().map(|z| z.label.as_str()).collect();
        assert_eq!(labels, ["main_in", "ramp_in", "main_out"]);
        assert_eq!(env.spec().num_slots, 20);
        let mut out = StepOut::new(env.spec());
        env.reset(3, &mut out);
        let actions = vec![env.spec().neutral_action; env.spec().num_slots];
        while !out.episode_done {
            env.step(&actions, &mut out);
        }
        assert!(env.all_arrived());
        let e = ScenarioConfig::from_yaml_str("kind: merge\nleg_length: 5\n").unwrap_err();
        assert!(e.to_string().starts_with("merge.leg_length"), "{e}");
    }
}

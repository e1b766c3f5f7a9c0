//! Scenario configuration (the `scenario:` section of a run config), from YAML, with the
//! thesis's values as defaults (Tables 6.2, 6.4, 6.5, 6.7, 6.9, 6.11, 6.13; eq. 6.6–6.8).
//!
//! Every struct denies unknown keys; [`ScenarioConfig::validate`] checks every value and
//! names the full key path and the allowed range in its error, e.g.
//! `highway.blockage.length_min: must be in (0, 1000] (road length), got -5`.
//!
//! ```yaml
//! kind: highway          # or intersection | grid
//! lanes: 3
//! length: 1000
//! demand: {vehicles: 100, depart_speed: 20, headway: 2}
//! pheromone: {in_observation: true, in_reward: true}   # IRL: both false
//! ```

use pherl_pheromone::{EmptyZone, Init, MultiInfluencer, PadRule};
use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// Registers the scenarios, one line each: `Variant(ConfigType) = "kind"`. Generates
/// [`ScenarioConfig`] (one variant per scenario, tagged by `kind`), [`ScenarioKind`]
/// and the dispatch from both to each config's [`Scenario`] implementation.
macro_rules! scenarios {
    ($( $(#[$doc:meta])* $variant:ident($cfg:ty) = $name:literal, )*) => {
        /// The scenario section of a run config, tagged by `kind`, which must be its first
        /// key (so that the rest is read directly into the scenario's struct and every YAML
        /// error points at its line and column).
        #[derive(Debug, Clone, PartialEq, Serialize)]
        #[serde(tag = "kind")]
        pub enum ScenarioConfig {
            $( $(#[$doc])* #[serde(rename = $name)] $variant($cfg), )*
        }

        /// The kind of a scenario (the `kind:` of its config), as the experiments group
        /// and report them.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        pub enum ScenarioKind {
            $( $(#[$doc])* #[serde(rename = $name)] $variant, )*
        }

        impl ScenarioKind {
            /// Every registered kind, in registration order.
            pub const ALL: &'static [ScenarioKind] = &[$(ScenarioKind::$variant),*];

            /// The `kind:` name (`highway`, `intersection`, …).
            pub fn name(self) -> &'static str {
                match self { $(ScenarioKind::$variant => $name,)* }
            }

            /// What the experiments need to know to report the kind.
            pub fn info(self) -> &'static KindInfo {
                match self { $(ScenarioKind::$variant => &<$cfg>::INFO,)* }
            }

            /// The kind's config with every default (the thesis's values).
            pub fn default_config(self) -> ScenarioConfig {
                match self {
                    $(ScenarioKind::$variant => ScenarioConfig::$variant(<$cfg>::default()),)*
                }
            }

            fn read<'de, A: serde::de::MapAccess<'de>>(
                self,
                rest: A,
            ) -> Result<ScenarioConfig, A::Error> {
                let rest = serde::de::value::MapAccessDeserializer::new(rest);
                Ok(match self {
                    $(ScenarioKind::$variant => ScenarioConfig::$variant(<$cfg>::deserialize(rest)?),)*
                })
            }
        }

        impl ScenarioConfig {
            /// The scenario's kind.
            pub fn kind(&self) -> ScenarioKind {
                match self { $(ScenarioConfig::$variant(_) => ScenarioKind::$variant,)* }
            }

            /// The scenario, for dispatch.
            pub fn scenario(&self) -> &dyn Scenario {
                match self { $(ScenarioConfig::$variant(c) => c,)* }
            }

            /// The scenario, mutably, for dispatch.
            pub fn scenario_mut(&mut self) -> &mut dyn Scenario {
                match self { $(ScenarioConfig::$variant(c) => c,)* }
            }
        }
    };
}

scenarios! {
    /// Multilane highway with a dynamic blockage (§6.4.1).
    Highway(HighwayConfig) = "highway",
    /// Single unsignalized intersection, two crossing flows (§6.4.2).
    Intersection(IntersectionConfig) = "intersection",
    /// N×M grid of unsignalized intersections (§6.4.3; 2×2 by default).
    Grid(GridConfig) = "grid",
}

/// What the experiments need to know about a scenario kind to report it (rows of the
/// tables, bar plots, the snapshot layout); each registered config type declares it as
/// an associated `const INFO: KindInfo` (e.g. [`HighwayConfig::INFO`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KindInfo {
    /// What a trial's vehicle count counts: `vehicles` (of the episode) or `vehicles per
    /// flow`.
    pub demand_unit: &'static str,
    /// The agents change lanes (the lane-change metrics apply).
    pub lane_changes: bool,
    /// Episodes have disturbances (blockages; the recovery metrics apply).
    pub disturbances: bool,
    /// Zones are lane segments labelled `l{lane}_s{segment}` (drawn one row per lane).
    pub lane_zones: bool,
}

/// What each scenario config provides; [`ScenarioConfig`]'s methods and
/// [`make_env`](crate::make_env) dispatch to it. A new scenario implements it and adds
/// one line to the `scenarios!` registry.
///
/// Besides the trait, a registered config type is `Default` (the thesis's values),
/// serde-(de)serialisable with `deny_unknown_fields`, and has a `const INFO: KindInfo`.
pub trait Scenario: std::fmt::Debug {
    /// Checks every value (keys prefixed by the kind); errors name the full key path and
    /// the allowed range.
    fn validate(&self) -> Result<(), EnvError>;
    /// Step limit of an episode (truncation).
    fn max_steps(&self) -> u32;
    /// Who drives.
    fn control(&self) -> Control;
    /// Sets who drives.
    fn set_control(&mut self, control: Control);
    /// The pheromone section.
    fn pheromone(&self) -> &PheromoneConfig;
    /// The pheromone section, mutably.
    fn pheromone_mut(&mut self) -> &mut PheromoneConfig;
    /// Sets the demand of a trial (§6.4 "Varying parameters"): `vehicles` counts what
    /// [`KindInfo::demand_unit`] says; `depart_speed` is the insertion speed (m/s).
    fn set_demand(&mut self, vehicles: u32, depart_speed: f64);
    /// The layout part of [`ScenarioConfig::scenario_id`], e.g. `highway-3l-1000m-4z-100a`.
    fn layout_id(&self) -> String;
    /// Builds the environment (called by [`make_env`](crate::make_env) after
    /// [`validate`](Self::validate)).
    fn build(&self) -> Result<crate::ScenarioEnv, EnvError>;
}

impl<'de> Deserialize<'de> for ScenarioConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = ScenarioConfig;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(
                    f,
                    "a scenario mapping whose first key is `kind: {}`",
                    kind_names()
                )
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<ScenarioConfig, A::Error> {
                use serde::de::Error;
                match map.next_key::<String>()?.as_deref() {
                    Some("kind") => {}
                    Some(other) => {
                        return Err(A::Error::custom(format!(
                            "the first key of a scenario must be `kind` ({}), found `{other}`",
                            kind_names()
                        )));
                    }
                    None => return Err(A::Error::missing_field("kind")),
                }
                let kind: ScenarioKind = map.next_value()?;
                kind.read(map)
            }
        }
        d.deserialize_map(V)
    }
}

/// `highway | intersection | grid | …`
fn kind_names() -> String {
    ScenarioKind::ALL
        .iter()
        .map(|k| k.name())
        .collect::<Vec<_>>()
        .join(" | ")
}

impl std::fmt::Display for ScenarioKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig::Highway(HighwayConfig::default())
    }
}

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
    pub sigma: f64,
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
    /// Field update every this many steps (Algorithm 1 line 12), in [1, 1e6]. Default 1.
    pub update_every: u32,
    /// Initial values (§4.2.1): `random` (U[-1, 1), see `pherl_pheromone::Init`),
    /// `zero`, or `{values: [...]}` one per zone. Default random.
    #[serde(with = "InitDef")]
    pub init: Init,
    /// What evaporation does in an empty zone. Default `evaporate` (towards 0).
    #[serde(with = "EmptyZoneDef")]
    pub empty_zone: EmptyZone,
    /// How several influencers of one zone combine (grid). Default mean of influencers.
    #[serde(with = "MultiInfluencerDef")]
    pub multi_influencer: MultiInfluencer,
    /// What a perceived zone that does not exist reads as (edge lanes, exit legs).
    /// Default `own` (the agent's own zone value).
    #[serde(with = "PadRuleDef")]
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
        PheromoneConfig {
            in_observation: true,
            in_reward: true,
            beta: 1.0,
            evaporation: 0.5,
            diffusion: 0.5,
            update_every: 1,
            init: Init::Random,
            empty_zone: EmptyZone::Evaporate,
            multi_influencer: MultiInfluencer::MeanOfInfluencers,
            pad: PadRule::Own,
            features: None,
            waiting_time_max: 100.0,
        }
    }
}

// Serde mirrors of the pheromone crate's enums (same YAML forms), so that the config
// also serialises.
#[derive(Serialize, Deserialize)]
#[serde(remote = "Init", rename_all = "snake_case")]
enum InitDef {
    Random,
    Zero,
    Values(Vec<f32>),
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "EmptyZone", rename_all = "snake_case")]
enum EmptyZoneDef {
    Evaporate,
    Hold,
    Deposit(f32),
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "MultiInfluencer", rename_all = "snake_case")]
enum MultiInfluencerDef {
    MeanOfInfluencers,
    Sequential,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "PadRule", rename_all = "snake_case")]
enum PadRuleDef {
    Own,
    Value(f32),
}

/// Reward weights of the highway, eq. 6.6.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HighwayRewardConfig {
    /// Added for every step after which the agent has not reached the end. Default −1.
    pub step_penalty: f32,
    /// Added for each intended illegal action. Default −0.1.
    pub illegal_penalty: f32,
}

impl Default for HighwayRewardConfig {
    fn default() -> Self {
        HighwayRewardConfig {
            step_penalty: -1.0,
            illegal_penalty: -0.1,
        }
    }
}

/// Reward weights at junctions, eq. 6.7 / 6.8.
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
}

impl Default for JunctionRewardConfig {
    fn default() -> Self {
        JunctionRewardConfig {
            arrival_bonus: 5.0,
            at_rest_penalty: -0.5,
            rest_speed: 0.1,
            step_penalty: -0.1,
            illegal_penalty: -0.5,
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

// ------------------------------------------------------------------ validation helpers

/// Range checks that name the key path.
pub(crate) struct Check<'a> {
    prefix: &'a str,
}

impl<'a> Check<'a> {
    pub(crate) fn new(prefix: &'a str) -> Self {
        Check { prefix }
    }

    fn key(&self, key: &str) -> String {
        format!("{}.{key}", self.prefix)
    }

    /// `lo <= v <= hi` (closed; `lo_open`/`hi_open` make either end open), finite.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn f64(
        &self,
        key: &str,
        v: f64,
        lo: f64,
        lo_open: bool,
        hi: f64,
        hi_open: bool,
        note: &str,
    ) -> Result<(), EnvError> {
        let ok_lo = if lo_open { v > lo } else { v >= lo };
        let ok_hi = if hi_open { v < hi } else { v <= hi };
        if v.is_finite() && ok_lo && ok_hi {
            return Ok(());
        }
        let range = format!(
            "in {}{}, {}{}{}",
            if lo_open { "(" } else { "[" },
            fmt_num(lo),
            fmt_num(hi),
            if hi_open { ")" } else { "]" },
            if note.is_empty() {
                String::new()
            } else {
                format!(" ({note})")
            }
        );
        Err(EnvError::invalid(self.key(key), range, fmt_num(v)))
    }

    pub(crate) fn f32(&self, key: &str, v: f32, lo: f32, hi: f32) -> Result<(), EnvError> {
        self.f64(
            key,
            f64::from(v),
            f64::from(lo),
            false,
            f64::from(hi),
            false,
            "",
        )
    }

    pub(crate) fn u32(
        &self,
        key: &str,
        v: u32,
        lo: u32,
        hi: u32,
        note: &str,
    ) -> Result<(), EnvError> {
        if (lo..=hi).contains(&v) {
            return Ok(());
        }
        let note = if note.is_empty() {
            String::new()
        } else {
            format!(" ({note})")
        };
        Err(EnvError::invalid(
            self.key(key),
            format!("in [{lo}, {hi}]{note}"),
            v,
        ))
    }

    pub(crate) fn fail(
        &self,
        key: &str,
        allowed: impl std::fmt::Display,
        got: impl std::fmt::Display,
    ) -> EnvError {
        EnvError::invalid(self.key(key), allowed, got)
    }

    pub(crate) fn sub(&self, section: &str) -> String {
        format!("{}.{section}", self.prefix)
    }
}

fn fmt_num(x: f64) -> String {
    if x.is_finite() && x == x.trunc() && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

impl VehicleConfig {
    fn validate(&self, c: &Check) -> Result<(), EnvError> {
        c.f64("max_speed", self.max_speed, 0.0, true, 100.0, false, "")?;
        c.f64("accel", self.accel, 0.0, true, 20.0, false, "")?;
        c.f64("decel", self.decel, 0.0, true, 20.0, false, "")?;
        c.f64("length", self.length, 0.0, true, 50.0, false, "")?;
        c.f64("min_gap", self.min_gap, 0.0, false, 50.0, false, "")?;
        c.f64("tau", self.tau, 0.0, true, 10.0, false, "")?;
        c.f64("sigma", self.sigma, 0.0, false, 1.0, false, "")
    }
}

impl PheromoneConfig {
    /// Checks every value; `n_zones` is the scenario's zone count (for `init.values`).
    fn validate(&self, c: &Check, n_zones: usize) -> Result<(), EnvError> {
        c.f32("beta", self.beta, 0.0, 100.0)?;
        c.f32("evaporation", self.evaporation, 0.0, 1.0)?;
        c.f32("diffusion", self.diffusion, 0.0, 1.0)?;
        c.u32("update_every", self.update_every, 1, 1_000_000, "steps")?;
        c.f64(
            "waiting_time_max",
            f64::from(self.waiting_time_max),
            0.0,
            true,
            1e6,
            false,
            "s",
        )?;
        if let Init::Values(v) = &self.init {
            if v.len() != n_zones {
                return Err(c.fail(
                    "init.values",
                    format!("one value per zone ({n_zones} values)"),
                    format!("{} values", v.len()),
                ));
            }
            for (i, &x) in v.iter().enumerate() {
                c.f32(&format!("init.values[{i}]"), x, -1.0, 1.0)?;
            }
        }
        if let EmptyZone::Deposit(x) = self.empty_zone {
            c.f32("empty_zone.deposit", x, -1.0, 1.0)?;
        }
        if let PadRule::Value(x) = self.pad {
            c.f32("pad.value", x, -1.0, 1.0)?;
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

fn check_reward_value(c: &Check, key: &str, v: f32) -> Result<(), EnvError> {
    c.f64(key, f64::from(v), -1e6, false, 1e6, false, "")
}

impl HighwayRewardConfig {
    fn validate(&self, c: &Check) -> Result<(), EnvError> {
        check_reward_value(c, "step_penalty", self.step_penalty)?;
        check_reward_value(c, "illegal_penalty", self.illegal_penalty)
    }
}

impl JunctionRewardConfig {
    fn validate(&self, c: &Check, max_speed: f64) -> Result<(), EnvError> {
        check_reward_value(c, "arrival_bonus", self.arrival_bonus)?;
        check_reward_value(c, "at_rest_penalty", self.at_rest_penalty)?;
        check_reward_value(c, "step_penalty", self.step_penalty)?;
        check_reward_value(c, "illegal_penalty", self.illegal_penalty)?;
        c.f64(
            "rest_speed",
            f64::from(self.rest_speed),
            0.0,
            false,
            max_speed,
            false,
            "vehicle.max_speed",
        )
    }
}

fn check_common(c: &Check, max_steps: u32, step_length: f64) -> Result<(), EnvError> {
    c.u32("max_steps", max_steps, 1, 10_000_000, "")?;
    c.f64("step_length", step_length, 0.0, true, 10.0, false, "s")
}

impl HighwayConfig {
    /// Number of zones: `lanes × zones_per_lane`.
    pub fn n_zones(&self) -> usize {
        self.lanes as usize * self.zones_per_lane as usize
    }

    /// Checks every value (keys prefixed `highway.`).
    pub fn validate(&self) -> Result<(), EnvError> {
        let c = Check::new("highway");
        c.f64("length", self.length, 10.0, false, 100_000.0, false, "m")?;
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
            0.0,
            false,
            self.vehicle.max_speed,
            false,
            "vehicle.max_speed",
        )?;
        d.f64("headway", n.headway, 0.0, true, 3600.0, false, "s")?;
        let bs = c.sub("blockage");
        let b = Check::new(&bs);
        let k = &self.blockage;
        let l = self.length;
        b.u32("count", k.count, 0, 16, "")?;
        if k.count > 0 {
            b.f64(
                "length_min",
                k.length_min,
                0.0,
                true,
                l,
                false,
                "road length",
            )?;
            b.f64(
                "length_max",
                k.length_max,
                k.length_min,
                false,
                l,
                false,
                "length_min to road length",
            )?;
            b.f64(
                "position_min",
                k.position_min,
                0.0,
                false,
                l,
                false,
                "road length",
            )?;
            b.f64(
                "position_max",
                k.position_max,
                k.position_min,
                false,
                l,
                false,
                "position_min to road length",
            )?;
            let t_end = f64::from(self.max_steps) * self.step_length;
            b.f64(
                "start_time_min",
                k.start_time_min,
                0.0,
                false,
                t_end,
                true,
                "episode time limit",
            )?;
            b.f64(
                "start_time_max",
                k.start_time_max,
                k.start_time_min,
                false,
                t_end,
                true,
                "start_time_min to episode time limit",
            )?;
            b.f64("duration_min", k.duration_min, 0.0, true, 1e9, false, "s")?;
            if let Some(m) = k.duration_max {
                b.f64(
                    "duration_max",
                    m,
                    k.duration_min,
                    false,
                    1e9,
                    false,
                    "duration_min or more; null = until the end",
                )?;
            }
        }
        self.pheromone
            .validate(&Check::new(&c.sub("pheromone")), self.n_zones())?;
        self.reward.validate(&Check::new(&c.sub("reward")))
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

fn validate_junction(prefix: &str, p: &JunctionParts, n_zones: usize) -> Result<(), EnvError> {
    let c = Check::new(prefix);
    c.f64(
        "leg_length",
        p.leg_length,
        20.0,
        false,
        10_000.0,
        false,
        "m",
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
        0.0,
        false,
        p.vehicle.max_speed,
        false,
        "vehicle.max_speed",
    )?;
    d.f64("headway", p.demand.headway, 0.0, true, 3600.0, false, "s")?;
    Check::new(&c.sub("junction")).f64(
        "foe_range",
        p.junction.foe_range,
        0.0,
        true,
        pherl_traffic::sim::FOE_RANGE,
        false,
        "m",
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

impl ScenarioConfig {
    /// Parses a scenario section from YAML (unknown keys are errors) and validates it.
    pub fn from_yaml_str(text: &str) -> Result<Self, EnvError> {
        let cfg: ScenarioConfig =
            serde_saphyr::from_str(text).map_err(|e| EnvError::Yaml(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and parses a YAML file holding a scenario section.
    pub fn from_yaml_file(path: impl AsRef<std::path::Path>) -> Result<Self, EnvError> {
        let p = path.as_ref();
        let text = std::fs::read_to_string(p)
            .map_err(|e| EnvError::Yaml(format!("{}: {e}", p.display())))?;
        Self::from_yaml_str(&text).map_err(|e| match e {
            EnvError::Yaml(m) => EnvError::Yaml(format!("{}: {m}", p.display())),
            other => other,
        })
    }

    /// Parses the `scenario:` section of a whole run config (other top-level sections,
    /// such as `learn:`, are left to their owners and not checked here) and validates it.
    pub fn from_run_config_str(text: &str) -> Result<Self, EnvError> {
        #[derive(Deserialize)]
        struct Run {
            scenario: ScenarioConfig,
        }
        let run: Run = serde_saphyr::from_str(text).map_err(|e| EnvError::Yaml(e.to_string()))?;
        run.scenario.validate()?;
        Ok(run.scenario)
    }

    /// Reads the `scenario:` section of a run config file (e.g. `configs/highway.yaml`).
    pub fn from_run_config_file(path: impl AsRef<std::path::Path>) -> Result<Self, EnvError> {
        let p = path.as_ref();
        let text = std::fs::read_to_string(p)
            .map_err(|e| EnvError::Yaml(format!("{}: {e}", p.display())))?;
        Self::from_run_config_str(&text).map_err(|e| match e {
            EnvError::Yaml(m) => EnvError::Yaml(format!("{}: {m}", p.display())),
            other => other,
        })
    }

    /// The configuration as YAML (round-trips through [`from_yaml_str`](Self::from_yaml_str)).
    pub fn to_yaml(&self) -> Result<String, EnvError> {
        serde_saphyr::to_string(self).map_err(|e| EnvError::Yaml(e.to_string()))
    }

    /// Checks every value; errors name the full key path and the allowed range.
    pub fn validate(&self) -> Result<(), EnvError> {
        self.scenario().validate()
    }

    /// Step limit of an episode (truncation).
    pub fn max_steps(&self) -> u32 {
        self.scenario().max_steps()
    }

    /// Sets the demand of a trial: `vehicles` (of the episode, or per flow: see
    /// [`KindInfo::demand_unit`]) inserted at `depart_speed` m/s.
    pub fn set_demand(&mut self, vehicles: u32, depart_speed: f64) {
        self.scenario_mut().set_demand(vehicles, depart_speed);
    }

    /// The pheromone section.
    pub fn pheromone(&self) -> &PheromoneConfig {
        self.scenario().pheromone()
    }

    /// The pheromone section, mutably (e.g. to switch to IRL).
    pub fn pheromone_mut(&mut self) -> &mut PheromoneConfig {
        self.scenario_mut().pheromone_mut()
    }

    /// Who drives.
    pub fn control(&self) -> Control {
        self.scenario().control()
    }

    /// Sets who drives.
    pub fn set_control(&mut self, control: Control) {
        self.scenario_mut().set_control(control);
    }

    /// A stable identifier of what a policy trained on this scenario depends on
    /// (spaces, sizes, layout, pheromone switches, control), for checkpoints to record,
    /// e.g. `highway-3l-1000m-4z-100a-perl`. Demand, blockage, reward weights and
    /// pheromone dynamics are not part of it (they vary across trials).
    ///
    /// The pheromone suffix is `perl` (observation and reward), `irl` (neither),
    /// `obs` (observation only) or `rew` (reward only); `-builtin` is appended under
    /// built-in control.
    pub fn scenario_id(&self) -> String {
        let p = self.pheromone();
        let method = match (p.in_observation, p.in_reward) {
            (true, true) => "perl",
            (false, false) => "irl",
            (true, false) => "obs",
            (false, true) => "rew",
        };
        let ctl = if self.control() == Control::Builtin {
            "-builtin"
        } else {
            ""
        };
        format!("{}-{method}{ctl}", self.scenario().layout_id())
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
}

/// How the experiments report a junction scenario.
const JUNCTION_INFO: KindInfo = KindInfo {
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
            fn layout_id(&self) -> String {
                let $c = self;
                $id
            }
            fn build(&self) -> Result<crate::ScenarioEnv, EnvError> {
                Ok(crate::ScenarioEnv::Junction($build(self)?))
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
        for c in [
            ScenarioConfig::Highway(h),
            ScenarioConfig::Intersection(j),
            ScenarioConfig::Grid(g),
        ] {
            c.validate().unwrap();
        }
    }

    #[test]
    fn yaml_parses_with_defaults_and_tag() {
        let c = ScenarioConfig::from_yaml_str(
            "kind: highway\nlanes: 5\nlength: 1500\ndemand: {vehicles: 20}\n",
        )
        .unwrap();
        let ScenarioConfig::Highway(h) = &c else {
            panic!("not a highway")
        };
        assert_eq!(
            (h.lanes, h.length, h.demand.vehicles, h.demand.headway),
            (5, 1500.0, 20, 2.0)
        );
        assert_eq!(c.scenario_id(), "highway-5l-1500m-4z-100a-perl");
        let g = ScenarioConfig::from_yaml_str(
            "kind: grid\nrows: 3\npheromone: {in_observation: false, in_reward: false}\n",
        )
        .unwrap();
        assert_eq!(g.scenario_id(), "grid-3x2-100m-100a-irl");
        let i = ScenarioConfig::from_yaml_str(
            "kind: intersection\ncontrol: builtin\npheromone: {init: zero, pad: {value: -1.0}}\n",
        )
        .unwrap();
        assert_eq!(i.scenario_id(), "intersection-100m-100a-perl-builtin");
        assert_eq!(i.pheromone().pad, PadRule::Value(-1.0));
    }

    #[test]
    fn shipped_configs_are_the_defaults() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        for (file, want) in [
            (
                "highway.yaml",
                ScenarioConfig::Highway(HighwayConfig::default()),
            ),
            (
                "intersection.yaml",
                ScenarioConfig::Intersection(IntersectionConfig::default()),
            ),
            ("grid.yaml", ScenarioConfig::Grid(GridConfig::default())),
        ] {
            let got = ScenarioConfig::from_run_config_file(dir.join(file)).unwrap();
            assert_eq!(got, want, "{file}");
        }
        let e = ScenarioConfig::from_run_config_str(
            "scenario: {kind: highway, lanez: 3}\nlearn: {x: 1}\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("lanez"), "{e}");
    }

    #[test]
    fn yaml_round_trips() {
        for c in [
            ScenarioConfig::Highway(HighwayConfig::default()),
            ScenarioConfig::Intersection(IntersectionConfig::default()),
            ScenarioConfig::Grid(GridConfig::default()),
        ] {
            let text = c.to_yaml().unwrap();
            assert_eq!(ScenarioConfig::from_yaml_str(&text).unwrap(), c, "{text}");
        }
    }

    #[test]
    fn unknown_keys_are_errors_that_name_the_key() {
        for (text, key) in [
            ("kind: highway\nlanez: 3\n", "lanez"),
            ("kind: highway\nblockage: {size: 3}\n", "size"),
            ("kind: intersection\nrows: 2\n", "rows"),
            ("kind: grid\npheromone: {betta: 1}\n", "betta"),
        ] {
            let e = ScenarioConfig::from_yaml_str(text).unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
        let e = ScenarioConfig::from_yaml_str("kind: roundabout\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("roundabout"), "{e}");
        let e = ScenarioConfig::from_yaml_str("lanes: 3\nkind: highway\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("first key of a scenario must be `kind`"), "{e}");
        // Nested unknown keys point at their line.
        let e = ScenarioConfig::from_yaml_str("kind: grid\ndemand:\n  headwai: 2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("headwai"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_the_path_and_range() {
        let cases = [
            (
                "kind: highway\nblockage: {length_min: -5}\n",
                "highway.blockage.length_min: must be in (0, 1000] (road length), got -5",
            ),
            (
                "kind: highway\nlanes: 0\n",
                "highway.lanes: must be in [1, 16], got 0",
            ),
            (
                "kind: highway\ndemand: {vehicles: 101}\n",
                "highway.demand.vehicles: must be in [1, 100] (highway.max_agents), got 101",
            ),
            (
                "kind: highway\npheromone: {evaporation: 1.5}\n",
                "highway.pheromone.evaporation: must be in [0, 1], got 1.5",
            ),
            (
                "kind: intersection\ndemand: {depart_speed: 30}\n",
                "intersection.demand.depart_speed: must be in [0, 20] (vehicle.max_speed), got 30",
            ),
            (
                "kind: grid\nrows: 0\n",
                "grid.rows: must be in [1, 32], got 0",
            ),
            (
                "kind: grid\npheromone: {init: {values: [0.0]}}\n",
                "grid.pheromone.init.values: must be one value per zone (12 values), got 1 values",
            ),
            (
                "kind: intersection\njunction: {foe_range: 0}\n",
                "intersection.junction.foe_range: must be in (0, 100] (m), got 0",
            ),
        ];
        for (text, want) in cases {
            let e = ScenarioConfig::from_yaml_str(text).unwrap_err().to_string();
            assert_eq!(e, want);
        }
    }
}

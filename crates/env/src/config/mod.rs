//! Scenario configuration (the `scenario:` section of a run config), from YAML, with the
//! thesis's values as defaults (Tables 6.2, 6.4, 6.5, 6.7, 6.9, 6.11, 6.13; eq. 6.6,
//! eq. 6.7, eq. 6.8).
//!
//! Every struct denies unknown keys; [`ScenarioConfig::validate`] checks every value and
//! names the full key path and the allowed range in its error, e.g.
//! `highway.blockage.length_min: must be in (0, 1000] (road length), got -5`.
//!
//! Layout: this module holds the registry of scenarios (`scenarios!`), the
//! [`Scenario`] trait each config implements and [`ScenarioConfig`]'s parsing and
//! dispatch; `check` the range checks; `common` what every scenario shares (vehicle,
//! pheromone, control); `highway` and `junction` the scenarios' own configs.
//!
//! ```yaml
//! kind: highway          # or intersection | grid
//! lanes: 3
//! length: 1000
//! demand: {vehicles: 100, depart_speed: 20, headway: 2}
//! pheromone: {in_observation: true, in_reward: true}   # IRL: both false
//! ```

use serde::{Deserialize, Serialize};

use crate::error::EnvError;

mod check;
mod common;
mod highway;
mod junction;

pub(crate) use check::fmt_num;
pub use common::{
    CarFollowName, Control, FeatureKind, PheromoneConfig, RewardProfile, VehicleConfig,
};
pub use highway::{
    BlockageAnchor, BlockageConfig, DepartLanes, HighwayConfig, HighwayDemandConfig,
    HighwayRewardConfig,
};
pub use junction::{
    GridConfig, IntersectionConfig, JunctionDemandConfig, JunctionRewardConfig, JunctionRulesConfig,
};
pub(crate) use junction::{JUNCTION_INFO, JunctionParts, validate_junction};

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
    /// Two single-lane roads merging into one (not in the thesis; `docs/EXTENDING.md`).
    Merge(crate::merge::MergeConfig) = "merge",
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
    /// The demand as [`set_demand`](Self::set_demand) takes it: `(vehicles, depart_speed)`.
    fn demand(&self) -> (u32, f64);
    /// Raises the agent-slot cap (`max_agents`, `max_agents_per_flow`) to at least
    /// `vehicles` (counted as in [`set_demand`](Self::set_demand)).
    fn reserve_slots(&mut self, vehicles: u32);
    /// Vehicle parameters.
    fn vehicle(&self) -> &VehicleConfig;
    /// Vehicle parameters, mutably.
    fn vehicle_mut(&mut self) -> &mut VehicleConfig;
    /// The layout part of [`ScenarioConfig::scenario_id`], e.g. `highway-3l-1000m-4z-100a`.
    fn layout_id(&self) -> String;
    /// Builds the environment (called by [`make_env`](crate::make_env) after
    /// [`validate`](Self::validate)).
    fn build(&self) -> Result<crate::ScenarioEnv, EnvError>;
    /// Sets the reward weights `profile` names (see [`RewardProfile`]).
    fn apply_reward_profile(&mut self, profile: RewardProfile);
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
                    ScenarioKind::names()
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
                            ScenarioKind::names()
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

impl ScenarioKind {
    /// Every registered `kind:` name, as errors list them: `highway | intersection | …`.
    pub fn names() -> String {
        ScenarioKind::ALL
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>()
            .join(" | ")
    }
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

/// The YAML options every pherl config is parsed with, by every reader (the env's loaders,
/// the CLI, `pherl reproduce`, the SUMO bridge's network files, the Python binding): YAML
/// 1.2 booleans only, known tags only. YAML 1.1's `yes`/`no`/`on`/`off`/`y`/`n` are refused for a boolean
/// key (serde-saphyr's `strict_booleans`), so `in_reward: off` is an error naming the key,
/// never a silent `false`. A tag the reader does not know (`lanes: !foo 3`) is an error
/// naming it (serde-saphyr's `reject_unsupported_tags`), never dropped; YAML's own
/// (`!!int`, `!!str`, ...) stay allowed.
pub fn yaml_options() -> serde_saphyr::Options {
    let mut options = serde_saphyr::Options::default();
    options.strict_booleans = true;
    options.reject_unsupported_tags = true;
    options
}

impl ScenarioConfig {
    /// Parses a scenario section from YAML (unknown keys are errors) and validates it.
    pub fn from_yaml_str(text: &str) -> Result<Self, EnvError> {
        let cfg: ScenarioConfig = serde_saphyr::from_str_with_options(text, yaml_options())
            .map_err(|e| EnvError::Yaml(e.to_string()))?;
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
        let run: Run = serde_saphyr::from_str_with_options(text, yaml_options())
            .map_err(|e| EnvError::Yaml(e.to_string()))?;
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

    /// Sets the reward weights of a named profile ([`RewardProfile`]); `as_printed`
    /// leaves the config as it is.
    pub fn apply_reward_profile(&mut self, profile: RewardProfile) {
        self.scenario_mut().apply_reward_profile(profile);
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
#[cfg(test)]
mod tests {
    use super::*;
    use pherl_pheromone::PadRule;
    use pherl_traffic::CarFollowModel;

    #[test]
    fn every_kind_has_a_valid_default_and_its_name() {
        for &k in ScenarioKind::ALL {
            let c = k.default_config();
            c.validate().unwrap();
            assert_eq!(c.kind(), k);
            let yaml = c.to_yaml().unwrap();
            assert_eq!(yaml.lines().next(), Some(&*format!("kind: {k}")));
        }
    }

    #[test]
    fn a_misplaced_kind_is_an_error_listing_every_kind() {
        let e = ScenarioConfig::from_yaml_str("lanes: 3\nkind: highway\n")
            .unwrap_err()
            .to_string();
        let listed = ScenarioKind::ALL
            .iter()
            .map(|k| format!("{k}"))
            .collect::<Vec<_>>();
        assert!(e.contains(&format!("({})", listed.join(" | "))), "{e}");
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
    fn unknown_yaml_tags_are_refused_naming_the_tag_and_the_key() {
        // `!foo` means nothing to pherl: refused, not dropped (`lanes: !foo 3` trained).
        for text in [
            "kind: highway\nlanes: !foo 3\n",
            "kind: highway\npheromone: !bar {evaporation: 0.5}\n",
        ] {
            let e = ScenarioConfig::from_yaml_str(text).unwrap_err().to_string();
            let (key, tag) = if text.contains("!foo") {
                ("lanes", "!foo")
            } else {
                ("pheromone", "!bar")
            };
            assert!(e.contains(tag) && e.contains(key), "{text}: {e}");
        }
        let e = ScenarioConfig::from_run_config_str("scenario:\n  kind: grid\n  rows: !x 2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("!x") && e.contains("rows"), "{e}");
        // YAML's own tags keep working.
        let c = ScenarioConfig::from_yaml_str("kind: highway\nlanes: !!int 5\n").unwrap();
        let ScenarioConfig::Highway(h) = &c else {
            panic!("not a highway")
        };
        assert_eq!(h.lanes, 5);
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
    fn yaml_1_1_booleans_are_refused_by_every_env_loader() {
        for word in ["off", "on", "yes", "no", "y", "n"] {
            let section = format!("kind: highway\npheromone: {{in_reward: {word}}}\n");
            let e = ScenarioConfig::from_yaml_str(&section)
                .unwrap_err()
                .to_string();
            assert!(e.contains("in_reward"), "{word}: {e}");
            let run = format!("scenario:\n  kind: highway\n  pheromone: {{in_reward: {word}}}\n");
            let e = ScenarioConfig::from_run_config_str(&run)
                .unwrap_err()
                .to_string();
            assert!(e.contains("in_reward"), "{word}: {e}");
        }
        // YAML 1.2's booleans still are.
        let c = ScenarioConfig::from_yaml_str("kind: highway\npheromone: {in_reward: False}\n")
            .unwrap();
        assert!(!c.pheromone().in_reward);
    }

    #[test]
    fn car_follow_models_are_krauss_or_idm() {
        let c = ScenarioConfig::from_yaml_str("kind: highway\nvehicle: {car_follow_model: IDM}\n")
            .unwrap();
        assert_eq!(
            c.scenario().vehicle().car_follow_model(),
            CarFollowModel::IDM
        );
        let c = ScenarioConfig::from_yaml_str("kind: highway\n").unwrap();
        assert_eq!(
            c.scenario().vehicle().car_follow_model(),
            CarFollowModel::Krauss
        );
        let e = ScenarioConfig::from_yaml_str("kind: highway\nvehicle: {car_follow_model: W99}\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`W99`") && e.contains("`Krauss` or `IDM`"),
            "{e}"
        );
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
                "highway.pheromone.evaporation: pheromone evaporation (j) = 1.5 is outside the allowed range [0, 1]",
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
                "grid.pheromone.init.values: pheromone init values (one per zone): expected length 12, got 1",
            ),
            (
                "kind: intersection\njunction: {foe_range: 0}\n",
                "intersection.junction.foe_range: must be in (0, 100] (m), got 0",
            ),
            (
                "kind: highway\nvehicle: {car_follow_model: IDM, delta: 0}\n",
                "highway.vehicle.delta: must be in (0, 100], got 0",
            ),
            (
                "kind: highway\nvehicle: {car_follow_model: IDM, stepping: -1}\n",
                "highway.vehicle.stepping: must be in (0, 10] (s), got -1",
            ),
        ];
        for (text, want) in cases {
            let e = ScenarioConfig::from_yaml_str(text).unwrap_err().to_string();
            assert_eq!(e, want);
        }
    }
}

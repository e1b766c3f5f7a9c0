//! The `signals` scenario's configuration (the `scenario:` section of a run config whose
//! `kind` is `signals`), with sumo-rl 1.4.5's defaults (`SumoEnvironment.__init__`):
//!
//! ```yaml
//! scenario:
//!   kind: signals
//!   net: nets/grid4x4/grid4x4.sumocfg   # or a .net.xml with `routes:`; relative to the config
//!   routes: null              # one more route file (after the sumocfg's)
//!   ts_ids: [A0, B1]          # the lights that are agents (default: every light)
//!   delta_time: 5             # s between decisions
//!   yellow_time: 2            # s of yellow between two greens
//!   min_green: 5              # s of green before a change is allowed
//!   max_green: 50             # s; only with enforce_max_green (sumo-rl 1.4.5 ignores it)
//!   enforce_max_green: false
//!   reward: diff-waiting-time # | pressure | queue | average-speed
//!   num_seconds: 3600         # episode length (default: the sumocfg's end - begin, else 3600)
//!   time_to_teleport: null    # s; default never (sumo-rl passes --time-to-teleport -1)
//! ```
//!
//! This file owns the struct, its parsing (unknown keys are errors) and the range checks
//! that need no network ([`SignalsConfig::validate`]); what needs the network (a
//! `ts_ids` entry that is no light, a light without green phase) is checked when the env
//! is built (`signals/mod.rs`). Loading the network files is the caller's (the CLI reads
//! them with `pherl-sumo`).

use serde::{Deserialize, Serialize};

use crate::config::yaml_options;
use crate::error::EnvError;

/// The reward of every light (sumo-rl's `reward_fn` names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SignalReward {
    /// Change of the accumulated waiting time on the incoming lanes, / 100 s (sumo-rl's
    /// `_diff_waiting_time_reward`).
    #[default]
    #[serde(rename = "diff-waiting-time")]
    DiffWaitingTime,
    /// Vehicles on the outgoing lanes minus those on the incoming lanes
    /// (`_pressure_reward`).
    #[serde(rename = "pressure")]
    Pressure,
    /// Minus the halting vehicles on the incoming lanes (`_queue_reward`).
    #[serde(rename = "queue")]
    Queue,
    /// Mean of speed / allowed speed over the vehicles on the incoming lanes, 1 without
    /// any (`_average_speed_reward`).
    #[serde(rename = "average-speed")]
    AverageSpeed,
}

/// The tag of a signals scenario (`kind: signals`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SignalsKind {
    /// `signals`.
    #[default]
    #[serde(rename = "signals")]
    Signals,
}

/// The `signals` scenario: every traffic light of a SUMO network (or those `ts_ids`
/// lists) is an agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalsConfig {
    /// `signals`.
    pub kind: SignalsKind,
    /// The network: a `.sumocfg` (its net, route and additional files, begin, end), a
    /// `.net.xml` (demand from `routes`) or a pherl network description (YAML);
    /// relative to the config file.
    pub net: String,
    /// One more route file, read after the sumocfg's (a `.net.xml`'s demand).
    #[serde(default)]
    pub routes: Option<String>,
    /// The lights that are agents, by tlLogic id (default: every light, sorted by id as
    /// SUMO's `trafficlight.getIDList` gives them).
    #[serde(default)]
    pub ts_ids: Option<Vec<String>>,
    /// Seconds between decisions (sumo-rl `delta_time`, 5).
    #[serde(default = "d_delta")]
    pub delta_time: f64,
    /// Seconds of yellow between greens (`yellow_time`, 2).
    #[serde(default = "d_yellow")]
    pub yellow_time: f64,
    /// Seconds of green before a change is allowed (`min_green`, 5).
    #[serde(default = "d_min_green")]
    pub min_green: f64,
    /// Longest green (s) when `enforce_max_green` (`max_green`, 50).
    #[serde(default = "d_max_green")]
    pub max_green: f64,
    /// Keep a green no longer than `max_green` (default false, as sumo-rl).
    #[serde(default)]
    pub enforce_max_green: bool,
    /// The reward of every light.
    #[serde(default)]
    pub reward: SignalReward,
    /// Episode length (s; sumo-rl `num_seconds`); default: the sumocfg's `end - begin`,
    /// else 3600.
    #[serde(default)]
    pub num_seconds: Option<f64>,
    /// SUMO's `time-to-teleport` (s); default none: never, as sumo-rl runs SUMO.
    #[serde(default)]
    pub time_to_teleport: Option<f64>,
}

fn d_delta() -> f64 {
    5.0
}
fn d_yellow() -> f64 {
    2.0
}
fn d_min_green() -> f64 {
    5.0
}
fn d_max_green() -> f64 {
    50.0
}

impl SignalsConfig {
    /// A config of network `net` with every default.
    pub fn new(net: impl Into<String>) -> Self {
        SignalsConfig {
            kind: SignalsKind::Signals,
            net: net.into(),
            routes: None,
            ts_ids: None,
            delta_time: d_delta(),
            yellow_time: d_yellow(),
            min_green: d_min_green(),
            max_green: d_max_green(),
            enforce_max_green: false,
            reward: SignalReward::DiffWaitingTime,
            num_seconds: None,
            time_to_teleport: None,
        }
    }

    /// Parses a scenario section (`kind: signals` ...) and validates it.
    pub fn from_yaml_str(text: &str) -> Result<Self, EnvError> {
        let c: SignalsConfig = serde_saphyr::from_str_with_options(text, yaml_options())
            .map_err(|e| EnvError::Yaml(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value that needs no network; errors name `signals.KEY`.
    pub fn validate(&self) -> Result<(), EnvError> {
        let pos = |key: &str, v: f64| -> Result<(), EnvError> {
            if v.is_finite() && v > 0.0 && v <= 86_400.0 {
                Ok(())
            } else {
                Err(EnvError::invalid(
                    format!("signals.{key}"),
                    "in (0, 86400] s",
                    v,
                ))
            }
        };
        if self.net.trim().is_empty() {
            return Err(EnvError::invalid(
                "signals.net",
                "a .sumocfg, .net.xml or network description file",
                "an empty path",
            ));
        }
        pos("delta_time", self.delta_time)?;
        pos("yellow_time", self.yellow_time)?;
        pos("min_green", self.min_green)?;
        pos("max_green", self.max_green)?;
        // sumo-rl asserts both.
        if self.delta_time <= self.yellow_time {
            return Err(EnvError::invalid(
                "signals.delta_time",
                format!("> yellow_time ({} s)", self.yellow_time),
                self.delta_time,
            ));
        }
        if self.max_green <= self.min_green {
            return Err(EnvError::invalid(
                "signals.max_green",
                format!("> min_green ({} s)", self.min_green),
                self.max_green,
            ));
        }
        if let Some(n) = self.num_seconds {
            if !(n.is_finite() && n > 0.0 && n <= 1e7) {
                return Err(EnvError::invalid("signals.num_seconds", "in (0, 1e7] s", n));
            }
        }
        if let Some(t) = self.time_to_teleport {
            if !(t.is_finite() && t > 0.0) {
                return Err(EnvError::invalid(
                    "signals.time_to_teleport",
                    "> 0 s (leave it out: never)",
                    t,
                ));
            }
        }
        if let Some(ids) = &self.ts_ids {
            if ids.is_empty() {
                return Err(EnvError::invalid(
                    "signals.ts_ids",
                    "a non-empty list of tlLogic ids (leave it out: every light)",
                    "[]",
                ));
            }
            let mut seen = std::collections::BTreeSet::new();
            for (i, id) in ids.iter().enumerate() {
                if !seen.insert(id) {
                    return Err(EnvError::invalid(
                        format!("signals.ts_ids[{i}]"),
                        "listed once",
                        format!("'{id}' again"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The timing in steps of `dt` s; an error unless every time is a whole number of
    /// steps.
    pub fn timing(&self, dt: f64) -> Result<super::phases::Timing, EnvError> {
        let steps = |key: &str, v: f64| -> Result<u32, EnvError> {
            let k = (v / dt).round();
            if (k * dt - v).abs() > 1e-6 || !(1.0..=1e7).contains(&k) {
                return Err(EnvError::invalid(
                    format!("signals.{key}"),
                    format!("a whole number of simulation steps ({dt} s)"),
                    v,
                ));
            }
            Ok(k as u32)
        };
        Ok(super::phases::Timing {
            delta: steps("delta_time", self.delta_time)?,
            yellow: steps("yellow_time", self.yellow_time)?,
            min_green: steps("min_green", self.min_green)?,
            max_green: steps("max_green", self.max_green)?,
            enforce_max_green: self.enforce_max_green,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_sumo_rls_and_bad_values_name_the_key() {
        let c = SignalsConfig::from_yaml_str("kind: signals\nnet: a.sumocfg\n").unwrap();
        assert_eq!(c, SignalsConfig::new("a.sumocfg"));
        let c = SignalsConfig::from_yaml_str("kind: signals\nnet: a.sumocfg\nreward: pressure\n")
            .unwrap();
        assert_eq!(c.reward, SignalReward::Pressure);
        for (text, want) in [
            (
                "delta_time: 2",
                "signals.delta_time: must be > yellow_time (2 s), got 2",
            ),
            (
                "min_green: -1",
                "signals.min_green: must be in (0, 86400] s, got -1",
            ),
            (
                "max_green: 5",
                "signals.max_green: must be > min_green (5 s), got 5",
            ),
            ("ts_ids: []", "signals.ts_ids: must be a non-empty list"),
            (
                "ts_ids: [A, A]",
                "signals.ts_ids[1]: must be listed once, got 'A' again",
            ),
            ("num_seconds: .nan", "signals.num_seconds"),
            ("reward: speed", "reward"),
            ("yelow_time: 3", "yelow_time"),
        ] {
            let e =
                SignalsConfig::from_yaml_str(&format!("kind: signals\nnet: a.sumocfg\n{text}\n"))
                    .unwrap_err()
                    .to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
        let e = SignalsConfig::new("a").timing(0.3).unwrap_err().to_string();
        assert!(
            e.contains("signals.delta_time") && e.contains("whole number"),
            "{e}"
        );
        let t = SignalsConfig::new("a").timing(1.0).unwrap();
        assert_eq!((t.delta, t.yellow, t.min_green, t.max_green), (5, 2, 5, 50));
    }
}

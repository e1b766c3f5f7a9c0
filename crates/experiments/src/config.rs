//! The evaluation protocol as a YAML file (§6.4 "Experimental Reproducibility" and
//! "Varying parameters"): scenarios, seeds, the trial grid, methods, training budgets,
//! metric options and the output folder. `pherl reproduce` and `pherl eval` read it.
//!
//! ```yaml
//! output: results/reproduce
//! seeds: [0, 1, 2, 3, 4]            # §6.4: 5 evaluation runs with different seeds
//! methods: [builtin, heuristic, irl, perl]
//! scenarios:
//!   - name: highway
//!     scenario: {kind: highway, lanes: 3, length: 1000}     # pherl-env ScenarioConfig
//!     trials:                        # §6.4: 10 trials varying vehicle count and speed
//!       - {vehicles: 20, depart_speed: 10}
//!     snapshot_steps: [1, 100, 150]  # Figures 6.11–6.13
//!     learn: {algorithm: ppo, total_steps: 1000000}          # pherl-learn LearnConfig
//! record:                            # runs to record for the replay viewer (replays/)
//!   - {scenario: highway, method: perl, seed: 0, trial: 0}
//! ```
//!
//! Every struct denies unknown keys; [`ReproduceConfig::validate`] names the key path and
//! the allowed range of any bad value. A trial's `vehicles` is the episode's vehicle
//! count on the highway and the count **per flow** at junctions (Tables 6.7, 6.11: "100
//! on each leg").

use crate::error::{ExperimentError, Result};
use pherl_env::RewardProfile;
use pherl_env::ScenarioConfig;
use pherl_env::config::Control;
use pherl_learn::{Algorithm, LearnConfig};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The scenario kinds, as the report groups them: registered by `pherl-env`, each
/// with what the report needs to know of it ([`pherl_env::KindInfo`]).
pub use pherl_env::ScenarioKind;

/// The evaluated methods: the four of §6.2 and a constant baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// The simulator's built-in rule models (the thesis's "SUMO" column, §6.2.1).
    Builtin,
    /// The pheromone heuristic, eq. 6.1, eq. 6.2 (the "HP" column, §6.2.2).
    Heuristic,
    /// The learner without pheromones in observation or reward (§6.2.3).
    Irl,
    /// The learner with pheromone observation and reward (PERL).
    Perl,
    /// Not in the thesis: every agent always takes the env's neutral action (`stay` on
    /// the highway, `go` at junctions) — what doing nothing clever scores, and the
    /// constant policy a collapsed learner equals.
    Neutral,
    /// Not in the thesis (issue 30): the best deterministic rule over IRL's observation
    /// of booleans found by local search on IRL's reward at the scenario's training
    /// demand ([`crate::rules`]) — what a learner should at least reach.
    BestRule,
}

impl PolicyKind {
    /// Every method: the thesis's four in its column order, then `neutral` and
    /// `best_rule`.
    pub const ALL: [PolicyKind; 6] = [
        PolicyKind::Builtin,
        PolicyKind::Heuristic,
        PolicyKind::Irl,
        PolicyKind::Perl,
        PolicyKind::Neutral,
        PolicyKind::BestRule,
    ];

    /// The thesis's four methods (§6.2), in its column order.
    pub const THESIS: [PolicyKind; 4] = [
        PolicyKind::Builtin,
        PolicyKind::Heuristic,
        PolicyKind::Irl,
        PolicyKind::Perl,
    ];

    /// snake_case name (`builtin`, `heuristic`, `irl`, `perl`, `neutral`, `best_rule`).
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Builtin => "builtin",
            PolicyKind::Heuristic => "heuristic",
            PolicyKind::Irl => "irl",
            PolicyKind::Perl => "perl",
            PolicyKind::Neutral => "neutral",
            PolicyKind::BestRule => "best_rule",
        }
    }

    /// Parses a snake_case name.
    pub fn from_name(s: &str) -> Option<Self> {
        PolicyKind::ALL.into_iter().find(|p| p.name() == s)
    }

    /// Column of the method in the thesis's tables (`None` for `neutral`, which the
    /// thesis does not have).
    pub fn thesis_column(self) -> Option<usize> {
        PolicyKind::THESIS.iter().position(|&m| m == self)
    }

    /// Index of the method in [`PolicyKind::ALL`] (plot colours).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether the method needs a trained policy.
    pub fn is_learned(self) -> bool {
        matches!(self, PolicyKind::Irl | PolicyKind::Perl)
    }

    /// Column header in the thesis's style: `SUMO` → `builtin (SUMO)`, `PPO-PERL`, …
    pub fn label(self, algorithm: Algorithm) -> String {
        let alg = algorithm.label();
        match self {
            PolicyKind::Builtin => "builtin".into(),
            PolicyKind::Heuristic => "HP".into(),
            PolicyKind::Irl => format!("{alg}-IRL"),
            PolicyKind::Perl => format!("{alg}-PERL"),
            PolicyKind::Neutral => "neutral".into(),
            PolicyKind::BestRule => "best rule".into(),
        }
    }

    /// The scenario config this method runs on: IRL switches pheromones off in the
    /// observation and the reward (§6.2.3); builtin hands control to the simulator.
    /// The field itself is always computed, so every method gets the same metrics.
    pub fn scenario_config(self, base: &ScenarioConfig) -> ScenarioConfig {
        let mut c = base.clone();
        match self {
            PolicyKind::Builtin => c.set_control(Control::Builtin),
            PolicyKind::Heuristic | PolicyKind::Perl | PolicyKind::Neutral => {
                c.set_control(Control::Agents)
            }
            // The rule reads IRL's observation (booleans only) and is scored on IRL's
            // reward (`crate::rules`).
            PolicyKind::Irl | PolicyKind::BestRule => {
                c.set_control(Control::Agents);
                let p = c.pheromone_mut();
                p.in_observation = false;
                p.in_reward = false;
            }
        }
        if self == PolicyKind::Perl {
            let p = c.pheromone_mut();
            p.in_observation = true;
            p.in_reward = true;
        }
        c
    }
}

/// One trial of the grid (§6.4 "Varying parameters").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trial {
    /// Vehicles in the episode (highway) or per flow (junctions).
    pub vehicles: u32,
    /// Insertion speed (m/s).
    pub depart_speed: f64,
}

impl Trial {
    /// The default 10-trial grid of `configs/reproduce.yaml` (§6.4 "Varying parameters":
    /// the thesis says only that trials vary the vehicle count, capped at 100, and the
    /// insertion speed, capped at 20 m/s): counts from sparse to the cap crossed with
    /// insertion speeds 5–20 m/s. `vehicles` is per flow at junctions.
    pub fn thesis_grid() -> Vec<Trial> {
        [
            (20, 5.0),
            (20, 20.0),
            (40, 10.0),
            (40, 20.0),
            (60, 5.0),
            (60, 15.0),
            (80, 10.0),
            (80, 20.0),
            (100, 15.0),
            (100, 20.0),
        ]
        .into_iter()
        .map(|(vehicles, depart_speed)| Trial {
            vehicles,
            depart_speed,
        })
        .collect()
    }

    /// `base` with this trial's demand.
    pub fn apply(&self, base: &ScenarioConfig) -> ScenarioConfig {
        let mut c = base.clone();
        c.set_demand(self.vehicles, self.depart_speed);
        c
    }
}

/// Options of the metrics (§6.3.4, §6.5.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricConfig {
    /// Recovery band around the pre-blockage Gini (§6.3.4: ±0.1), in (0, 1].
    pub recovery_tolerance: f64,
    /// Steps skipped before looking for the time to equilibrium, in [0, 100000].
    pub equilibrium_warmup: u32,
    /// How pheromone values in `[-1, 1]` are read as the non-negative values Gini and
    /// entropy need (§6.3.1); see [`crate::metrics::PheromoneScale`]. Default `shift`,
    /// the map the thesis's text states.
    pub pheromone_scale: crate::metrics::PheromoneScale,
}

impl Default for MetricConfig {
    fn default() -> Self {
        MetricConfig {
            recovery_tolerance: crate::metrics::RECOVERY_TOLERANCE,
            equilibrium_warmup: 10,
            pheromone_scale: crate::metrics::PheromoneScale::default(),
        }
    }
}

impl MetricConfig {
    /// As metric options.
    pub fn options(&self) -> crate::metrics::MetricOptions {
        crate::metrics::MetricOptions {
            recovery_tolerance: self.recovery_tolerance,
            equilibrium_warmup: self.equilibrium_warmup as usize,
            pheromone_scale: self.pheromone_scale,
        }
    }
}

/// One scenario of the protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioPlan {
    /// Name used in folders and the report (`[a-z0-9_-]+`).
    pub name: String,
    /// The scenario (pherl-env). Learned methods train on it as given (its own demand);
    /// every method is evaluated on each trial's demand.
    pub scenario: ScenarioConfig,
    /// The trial grid: 10 in the thesis.
    pub trials: Vec<Trial>,
    /// Steps at which the first run (first seed, first trial) of each method stores a
    /// field snapshot for the figures.
    #[serde(default)]
    pub snapshot_steps: Vec<u32>,
    /// Training of the learned methods (IRL and PERL get the same budget).
    pub learn: LearnConfig,
}

/// The whole reproduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReproduceConfig {
    /// Output folder (relative to the working directory); the CLI may override it.
    #[serde(default = "d_output")]
    pub output: PathBuf,
    /// Evaluation seeds (§6.4: 5).
    pub seeds: Vec<u64>,
    /// Methods to evaluate (default all four).
    #[serde(default = "d_methods")]
    pub methods: Vec<PolicyKind>,
    /// Threads for evaluation runs and training (0 = all cores). Never changes results.
    #[serde(default)]
    pub threads: usize,
    /// How many trainings `reproduce` runs at the same time (0 = one per thread of
    /// `threads`, as many as there are trainings); each gets `threads / parallel_trainings`
    /// threads (at least 1) for env stepping and SGD, and the longest expected run
    /// starts first. 1 trains one after the other on all threads. Never changes results:
    /// a training computes the same bits on any thread count. (`reproduce` sets each
    /// training's threads so; a scenario's `learn.threads` is for `pherl train`.)
    #[serde(default)]
    pub parallel_trainings: usize,
    /// Metric options.
    #[serde(default)]
    pub metrics: MetricConfig,
    /// Reward profiles to run the whole protocol under ([`RewardProfile`]: `as_printed`,
    /// the default, and `aligned`); each trains and evaluates separately. `as_printed`
    /// writes to the output folder's top level, another profile under
    /// `profiles/{profile}/`.
    #[serde(default = "d_profiles")]
    pub reward_profiles: Vec<RewardProfile>,
    /// The scenarios.
    pub scenarios: Vec<ScenarioPlan>,
    /// Runs to record step by step for the replay viewer (`replays/` in the output
    /// folder, beside `plots/`; see [`crate::replay`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub record: Vec<RecordSpec>,
    /// The simulator the evaluation runs in ([`EvalBackend`]): pherl's own (`native`,
    /// the default) or SUMO over TraCI (`sumo`; trainings stay in pherl).
    #[serde(default, skip_serializing_if = "EvalBackend::is_native")]
    pub eval_backend: EvalBackend,
}

/// The simulator evaluation episodes run in.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalBackend {
    /// pherl's own simulator.
    #[default]
    Native,
    /// SUMO over TraCI (`pherl_traci::world`): the same episode, observations, masks,
    /// rewards and field computed in pherl from SUMO's states, actions sent back.
    Sumo,
}

impl EvalBackend {
    /// Whether it is pherl's own simulator.
    pub fn is_native(&self) -> bool {
        *self == EvalBackend::Native
    }
    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            EvalBackend::Native => "native",
            EvalBackend::Sumo => "sumo",
        }
    }
    /// Whether `method` on `plan` can run in this backend: the SUMO backend runs agents
    /// on the highway only, and the junction scenarios under `builtin` (see
    /// `pherl_traci::world`).
    pub fn check(self, plan: &ScenarioPlan, method: PolicyKind) -> Result<()> {
        let junction = !matches!(plan.scenario, pherl_env::ScenarioConfig::Highway(_));
        if self == EvalBackend::Sumo && junction && method != PolicyKind::Builtin {
            return Err(ExperimentError::invalid(
                "eval_backend",
                "sumo",
                format!(
                    "native for `{}` on scenario `{}` (a {}): the SUMO backend runs agents on \
                     the highway only for now, junction scenarios under builtin only",
                    method.name(),
                    plan.name,
                    plan.scenario.kind()
                ),
            ));
        }
        Ok(())
    }
    /// Parses `native` or `sumo`.
    pub fn from_name(name: &str) -> Option<EvalBackend> {
        [EvalBackend::Native, EvalBackend::Sumo]
            .into_iter()
            .find(|b| b.name() == name)
    }
}

/// One evaluation run of the protocol to record for the replay viewer:
/// `{scenario: highway, method: perl, seed: 0, trial: 2}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Scenario plan name.
    pub scenario: String,
    /// Method (one of the config's `methods`).
    pub method: PolicyKind,
    /// Evaluation seed (one of `seeds`; default the first).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Trial index in the scenario's `trials` (default 0).
    #[serde(default)]
    pub trial: usize,
}

fn d_output() -> PathBuf {
    PathBuf::from("results/reproduce")
}

fn d_profiles() -> Vec<RewardProfile> {
    vec![RewardProfile::AsPrinted]
}

fn d_methods() -> Vec<PolicyKind> {
    PolicyKind::ALL.to_vec()
}

impl ScenarioPlan {
    /// This plan with its scenario's reward weights set to `profile`'s.
    pub fn under(&self, profile: RewardProfile) -> ScenarioPlan {
        let mut p = self.clone();
        p.scenario.apply_reward_profile(profile);
        p
    }
}

/// Where a profile's checkpoints and runs live inside the output folder: the folder
/// itself for `as_printed`, `profiles/{profile}/` otherwise.
pub fn profile_root(out_dir: &std::path::Path, profile: RewardProfile) -> PathBuf {
    match profile {
        RewardProfile::AsPrinted => out_dir.to_path_buf(),
        p => out_dir.join("profiles").join(p.name()),
    }
}

impl ReproduceConfig {
    /// The threads `threads` stands for: the machine's available parallelism for 0.
    pub fn thread_count(&self) -> usize {
        match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        }
    }

    /// `(trainings at once, threads each)` for `jobs` trainings: `parallel_trainings`
    /// (0: one per thread) capped at `jobs`, and the threads shared out among them.
    pub fn training_schedule(&self, jobs: usize) -> (usize, usize) {
        let threads = self.thread_count();
        let want = match self.parallel_trainings {
            0 => threads,
            n => n,
        };
        let workers = want.min(jobs).max(1);
        (workers, (threads / workers).max(1))
    }

    /// Parses YAML (unknown keys are errors) and validates; `origin` names the source in
    /// messages.
    pub fn from_yaml_str(text: &str, origin: &str) -> Result<Self> {
        // YAML 1.2 booleans only: `yes`/`off` for a boolean is an error, not a guess.
        let cfg: ReproduceConfig =
            serde_saphyr::from_str_with_options(text, pherl_env::yaml_options()).map_err(|e| {
                ExperimentError::Parse {
                    path: origin.to_string(),
                    message: e.to_string(),
                }
            })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads, parses and validates a file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
        Self::from_yaml_str(&text, &path.display().to_string())
    }

    /// The plan named `name`, or the only one when `name` is `None`.
    pub fn plan(&self, name: Option<&str>) -> Result<&ScenarioPlan> {
        let names = || {
            self.scenarios
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match name {
            Some(n) => self.scenarios.iter().find(|p| p.name == n).ok_or_else(|| {
                ExperimentError::invalid("scenario", n, format!("one of: {}", names()))
            }),
            None if self.scenarios.len() == 1 => Ok(&self.scenarios[0]),
            None => Err(ExperimentError::invalid(
                "scenario",
                "(none given)",
                format!("one of: {} (the config has several; name one)", names()),
            )),
        }
    }

    /// Checks every value; errors name the key path and the allowed range.
    pub fn validate(&self) -> Result<()> {
        if !self.eval_backend.is_native() && !self.record.is_empty() {
            // Replays are recorded in pherl's simulator: beside SUMO-backend results
            // they would show other episodes than the ones evaluated.
            return Err(ExperimentError::invalid(
                "record",
                format!("{} recordings", self.record.len()),
                "none with `eval_backend: sumo` (replays record pherl's own simulator)",
            ));
        }
        if self.seeds.is_empty() || self.seeds.len() > 1000 {
            return Err(ExperimentError::invalid(
                "seeds",
                format!("{} seeds", self.seeds.len()),
                "1 to 1000 seeds",
            ));
        }
        if self.output.as_os_str().is_empty() {
            // An empty path is the current folder: the report and results would land
            // among whatever files are there.
            return Err(ExperimentError::invalid(
                "output",
                "\"\"",
                "a folder path (e.g. results/reproduce)",
            ));
        }
        if let Some(d) = first_duplicate(&self.seeds) {
            return Err(ExperimentError::invalid(
                "seeds",
                format!("{d} twice"),
                "distinct seeds",
            ));
        }
        if self.methods.is_empty() {
            return Err(ExperimentError::invalid(
                "methods",
                "[]",
                "a non-empty subset of [builtin, heuristic, irl, perl, neutral]",
            ));
        }
        if self.reward_profiles.is_empty() {
            return Err(ExperimentError::invalid(
                "reward_profiles",
                "[]",
                "a non-empty subset of [as_printed, aligned]",
            ));
        }
        if let Some(d) = first_duplicate(&self.reward_profiles) {
            return Err(ExperimentError::invalid(
                "reward_profiles",
                format!("{} twice", d.name()),
                "distinct profiles",
            ));
        }
        if let Some(d) = first_duplicate(&self.methods) {
            return Err(ExperimentError::invalid(
                "methods",
                format!("{} twice", d.name()),
                "distinct methods",
            ));
        }
        if self.threads > 1024 {
            return Err(ExperimentError::invalid(
                "threads",
                self.threads,
                "[0, 1024]",
            ));
        }
        if self.parallel_trainings > 1024 {
            return Err(ExperimentError::invalid(
                "parallel_trainings",
                self.parallel_trainings,
                "[0, 1024] (0: one training per thread)",
            ));
        }
        if self.threads > 0 && self.parallel_trainings > self.threads {
            return Err(ExperimentError::invalid(
                "parallel_trainings",
                self.parallel_trainings,
                format!(
                    "[0, {}] (at most `threads`, {}: each training needs a thread of its own; 0: one per thread)",
                    self.threads, self.threads
                ),
            ));
        }
        let m = &self.metrics;
        if !(m.recovery_tolerance > 0.0 && m.recovery_tolerance <= 1.0) {
            return Err(ExperimentError::invalid(
                "metrics.recovery_tolerance",
                m.recovery_tolerance,
                "(0, 1]",
            ));
        }
        if m.equilibrium_warmup > 100_000 {
            return Err(ExperimentError::invalid(
                "metrics.equilibrium_warmup",
                m.equilibrium_warmup,
                "[0, 100000]",
            ));
        }
        if self.scenarios.is_empty() {
            return Err(ExperimentError::invalid(
                "scenarios",
                "[]",
                "at least one scenario",
            ));
        }
        let names: Vec<&str> = self.scenarios.iter().map(|p| p.name.as_str()).collect();
        if let Some(d) = first_duplicate(&names) {
            return Err(ExperimentError::invalid(
                "scenarios[].name",
                format!("`{d}` twice"),
                "distinct names",
            ));
        }
        for (i, p) in self.scenarios.iter().enumerate() {
            p.validate(&format!("scenarios[{i}]"))?;
        }
        if self.record.len() > 100 {
            return Err(ExperimentError::invalid(
                "record",
                format!("{} runs", self.record.len()),
                "at most 100 recorded runs",
            ));
        }
        for (i, r) in self.record.iter().enumerate() {
            let key = format!("record[{i}]");
            let Some(plan) = self.scenarios.iter().find(|p| p.name == r.scenario) else {
                return Err(ExperimentError::invalid(
                    format!("{key}.scenario"),
                    &r.scenario,
                    format!("one of: {}", names.join(", ")),
                ));
            };
            if !self.methods.contains(&r.method) {
                return Err(ExperimentError::invalid(
                    format!("{key}.method"),
                    r.method.name(),
                    "one of the config's methods",
                ));
            }
            if let Some(seed) = r.seed
                && !self.seeds.contains(&seed)
            {
                return Err(ExperimentError::invalid(
                    format!("{key}.seed"),
                    seed,
                    "one of the config's seeds",
                ));
            }
            if r.trial >= plan.trials.len() {
                return Err(ExperimentError::invalid(
                    format!("{key}.trial"),
                    r.trial,
                    format!("0..{} (the scenario's trials)", plan.trials.len()),
                ));
            }
        }
        if let Some(d) = first_duplicate(&self.record) {
            return Err(ExperimentError::invalid(
                "record",
                format!("{}/{} twice", d.scenario, d.method.name()),
                "distinct runs",
            ));
        }
        Ok(())
    }
}

impl RecordSpec {
    /// The evaluation seed: the spec's, or the config's first.
    pub fn seed_in(&self, cfg: &ReproduceConfig) -> u64 {
        self.seed.unwrap_or(cfg.seeds[0])
    }

    /// File stem of the recording: `{method}-s{seed}-t{trial}`.
    pub fn file_stem(&self, cfg: &ReproduceConfig) -> String {
        format!(
            "{}-s{}-t{}",
            self.method.name(),
            self.seed_in(cfg),
            self.trial
        )
    }
}

impl ScenarioPlan {
    /// Checks the plan; `key` prefixes error key paths.
    pub fn validate(&self, key: &str) -> Result<()> {
        let ok_name = !self.name.is_empty()
            && self.name.len() <= 64
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-');
        if !ok_name {
            return Err(ExperimentError::invalid(
                format!("{key}.name"),
                &self.name,
                "1 to 64 characters of [a-z0-9_-]",
            ));
        }
        let env_err = |k: String, e: pherl_env::EnvError| ExperimentError::Parse {
            path: k,
            message: e.to_string(),
        };
        self.scenario
            .validate()
            .map_err(|e| env_err(format!("{key}.scenario"), e))?;
        if self.trials.is_empty() || self.trials.len() > 1000 {
            return Err(ExperimentError::invalid(
                format!("{key}.trials"),
                format!("{} trials", self.trials.len()),
                "1 to 1000 trials (the thesis uses 10)",
            ));
        }
        for (j, t) in self.trials.iter().enumerate() {
            t.apply(&self.scenario)
                .validate()
                .map_err(|e| env_err(format!("{key}.trials[{j}]"), e))?;
        }
        let max_steps = self.scenario.max_steps();
        if let Some(&s) = self.snapshot_steps.iter().find(|&&s| s > max_steps) {
            return Err(ExperimentError::invalid(
                format!("{key}.snapshot_steps"),
                s,
                format!("[0, {max_steps}] (the scenario's max_steps)"),
            ));
        }
        self.learn.validate().map_err(|e| ExperimentError::Parse {
            path: format!("{key}.learn"),
            message: e.to_string(),
        })?;
        Ok(())
    }

    /// The scenario's kind.
    pub fn kind(&self) -> ScenarioKind {
        self.scenario.kind()
    }
}

fn first_duplicate<T: PartialEq + Clone>(xs: &[T]) -> Option<T> {
    xs.iter()
        .enumerate()
        .find(|(i, x)| xs[..*i].contains(x))
        .map(|(_, x)| x.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = "
seeds: [0, 1]
scenarios:
  - name: hw
    scenario: {kind: highway, lanes: 2, demand: {vehicles: 10}}
    trials: [{vehicles: 5, depart_speed: 10}, {vehicles: 8, depart_speed: 20}]
    snapshot_steps: [1, 5]
    learn: {algorithm: ppo, total_steps: 1000}
";

    #[test]
    fn parses_with_defaults() {
        let c = ReproduceConfig::from_yaml_str(OK, "t").unwrap();
        assert_eq!(c.methods, PolicyKind::ALL.to_vec());
        assert_eq!(c.output, PathBuf::from("results/reproduce"));
        assert_eq!(c.plan(None).unwrap().kind(), ScenarioKind::Highway);
        let t = c.scenarios[0].trials[1].apply(&c.scenarios[0].scenario);
        let ScenarioConfig::Highway(h) = t else {
            panic!()
        };
        assert_eq!((h.demand.vehicles, h.demand.depart_speed), (8, 20.0));
    }

    #[test]
    fn errors_name_the_key() {
        let bad = |text: &str| {
            ReproduceConfig::from_yaml_str(text, "t")
                .unwrap_err()
                .to_string()
        };
        assert!(bad(&OK.replace("seeds: [0, 1]", "seeds: []")).contains("seeds"));
        assert!(bad(&OK.replace("seeds: [0, 1]", "seeds: [0, 1]\nbogus: 1")).contains("bogus"));
        let e = bad(&OK.replace("vehicles: 8,", "vehicles: 500,"));
        assert!(e.contains("scenarios[0].trials[1]"), "{e}");
        let e = bad(&OK.replace("[1, 5]", "[1, 999999]"));
        assert!(e.contains("snapshot_steps") && e.contains("3600"), "{e}");
        let e = bad(&OK.replace("name: hw", "name: Hw!"));
        assert!(e.contains("scenarios[0].name"), "{e}");
        let e = bad(&OK.replace("seeds: [0, 1]", "seeds: [0, 0]"));
        assert_eq!(e, "seeds = 0 twice, but must be distinct seeds");
        let e = bad(&format!("output: \"\"\n{OK}"));
        assert!(
            e.starts_with("output = \"\", but must be a folder path"),
            "{e}"
        );
    }

    #[test]
    fn parallel_trainings_is_checked_and_shares_the_threads() {
        let with = |extra: &str| format!("{OK}{extra}");
        let c = ReproduceConfig::from_yaml_str(&with("threads: 4\nparallel_trainings: 2\n"), "t")
            .unwrap();
        assert_eq!(c.training_schedule(12), (2, 2));
        assert_eq!(
            c.training_schedule(1),
            (1, 4),
            "one training gets every thread"
        );
        let c = ReproduceConfig::from_yaml_str(&with("threads: 2\n"), "t").unwrap();
        assert_eq!(c.parallel_trainings, 0, "default: auto");
        assert_eq!(
            c.training_schedule(12),
            (2, 1),
            "auto: one training per thread"
        );
        assert_eq!(c.training_schedule(0), (1, 2));
        let c = ReproduceConfig::from_yaml_str(&with("threads: 3\nparallel_trainings: 1\n"), "t")
            .unwrap();
        assert_eq!(
            c.training_schedule(12),
            (1, 3),
            "1: sequential, on all threads"
        );
        let c = ReproduceConfig::from_yaml_str(&with("threads: 5\nparallel_trainings: 2\n"), "t")
            .unwrap();
        assert_eq!(c.training_schedule(12), (2, 2));
        let bad = |extra: &str| {
            ReproduceConfig::from_yaml_str(&with(extra), "t")
                .unwrap_err()
                .to_string()
        };
        let e = bad("threads: 2\nparallel_trainings: 3\n");
        assert!(
            e.contains("parallel_trainings = 3") && e.contains("[0, 2]") && e.contains("threads"),
            "{e}"
        );
        let e = bad("parallel_trainings: 5000\n");
        assert!(
            e.contains("parallel_trainings = 5000") && e.contains("[0, 1024]"),
            "{e}"
        );
        for v in ["-1", "1.5", "auto"] {
            let e = bad(&format!("parallel_trainings: {v}\n"));
            assert!(e.contains("parallel_trainings"), "{v}: {e}");
        }
    }

    #[test]
    fn record_entries_are_checked_against_the_protocol() {
        let rec = |e: &str| format!("{OK}record:\n  - {e}\n");
        let c = ReproduceConfig::from_yaml_str(&rec("{scenario: hw, method: perl, trial: 1}"), "t")
            .unwrap();
        assert_eq!(c.record[0].seed_in(&c), 0);
        assert_eq!(c.record[0].file_stem(&c), "perl-s0-t1");
        let bad = |e: &str| {
            ReproduceConfig::from_yaml_str(&rec(e), "t")
                .unwrap_err()
                .to_string()
        };
        assert!(bad("{scenario: nope, method: perl}").contains("record[0].scenario"));
        assert!(bad("{scenario: hw, method: perl, seed: 7}").contains("record[0].seed"));
        assert!(bad("{scenario: hw, method: perl, trial: 2}").contains("record[0].trial"));
        assert!(bad("{scenario: hw, method: perl, bogus: 1}").contains("bogus"));
        let e = ReproduceConfig::from_yaml_str(
            &rec("{scenario: hw, method: perl}")
                .replace("seeds: [0, 1]", "seeds: [0, 1]\nmethods: [builtin]"),
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("record[0].method"), "{e}");
    }

    #[test]
    fn method_configs_switch_pheromones_and_control() {
        let c = ReproduceConfig::from_yaml_str(OK, "t").unwrap();
        let base = &c.scenarios[0].scenario;
        assert_eq!(
            PolicyKind::Builtin.scenario_config(base).control(),
            Control::Builtin
        );
        let irl = PolicyKind::Irl.scenario_config(base);
        assert!(!irl.pheromone().in_observation && !irl.pheromone().in_reward);
        assert!(irl.scenario_id().ends_with("-irl"));
        assert!(
            PolicyKind::Perl
                .scenario_config(base)
                .scenario_id()
                .ends_with("-perl")
        );
        assert_eq!(PolicyKind::Perl.label(Algorithm::Td3), "TD3-PERL");
        assert_eq!(
            PolicyKind::from_name("heuristic"),
            Some(PolicyKind::Heuristic)
        );
    }
}

#[cfg(test)]
mod grid_tests {
    use super::*;

    #[test]
    fn shipped_reproduce_config_uses_the_default_trial_grid_everywhere() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/reproduce.yaml");
        let cfg = ReproduceConfig::from_file(&path).unwrap();
        let grid = Trial::thesis_grid();
        assert_eq!(grid.len(), 10, "§6.4: 10 trials");
        for plan in &cfg.scenarios {
            assert_eq!(plan.trials, grid, "scenario {}", plan.name);
        }
        assert_eq!(cfg.seeds.len(), 5, "§6.4: 5 seeds");
    }
}

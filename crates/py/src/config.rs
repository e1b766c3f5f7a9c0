//! Reading the `config` argument of `Env` / `VecEnv`: a path or YAML text, holding a run
//! config (`scenario:`), a reproduce config (`scenarios:`, one picked by name) or a bare
//! scenario section (`kind:`). Every failure is a [`ConfigError`] with pherl's message.

use pherl_env::{ScenarioConfig, ScenarioKind};
use pyo3::exceptions::{PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyString;
use serde::Deserialize;
use serde::de::IgnoredAny;

use crate::ConfigError;

/// A scenario resolved from a config, with the name its agents are called by.
pub struct Loaded {
    /// The validated scenario.
    pub cfg: ScenarioConfig,
    /// The reproduce plan's name, else the scenario kind (`highway`, ...).
    pub name: String,
}

/// Reads `config` (a `str` of YAML or a path, or an `os.PathLike`) and picks `scenario`.
pub fn load(config: &Bound<'_, PyAny>, scenario: Option<&str>) -> PyResult<Loaded> {
    let (text, origin) = read_source(config)?;
    let prefix = origin
        .as_deref()
        .map_or(String::new(), |p| format!("{p}: "));
    parse(&text, scenario).map_err(|m| ConfigError::new_err(format!("{prefix}{m}")))
}

/// The config text, and the path it came from (None for YAML text).
fn read_source(config: &Bound<'_, PyAny>) -> PyResult<(String, Option<String>)> {
    let path: String = if let Ok(s) = config.cast::<PyString>() {
        let s: String = s.extract()?;
        if !looks_like_path(&s) {
            let t = s.trim();
            if is_bare_name(t) {
                return read_shipped(config.py(), t);
            }
            if !s.contains('\n') && std::path::Path::new(t).is_dir() {
                return Err(PyIsADirectoryError::new_err(format!(
                    "config `{t}` is a directory; pass a config file"
                )));
            }
            if !s.contains('\n') && t.contains('/') && !t.contains([':', '[', '{']) {
                // One line with a `/` and no mapping: a path to a file that is not there.
                return Err(PyFileNotFoundError::new_err(format!(
                    "config `{t}`: no such file, and not YAML text either (a mapping with \
                     `scenario:`, `scenarios:` or `kind:`)"
                )));
            }
            return Ok((s, None));
        }
        s
    } else {
        let os = config.py().import("os")?;
        let fspath = os.call_method1("fspath", (config,)).map_err(|_| {
            PyTypeError::new_err(format!(
                "config must be YAML text, a path or an os.PathLike, got {}",
                config
                    .get_type()
                    .name()
                    .map_or("an object".to_string(), |n| n.to_string())
            ))
        })?;
        fspath.extract::<String>().map_err(|_| {
            PyTypeError::new_err("config: a bytes path is not supported, pass a str path")
        })?
    };
    match std::fs::read_to_string(&path) {
        Ok(text) => Ok((text, Some(path))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(PyFileNotFoundError::new_err(
            format!("cannot read config file {path}: {e}"),
        )),
        Err(e) => Err(PyOSError::new_err(format!(
            "cannot read config file {path}: {e}"
        ))),
    }
}

/// A config name such as `highway` (letters, digits, `-`, `_`; no file by that name):
/// one of the shipped configs, else an error listing them.
fn is_bare_name(t: &str) -> bool {
    !t.is_empty()
        && t.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// The text of shipped config `name` (`pherl/configs/NAME.yaml`, found by
/// `pherl._configs`), with its path.
fn read_shipped(py: Python<'_>, name: &str) -> PyResult<(String, Option<String>)> {
    let configs = py.import("pherl._configs")?;
    let path = configs.call_method1("shipped_path", (name,))?;
    if path.is_none() {
        let names: Vec<String> = configs.call_method0("config_names")?.extract()?;
        return Err(ConfigError::new_err(format!(
            "config `{name}`: not a file, not YAML text, and not a shipped config (one of: {})",
            names.join(", ")
        )));
    }
    let path: String = path.extract()?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| PyOSError::new_err(format!("cannot read config file {path}: {e}")))?;
    Ok((text, Some(path)))
}

/// A one-line `str` naming an existing file, or ending in `.yaml` / `.yml`, is a path;
/// anything else is YAML text (but a directory, or one line with a `/` and no `:`, `[`
/// or `{`, is refused as a path that is not a file).
fn looks_like_path(s: &str) -> bool {
    if s.contains('\n') {
        return false;
    }
    let t = s.trim();
    t.ends_with(".yaml") || t.ends_with(".yml") || std::path::Path::new(t).is_file()
}

#[derive(Deserialize)]
struct TopLevel {
    kind: Option<IgnoredAny>,
    scenario: Option<IgnoredAny>,
    scenarios: Option<IgnoredAny>,
}

/// A run config (`pherl train` / `eval`): the keys of `pherl`'s `RunConfig`. Only the
/// scenario is read here; `learn:` and `eval:` are the CLI's to check.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Run {
    scenario: ScenarioConfig,
    learn: Option<IgnoredAny>,
    eval: Option<IgnoredAny>,
}

/// A reproduce config: the keys of `pherl_experiments::ReproduceConfig` (the same names;
/// `every_config_file_loads` in python/tests keeps them in step with configs/). Only the
/// plans' scenarios are read here.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Reproduce {
    scenarios: Vec<Plan>,
    output: Option<IgnoredAny>,
    seeds: Option<IgnoredAny>,
    methods: Option<IgnoredAny>,
    threads: Option<IgnoredAny>,
    parallel_trainings: Option<IgnoredAny>,
    metrics: Option<IgnoredAny>,
    reward_profiles: Option<IgnoredAny>,
    record: Option<IgnoredAny>,
}

/// One plan of a reproduce config (`pherl_experiments::ScenarioPlan`'s keys).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Plan {
    name: String,
    scenario: ScenarioConfig,
    trials: Option<IgnoredAny>,
    snapshot_steps: Option<IgnoredAny>,
    learn: Option<IgnoredAny>,
}

fn parse(text: &str, scenario: Option<&str>) -> Result<Loaded, String> {
    let top: TopLevel = serde_saphyr::from_str_with_options(text, pherl_env::yaml_options())
        .map_err(|e| format!("scenario config: {e}"))?;
    let forms: Vec<&str> = [
        (top.kind.is_some(), "`kind:` (a scenario section)"),
        (top.scenario.is_some(), "`scenario:` (a run config)"),
        (top.scenarios.is_some(), "`scenarios:` (a reproduce config)"),
    ]
    .into_iter()
    .filter_map(|(there, form)| there.then_some(form))
    .collect();
    if forms.len() > 1 {
        return Err(format!(
            "the config has both {}: keep the one it is",
            forms.join(" and ")
        ));
    }
    if top.scenarios.is_some() {
        let r: Reproduce = serde_saphyr::from_str_with_options(text, pherl_env::yaml_options())
            .map_err(|e| format!("scenario config: {e}"))?;
        if r.scenarios.is_empty() {
            return Err(
                "scenarios: the list is empty; a reproduce config needs at least one".into(),
            );
        }
        for (i, p) in r.scenarios.iter().enumerate() {
            if let Some(j) = r.scenarios[..i].iter().position(|q| q.name == p.name) {
                return Err(format!(
                    "scenarios[{i}].name: `{}` is already the name of scenarios[{j}]; names must differ",
                    p.name
                ));
            }
        }
        let names = || {
            r.scenarios
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let i = match scenario {
            Some(n) => r
                .scenarios
                .iter()
                .position(|p| p.name == n)
                .ok_or_else(|| {
                    format!("scenario `{n}` is not in the config; it holds: {}", names())
                })?,
            None if r.scenarios.len() == 1 => 0,
            None => {
                return Err(format!(
                    "the config holds several scenarios ({}); pick one with scenario=NAME",
                    names()
                ));
            }
        };
        let plan = &r.scenarios[i];
        plan.scenario
            .validate()
            .map_err(|e| format!("scenarios[{i}] ({}): {e}", plan.name))?;
        return Ok(Loaded {
            cfg: plan.scenario.clone(),
            name: plan.name.clone(),
        });
    }
    let cfg = if top.scenario.is_some() {
        let run: Run = serde_saphyr::from_str_with_options(text, pherl_env::yaml_options())
            .map_err(|e| format!("run config: {e}"))?;
        run.scenario
            .validate()
            .map_err(|e| format!("scenario: {e}"))?;
        run.scenario
    } else if top.kind.is_some() {
        ScenarioConfig::from_yaml_str(text).map_err(|e| e.to_string())?
    } else {
        return Err(format!(
            "expected a run config (`scenario:`), a reproduce config (`scenarios:`) \
             or a scenario section (`kind: {}`)",
            ScenarioKind::names()
        ));
    };
    if let Some(n) = scenario
        && n != cfg.kind().name()
    {
        return Err(format!(
            "scenario=`{n}`: this config holds one scenario, of kind `{}` (scenario= picks \
             a scenario of a reproduce config)",
            cfg.kind()
        ));
    }
    Ok(Loaded {
        name: cfg.kind().name().to_string(),
        cfg,
    })
}

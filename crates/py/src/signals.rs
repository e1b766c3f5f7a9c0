//! `pherl._pherl.SignalsEnv`: the `signals` scenario (traffic lights of a SUMO network as
//! sumo-rl's agents, `pherl_env::signals`) for the PettingZoo adapter
//! (`pherl.pettingzoo.parallel_env` of a `kind: signals` config).
//!
//! This file owns reading such a config from a path (a run config with `scenario:`, or a
//! bare `kind: signals` section), loading its network as `pherl sim` does (a `.sumocfg`
//! with its net, additional and route files, begin and end; or a `.net.xml` with
//! `routes`; paths relative to the config file), and the arrays handed to Python: each
//! `reset` / `step` returns new NumPy arrays (slots × the env's largest observation, the
//! masks, the rewards), the adapter cuts each light's own part.

use numpy::{PyArray1, PyArray2};
use pherl_env::signals::SignalsConfig;
use pherl_env::{MultiAgentEnv, SignalsEnv as Inner, StepOut};
use pherl_sumo::netfile::NetworkFile;
use pherl_sumo::routes::RouteReader;
use pherl_sumo::{import, sumocfg};
use pherl_traffic::{JunctionControl, SimConfig};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};

use crate::ConfigError;

/// Observations (lights × the largest observation) and masks (lights × the largest
/// action count).
type ObsMasks<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<bool>>);
/// [`ObsMasks`] and the rewards of the step.
type StepArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray1<f32>>,
);

/// Whether the YAML text `text` is a signals config (run config or bare section).
pub fn is_signals_text(text: &str) -> bool {
    #[derive(Deserialize)]
    struct Top {
        kind: Option<String>,
        scenario: Option<Kind>,
    }
    #[derive(Deserialize)]
    struct Kind {
        kind: Option<String>,
    }
    serde_saphyr::from_str::<Top>(text).is_ok_and(|t| {
        t.kind.as_deref() == Some("signals")
            || t.scenario.and_then(|s| s.kind).as_deref() == Some("signals")
    })
}

/// Whether `config` (a path) holds a signals config; `False` for anything else (the
/// other loaders report what is wrong with it).
#[pyfunction]
pub fn is_signals_config(config: &Bound<'_, PyAny>) -> bool {
    let Ok(path) = path_of(config) else {
        return false;
    };
    std::fs::metadata(&path).is_ok_and(|m| m.is_file() && m.len() < 8 << 20)
        && std::fs::read_to_string(&path).is_ok_and(|t| is_signals_text(&t))
}

fn path_of(config: &Bound<'_, PyAny>) -> PyResult<PathBuf> {
    let os = config.py().import("os")?;
    let p: String = os.call_method1("fspath", (config,))?.extract()?;
    Ok(PathBuf::from(p))
}

fn parse(text: &str) -> Result<SignalsConfig, String> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Run {
        scenario: SignalsConfig,
        #[allow(dead_code)]
        eval: Option<serde::de::IgnoredAny>,
    }
    let opts = pherl_env::yaml_options;
    let cfg = if text.lines().any(|l| l.starts_with("scenario:")) {
        serde_saphyr::from_str_with_options::<Run>(text, opts())
            .map(|r| r.scenario)
            .map_err(|e| e.to_string())?
    } else {
        serde_saphyr::from_str_with_options::<SignalsConfig>(text, opts())
            .map_err(|e| e.to_string())?
    };
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(cfg)
}

fn beside(config: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        config.parent().unwrap_or(Path::new(".")).join(p)
    }
}

fn read(p: &Path, what: &str) -> Result<String, String> {
    std::fs::read_to_string(p).map_err(|e| format!("cannot read {what} {}: {e}", p.display()))
}

/// The env of the config at `path`, its random flows drawn with `seed`.
fn build(
    path: &Path,
    seed: u64,
    ts_ids: Option<Vec<String>>,
) -> Result<(Inner, SignalsConfig), String> {
    let mut cfg = parse(&read(path, "config")?)?;
    if ts_ids.is_some() {
        cfg.ts_ids = ts_ids;
        cfg.validate().map_err(|e| e.to_string())?;
    }
    let net = beside(path, &cfg.net);
    let name = net.display().to_string();
    let mut demand: Vec<PathBuf> = Vec::new();
    let (mut file, sc) = if net.extension().is_some_and(|e| e == "sumocfg") {
        let dir = net.parent().unwrap_or(Path::new("."));
        let sc = sumocfg::read_sumocfg(&name, &read(&net, "SUMO configuration")?, dir)
            .map_err(|e| e.to_string())?;
        let imp = import::import_net(&sc.net.display().to_string(), &read(&sc.net, "network")?)
            .map_err(|e| e.to_string())?;
        demand.extend(sc.additional.iter().cloned());
        demand.extend(sc.routes.iter().cloned());
        (imp.file, Some(sc))
    } else if name.ends_with(".net.xml") {
        let imp = import::import_net(&name, &read(&net, "network")?).map_err(|e| e.to_string())?;
        (imp.file, None)
    } else {
        (
            NetworkFile::from_yaml(&name, &read(&net, "network")?).map_err(|e| e.to_string())?,
            None,
        )
    };
    demand.extend(cfg.routes.as_deref().map(|r| beside(path, r)));
    let end = sc.as_ref().and_then(|c| c.end).unwrap_or(3600.0);
    let begin = sc.as_ref().and_then(|c| c.begin).unwrap_or(0.0);
    let step_length = sc.as_ref().and_then(|c| c.step_length).unwrap_or(1.0);
    if !demand.is_empty() {
        let mut reader = RouteReader::new(&file)
            .map_err(|e| e.to_string())?
            .seed(seed)
            .end(end);
        for r in &demand {
            reader
                .read(
                    &r.display().to_string(),
                    &read(r, "routes file")?,
                    &mut file,
                )
                .map_err(|e| e.to_string())?;
        }
    }
    if !(begin.is_finite() && begin >= 0.0 && end > begin) {
        return Err(format!(
            "{name}: begin {begin} s and end {end} s: need 0 <= begin < end"
        ));
    }
    file.vehicles.retain(|v| v.depart >= begin);
    let built = file.build().map_err(|e| e.to_string())?;
    let sim = SimConfig {
        step_length,
        seed,
        junction_control: JunctionControl::Builtin(file.right_of_way),
        begin,
        ..SimConfig::default()
    };
    let env = Inner::new(&cfg, built.network, built.demand, sim, end - begin)
        .map_err(|e| e.to_string())?;
    Ok((env, cfg))
}

/// The signals env. See `python/pherl/pettingzoo.py` (`SignalsParallelEnv`).
#[pyclass(module = "pherl._pherl", name = "SignalsEnv")]
pub struct SignalsEnv {
    env: Inner,
    out: StepOut,
    actions: Vec<u32>,
    started: bool,
}

impl SignalsEnv {
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<StepArrays<'py>> {
        let spec = self.env.spec();
        let (n, d, a) = (spec.num_slots, spec.observation.dim(), spec.action_count);
        let rows = |v: &[f32], w: usize| -> Vec<Vec<f32>> {
            (0..n).map(|s| v[s * w..(s + 1) * w].to_vec()).collect()
        };
        let obs = PyArray2::from_vec2(py, &rows(&self.out.obs, d))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let masks: Vec<Vec<bool>> = (0..n)
            .map(|s| self.out.action_mask[s * a..(s + 1) * a].to_vec())
            .collect();
        let masks =
            PyArray2::from_vec2(py, &masks).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((obs, masks, PyArray1::from_slice(py, &self.out.reward)))
    }
}

#[pymethods]
impl SignalsEnv {
    /// The env of the signals config at path `config` (a run config or a bare
    /// `kind: signals` section); `seed` draws its random flows.
    /// `ts_ids` overrides the config's list of the lights that are agents (the others
    /// run their programs).
    #[new]
    #[pyo3(signature = (config, seed=0, ts_ids=None))]
    fn new(config: &Bound<'_, PyAny>, seed: u64, ts_ids: Option<Vec<String>>) -> PyResult<Self> {
        let path = path_of(config)?;
        let (env, _cfg) = build(&path, seed, ts_ids)
            .map_err(|m| ConfigError::new_err(format!("{}: {m}", path.display())))?;
        let spec = env.spec().clone();
        Ok(SignalsEnv {
            out: StepOut::new(&spec),
            actions: vec![0; spec.num_slots],
            env,
            started: false,
        })
    }

    /// Starts an episode: `(obs, masks)`, one row per light.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<ObsMasks<'py>> {
        let (env, out) = (&mut self.env, &mut self.out);
        py.detach(|| env.reset(seed, out));
        self.started = true;
        let (o, m, _) = self.arrays(py)?;
        Ok((o, m))
    }

    /// One decision of every light (`actions`: one green index per light, in agent
    /// order): `(obs, masks, rewards, done)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: Vec<i64>,
    ) -> PyResult<(StepArrays<'py>, bool)> {
        if !self.started {
            return Err(PyRuntimeError::new_err("step before reset"));
        }
        let n = self.env.spec().num_slots;
        if actions.len() != n {
            return Err(PyValueError::new_err(format!(
                "actions: one per light ({n}), got {}",
                actions.len()
            )));
        }
        for (s, &x) in actions.iter().enumerate() {
            let count = self.env.agent_action_count(s);
            if x < 0 || x as usize >= count {
                return Err(PyValueError::new_err(format!(
                    "actions[{s}] (light {}): must be a green phase in 0..{count}, got {x}",
                    self.env.agents()[s].id
                )));
            }
            self.actions[s] = x as u32;
        }
        let (env, out, acts) = (&mut self.env, &mut self.out, &self.actions);
        py.detach(|| env.step(acts, out));
        Ok((self.arrays(py)?, self.out.episode_done))
    }

    /// The lights' tlLogic ids, in agent order (sumo-rl's `ts_ids`).
    #[getter]
    fn agent_ids(&self) -> Vec<String> {
        self.env.agent_ids().map(str::to_string).collect()
    }

    /// Each light's own observation size (`n_green + 1 + 2 × lanes`).
    #[getter]
    fn obs_dims(&self) -> Vec<usize> {
        (0..self.env.spec().num_slots)
            .map(|s| self.env.agent_obs_dim(s))
            .collect()
    }

    /// Each light's green phases (its action count).
    #[getter]
    fn action_counts(&self) -> Vec<usize> {
        (0..self.env.spec().num_slots)
            .map(|s| self.env.agent_action_count(s))
            .collect()
    }

    /// Decisions per episode.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.env.spec().max_steps
    }

    /// The simulation time (s).
    #[getter]
    fn sim_time(&self) -> f64 {
        self.env.sim().time()
    }
}

//! Watching from Python: `pherl.record` runs one episode of a scenario under a policy
//! the caller gives (a Python callable, or a method's name) and writes the replay viewer's
//! recording (`pherl-replay/1` NDJSON, as `pherl record` writes it), optionally with the
//! self-contained HTML page; `pherl.replay_html` turns a recording into that page.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArrayMethods};
use pherl_env::{EnvSpec, StepOut};
use pherl_experiments::EvalPolicy;
use pherl_experiments::config::{MetricConfig, PolicyKind};
use pherl_experiments::policies::{BuiltinPolicy, HeuristicPolicy, NeutralPolicy};
use pherl_experiments::replay::{
    RecordMeta, external_fingerprint, inline_html, record_text, validate,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::buffers::read_actions;
use crate::{config, env_err, int_arg, u64_arg};

/// The methods `pherl.record` takes by name (the learned ones need a checkpoint: use
/// `pherl record` or pass the loaded policy as a callable).
const METHODS: &str = "`builtin`, `neutral` or `heuristic`";

/// A Python callable `policy(obs, action_mask, active) -> actions` as an [`EvalPolicy`]:
/// called once per step with fresh arrays (`obs` `float32 [num_slots, obs_dim]`,
/// `action_mask` `bool [num_slots, action_count]`, `active` `bool [num_slots]`); it
/// returns one integer action per slot. The first exception it raises (or a bad return)
/// is kept, the rest of the episode runs neutral, and `record` raises it.
struct PyPolicy {
    callable: Py<PyAny>,
    error: Option<PyErr>,
}

impl PyPolicy {
    fn call(
        &self,
        py: Python<'_>,
        spec: &EnvSpec,
        out: &StepOut,
        actions: &mut [u32],
    ) -> PyResult<()> {
        let (n, d, a) = (spec.num_slots, spec.observation.dim(), spec.action_count);
        let obs = PyArray1::from_slice(py, &out.obs[..n * d]).reshape([n, d])?;
        let mask = PyArray1::from_slice(py, &out.action_mask[..n * a]).reshape([n, a])?;
        let active = PyArray1::from_slice(py, &out.active[..n]);
        let got = self.callable.bind(py).call1((obs, mask, active))?;
        read_actions(&got, &[&[n]], spec, actions)
    }
}

impl EvalPolicy for PyPolicy {
    fn act(&mut self, spec: &EnvSpec, out: &StepOut, actions: &mut [u32]) {
        if self.error.is_none() {
            let r = Python::attach(|py| self.call(py, spec, out, actions));
            match r {
                Ok(()) => return,
                Err(e) => self.error = Some(e),
            }
        }
        actions.fill(spec.neutral_action);
    }
}

fn write(path: &Path, bytes: &[u8], what: &str) -> PyResult<()> {
    pherl_util::atomic_write(path, bytes)
        .map_err(|e| PyOSError::new_err(format!("cannot write the {what} {}: {e}", path.display())))
}

/// Records one episode of `config` (YAML text or a path, as `Env` takes) under `policy` into
/// `path` (NDJSON for the viewer; `html`: also the self-contained page). `policy` is a
/// callable `policy(obs, action_mask, active) -> actions`, or `"builtin"`,
/// `"neutral"`, `"heuristic"`. The episode is reset with `seed` (default 0). Returns what was
/// recorded (`path`, `frames`, `steps`, `bytes`, `all_arrived`, `html`).
#[pyfunction]
#[pyo3(signature = (config, policy, path, seed=None, html=None, scenario=None, name=None))]
#[allow(clippy::too_many_arguments)]
pub fn record<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    policy: &Bound<'py, PyAny>,
    path: PathBuf,
    seed: Option<&Bound<'py, PyAny>>,
    html: Option<PathBuf>,
    scenario: Option<&str>,
    name: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let seed = match seed {
        Some(s) => u64_arg("seed", int_arg("seed", s)?)?,
        None => 0,
    };
    let loaded = config::load(config, scenario)?;
    let mut scenario_cfg = loaded.cfg;
    // A method by name, or the caller's callable.
    let mut method: Option<Box<dyn EvalPolicy>> = None;
    let mut callable: Option<PyPolicy> = None;
    let policy_name = if let Ok(s) = policy.cast::<PyString>() {
        let s: String = s.extract()?;
        let (kind, p): (PolicyKind, Box<dyn EvalPolicy>) = match s.as_str() {
            "builtin" => (PolicyKind::Builtin, Box::new(BuiltinPolicy)),
            "neutral" => (PolicyKind::Neutral, Box::new(NeutralPolicy)),
            "heuristic" => (PolicyKind::Heuristic, Box::new(HeuristicPolicy)),
            other => {
                return Err(PyValueError::new_err(format!(
                    "policy: unknown method `{other}`; pass {METHODS}, or a callable \
                     policy(obs, action_mask, active) -> actions"
                )));
            }
        };
        // A method runs on its own switches (`builtin`: the simulator drives).
        scenario_cfg = kind.scenario_config(&scenario_cfg);
        method = Some(p);
        s
    } else if policy.is_callable() {
        callable = Some(PyPolicy {
            callable: policy.clone().unbind(),
            error: None,
        });
        "python".to_string()
    } else {
        return Err(PyValueError::new_err(format!(
            "policy must be a callable policy(obs, action_mask, active) -> actions or one \
             of {METHODS}"
        )));
    };
    let mut env = pherl_env::make_env(&scenario_cfg).map_err(env_err)?;
    let meta = RecordMeta {
        scenario: name.unwrap_or(loaded.name),
        config: scenario_cfg.clone(),
        policy: policy_name.clone(),
        policy_tag: policy_name.clone(),
        checkpoint: None,
        seed,
        trial_index: None,
        trial: None,
        episode_seed: seed,
        fingerprint: external_fingerprint(&scenario_cfg, &policy_name, seed),
    };
    let driver: &mut dyn EvalPolicy = match (&mut callable, &mut method) {
        (Some(c), _) => c,
        (None, Some(m)) => m.as_mut(),
        (None, None) => unreachable!("one of the two is set above"),
    };
    let rec = record_text(&mut env, &meta, driver, &MetricConfig::default());
    // A Python policy's error ends the call (the recording is not written).
    if let Some(e) = callable.and_then(|c| c.error) {
        return Err(e);
    }
    write(&path, rec.text.as_bytes(), "recording")?;
    if let Some(h) = &html {
        write(h, inline_html(&rec.text).as_bytes(), "page")?;
    }
    let d = PyDict::new(py);
    d.set_item("path", path)?;
    d.set_item("frames", rec.frames)?;
    d.set_item("steps", rec.episode.steps)?;
    d.set_item("bytes", rec.text.len())?;
    d.set_item("all_arrived", rec.episode.all_arrived)?;
    d.set_item("html", html)?;
    Ok(d)
}

/// Writes the self-contained viewer page of the recording `recording` (a file `pherl
/// record` or [`record`] wrote) to `html`; a malformed recording raises `ValueError`
/// naming its first bad line. Returns the number of frames.
#[pyfunction]
pub fn replay_html(recording: PathBuf, html: PathBuf) -> PyResult<usize> {
    let text = std::fs::read_to_string(&recording).map_err(|e| {
        PyOSError::new_err(format!(
            "cannot read the recording {}: {e}",
            recording.display()
        ))
    })?;
    let info = validate(&text)
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", recording.display())))?;
    write(&html, inline_html(&text).as_bytes(), "page")?;
    Ok(info.frames)
}

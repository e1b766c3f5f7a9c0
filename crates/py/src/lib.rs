//! `pherl._pherl`: the batch API of the `pherl` Python package.
//!
//! [`Env`] (one scenario) and [`VecEnv`] (K copies stepped in parallel on Rust threads)
//! own preallocated NumPy arrays that Rust overwrites after every `reset` / `step`;
//! `reset` and `step` release the GIL. Every bad input (a config error, a wrong actions
//! shape or dtype, an action out of range, a step before `reset`) raises a Python
//! exception with pherl's message; nothing panics on user input.
//!
//! The PettingZoo, Gymnasium and RLlib adapters are Python over these two classes
//! (`python/pherl/`); the per-agent dicts of the PettingZoo and RLlib ones are read and
//! built here ([`agents`], `Env._step_agents`), where Python spent most of their time.

mod agents;
mod args;
mod buffers;
mod config;
mod record;
mod render;
mod signals;
mod sweep;
mod vec_env;

use args::{borrow_for_step, closed_err, frame_size, int_arg, u64_arg, usize_arg};
use buffers::{Arrays, read_actions};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods};
use pherl_env::{EnvSpec, MultiAgentEnv, ScenarioConfig, ScenarioEnv, StepOut};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyTuple};
use vec_env::VecEnv;

pyo3::create_exception!(
    _pherl,
    ConfigError,
    pyo3::exceptions::PyValueError,
    "A pherl config could not be parsed or validated (the message names the key and the \
     allowed range)."
);

fn env_err(e: pherl_env::EnvError) -> PyErr {
    match e {
        // The system's refusal to start threads is not a config error.
        pherl_env::EnvError::VecEnv(pherl_env::vec_env::VecEnvError::ThreadPool { .. }) => {
            pyo3::exceptions::PyOSError::new_err(e.to_string())
        }
        e => ConfigError::new_err(e.to_string()),
    }
}

/// Builds the spec dict shared by `Env.spec()` and `VecEnv.spec()`.
fn spec_dict<'py>(
    py: Python<'py>,
    spec: &EnvSpec,
    env: &ScenarioEnv,
    name: &str,
    kind: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", name)?;
    d.set_item("kind", kind)?;
    d.set_item("num_slots", spec.num_slots)?;
    d.set_item("obs_dim", spec.observation.dim())?;
    d.set_item("obs_low", PyArray1::from_slice(py, &spec.observation.low))?;
    d.set_item("obs_high", PyArray1::from_slice(py, &spec.observation.high))?;
    d.set_item("obs_names", spec.observation.names.clone())?;
    d.set_item("action_count", spec.action_count)?;
    d.set_item("action_names", spec.action_names.clone())?;
    d.set_item("neutral_action", spec.neutral_action)?;
    d.set_item("max_steps", spec.max_steps)?;
    let zones = env.zones();
    d.set_item("num_zones", zones.len())?;
    d.set_item(
        "zone_labels",
        zones.iter().map(|z| z.label.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item("step_length", env.sim().step_length())?;
    // The global state (PettingZoo's `state()`): the pheromone field, one value per zone.
    let (lo, hi, names) = match env.state_space() {
        Some(b) => (b.low.clone(), b.high.clone(), b.names.clone()),
        None => (Vec::new(), Vec::new(), Vec::new()),
    };
    d.set_item("state_dim", env.state_dim())?;
    d.set_item("state_low", PyArray1::from_vec(py, lo))?;
    d.set_item("state_high", PyArray1::from_vec(py, hi))?;
    d.set_item("state_names", names)?;
    Ok(d)
}

/// The simulator's trip record of every vehicle, as a dict of arrays (NaN: not yet).
fn trips_dict<'py>(py: Python<'py>, env: &ScenarioEnv) -> PyResult<Bound<'py, PyDict>> {
    let t: Vec<_> = env.trip_records().collect();
    let f = |g: &dyn Fn(&pherl_traffic::TripRecord) -> f64| t.iter().map(g).collect::<Vec<_>>();
    let u = |g: &dyn Fn(&pherl_traffic::TripRecord) -> u32| t.iter().map(g).collect::<Vec<_>>();
    let d = PyDict::new(py);
    d.set_item("vehicle", PyArray1::from_vec(py, u(&|r| r.vehicle.0)))?;
    d.set_item(
        "scheduled_depart",
        PyArray1::from_vec(py, f(&|r| r.scheduled_depart)),
    )?;
    d.set_item(
        "depart",
        PyArray1::from_vec(py, f(&|r| r.depart.unwrap_or(f64::NAN))),
    )?;
    d.set_item(
        "arrival",
        PyArray1::from_vec(py, f(&|r| r.arrival.unwrap_or(f64::NAN))),
    )?;
    d.set_item(
        "waiting_time",
        PyArray1::from_vec(py, f(&|r| r.waiting_time)),
    )?;
    d.set_item("stops", PyArray1::from_vec(py, u(&|r| r.stops)))?;
    d.set_item(
        "lane_changes",
        PyArray1::from_vec(py, u(&|r| r.lane_changes)),
    )?;
    d.set_item(
        "emergency_brakes",
        PyArray1::from_vec(py, u(&|r| r.emergency_brakes)),
    )?;
    Ok(d)
}

fn stats_dict<'py>(py: Python<'py>, env: &ScenarioEnv) -> PyResult<Bound<'py, PyDict>> {
    let s = env.stats();
    let d = PyDict::new(py);
    d.set_item("steps", s.steps)?;
    d.set_item("agent_steps", s.agent_steps)?;
    d.set_item("illegal_actions", s.illegal_actions)?;
    d.set_item("joint_illegal_actions", s.joint_illegal_actions)?;
    d.set_item("refused_lane_changes", s.refused_lane_changes)?;
    d.set_item("arrived", s.arrived)?;
    d.set_item("all_arrived", env.all_arrived())?;
    d.set_item("sim_time", env.sim_time())?;
    d.set_item("episode_seed", env.episode_seed())?;
    Ok(d)
}

fn to_yaml(cfg: &ScenarioConfig) -> PyResult<String> {
    cfg.to_yaml().map_err(env_err)
}

/// One scenario. See the Python docstring (`python/pherl/_pherl.pyi`).
#[pyclass(module = "pherl._pherl", name = "Env")]
pub struct Env {
    env: ScenarioEnv,
    out: StepOut,
    actions: Vec<u32>,
    spec: EnvSpec,
    yaml: String,
    name: String,
    kind: &'static str,
    arrays: Arrays,
    /// Per slot: whether its rows are non-zero in the arrays.
    live: Vec<bool>,
    /// The PettingZoo adapter's dict of the live agents' ids (see `agents`).
    template: agents::Template,
    /// The layout `render` draws, built at its first call.
    scene: Option<pherl_env::scene::Scene>,
    started: bool,
    closed: bool,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (config, scenario=None, name=None, ego=None))]
    fn new(
        py: Python<'_>,
        config: &Bound<'_, PyAny>,
        scenario: Option<&str>,
        name: Option<String>,
        ego: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let ego = ego
            .map(|e| int_arg("ego", e).and_then(|e| usize_arg("ego", e)))
            .transpose()?;
        let loaded = config::load(config, scenario)?;
        let mut env = pherl_env::make_env(&loaded.cfg).map_err(env_err)?;
        env.set_ego(ego).map_err(env_err)?;
        let spec = env.spec().clone();
        Ok(Env {
            out: StepOut::new(&spec),
            actions: vec![spec.neutral_action; spec.num_slots],
            arrays: Arrays::new(py, &spec, &[]),
            live: vec![false; spec.num_slots],
            template: agents::Template::default(),
            scene: None,
            yaml: to_yaml(&loaded.cfg)?,
            name: name.unwrap_or(loaded.name),
            kind: loaded.cfg.kind().name(),
            spec,
            env,
            started: false,
            closed: false,
        })
    }

    /// Marks the env closed: `reset` and `step` raise afterwards (it holds no threads).
    fn close(&mut self) {
        self.closed = true;
    }

    /// Whether `close()` was called.
    #[getter]
    fn closed(&self) -> bool {
        self.closed
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&mut self, _args: &Bound<'_, pyo3::types::PyTuple>) -> bool {
        self.close();
        false
    }

    /// Starts an episode from `seed` and overwrites the arrays.
    fn reset(slf: &Bound<'_, Self>, py: Python<'_>, seed: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut this = borrow_for_step(slf)?;
        let this = &mut *this;
        let seed = u64_arg("seed", int_arg("seed", seed)?)?;
        if this.closed {
            return Err(closed_err());
        }
        let Env {
            env,
            out,
            arrays,
            spec,
            live,
            ..
        } = this;
        let mut v = arrays.views(py, spec, 1)?;
        py.detach(|| {
            env.reset(seed, out);
            v.write(0, out, true, live, true);
        });
        this.started = true;
        Ok(())
    }

    /// Executes one action per slot (integers, shape `[num_slots]`; inactive slots'
    /// entries are ignored but must be in range) and overwrites the arrays.
    fn step(slf: &Bound<'_, Self>, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut this = borrow_for_step(slf)?;
        let this = &mut *this;
        if this.closed {
            return Err(closed_err());
        }
        if !this.started {
            return Err(PyRuntimeError::new_err("call reset(seed) before step()"));
        }
        if this.out.episode_done {
            return Err(PyRuntimeError::new_err(
                "the episode is over (episode_done); call reset(seed) before stepping again",
            ));
        }
        read_actions(
            actions,
            &[&[this.spec.num_slots]],
            &this.spec,
            &mut this.actions,
        )?;
        this.step_actions(py)
    }

    /// The PettingZoo adapter's step (`pherl._agents.SlotAgents.step`): reads the dict
    /// `actions` (agent id to action; `index`: id to slot), steps, and returns `(obs,
    /// rewards, terms, truncs, infos, agents)` of the step's live set (`ids`: the id of
    /// every slot). `None`, without stepping, when `actions` is not a dict of known ids
    /// to legal integer actions: the Python code then raises its error.
    fn _step_agents<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        ids: &Bound<'py, PyTuple>,
        index: &Bound<'py, PyDict>,
        mask_in_obs: bool,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let mut this = borrow_for_step(slf)?;
        let this = &mut *this;
        if this.closed || !this.started || this.out.episode_done {
            return Ok(None); // `step`, after the Python checks, raises its error
        }
        agents::check_ids(ids, this.spec.num_slots)?;
        if !agents::read_dict(
            actions,
            index,
            &this.out.active,
            this.spec.action_count,
            this.spec.neutral_action,
            &mut this.actions,
        ) {
            return Ok(None);
        }
        this.step_actions(py)?;
        let rows = agents::live_rows(&this.out, true);
        agents::dicts(
            py,
            &this.out,
            ids,
            &rows,
            mask_in_obs,
            true,
            &mut this.template,
        )
        .map(Some)
    }

    /// The PettingZoo adapter's dicts of the last `reset` / `step` (`ids`: the id of
    /// every slot): `(obs, infos, agents)` of the active agents, or with `finished`
    /// `(obs, rewards, terms, truncs, infos, agents)` of the active and just finished.
    fn _agent_dicts<'py>(
        &mut self,
        py: Python<'py>,
        ids: &Bound<'py, PyTuple>,
        mask_in_obs: bool,
        finished: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        if self.closed {
            return Err(closed_err());
        }
        agents::check_ids(ids, self.spec.num_slots)?;
        let rows = agents::live_rows(&self.out, finished);
        agents::dicts(
            py,
            &self.out,
            ids,
            &rows,
            mask_in_obs,
            finished,
            &mut self.template,
        )
    }

    /// Spaces and sizes: a dict (see the stub).
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, &self.spec, &self.env, &self.name, self.kind)
    }

    /// The global state: the pheromone field, one value per zone (a new float32 array
    /// `[state_dim]`, within `spec()["state_low"]` / `["state_high"]`).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let mut buf = vec![0.0; self.env.state_dim()];
        self.env.state(&mut buf);
        PyArray1::from_vec(py, buf)
    }

    /// Trip records of every vehicle of the episode (dict of arrays).
    fn trip_records<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        trips_dict(py, &self.env)
    }

    /// The current state drawn as a new `uint8` array `[height, width, 3]` (see
    /// `render.rs`): lanes, with `field` the pheromone of each zone, active blockages,
    /// vehicles coloured ego / agent / built-in.
    #[pyo3(signature = (width=None, height=None, field=true))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        width: Option<&Bound<'py, PyAny>>,
        height: Option<&Bound<'py, PyAny>>,
        field: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = frame_size(width, height)?;
        let env = &self.env;
        let scene = self
            .scene
            .get_or_insert_with(|| pherl_env::scene::Scene::of(env));
        let px = py.detach(|| render::frame(env, scene, w, h, field));
        Ok(PyArray1::from_vec(py, px).reshape([h, w, 3])?.into_any())
    }

    /// Where `render(width, height)` draws the middle of slot `slot`'s vehicle: `(row,
    /// column)` of that pixel, or `None` while the vehicle is not on the road.
    #[pyo3(signature = (slot, width=None, height=None))]
    fn render_pixel_of(
        &mut self,
        slot: &Bound<'_, PyAny>,
        width: Option<&Bound<'_, PyAny>>,
        height: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Option<(usize, usize)>> {
        let slot = usize_arg("slot", int_arg("slot", slot)?)?;
        let (w, h) = frame_size(width, height)?;
        let env = &self.env;
        let scene = self
            .scene
            .get_or_insert_with(|| pherl_env::scene::Scene::of(env));
        let mut poses = Vec::new();
        scene.vehicle_poses(env, &[], &mut poses);
        let Some(v) = poses.iter().find(|v| v.id as usize == slot) else {
            return Ok(None);
        };
        let c = render::Canvas::fit(w, h, scene.bounds);
        let k = render::car_corners(v);
        let (x, y) = (
            k.iter().map(|p| p[0]).sum::<f64>() / 4.0,
            k.iter().map(|p| p[1]).sum::<f64>() / 4.0,
        );
        let (col, row) = c.to_px(x, y);
        if !(0.0..w as f64).contains(&col) || !(0.0..h as f64).contains(&row) {
            return Ok(None);
        }
        Ok(Some((row as usize, col as usize)))
    }

    /// The ego slot (`Env(..., ego=SLOT)`: the only agent, every other vehicle driven by
    /// the built-in models), or `None`.
    #[getter]
    fn ego(&self) -> Option<usize> {
        self.env.ego()
    }

    /// Counters of the current episode.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, &self.env)
    }

    #[getter]
    fn obs(&self, py: Python<'_>) -> Py<PyArrayDyn<f32>> {
        self.arrays.obs.clone_ref(py)
    }
    #[getter]
    fn action_mask(&self, py: Python<'_>) -> Py<PyArrayDyn<i8>> {
        self.arrays.action_mask.clone_ref(py)
    }
    #[getter]
    fn action_pheromone(&self, py: Python<'_>) -> Py<PyArrayDyn<f32>> {
        self.arrays.action_pheromone.clone_ref(py)
    }
    #[getter]
    fn active(&self, py: Python<'_>) -> Py<PyArrayDyn<bool>> {
        self.arrays.active.clone_ref(py)
    }
    #[getter]
    fn reward(&self, py: Python<'_>) -> Py<PyArrayDyn<f32>> {
        self.arrays.reward.clone_ref(py)
    }
    #[getter]
    fn terminated(&self, py: Python<'_>) -> Py<PyArrayDyn<bool>> {
        self.arrays.terminated.clone_ref(py)
    }
    #[getter]
    fn truncated(&self, py: Python<'_>) -> Py<PyArrayDyn<bool>> {
        self.arrays.truncated.clone_ref(py)
    }
    /// Whether the episode is over (`reset` before stepping again).
    #[getter]
    fn episode_done(&self) -> bool {
        self.out.episode_done
    }
    /// Steps executed since the last reset.
    #[getter]
    fn step_count(&self) -> u32 {
        self.out.step
    }
    #[getter]
    fn num_slots(&self) -> usize {
        self.spec.num_slots
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.spec.observation.dim()
    }
    #[getter]
    fn action_count(&self) -> usize {
        self.spec.action_count
    }
    #[getter]
    fn neutral_action(&self) -> u32 {
        self.spec.neutral_action
    }
    #[getter]
    fn num_zones(&self) -> usize {
        self.env.zones().len()
    }
    /// The agents' name prefix: the reproduce plan's name, else the scenario kind.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }
    /// `highway`, `intersection` or `grid`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }
    /// The scenario section as YAML (what pickling rebuilds the env from).
    #[getter]
    fn config_yaml(&self) -> &str {
        &self.yaml
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.borrow();
        let args = (me.yaml.clone(), py.None(), me.name.clone(), me.env.ego()).into_pyobject(py)?;
        PyTuple::new(py, [slf.get_type().into_any(), args.into_any()])
    }

    fn __repr__(&self) -> String {
        format!(
            "pherl.Env(name={:?}, kind={}, slots={}, obs_dim={}, actions={:?})",
            self.name,
            self.kind,
            self.spec.num_slots,
            self.spec.observation.dim(),
            self.spec.action_names
        )
    }
}

impl Env {
    /// Steps with the actions read into `self.actions` and overwrites the arrays (the
    /// GIL released while the env steps): `step`'s and `_step_agents`' common part.
    fn step_actions(&mut self, py: Python<'_>) -> PyResult<()> {
        let Env {
            env,
            out,
            arrays,
            spec,
            actions,
            live,
            ..
        } = self;
        let mut v = arrays.views(py, spec, 1)?;
        py.detach(|| {
            env.step(actions, out);
            v.write(0, out, false, live, false);
        });
        Ok(())
    }
}

/// Runs the `pherl` command line `args` (the program name first) as the `pherl` binary
/// does, without the GIL, and returns its exit status (see `pherl::run`).
#[pyfunction]
fn cli(py: Python<'_>, args: Vec<String>) -> u8 {
    py.detach(|| pherl::run(args))
}

/// Seed of episode `episode` of copy `index` under `base_seed` (what `VecEnv` uses).
#[pyfunction]
fn episode_seed(
    base_seed: &Bound<'_, PyAny>,
    index: &Bound<'_, PyAny>,
    episode: &Bound<'_, PyAny>,
) -> PyResult<u64> {
    Ok(pherl_env::episode_seed(
        u64_arg("base_seed", int_arg("base_seed", base_seed)?)?,
        usize_arg("index", int_arg("index", index)?)?,
        u64_arg("episode", int_arg("episode", episode)?)?,
    ))
}

#[pymodule]
fn _pherl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_class::<signals::SignalsEnv>()?;
    m.add_function(wrap_pyfunction!(signals::is_signals_config, m)?)?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(cli, m)?)?;
    m.add_function(wrap_pyfunction!(record::record, m)?)?;
    m.add_function(wrap_pyfunction!(record::replay_html, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_run_cell, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_summarize, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_cell_record, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

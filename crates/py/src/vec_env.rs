//! `VecEnv`: K copies of a scenario stepped in parallel on Rust threads, with next-step
//! auto-reset, over one set of preallocated NumPy arrays.

use super::*;

/// K copies of a scenario stepped in parallel, with next-step auto-reset.
#[pyclass(module = "pherl._pherl", name = "VecEnv")]
pub struct VecEnv {
    venv: pherl_env::VecEnv<ScenarioEnv>,
    cfg: ScenarioConfig,
    kind: &'static str,
    copies: usize,
    threads_arg: usize,
    threads: usize,
    seed: u64,
    actions: Vec<u32>,
    spec: EnvSpec,
    yaml: String,
    name: String,
    arrays: Arrays,
    /// Per copy and slot: whether its rows are non-zero in the arrays.
    live: Vec<bool>,
    started: bool,
    closed: bool,
}

fn resolve_threads(threads: usize, copies: usize) -> usize {
    let t = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    t.clamp(1, copies.max(1))
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (config, copies, threads=None, seed=None, scenario=None, name=None))]
    fn new(
        py: Python<'_>,
        config: &Bound<'_, PyAny>,
        copies: &Bound<'_, PyAny>,
        threads: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        scenario: Option<&str>,
        name: Option<String>,
    ) -> PyResult<Self> {
        let copies = int_arg("copies", copies)?;
        let threads = threads.map_or(Ok(0), |t| int_arg("threads", t))?;
        let seed = seed.map_or(Ok(0), |s| int_arg("seed", s))?;
        if !(1..=4096).contains(&copies) {
            return Err(PyValueError::new_err(format!(
                "copies must be in 1..=4096, got {copies}"
            )));
        }
        if !(0..=1024).contains(&threads) {
            return Err(PyValueError::new_err(format!(
                "threads must be in 0..=1024 (0: one per core, at most one per copy), got {threads}"
            )));
        }
        let (copies, threads, seed) = (copies as usize, threads as usize, u64_arg("seed", seed)?);
        let loaded = config::load(config, scenario)?;
        let nthreads = resolve_threads(threads, copies);
        let venv = pherl_env::make_vec_env(&loaded.cfg, copies, seed, nthreads).map_err(env_err)?;
        let spec = venv.spec().clone();
        let kind = loaded.cfg.kind().name();
        Ok(VecEnv {
            actions: vec![spec.neutral_action; spec.num_slots * copies],
            arrays: Arrays::new(py, &spec, &[copies]),
            live: vec![false; spec.num_slots * copies],
            yaml: to_yaml(&loaded.cfg)?,
            name: name.unwrap_or(loaded.name),
            cfg: loaded.cfg,
            kind,
            copies,
            threads_arg: threads,
            threads: nthreads,
            seed,
            spec,
            venv,
            started: false,
            closed: false,
        })
    }

    /// Resets every copy. With `seed`, the base seed becomes `seed` and the episode
    /// counters restart (copy `i`'s episode `e` runs on `episode_seed(seed, i, e)`);
    /// without, every copy starts its next episode under the current base seed.
    #[pyo3(signature = (seed=None))]
    fn reset(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let seed = seed
            .map(|s| int_arg("seed", s).and_then(|s| u64_arg("seed", s)))
            .transpose()?;
        let mut this = borrow_for_step(slf)?;
        let this = &mut *this;
        if this.closed {
            return Err(closed_err());
        }
        if let Some(s) = seed {
            this.venv = pherl_env::make_vec_env(&this.cfg, this.copies, s, this.threads)
                .map_err(env_err)?;
            this.seed = s;
        }
        let VecEnv {
            venv,
            arrays,
            spec,
            copies,
            live,
            ..
        } = this;
        let mut v = arrays.views(py, spec, *copies)?;
        let s = spec.num_slots;
        py.detach(|| {
            venv.reset();
            for (i, o) in venv.outs().iter().enumerate() {
                v.write(i, o, true, &mut live[i * s..(i + 1) * s], true);
            }
        });
        this.started = true;
        Ok(())
    }

    /// Steps every copy with its row of `actions` (integers, shape `[K, num_slots]` or
    /// `[K * num_slots]`); a copy whose episode ended in the previous step is reset
    /// instead (its actions ignored, `just_reset[i]` true).
    fn step(slf: &Bound<'_, Self>, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut this = borrow_for_step(slf)?;
        let this = &mut *this;
        if this.closed {
            return Err(closed_err());
        }
        if !this.started {
            return Err(PyRuntimeError::new_err("call reset() before step()"));
        }
        let s = this.spec.num_slots;
        read_actions(
            actions,
            &[&[this.copies, s], &[this.copies * s]],
            &this.spec,
            &mut this.actions,
        )?;
        let VecEnv {
            venv,
            arrays,
            spec,
            copies,
            actions,
            live,
            ..
        } = this;
        let mut v = arrays.views(py, spec, *copies)?;
        py.detach(|| {
            venv.step(actions);
            for (i, o) in venv.outs().iter().enumerate() {
                let jr = venv.just_reset(i);
                v.write(i, o, jr, &mut live[i * s..(i + 1) * s], jr);
            }
        });
        Ok(())
    }

    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = spec_dict(py, &self.spec, &self.venv.envs()[0], &self.name, self.kind)?;
        d.set_item("copies", self.copies)?;
        d.set_item("threads", self.threads)?;
        Ok(d)
    }

    /// The global state of every copy (the pheromone field): a new float32 array
    /// `[K, state_dim]`; a copy whose episode just ended gives its final state.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.venv.state_dim();
        let mut buf = vec![0.0; n * self.copies];
        self.venv.batched_state(&mut buf);
        PyArray1::from_vec(py, buf)
            .reshape([self.copies, n])
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Trip records of copy `copy`'s current episode.
    fn trip_records<'py>(
        &self,
        py: Python<'py>,
        copy: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        trips_dict(py, self.copy(copy)?)
    }

    /// Counters of copy `copy`'s current episode.
    fn stats<'py>(&self, py: Python<'py>, copy: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, self.copy(copy)?)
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
    #[getter]
    fn episode_done(&self, py: Python<'_>) -> Py<PyArrayDyn<bool>> {
        self.arrays.episode_done.clone_ref(py)
    }
    #[getter]
    fn just_reset(&self, py: Python<'_>) -> Py<PyArrayDyn<bool>> {
        self.arrays.just_reset.clone_ref(py)
    }
    #[getter]
    fn step_count(&self, py: Python<'_>) -> Py<PyArrayDyn<u32>> {
        self.arrays.step_count.clone_ref(py)
    }
    #[getter]
    fn copies(&self) -> usize {
        self.copies
    }
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Ends the helper threads (joined here) and marks the env closed: `reset` and `step`
    /// raise afterwards. Also on leaving a `with` block.
    fn close(&mut self, py: Python<'_>) {
        let venv = &mut self.venv;
        py.detach(|| venv.stop_threads());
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
    fn __exit__(&mut self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> bool {
        self.close(py);
        false
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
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
        self.venv.envs()[0].zones().len()
    }
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }
    #[getter]
    fn config_yaml(&self) -> &str {
        &self.yaml
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.borrow();
        let args = (
            me.yaml.clone(),
            me.copies,
            me.threads_arg,
            me.seed,
            py.None(),
            me.name.clone(),
        )
            .into_pyobject(py)?;
        PyTuple::new(py, [slf.get_type().into_any(), args.into_any()])
    }

    fn __repr__(&self) -> String {
        format!(
            "pherl.VecEnv(name={:?}, kind={}, copies={}, threads={}, slots={}, obs_dim={}, actions={:?})",
            self.name,
            self.kind,
            self.copies,
            self.threads,
            self.spec.num_slots,
            self.spec.observation.dim(),
            self.spec.action_names
        )
    }
}

impl VecEnv {
    fn copy(&self, i: &Bound<'_, PyAny>) -> PyResult<&ScenarioEnv> {
        let i = int_arg("copy", i)?;
        usize::try_from(i)
            .ok()
            .and_then(|i| self.venv.envs().get(i))
            .ok_or_else(|| {
                PyIndexError::new_err(format!("copy {i} out of range 0..{}", self.copies))
            })
    }
}

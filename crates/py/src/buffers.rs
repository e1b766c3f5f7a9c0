//! The preallocated NumPy arrays that Rust overwrites after every `reset` / `step`, and
//! the checked reading of an actions array.

use numpy::{
    Element, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pherl_env::{EnvSpec, StepOut};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;

/// The output arrays of an `Env` (`lead = []`) or a `VecEnv` (`lead = [K]`).
pub struct Arrays {
    pub obs: Py<PyArrayDyn<f32>>,
    pub action_mask: Py<PyArrayDyn<i8>>,
    pub action_pheromone: Py<PyArrayDyn<f32>>,
    pub active: Py<PyArrayDyn<bool>>,
    pub reward: Py<PyArrayDyn<f32>>,
    pub terminated: Py<PyArrayDyn<bool>>,
    pub truncated: Py<PyArrayDyn<bool>>,
    pub episode_done: Py<PyArrayDyn<bool>>,
    pub just_reset: Py<PyArrayDyn<bool>>,
    pub step_count: Py<PyArrayDyn<u32>>,
}

fn zeros<T: Element>(py: Python<'_>, lead: &[usize], rest: &[usize]) -> Py<PyArrayDyn<T>> {
    let dims: Vec<usize> = lead.iter().chain(rest).copied().collect();
    PyArrayDyn::<T>::zeros(py, dims, false).unbind()
}

impl Arrays {
    pub fn new(py: Python<'_>, spec: &EnvSpec, lead: &[usize]) -> Self {
        let (s, d, a) = (spec.num_slots, spec.observation.dim(), spec.action_count);
        Arrays {
            obs: zeros(py, lead, &[s, d]),
            action_mask: zeros(py, lead, &[s, a]),
            action_pheromone: zeros(py, lead, &[s, a]),
            active: zeros(py, lead, &[s]),
            reward: zeros(py, lead, &[s]),
            terminated: zeros(py, lead, &[s]),
            truncated: zeros(py, lead, &[s]),
            episode_done: zeros(py, lead, &[]),
            just_reset: zeros(py, lead, &[]),
            step_count: zeros(py, lead, &[]),
        }
    }
}

/// Mutable views of every array, borrowed for one write.
pub struct Views<'a> {
    obs: &'a mut [f32],
    action_mask: &'a mut [i8],
    action_pheromone: &'a mut [f32],
    active: &'a mut [bool],
    reward: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    episode_done: &'a mut [bool],
    just_reset: &'a mut [bool],
    step_count: &'a mut [u32],
}

/// The NumPy borrows behind [`Views`] (kept alive while the views are used).
pub struct Guards<'py> {
    obs: numpy::PyReadwriteArrayDyn<'py, f32>,
    action_mask: numpy::PyReadwriteArrayDyn<'py, i8>,
    action_pheromone: numpy::PyReadwriteArrayDyn<'py, f32>,
    active: numpy::PyReadwriteArrayDyn<'py, bool>,
    reward: numpy::PyReadwriteArrayDyn<'py, f32>,
    terminated: numpy::PyReadwriteArrayDyn<'py, bool>,
    truncated: numpy::PyReadwriteArrayDyn<'py, bool>,
    episode_done: numpy::PyReadwriteArrayDyn<'py, bool>,
    just_reset: numpy::PyReadwriteArrayDyn<'py, bool>,
    step_count: numpy::PyReadwriteArrayDyn<'py, u32>,
}

fn borrow<'py, T: Element>(
    py: Python<'py>,
    a: &Py<PyArrayDyn<T>>,
    what: &str,
) -> PyResult<numpy::PyReadwriteArrayDyn<'py, T>> {
    a.bind(py).try_readwrite().map_err(|e| {
        PyRuntimeError::new_err(format!(
            "cannot write the `{what}` array ({e}); was it made read-only or is it borrowed?"
        ))
    })
}

fn slice<'a, T: Element>(
    g: &'a mut numpy::PyReadwriteArrayDyn<'_, T>,
    len: usize,
    what: &str,
) -> PyResult<&'a mut [T]> {
    match g.as_slice_mut() {
        Ok(s) if s.len() == len => Ok(s),
        _ => Err(PyRuntimeError::new_err(format!(
            "the `{what}` array was changed (reshaped or retyped in place); it must stay as \
             the env made it"
        ))),
    }
}

impl Arrays {
    pub fn borrow<'py>(&self, py: Python<'py>) -> PyResult<Guards<'py>> {
        Ok(Guards {
            obs: borrow(py, &self.obs, "obs")?,
            action_mask: borrow(py, &self.action_mask, "action_mask")?,
            action_pheromone: borrow(py, &self.action_pheromone, "action_pheromone")?,
            active: borrow(py, &self.active, "active")?,
            reward: borrow(py, &self.reward, "reward")?,
            terminated: borrow(py, &self.terminated, "terminated")?,
            truncated: borrow(py, &self.truncated, "truncated")?,
            episode_done: borrow(py, &self.episode_done, "episode_done")?,
            just_reset: borrow(py, &self.just_reset, "just_reset")?,
            step_count: borrow(py, &self.step_count, "step_count")?,
        })
    }
}

impl<'py> Guards<'py> {
    /// Views for `copies` copies of `spec`.
    pub fn views(&mut self, spec: &EnvSpec, copies: usize) -> PyResult<Views<'_>> {
        let s = spec.num_slots * copies;
        let d = spec.observation.dim();
        let a = spec.action_count;
        Ok(Views {
            obs: slice(&mut self.obs, s * d, "obs")?,
            action_mask: slice(&mut self.action_mask, s * a, "action_mask")?,
            action_pheromone: slice(&mut self.action_pheromone, s * a, "action_pheromone")?,
            active: slice(&mut self.active, s, "active")?,
            reward: slice(&mut self.reward, s, "reward")?,
            terminated: slice(&mut self.terminated, s, "terminated")?,
            truncated: slice(&mut self.truncated, s, "truncated")?,
            episode_done: slice(&mut self.episode_done, copies, "episode_done")?,
            just_reset: slice(&mut self.just_reset, copies, "just_reset")?,
            step_count: slice(&mut self.step_count, copies, "step_count")?,
        })
    }
}

impl Views<'_> {
    /// Writes copy `i`'s output (every array's block `i`).
    pub fn write(&mut self, i: usize, out: &StepOut, just_reset: bool) {
        let s = out.active.len();
        let d = out.obs.len() / s.max(1);
        let a = out.action_mask.len() / s.max(1);
        self.obs[i * s * d..(i + 1) * s * d].copy_from_slice(&out.obs);
        for (m, &b) in self.action_mask[i * s * a..(i + 1) * s * a]
            .iter_mut()
            .zip(&out.action_mask)
        {
            *m = i8::from(b);
        }
        self.action_pheromone[i * s * a..(i + 1) * s * a].copy_from_slice(&out.action_pheromone);
        self.active[i * s..(i + 1) * s].copy_from_slice(&out.active);
        self.reward[i * s..(i + 1) * s].copy_from_slice(&out.reward);
        self.terminated[i * s..(i + 1) * s].copy_from_slice(&out.terminated);
        self.truncated[i * s..(i + 1) * s].copy_from_slice(&out.truncated);
        self.episode_done[i] = out.episode_done;
        self.just_reset[i] = just_reset;
        self.step_count[i] = out.step;
    }
}

/// Reads `obj` (any integer array-like of one of `shapes`) into `buf`, checking every
/// entry against `0..action_count`. `slots` is the number of slots per copy (for the
/// error message's copy/slot position).
pub fn read_actions(
    obj: &Bound<'_, PyAny>,
    shapes: &[Vec<usize>],
    spec: &EnvSpec,
    buf: &mut [u32],
) -> PyResult<()> {
    let py = obj.py();
    let arr = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let np = py.import("numpy")?;
            let a = np.call_method1("asarray", (obj,))?;
            a.cast_into::<PyUntypedArray>()
                .map_err(|_| PyTypeError::new_err("actions: numpy.asarray did not give an array"))?
        }
    };
    let dtype = arr.dtype();
    let kind = dtype.kind();
    if kind != b'i' && kind != b'u' {
        return Err(PyTypeError::new_err(format!(
            "actions must be an integer array (any integer dtype), got dtype {}",
            dtype
                .str()
                .map_or_else(|_| "?".to_string(), |s| s.to_string())
        )));
    }
    if !shapes.iter().any(|s| s.as_slice() == arr.shape()) {
        let want = shapes
            .iter()
            .map(|s| format!("{s:?}"))
            .collect::<Vec<_>>()
            .join(" or ");
        return Err(PyValueError::new_err(format!(
            "actions must have shape {want} (one per slot), got {:?}",
            arr.shape()
        )));
    }
    let n = spec.action_count as i64;
    let slots = spec.num_slots.max(1);
    let bad = |j: usize, v: i64| {
        let names = spec.action_names.join(", ");
        PyValueError::new_err(format!(
            "action {v} of copy {} slot {} is out of range: actions are 0..{} ({names}); \
             give inactive slots the neutral action {}",
            j / slots,
            j % slots,
            n,
            spec.neutral_action
        ))
    };
    if dtype.is_equiv_to(&numpy::dtype::<u32>(py)) {
        let a = arr.cast::<PyArrayDyn<u32>>()?.readonly();
        for (j, (b, &v)) in buf.iter_mut().zip(a.as_array().iter()).enumerate() {
            if i64::from(v) >= n {
                return Err(bad(j, i64::from(v)));
            }
            *b = v;
        }
        return Ok(());
    }
    let a64 = if dtype.is_equiv_to(&numpy::dtype::<i64>(py)) {
        arr.clone().into_any()
    } else {
        arr.call_method1("astype", ("int64",))?
    };
    let a = a64.cast::<PyArrayDyn<i64>>()?.readonly();
    for (j, (b, &v)) in buf.iter_mut().zip(a.as_array().iter()).enumerate() {
        if v < 0 || v >= n {
            return Err(bad(j, v));
        }
        *b = v as u32;
    }
    Ok(())
}

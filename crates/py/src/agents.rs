//! The per-agent dicts of the PettingZoo adapter (`python/pherl/_agents.py`), built in
//! one pass over the env's `StepOut`.
//!
//! Built in Python, a step's dicts cost about ten times the step itself (a fancy-indexed
//! copy per array, a view, a dict entry and an info dict per agent, each through the
//! interpreter). Here the actions dict is read and the step's dicts are made without
//! the interpreter: one fresh array per output (observations, masks, pheromone levels)
//! holds the step's live rows, and each agent gets row views of it. The arrays are new
//! every step and never written afterwards, so what a caller keeps stays as it was (the
//! same as NumPy's fancy indexing gave before).

use numpy::ndarray::Array2;
use numpy::{Element, IntoPyArray};
use pherl_env::StepOut;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple};

/// The slots of `out` that belong in this step's dicts: the active ones, and with
/// `finished` also those that terminated or were truncated in it.
pub fn live_rows(out: &StepOut, finished: bool) -> Vec<usize> {
    (0..out.active.len())
        .filter(|&s| out.active[s] || (finished && (out.terminated[s] || out.truncated[s])))
        .collect()
}

/// A fresh `[rows.len(), width]` array of the rows `rows` of `data` (row-major,
/// `width` per row), cast with `f`.
fn gather<'py, T: Element, U: Copy>(
    py: Python<'py>,
    data: &[U],
    width: usize,
    rows: &[usize],
    f: impl Fn(U) -> T,
) -> Bound<'py, PyAny> {
    let mut v = Vec::with_capacity(rows.len() * width);
    for &s in rows {
        v.extend(data[s * width..(s + 1) * width].iter().map(|&x| f(x)));
    }
    let a = Array2::from_shape_vec((rows.len(), width), v).expect("rows × width elements");
    a.into_pyarray(py).into_any()
}

/// Row `i` of the 2-D array `a`, a view (NumPy's own `a[i]`).
fn row<'py>(a: &Bound<'py, PyAny>, i: usize) -> PyResult<Bound<'py, PyAny>> {
    // SAFETY: `a` is a live object; `PySequence_GetItem` returns a new reference or
    // NULL with an exception set, which `from_owned_ptr_or_err` takes over.
    unsafe {
        Bound::from_owned_ptr_or_err(
            a.py(),
            pyo3::ffi::PySequence_GetItem(a.as_ptr(), i as pyo3::ffi::Py_ssize_t),
        )
    }
}

/// The id of slot `s` (`ids` holds one `str` per slot).
fn id_of<'py>(ids: &Bound<'py, PyTuple>, s: usize) -> PyResult<Bound<'py, PyAny>> {
    ids.get_item(s)
}

/// Checks that `ids` has one entry per slot.
pub fn check_ids(ids: &Bound<'_, PyTuple>, num_slots: usize) -> PyResult<()> {
    if ids.len() != num_slots {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "ids must hold one agent id per slot ({num_slots}), got {}",
            ids.len()
        )));
    }
    Ok(())
}

/// The last step's live rows and a dict of their ids (each to `False`), kept between
/// steps: the live set changes only when an agent appears or finishes, and every dict
/// of a step is a copy of it (`PyDict_Copy` clones its table, no insertion or resize),
/// whose values are then replaced.
#[derive(Default)]
pub struct Template {
    ids: Option<Py<PyTuple>>,
    rows: Vec<usize>,
    keys: Option<Py<PyDict>>,
}

impl Template {
    fn get<'py>(
        &mut self,
        ids: &Bound<'py, PyTuple>,
        rows: &[usize],
    ) -> PyResult<Bound<'py, PyDict>> {
        let py = ids.py();
        let same_ids = self.ids.as_ref().is_some_and(|t| t.is(ids));
        if let (true, Some(keys)) = (same_ids && self.rows == rows, &self.keys) {
            return Ok(keys.bind(py).clone());
        }
        let keys = PyDict::new(py);
        for &slot in rows {
            keys.set_item(ids.get_item(slot)?, false)?;
        }
        self.ids = Some(ids.clone().unbind());
        self.rows.clear();
        self.rows.extend_from_slice(rows);
        self.keys = Some(keys.clone().unbind());
        Ok(keys)
    }
}

/// The dicts of the agents in `rows`: `(obs, infos)`, and with `rewards` also the
/// rewards, terminations and truncations, as `(obs, rewards, terms, truncs, infos)`.
/// The last element of the tuple is always the list of active agents (`agents`).
pub fn dicts<'py>(
    py: Python<'py>,
    out: &StepOut,
    ids: &Bound<'py, PyTuple>,
    rows: &[usize],
    mask_in_obs: bool,
    rewards: bool,
    template: &mut Template,
) -> PyResult<Bound<'py, PyTuple>> {
    let s = out.active.len();
    let d = out.obs.len() / s.max(1);
    let a = out.action_mask.len() / s.max(1);
    let obs_a = gather::<f32, f32>(py, &out.obs, d, rows, |x| x);
    let mask_a = gather::<i8, bool>(py, &out.action_mask, a, rows, i8::from);
    let aph_a = gather::<f32, f32>(py, &out.action_pheromone, a, rows, |x| x);
    let k_mask = pyo3::intern!(py, "action_mask");
    let k_aph = pyo3::intern!(py, "action_pheromone");
    let k_obs = pyo3::intern!(py, "observation");
    let keys = template.get(ids, rows)?;
    let obs = keys.copy()?;
    let infos = keys.copy()?;
    let info_keys = PyDict::new(py);
    info_keys.set_item(k_mask, py.None())?;
    info_keys.set_item(k_aph, py.None())?;
    let obs_keys = PyDict::new(py);
    obs_keys.set_item(k_obs, py.None())?;
    obs_keys.set_item(k_mask, py.None())?;
    let (rew, terms, truncs) = if rewards {
        (keys.copy()?, keys.copy()?, keys.copy()?)
    } else {
        (PyDict::new(py), PyDict::new(py), PyDict::new(py))
    };
    let one = PyBool::new(py, true);
    for (i, &slot) in rows.iter().enumerate() {
        let id = id_of(ids, slot)?;
        let o = row(&obs_a, i)?;
        let m = row(&mask_a, i)?;
        if mask_in_obs {
            let od = obs_keys.copy()?;
            od.set_item(k_obs, o)?;
            od.set_item(k_mask, &m)?;
            obs.set_item(&id, od)?;
        } else {
            obs.set_item(&id, o)?;
        }
        let info = info_keys.copy()?;
        info.set_item(k_mask, m)?;
        info.set_item(k_aph, row(&aph_a, i)?)?;
        infos.set_item(&id, info)?;
        if rewards {
            rew.set_item(&id, PyFloat::new(py, f64::from(out.reward[slot])))?;
            if out.terminated[slot] {
                terms.set_item(&id, one)?;
            }
            if out.truncated[slot] {
                truncs.set_item(&id, one)?;
            }
        }
    }
    let agents = PyList::empty(py);
    for slot in (0..s).filter(|&j| out.active[j]) {
        agents.append(id_of(ids, slot)?)?;
    }
    if rewards {
        PyTuple::new(
            py,
            [
                obs.into_any(),
                rew.into_any(),
                terms.into_any(),
                truncs.into_any(),
                infos.into_any(),
                agents.into_any(),
            ],
        )
    } else {
        PyTuple::new(py, [obs.into_any(), infos.into_any(), agents.into_any()])
    }
}

/// Reads a dict of agent id to action into `actions` (`neutral` for every slot without
/// one), the way `SlotAgents.step` does: an id must be in `index` (id to slot), an
/// action of a slot that is not `live` is ignored, one of a live slot must be an integer
/// in `0..count`. `false` (nothing else done) when any entry is not so, or `actions` is
/// not exactly a `dict`: the Python code then reads it again and raises its error.
pub fn read_dict(
    actions: &Bound<'_, PyAny>,
    index: &Bound<'_, PyDict>,
    live: &[bool],
    count: usize,
    neutral: u32,
    out: &mut [u32],
) -> bool {
    let Ok(actions) = actions.cast_exact::<PyDict>() else {
        return false;
    };
    out.fill(neutral);
    for (k, v) in actions.iter() {
        if !k.is_exact_instance_of::<PyString>() {
            return false;
        }
        let Ok(Some(slot)) = index.get_item(&k) else {
            return false;
        };
        let Ok(slot) = slot.extract::<usize>() else {
            return false;
        };
        if slot >= live.len() || slot >= out.len() {
            return false;
        }
        if !live[slot] {
            continue;
        }
        // operator.index(v), as the Python code does (ints, bools, NumPy integers)
        // SAFETY: `v` is live; a new reference or NULL with an exception set, which
        // `from_owned_ptr_or_err` takes over (and clears here).
        let Ok(v) = (unsafe {
            Bound::from_owned_ptr_or_err(v.py(), pyo3::ffi::PyNumber_Index(v.as_ptr()))
        }) else {
            return false;
        };
        match v.extract::<i64>() {
            Ok(x) if x >= 0 && (x as u64) < count as u64 => out[slot] = x as u32,
            _ => return false,
        }
    }
    true
}

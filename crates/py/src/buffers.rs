//! The preallocated NumPy arrays that Rust overwrites after every `reset` / `step`, and
//! the checked reading of an actions array.
//!
//! The arrays are read-only to Python (the contract: they are outputs, overwritten by
//! the next step; copy what you keep or change), so Rust can write only what changed:
//! the rows of slots that are live in this step and the rows that were live in the
//! previous one (zeroed). Every other row is zero in pherl's `StepOut` and stays zero.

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

/// A zero array of shape `lead ++ rest`, read-only to Python.
fn zeros<T: Element>(py: Python<'_>, lead: &[usize], rest: &[usize]) -> Py<PyArrayDyn<T>> {
    let dims: Vec<usize> = lead.iter().chain(rest).copied().collect();
    let a = PyArrayDyn::<T>::zeros(py, dims, false);
    // SAFETY: a fresh array we own; clearing its write flag (what `setflags(write=False)`
    // does). Rust writes through `slice` below, which does not consult the flag.
    unsafe {
        (*numpy::npyffi::_PyArray_GET_ITEM_DATA(a.as_array_ptr())).flags &=
            !numpy::npyffi::NPY_ARRAY_WRITEABLE;
    }
    a.unbind()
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

/// Mutable views of every array, for one write.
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

/// The data of one of the env's own arrays as a mutable slice of `len` elements.
///
/// Not through rust-numpy's borrow tracking, which costs about as much per step as a
/// small scenario's whole step: the arrays belong to the env, are read-only to Python,
/// and only this crate writes them, only while it holds `&mut` of the env (so never twice
/// at once). What Python could still change in place is checked: contiguity and the
/// element count (a reshape or retype in place).
#[allow(clippy::mut_from_ref)] // the data is the NumPy array's, not the `Py` handle's
fn slice<'a, T: Element>(
    py: Python<'_>,
    a: &'a Py<PyArrayDyn<T>>,
    len: usize,
    what: &str,
) -> PyResult<&'a mut [T]> {
    let b = a.bind_borrowed(py);
    // SAFETY: see above; the slice lives no longer than our reference to the array, and
    // Rust holds no other reference into its data while it is used.
    match unsafe { b.as_slice_mut() } {
        Ok(s) if s.len() == len => Ok(unsafe { &mut *(s as *mut [T]) }),
        _ => Err(PyRuntimeError::new_err(format!(
            "cannot write the `{what}` array: it was changed (reshaped or retyped in \
             place); it must stay as the env made it"
        ))),
    }
}

impl Arrays {
    /// Views for `copies` copies of `spec`.
    pub fn views(&self, py: Python<'_>, spec: &EnvSpec, copies: usize) -> PyResult<Views<'_>> {
        let s = spec.num_slots * copies;
        let d = spec.observation.dim();
        let a = spec.action_count;
        Ok(Views {
            obs: slice(py, &self.obs, s * d, "obs")?,
            action_mask: slice(py, &self.action_mask, s * a, "action_mask")?,
            action_pheromone: slice(py, &self.action_pheromone, s * a, "action_pheromone")?,
            active: slice(py, &self.active, s, "active")?,
            reward: slice(py, &self.reward, s, "reward")?,
            terminated: slice(py, &self.terminated, s, "terminated")?,
            truncated: slice(py, &self.truncated, s, "truncated")?,
            episode_done: slice(py, &self.episode_done, copies, "episode_done")?,
            just_reset: slice(py, &self.just_reset, copies, "just_reset")?,
            step_count: slice(py, &self.step_count, copies, "step_count")?,
        })
    }
}

impl Views<'_> {
    /// Writes copy `i`'s output (every array's block `i`). `live` holds, per slot of
    /// the copy, whether its rows are non-zero in the arrays (updated here); with `full`
    /// every row is written (after a reset).
    pub fn write(
        &mut self,
        i: usize,
        out: &StepOut,
        just_reset: bool,
        live: &mut [bool],
        full: bool,
    ) {
        let s = out.active.len();
        let d = out.obs.len() / s.max(1);
        let a = out.action_mask.len() / s.max(1);
        let obs = &mut self.obs[i * s * d..(i + 1) * s * d];
        let mask = &mut self.action_mask[i * s * a..(i + 1) * s * a];
        let aph = &mut self.action_pheromone[i * s * a..(i + 1) * s * a];
        // Slots in blocks of 8: a block where no slot is live now or was live at the last
        // step is skipped with four word tests (an episode's live slots are few and
        // clustered: vehicles get slots in insertion order).
        let mut j0 = 0;
        while j0 < s {
            let j1 = (j0 + 8).min(s);
            let busy = full
                || any_set(&out.active[j0..j1])
                || any_set(&out.terminated[j0..j1])
                || any_set(&out.truncated[j0..j1])
                || any_set(&live[j0..j1]);
            if busy {
                for j in j0..j1 {
                    let now = out.active[j] || out.terminated[j] || out.truncated[j];
                    if now || live[j] || full {
                        // rows of slots that are not live are zero in `out`
                        obs[j * d..(j + 1) * d].copy_from_slice(&out.obs[j * d..(j + 1) * d]);
                        for (m, &b) in mask[j * a..(j + 1) * a]
                            .iter_mut()
                            .zip(&out.action_mask[j * a..(j + 1) * a])
                        {
                            *m = i8::from(b);
                        }
                        aph[j * a..(j + 1) * a]
                            .copy_from_slice(&out.action_pheromone[j * a..(j + 1) * a]);
                    }
                    live[j] = now;
                }
            }
            j0 = j1;
        }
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
/// Whether any of (at most 8) flags is set, as one word test.
#[inline]
fn any_set(flags: &[bool]) -> bool {
    debug_assert!(flags.len() <= 8);
    let mut word = [0u8; 8];
    for (w, &f) in word.iter_mut().zip(flags) {
        *w = u8::from(f);
    }
    u64::from_ne_bytes(word) != 0
}

pub fn read_actions(
    obj: &Bound<'_, PyAny>,
    shapes: &[&[usize]],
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
    if !shapes.iter().any(|s| *s == arr.shape()) {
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
    if arr.is_contiguous() && dtype.is_equiv_to(&numpy::dtype::<u32>(py)) {
        let a = arr.cast::<PyArrayDyn<u32>>()?;
        // SAFETY: read while holding the GIL, into our own buffer, before anything else
        // runs; nothing in Rust writes this array.
        let src = unsafe { a.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
        for (j, (b, &v)) in buf.iter_mut().zip(src).enumerate() {
            if i64::from(v) >= n {
                return Err(bad(j, i64::from(v)));
            }
            *b = v;
        }
        return Ok(());
    }
    let a64 = if arr.is_contiguous() && dtype.is_equiv_to(&numpy::dtype::<i64>(py)) {
        arr.clone().into_any()
    } else {
        py.import("numpy")?
            .call_method1("ascontiguousarray", (&arr, "int64"))?
    };
    let a = a64.cast::<PyArrayDyn<i64>>()?;
    // SAFETY: as above.
    let src = unsafe { a.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    for (j, (b, &v)) in buf.iter_mut().zip(src).enumerate() {
        if v < 0 || v >= n {
            return Err(bad(j, v));
        }
        *b = v as u32;
    }
    Ok(())
}

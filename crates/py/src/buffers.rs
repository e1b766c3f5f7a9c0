//! The preallocated NumPy arrays that Rust overwrites after every `reset` / `step`, and
//! the checked reading of an actions array.
//!
//! The arrays are read-only to Python (the contract: they are outputs, overwritten by
//! the next step; copy what you keep or change), so Rust can write only what changed:
//! the rows of slots that are live in this step and the rows that were live in the
//! previous one (zeroed). Every other row is zero in pherl's `StepOut` and stays zero.

use numpy::{
    Element, PyArrayDescrMethods, PyArrayDyn, PyUntypedArray, PyUntypedArrayMethods, npyffi,
};
use pherl_env::{EnvSpec, StepOut};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::IntoPyDict;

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
/// at once). What Python could still change in place is checked, from the array's own
/// fields every call (a few loads): contiguity and the element count (a reshape or
/// retype in place; `resize`, which can move the data, changes the count or is refused
/// by NumPy while the env holds a reference).
#[allow(clippy::mut_from_ref)] // the data is the NumPy array's, not the `Py` handle's
fn slice<'a, T: Element>(
    a: &'a Py<PyArrayDyn<T>>,
    len: usize,
    what: &str,
) -> PyResult<&'a mut [T]> {
    // SAFETY: `a` is a live NumPy array (we hold a reference); its struct is read while
    // attached (`views` takes `Python`), and nothing else runs meanwhile.
    let raw = unsafe { &*npyffi::_PyArray_GET_ITEM_DATA(a.as_ptr().cast()) };
    let contiguous = raw.flags & (npyffi::NPY_ARRAY_C_CONTIGUOUS | npyffi::NPY_ARRAY_F_CONTIGUOUS);
    let nd = usize::try_from(raw.nd).unwrap_or(0);
    // SAFETY: `dimensions` holds `nd` entries (NumPy's invariant).
    let dims: &[npyffi::npy_intp] = if nd == 0 {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(raw.dimensions, nd) }
    };
    let count = dims.iter().map(|&d| d as usize).product::<usize>();
    if contiguous == 0 || count != len || raw.data.is_null() {
        return Err(PyRuntimeError::new_err(format!(
            "cannot write the `{what}` array: it was changed (reshaped or retyped in \
             place); it must stay as the env made it"
        )));
    }
    // SAFETY: see above: `len` contiguous elements of `T` (the dtype the env made it
    // with; a retype in place to another size changes the count), and Rust holds no
    // other reference into the data while the slice is used.
    Ok(unsafe { std::slice::from_raw_parts_mut(raw.data.cast::<T>(), len) })
}

impl Arrays {
    /// Views for `copies` copies of `spec` (`_py`: the arrays' fields are read while
    /// attached).
    pub fn views(&self, _py: Python<'_>, spec: &EnvSpec, copies: usize) -> PyResult<Views<'_>> {
        let s = spec.num_slots * copies;
        let d = spec.observation.dim();
        let a = spec.action_count;
        Ok(Views {
            obs: slice(&self.obs, s * d, "obs")?,
            action_mask: slice(&self.action_mask, s * a, "action_mask")?,
            action_pheromone: slice(&self.action_pheromone, s * a, "action_pheromone")?,
            active: slice(&self.active, s, "active")?,
            reward: slice(&self.reward, s, "reward")?,
            terminated: slice(&self.terminated, s, "terminated")?,
            truncated: slice(&self.truncated, s, "truncated")?,
            episode_done: slice(&self.episode_done, copies, "episode_done")?,
            just_reset: slice(&self.just_reset, copies, "just_reset")?,
            step_count: slice(&self.step_count, copies, "step_count")?,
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
        // Copies the rows of slots `lo..hi` (rows of slots that are not live are zero in
        // `out`, so a run of slots is copied whole whatever its slots' state).
        let mut rows = |lo: usize, hi: usize| {
            obs[lo * d..hi * d].copy_from_slice(&out.obs[lo * d..hi * d]);
            mask[lo * a..hi * a].copy_from_slice(as_i8(&out.action_mask[lo * a..hi * a]));
            aph[lo * a..hi * a].copy_from_slice(&out.action_pheromone[lo * a..hi * a]);
        };
        let (act, term, trunc) = (
            as_u8(&out.active),
            as_u8(&out.terminated),
            as_u8(&out.truncated),
        );
        // SAFETY: `bool` and `u8` have the same size and alignment; only 0 or 1 (an OR of flags) is stored below.
        let live = unsafe { std::slice::from_raw_parts_mut(live.as_mut_ptr().cast::<u8>(), s) };
        if full {
            rows(0, s);
            for (j, l) in live.iter_mut().enumerate() {
                *l = act[j] | term[j] | trunc[j];
            }
        } else {
            // Slots in blocks of 8, one word per flag array: a block where no slot is
            // live now or was live at the last step is skipped with four loads (an
            // episode's live slots are few and clustered: vehicles get slots in
            // insertion order), and each run of busy blocks is copied in one go.
            let n8 = s / 8 * 8;
            let (live8, live_tail) = live.split_at_mut(n8);
            let blocks = act[..n8]
                .chunks_exact(8)
                .zip(term[..n8].chunks_exact(8))
                .zip(trunc[..n8].chunks_exact(8))
                .zip(live8.chunks_exact_mut(8))
                .map(|(((a, t), r), l)| {
                    let now = word(a) | word(t) | word(r);
                    let busy = now | word(l) != 0;
                    if busy {
                        set_word(l, now);
                    }
                    busy
                });
            // the last, partial block (when `s` is not a multiple of 8)
            let tail = (n8 < s).then(|| {
                let now = word(&act[n8..]) | word(&term[n8..]) | word(&trunc[n8..]);
                let busy = now | word(live_tail) != 0;
                if busy {
                    set_word(live_tail, now);
                }
                busy
            });
            let mut run = None;
            // a final `false` closes a run that reaches the last block
            for (k, busy) in blocks.chain(tail).chain([false]).enumerate() {
                match (busy, run) {
                    (true, None) => run = Some(k * 8),
                    (false, Some(lo)) => {
                        rows(lo, (k * 8).min(s));
                        run = None;
                    }
                    _ => {}
                }
            }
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

/// The mask's bools as `i8` (the array's dtype): the same bytes, 0 or 1.
fn as_i8(b: &[bool]) -> &[i8] {
    bytemuck::cast_slice(b)
}

/// The flags as bytes (0 or 1).
fn as_u8(b: &[bool]) -> &[u8] {
    bytemuck::cast_slice(b)
}

/// Up to 8 flag bytes as one little-endian word (byte `j` is flag `j`).
#[inline(always)]
fn word(x: &[u8]) -> u64 {
    match <[u8; 8]>::try_from(x) {
        Ok(w) => u64::from_le_bytes(w),
        Err(_) => x
            .iter()
            .enumerate()
            .fold(0, |w, (j, &b)| w | u64::from(b) << (8 * j)),
    }
}

/// Stores the first `x.len()` (at most 8) bytes of `w` into `x` (the inverse of `word`).
#[inline(always)]
fn set_word(x: &mut [u8], w: u64) {
    match <&mut [u8; 8]>::try_from(&mut *x) {
        Ok(x) => *x = w.to_le_bytes(),
        Err(_) => {
            for (j, b) in x.iter_mut().enumerate() {
                *b = (w >> (8 * j)) as u8;
            }
        }
    }
}

/// Whether `a` is a `numpy.ma.MaskedArray` (a plain `ndarray`, the usual case, is
/// answered without importing `numpy.ma`).
fn is_masked(a: &Bound<'_, PyUntypedArray>) -> PyResult<bool> {
    let py = a.py();
    if a.get_type().is(py.get_type::<PyUntypedArray>()) {
        return Ok(false);
    }
    let masked = py.import("numpy.ma")?.getattr("MaskedArray")?;
    a.is_instance(&masked)
}

/// Reads `obj` (any integer array-like of one of `shapes`) into `buf`, checking every
/// entry against `0..spec.action_count` (the error names the entry's copy and slot); a
/// masked array is refused.
pub fn read_actions(
    obj: &Bound<'_, PyAny>,
    shapes: &[&[usize]],
    spec: &EnvSpec,
    buf: &mut [u32],
) -> PyResult<()> {
    let py = obj.py();
    let arr = match obj.cast::<PyUntypedArray>() {
        // A masked array is an ndarray whose mask reading its data would drop: the masked
        // entries' hidden values would be executed.
        Ok(a) if is_masked(a)? => {
            return Err(PyTypeError::new_err(
                "actions must not be a numpy masked array (its mask would be ignored); \
                 pass a plain array, e.g. actions.filled(neutral_action)",
            ));
        }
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
    let n = spec.action_count as u64;
    let bad = |j: usize, v: &dyn std::fmt::Display| {
        let slots = spec.num_slots.max(1);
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
    if let Some(r) = read_in_place(&arr, n, buf, &bad) {
        return r;
    }
    // Anything else (strided, Fortran order, byte-swapped, unaligned): a C-ordered copy of
    // native byte order, same width (NumPy's fresh arrays are aligned), read in place.
    let native = dtype.call_method1("newbyteorder", ("=",))?;
    let kwargs = [
        ("dtype", native.into_any()),
        ("order", "C".into_pyobject(py)?.into_any()),
    ]
    .into_py_dict(py)?;
    let copy = py
        .import("numpy")?
        .getattr("array")?
        .call((&arr,), Some(&kwargs))?
        .cast_into::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err("actions: numpy.array did not give an array"))?;
    read_in_place(&copy, n, buf, &bad).unwrap_or_else(|| {
        Err(PyRuntimeError::new_err(
            "actions: a C-ordered native copy of the array could not be read",
        ))
    })
}

/// Reads `arr` (an integer array of `buf.len()` elements) into `buf`, range-checked
/// against `0..n`, if it can be read in place: C-contiguous, aligned, of native byte
/// order (as NumPy makes arrays); `None` otherwise. One branch-free pass converts and
/// checks every entry (a negative value is out of range too); only the error path looks
/// for the first bad entry, for its message.
fn read_in_place(
    arr: &Bound<'_, PyUntypedArray>,
    n: u64,
    buf: &mut [u32],
    bad: &dyn Fn(usize, &dyn std::fmt::Display) -> PyErr,
) -> Option<PyResult<()>> {
    // SAFETY: `arr` is a live NumPy array; its fields are read while attached.
    let raw = unsafe { &*npyffi::_PyArray_GET_ITEM_DATA(arr.as_array_ptr()) };
    let dtype = arr.dtype();
    let aligned = npyffi::NPY_ARRAY_C_CONTIGUOUS | npyffi::NPY_ARRAY_ALIGNED;
    if raw.flags & aligned != aligned
        || dtype.is_native_byteorder() == Some(false)
        || arr.len() != buf.len()
    {
        return None;
    }
    let data = raw.data as *const u8;
    let len = buf.len();
    // SAFETY: the array holds `len` elements of the width matched below, contiguous and
    // aligned (checked above); read while attached, before anything else runs, into our
    // own buffer; nothing in Rust writes this array.
    macro_rules! read {
        ($t:ty) => {{
            let src = unsafe { std::slice::from_raw_parts(data as *const $t, len) };
            if copy_checked(src, buf, n) {
                return Some(Ok(()));
            }
            let j = src
                .iter()
                .position(|&v| !(0..n as i128).contains(&(v as i128)))
                .unwrap_or(0);
            Some(Err(bad(j, &src[j])))
        }};
    }
    match (dtype.kind(), dtype.itemsize()) {
        (b'u', 1) => read!(u8),
        (b'u', 2) => read!(u16),
        (b'u', 4) => read!(u32),
        (b'u', 8) => read!(u64),
        (b'i', 1) => read!(i8),
        (b'i', 2) => read!(i16),
        (b'i', 4) => read!(i32),
        (b'i', 8) => read!(i64),
        _ => None,
    }
}

/// An integer element type of an actions array.
trait ActionInt: Copy {
    /// The value's high and low 32 bits as unsigned (two's complement: a negative value
    /// has high bits set, or a low part of at least 2^31 for the narrow types), so that
    /// `v` is in `0..n` (`n` < 2^31) exactly when `high == 0 && low < n`: 32-bit
    /// operations only, which vectorise on every x86-64.
    fn split(self) -> (u32, u32);
}
macro_rules! narrow_int {
    ($($t:ty),*) => {$(
        impl ActionInt for $t {
            #[inline(always)]
            fn split(self) -> (u32, u32) {
                (0, self as i64 as u32)
            }
        }
    )*};
}
narrow_int!(u8, u16, u32, i8, i16, i32);
impl ActionInt for u64 {
    #[inline(always)]
    fn split(self) -> (u32, u32) {
        ((self >> 32) as u32, self as u32)
    }
}
impl ActionInt for i64 {
    #[inline(always)]
    fn split(self) -> (u32, u32) {
        (self as u64).split()
    }
}

/// Copies `src` into `buf` as `u32`; whether every entry was in `0..n` (`n` < 2^31).
/// Branch-free, so that the loop vectorises; `buf` holds garbage where it returns false.
#[inline]
fn copy_checked<T: ActionInt>(src: &[T], buf: &mut [u32], n: u64) -> bool {
    let n = n.min(i32::MAX as u64) as u32;
    let mut bad = 0u32;
    for (b, &v) in buf.iter_mut().zip(src) {
        let (high, low) = v.split();
        bad |= high | u32::from(low >= n);
        *b = low;
    }
    bad == 0
}

//! Arguments from Python checked once: integers (no `bool`, in range), frame sizes, the
//! borrow of an env for a step (a clear error when two threads share one), and the
//! error of a closed env.

use super::*;

/// `v` (any Python int: arguments are taken as `i128`, so that a negative one is a
/// `ValueError` naming the argument and its range, not pyo3's bare `OverflowError`) as a
/// `u64`.
pub(crate) fn u64_arg(name: &str, v: i128) -> PyResult<u64> {
    u64::try_from(v).map_err(|_| {
        PyValueError::new_err(format!(
            "{name} must be a whole number in 0..=18446744073709551615 (2**64 - 1), got {v}"
        ))
    })
}

/// Argument `name` as an integer: a Python int or anything with `__index__` (NumPy's
/// integers), but not a `bool` — Python counts `True` as 1, but `reset(True)` or
/// `copies=True` is a mistake, not seed 1 or one copy. Anything else is a `TypeError`
/// naming the argument.
pub(crate) fn int_arg(name: &str, v: &Bound<'_, PyAny>) -> PyResult<i128> {
    let type_name = || {
        v.get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string())
    };
    if v.is_instance_of::<PyBool>() || type_name() == "bool" {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an integer, not bool"
        )));
    }
    v.extract::<i128>().map_err(|e| {
        if e.is_instance_of::<PyTypeError>(v.py()) {
            PyTypeError::new_err(format!("{name} must be an integer, not {}", type_name()))
        } else {
            e
        }
    })
}

/// Borrows an env for `reset` / `step`, which run without the GIL: while one thread is
/// inside one of them, another thread's call on the same env is refused with a message
/// that says so (pyo3's own is "Already borrowed").
pub(crate) fn borrow_for_step<'py, T>(slf: &Bound<'py, T>) -> PyResult<PyRefMut<'py, T>>
where
    T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False>,
{
    slf.try_borrow_mut().map_err(|_| {
        PyRuntimeError::new_err(format!(
            "this pherl.{} is in use by another thread (reset/step run without the GIL); \
             an env is not shared between threads: give each thread its own, or hold a \
             lock around every call",
            <T as pyo3::PyClass>::NAME
        ))
    })
}

/// The frame size of `render`: `width` (default 640) and `height` (default 320) in
/// 1..=4096 pixels.
pub(crate) fn frame_size(
    width: Option<&Bound<'_, PyAny>>,
    height: Option<&Bound<'_, PyAny>>,
) -> PyResult<(usize, usize)> {
    let mut out = [640, 320];
    for (o, (name, v)) in out.iter_mut().zip([("width", width), ("height", height)]) {
        let Some(v) = v else { continue };
        let n = int_arg(name, v)?;
        if !(1..=4096).contains(&n) {
            return Err(PyValueError::new_err(format!(
                "{name} must be in 1..=4096 pixels, got {n}"
            )));
        }
        *o = n as usize;
    }
    Ok((out[0], out[1]))
}

/// [`u64_arg`] for counts and indices.
pub(crate) fn usize_arg(name: &str, v: i128) -> PyResult<usize> {
    usize::try_from(u64_arg(name, v)?)
        .map_err(|_| PyValueError::new_err(format!("{name} is too large, got {v}")))
}

/// The error of a method called after `close()`.
pub(crate) fn closed_err() -> PyErr {
    PyRuntimeError::new_err("the env is closed (close() was called); make a new one")
}

//! The `ExcavError` hierarchy and the mapping from the core's [`Error`].
//!
//! - `ExcavError(Exception)`: the base; also file errors (with `.path`) and
//!   internal errors (a Rust panic caught at the boundary — a bug).
//! - `ParameterError(ExcavError, ValueError)`: a bad key, value or argument
//!   (`.key`: the dotted key or argument name, or None; `.suggestion`: the
//!   nearest known key for an unknown one).
//! - `SimulationError(ExcavError, RuntimeError)`: the run diverged or its
//!   command left the workspace (`.t` s, `.step`).
//!
//! Every instance has `.status` (the core's status word). All three live in
//! `excav._excav` (their `__module__`), so they pickle across processes.
//! `create_exception!` takes a single base, so the two subclasses with a
//! second builtin base are made once with `type(name, bases, namespace)`.

use excav_core::Error;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use std::any::Any;

pyo3::create_exception!(
    excav._excav,
    ExcavError,
    PyException,
    "Base class of every error raised by excav (file errors carry `.path`)."
);

static PARAMETER_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static SIMULATION_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

const PARAMETER_DOC: &str = "A bad scenario key, parameter value or argument (also a ValueError).\n\n\
Attributes: key (the dotted key or argument name, or None), suggestion (the nearest \
known key for an unknown one, or None), status (\"invalid\" or \"unreachable\").";

const SIMULATION_DOC: &str = "A run failed: it diverged, or its command left the workspace \
(also a RuntimeError).\n\nAttributes: t (simulated time, s), step (control step index), \
status (\"diverged\" or \"unreachable\").";

/// `type(name, (ExcavError, other), {...})` in `excav._excav`.
fn subclass(
    py: Python<'_>,
    name: &str,
    other: Bound<'_, PyType>,
    doc: &str,
) -> PyResult<Py<PyType>> {
    let bases = PyTuple::new(py, [py.get_type::<ExcavError>(), other])?;
    let ns = PyDict::new(py);
    ns.set_item("__module__", "excav._excav")?;
    ns.set_item("__doc__", doc)?;
    let t = py.get_type::<PyType>().call1((name, bases, ns))?;
    Ok(t.cast_into::<PyType>()?.unbind())
}

/// The `ParameterError` type.
pub fn parameter_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    PARAMETER_ERROR
        .get_or_try_init(py, || {
            subclass(
                py,
                "ParameterError",
                py.get_type::<PyValueError>(),
                PARAMETER_DOC,
            )
        })
        .map(|t| t.bind(py).clone())
}

/// The `SimulationError` type.
pub fn simulation_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    SIMULATION_ERROR
        .get_or_try_init(py, || {
            subclass(
                py,
                "SimulationError",
                py.get_type::<PyRuntimeError>(),
                SIMULATION_DOC,
            )
        })
        .map(|t| t.bind(py).clone())
}

/// An instance of `ty` with message `msg`, attributes set by `set`.
fn build<'py>(
    ty: PyResult<Bound<'py, PyType>>,
    msg: &str,
    set: impl FnOnce(&Bound<'py, PyAny>) -> PyResult<()>,
) -> PyErr {
    let made = ty.and_then(|t| {
        let inst = t.call1((msg,))?;
        set(&inst)?;
        Ok(inst)
    });
    match made {
        Ok(inst) => PyErr::from_value(inst),
        Err(e) => e,
    }
}

/// A `ParameterError` about `key` (a dotted key or an argument name).
pub fn param_err(py: Python<'_>, key: Option<&str>, msg: &str) -> PyErr {
    build(parameter_error(py), msg, |e| {
        e.setattr("key", key)?;
        e.setattr("suggestion", py.None())?;
        e.setattr("status", "invalid")
    })
}

/// Python argument names for the core's command-line flags (`--samples` → `samples`).
fn pythonic(mut e: Error) -> Error {
    if let Error::InvalidParameter { key, .. } = &mut e
        && let Some(flag) = key.strip_prefix("--")
    {
        *key = match flag {
            "range" => "shard range".to_owned(),
            other => other.to_owned(),
        };
    }
    e
}

/// The Python exception for a core error.
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let e = pythonic(e);
    let msg = match &e {
        Error::UnknownKey {
            key,
            suggestion: None,
        } => format!("unknown key {key:?} (excav.Scenario.keys() lists every key)"),
        other => other.to_string(),
    };
    let status = e.status();
    match &e {
        Error::Diverged { t, step } | Error::Unreachable { t, step, .. } => {
            build(simulation_error(py), &msg, |x| {
                x.setattr("t", *t)?;
                x.setattr("step", *step)?;
                x.setattr("status", status)
            })
        }
        Error::InvalidParameter { key, .. } => build(parameter_error(py), &msg, |x| {
            x.setattr("key", key.as_str())?;
            x.setattr("suggestion", py.None())?;
            x.setattr("status", status)
        }),
        Error::UnknownKey { key, suggestion } => build(parameter_error(py), &msg, |x| {
            x.setattr("key", key.as_str())?;
            x.setattr("suggestion", suggestion.as_deref())?;
            x.setattr("status", status)
        }),
        Error::UnstableTimeStep { .. } => build(parameter_error(py), &msg, |x| {
            x.setattr("key", "sim.substeps")?;
            x.setattr("suggestion", py.None())?;
            x.setattr("status", status)
        }),
        Error::Parse { .. } | Error::PathUnreachable { .. } => {
            build(parameter_error(py), &msg, |x| {
                x.setattr("key", py.None())?;
                x.setattr("suggestion", py.None())?;
                x.setattr("status", status)
            })
        }
        Error::Io { path, .. } => build(Ok(py.get_type::<ExcavError>()), &msg, |x| {
            x.setattr("path", path.as_str())?;
            x.setattr("status", status)
        }),
        _ => build(Ok(py.get_type::<ExcavError>()), &msg, |x| {
            x.setattr("status", status)
        }),
    }
}

/// An `ExcavError` for a Rust panic caught at the boundary (a bug in excav).
pub fn panic_err(payload: Box<dyn Any + Send>) -> PyErr {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_owned());
    ExcavError::new_err(format!(
        "internal error in excav (a bug, please report it): {what}"
    ))
}

/// Runs `f` with the GIL released; a panic becomes an `ExcavError`.
pub fn nopanic<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> T + Send,
    T: Send,
{
    nopanic_if(py, true, f)
}

/// [`nopanic`], releasing the GIL only if `long`: a release and re-take
/// costs about as much as a control period, so a call of a few periods
/// keeps it (other threads wait well under a switch interval).
pub fn nopanic_if<T, F>(py: Python<'_>, long: bool, f: F) -> PyResult<T>
where
    F: FnOnce() -> T + Send,
    T: Send,
{
    let run = move || std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    if long { py.detach(run) } else { run() }.map_err(panic_err)
}

/// Runs a fallible core call with the GIL released, mapping its error.
pub fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> Result<T, Error> + Send,
    T: Send,
{
    nopanic(py, f)?.map_err(|e| to_py(py, e))
}

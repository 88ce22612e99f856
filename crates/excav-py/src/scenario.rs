//! `Scenario`: the core's [`Scenario`] with its dotted keys and `key = value` text.

use crate::convert::{floats, short_repr, type_name};
use crate::errors::{detached, param_err, to_py};
use excav_core::scenario::{BUILTINS, KEYS, levenshtein, lookup};
use excav_core::{Error, Scenario};
use pyo3::IntoPyObjectExt;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString, PyTuple, PyType};
use std::path::PathBuf;

/// A complete description of a dig: arm, soil, controller gains, path, timing.
#[pyclass(name = "Scenario", module = "excav._excav")]
#[derive(Clone)]
pub struct PyScenario {
    /// The core scenario.
    pub inner: Scenario,
}

/// A scenario argument: a `Scenario`, a built-in name, or a scenario file path.
pub fn scenario_arg(arg: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    let py = arg.py();
    if let Ok(s) = arg.cast::<PyScenario>() {
        return Ok(s.borrow().inner.clone());
    }
    if let Ok(name) = arg.extract::<String>()
        && BUILTINS.iter().any(|b| b.0 == name)
    {
        return detached(py, || Scenario::builtin(&name));
    }
    match arg.extract::<PathBuf>() {
        Ok(path) if !path.exists() => {
            // Neither a built-in nor a file: name the nearest built-in.
            let name = path.display().to_string();
            let near = BUILTINS
                .iter()
                .map(|b| (levenshtein(&name, b.0), b.0))
                .min()
                .filter(|&(d, _)| d <= 3)
                .map(|(_, b)| format!("; did you mean {b:?}?"))
                .unwrap_or_default();
            let allowed = format!(
                "a built-in name ({}) or a scenario file (there is no file {name:?}{near})",
                BUILTINS.map(|b| b.0).join(", ")
            );
            Err(to_py(py, Error::invalid("scenario", &name, &allowed)))
        }
        Ok(path) => detached(py, move || Scenario::from_file(&path)),
        Err(_) => Err(PyTypeError::new_err(format!(
            "scenario: expected an excav.Scenario, a built-in name ({}) or a scenario file path, got {}",
            BUILTINS.map(|b| b.0).join(", "),
            type_name(arg)
        ))),
    }
}

/// A Python value as scenario text: numbers in shortest round-trip form,
/// booleans as true/false, sequences comma-separated.
fn value_text(key: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    if v.is_instance_of::<PyBool>() {
        return Ok(if v.is_truthy()? { "true" } else { "false" }.to_owned());
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(s.to_cow()?.into_owned());
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(v.str()?.to_cow()?.into_owned());
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(format!("{}", v.extract::<f64>()?));
    }
    if v.try_iter().is_ok() {
        let xs = floats(v, key)?;
        return Ok(xs
            .iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", "));
    }
    match v.extract::<f64>() {
        Ok(x) => Ok(format!("{x}")),
        Err(_) => Err(param_err(
            v.py(),
            Some(key),
            &format!(
                "{key}: expected a number, a word, true/false or a sequence of numbers, got {}",
                short_repr(v)
            ),
        )),
    }
}

/// Sets `pairs` on a copy of `sc`, then checks each set key against its
/// allowed range (the core's `validate`), so a bad value fails here and names
/// its key rather than at build time.
fn with_values(sc: &Scenario, pairs: &[(String, String)]) -> Result<Scenario, Error> {
    let mut out = sc.clone();
    for (k, v) in pairs {
        out.set(k, v)?;
    }
    if let Err(e) = out.validate()
        && let Error::InvalidParameter { key, .. } = &e
        && pairs.iter().any(|(k, _)| k == key)
    {
        return Err(e);
    }
    Ok(out)
}

/// A key's value as Python: float for numeric scalars, list of floats for
/// vectors, str for words.
fn value_py(py: Python<'_>, sc: &Scenario, key: &str) -> PyResult<Py<PyAny>> {
    let text = sc.get(key).map_err(|e| to_py(py, e))?;
    if let Ok(v) = sc.get_f64(key) {
        return v.into_py_any(py);
    }
    if text.contains(',')
        && let Some(v) = text
            .split(',')
            .map(|p| p.trim().parse::<f64>().ok())
            .collect::<Option<Vec<f64>>>()
    {
        return v.into_py_any(py);
    }
    text.into_py_any(py)
}

#[pymethods]
impl PyScenario {
    /// A built-in scenario by name: "paper-moving" or "paper-fixed" (see `Scenario.builtins()`).
    #[classmethod]
    fn builtin(_cls: &Bound<'_, PyType>, py: Python<'_>, name: &str) -> PyResult<Self> {
        let name = name.to_owned();
        let inner = detached(py, move || Scenario::builtin(&name))?;
        Ok(PyScenario { inner })
    }

    /// Reads the `key = value` text format (on top of paper-moving, or the
    /// built-in of a leading `base = NAME` line); `source` names the text in errors.
    #[classmethod]
    #[pyo3(signature = (text, *, source = "<text>"))]
    fn from_text(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        text: &str,
        source: &str,
    ) -> PyResult<Self> {
        let (text, source) = (text.to_owned(), source.to_owned());
        let inner = detached(py, move || Scenario::from_text(&text, &source))?;
        Ok(PyScenario { inner })
    }

    /// Reads a scenario file (the CLI's `--scenario FILE`, a `.meta` sidecar included).
    #[classmethod]
    fn from_file(_cls: &Bound<'_, PyType>, py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = detached(py, move || Scenario::from_file(&path))?;
        Ok(PyScenario { inner })
    }

    /// Names of the built-in scenarios.
    #[staticmethod]
    fn builtins() -> Vec<&'static str> {
        BUILTINS.iter().map(|b| b.0).collect()
    }

    /// Every scenario key, in the order of `to_text()`.
    #[staticmethod]
    fn keys() -> Vec<&'static str> {
        KEYS.iter().map(|k| k.key).collect()
    }

    /// A key's unit and meaning: {"key", "unit", "doc"}.
    #[staticmethod]
    fn key_info<'py>(py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyDict>> {
        let info = lookup(key).map_err(|e| to_py(py, e))?;
        let d = PyDict::new(py);
        d.set_item("key", info.key)?;
        d.set_item("unit", info.unit)?;
        d.set_item("doc", info.doc)?;
        Ok(d)
    }

    /// The value of `key`: a float for numeric keys, a list of floats for
    /// vectors (e.g. `control.pd.kp`), a str for words (e.g. `soil.setpoint`).
    fn get(&self, py: Python<'_>, key: &str) -> PyResult<Py<PyAny>> {
        value_py(py, &self.inner, key)
    }

    /// Sets `key` to `value` (a number, a word, True/False or a sequence of
    /// numbers); raises ParameterError naming the key and its allowed range.
    fn set(&mut self, py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let pairs = vec![(key.to_owned(), value_text(key, value)?)];
        let sc = &self.inner;
        self.inner = detached(py, || with_values(sc, &pairs))?;
        Ok(())
    }

    /// A copy with overrides: `with_({"soil.k_x": 1500})` and/or
    /// `with_(soil__k_x=1500)` (a double underscore stands for a dot).
    #[pyo3(signature = (overrides = None, /, **kwargs))]
    fn with_(
        &self,
        py: Python<'_>,
        overrides: Option<&Bound<'_, PyDict>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut pairs = Vec::new();
        for (k, v) in overrides.into_iter().flat_map(|d| d.iter()) {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("scenario keys are str, not {}", type_name(&k)))
            })?;
            let text = value_text(&key, &v)?;
            pairs.push((key, text));
        }
        for (k, v) in kwargs.into_iter().flat_map(|d| d.iter()) {
            let key = k.extract::<String>()?.replace("__", ".");
            let text = value_text(&key, &v)?;
            pairs.push((key, text));
        }
        let sc = &self.inner;
        let inner = detached(py, || with_values(sc, &pairs))?;
        Ok(PyScenario { inner })
    }

    /// Every parameter as `key = value` lines with units in comments (the
    /// CLI's `excav scenario show`); `Scenario.from_text` reads it back exactly.
    fn to_text(&self) -> String {
        self.inner.to_text()
    }

    /// Checks the scenario as `simulate` would: ranges, resource bounds, the
    /// path's reach, the plant step's stability (ParameterError naming the
    /// first bad key; SimulationError if the first control step fails).
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        let sc = &self.inner;
        detached(py, || sc.validate())
    }

    /// A copy.
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, memo: &Bound<'_, PyAny>) -> Self {
        let _ = memo;
        self.clone()
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let text = slf.borrow().inner.to_text();
        let ctor = slf.get_type().getattr("from_text")?;
        Ok((ctor, PyTuple::new(slf.py(), [text])?))
    }

    fn __eq__(&self, other: PyRef<'_, Self>) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        let g = |k: &str| self.inner.get(k).unwrap_or_default();
        format!(
            "<excav.Scenario controller={} soil.setpoint={} path.duration={} s>",
            g("control.controller"),
            g("soil.setpoint"),
            g("path.duration")
        )
    }
}

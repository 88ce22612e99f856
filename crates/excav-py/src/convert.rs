//! Argument conversion: Python values to owned Rust values, validated so
//! that nothing out of shape reaches the core.

use crate::errors::param_err;
use nalgebra::{SMatrix, SVector};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyList, PyString, PyTuple};

/// A sequence of finite numbers (list, tuple, ndarray, any iterable of reals).
pub fn floats(arg: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    floats_upto(arg, what, usize::MAX)
}

/// As [`floats`], reading at most `most` items: an endless iterator given
/// where a few numbers are wanted fails at once instead of filling memory.
fn floats_upto(arg: &Bound<'_, PyAny>, what: &str, most: usize) -> PyResult<Vec<f64>> {
    let py = arg.py();
    let bad = || {
        param_err(
            py,
            Some(what),
            &format!(
                "{what}: expected a sequence of finite numbers, got {}",
                short_repr(arg)
            ),
        )
    };
    if arg.is_instance_of::<PyString>() || arg.is_instance_of::<PyBytes>() {
        return Err(bad());
    }
    // A numpy array's items read one by one are numpy scalars, several
    // times slower than the list its `tolist()` makes at once (and a
    // per-step torque is often an array). Only for a short one: `most`
    // bounds what is read.
    let listed;
    let arg = if !(arg.is_instance_of::<PyList>() || arg.is_instance_of::<PyTuple>())
        && arg.len().is_ok_and(|n| n <= most)
        && arg.hasattr(pyo3::intern!(py, "tolist"))?
    {
        listed = arg
            .call_method0(pyo3::intern!(py, "tolist"))
            .map_err(|_| bad())?;
        &listed
    } else {
        arg
    };
    let it = arg.try_iter().map_err(|_| bad())?;
    let mut out = Vec::new();
    for item in it.take(most) {
        let item = item?;
        if item.is_instance_of::<PyBool>() || item.is_instance_of::<PyString>() {
            return Err(bad());
        }
        let v: f64 = item.extract().map_err(|_| bad())?;
        if !v.is_finite() {
            return Err(param_err(
                py,
                Some(what),
                &format!("{what}: expected finite numbers, got {v}"),
            ));
        }
        out.push(v);
    }
    Ok(out)
}

/// Exactly `N` finite numbers (reading at most `N + 1`).
pub fn fixed<const N: usize>(arg: &Bound<'_, PyAny>, what: &str) -> PyResult<SVector<f64, N>> {
    let v = floats_upto(arg, what, N + 1)?;
    if v.len() != N {
        let got = if v.len() > N {
            format!("more than {N}")
        } else {
            v.len().to_string()
        };
        return Err(param_err(
            arg.py(),
            Some(what),
            &format!("{what}: expected {N} numbers, got {got}"),
        ));
    }
    Ok(SVector::<f64, N>::from_column_slice(&v))
}

/// An array `[f64; N]` of exactly `N` finite numbers.
pub fn array<const N: usize>(arg: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; N]> {
    let v = fixed::<N>(arg, what)?;
    let mut a = [0.0; N];
    a.copy_from_slice(v.as_slice());
    Ok(a)
}

/// One finite number.
pub fn number(arg: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    let py = arg.py();
    let v: Option<f64> = if arg.is_instance_of::<PyBool>() || arg.is_instance_of::<PyString>() {
        None
    } else {
        arg.extract().ok()
    };
    match v {
        Some(v) if v.is_finite() => Ok(v),
        _ => Err(param_err(
            py,
            Some(what),
            &format!("{what}: expected a finite number, got {}", short_repr(arg)),
        )),
    }
}

/// An integer >= `min`.
pub fn integer(arg: &Bound<'_, PyAny>, what: &str, min: u64) -> PyResult<u64> {
    let v: Option<u64> = if arg.is_instance_of::<PyBool>() {
        None
    } else {
        arg.extract().ok()
    };
    match v {
        Some(v) if v >= min => Ok(v),
        _ => Err(param_err(
            arg.py(),
            Some(what),
            &format!(
                "{what}: expected an integer >= {min}, got {}",
                short_repr(arg)
            ),
        )),
    }
}

/// A matrix as nested lists, row by row.
pub fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|r| (0..C).map(|c| m[(r, c)]).collect())
        .collect()
}

/// The type name of `arg`, for messages.
pub fn type_name(arg: &Bound<'_, PyAny>) -> String {
    arg.get_type()
        .name()
        .map_or_else(|_| "?".to_owned(), |n| n.to_string())
}

/// `repr(arg)`, cut to 60 characters.
pub fn short_repr(arg: &Bound<'_, PyAny>) -> String {
    let r = arg
        .repr()
        .map_or_else(|_| type_name(arg), |r| r.to_string());
    if r.chars().count() > 60 {
        format!("{}...", r.chars().take(57).collect::<String>())
    } else {
        r
    }
}

/// `pandas.DataFrame(columns)`, each zero-copy [`crate::column::Column`]
/// first turned into a numpy array (pandas is optional: without it the
/// ImportError says how to get it; numpy comes with pandas).
pub fn data_frame<'py>(
    columns: &Bound<'py, pyo3::types::PyDict>,
    what: &str,
    index_name: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = columns.py();
    let pd = py.import("pandas").map_err(|e| {
        pyo3::exceptions::PyImportError::new_err(format!(
            "{what} needs pandas, an optional dependency (pip install pandas): {e}"
        ))
    })?;
    let asarray = py.import("numpy")?.getattr("asarray")?;
    let d = pyo3::types::PyDict::new(py);
    for (k, v) in columns.iter() {
        if v.is_instance_of::<crate::column::Column>() {
            d.set_item(k, asarray.call1((v,))?)?;
        } else {
            d.set_item(k, v)?;
        }
    }
    let df = pd.getattr("DataFrame")?.call1((d,))?;
    if let Some(name) = index_name {
        df.getattr("index")?.setattr("name", name)?;
    }
    Ok(df)
}

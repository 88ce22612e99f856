//! `Column`: a read-only, zero-copy view of f64 values in a shared block.
//!
//! A result (a run or a sweep) owns one immutable [`Block`], column
//! after column. A `Column` holds the `Arc`, a start, a length and a stride
//! (in elements), so columns and their slices share the block without copies.
//! It exposes `__array_interface__` (version 3), so `numpy.asarray(col)` is a
//! read-only view whose `base` is the column, keeping the block alive; the
//! buffer protocol is not available under abi3-py39. Without numpy a column
//! is a read-only sequence of floats (len, int and slice indexing, iteration).
//!
//! The pointer handed to numpy is an integer (`as usize`), which needs no
//! `unsafe`; it stays valid because the class is frozen and the block is never
//! written after construction.

use pyo3::exceptions::{PyIndexError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PySlice};
use std::sync::Arc;

/// numpy's type string for native-endian f64.
const TYPESTR: &str = if cfg!(target_endian = "little") {
    "<f8"
} else {
    ">f8"
};

/// The immutable column-major block of a result, shared by its columns
/// (a vector moved into the `Arc`, never copied).
pub type Block = Arc<Vec<f64>>;

/// A read-only column of floats (SI units; see the column's name).
#[pyclass(frozen, sequence, module = "excav._excav")]
pub struct Column {
    buf: Block,
    /// Block index of element 0.
    start: usize,
    len: usize,
    /// Step between elements, in elements (negative for reversed slices).
    stride: isize,
    name: String,
}

impl Column {
    /// Column `start..start + len` of `buf`, named `name`.
    pub fn new(buf: Block, start: usize, len: usize, name: &str) -> Self {
        debug_assert!(start + len <= buf.len());
        Column {
            buf,
            start,
            len,
            stride: 1,
            name: name.to_owned(),
        }
    }

    /// Block index of element `i` (< len).
    fn pos(&self, i: usize) -> usize {
        (self.start as isize + i as isize * self.stride) as usize
    }

    fn value(&self, i: usize) -> f64 {
        self.buf[self.pos(i)]
    }

    fn values(&self) -> Vec<f64> {
        (0..self.len).map(|i| self.value(i)).collect()
    }
}

#[pymethods]
impl Column {
    /// The column's name (a run column such as `tip_y`, a drawn key, or `CONTROLLER.METRIC`).
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    fn __len__(&self) -> usize {
        self.len
    }

    fn __getitem__(&self, py: Python<'_>, index: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        if let Ok(slice) = index.cast::<PySlice>() {
            let ind = slice.indices(self.len as isize)?;
            let n = ind.slicelength;
            let col = Column {
                buf: self.buf.clone(),
                start: if n > 0 {
                    self.pos(ind.start as usize)
                } else {
                    self.start
                },
                len: n,
                stride: if n > 1 { self.stride * ind.step } else { 1 },
                name: self.name.clone(),
            };
            return Ok(Py::new(py, col)?.into_any());
        }
        let n = self.len as isize;
        if let Ok(int) = index.cast::<pyo3::types::PyInt>()
            && int.extract::<isize>().is_err()
        {
            // Beyond isize either way: out of range for any column.
            return Err(PyIndexError::new_err(format!(
                "column index {} out of range for length {n}",
                excav_core::error::cut(&int.to_string())
            )));
        }
        let i: isize = index.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "column indices must be integers or slices, not {}",
                index
                    .get_type()
                    .name()
                    .map_or_else(|_| "?".to_owned(), |n| n.to_string())
            ))
        })?;
        let j = if i < 0 { i + n } else { i };
        if !(0..n).contains(&j) {
            return Err(PyIndexError::new_err(format!(
                "column index {i} out of range for length {n}"
            )));
        }
        Ok(self
            .value(j as usize)
            .into_pyobject(py)?
            .into_any()
            .unbind())
    }

    fn __iter__(slf: Bound<'_, Self>) -> ColumnIter {
        ColumnIter {
            col: slf.unbind(),
            next: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    /// numpy's array interface (version 3): a read-only float64 view of the block.
    #[getter]
    fn __array_interface__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("version", 3)?;
        d.set_item("shape", (self.len,))?;
        d.set_item("typestr", TYPESTR)?;
        let ptr = self.buf.as_ptr().wrapping_add(self.start) as usize;
        d.set_item("data", (ptr, true))?;
        if self.stride == 1 {
            d.set_item("strides", py.None())?;
        } else {
            d.set_item("strides", (self.stride * 8,))?;
        }
        Ok(d)
    }

    /// The values as a list of floats (a copy).
    fn tolist(&self) -> Vec<f64> {
        self.values()
    }

    fn __repr__(&self) -> String {
        let show = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let body = if self.len <= 6 {
            show(&self.values())
        } else {
            let head: Vec<f64> = (0..3).map(|i| self.value(i)).collect();
            let tail: Vec<f64> = (self.len - 3..self.len).map(|i| self.value(i)).collect();
            format!("{}, ..., {}", show(&head), show(&tail))
        };
        format!("Column({:?}, [{body}], len={})", self.name, self.len)
    }
}

/// Iterator over a column's floats.
#[pyclass(frozen, module = "excav._excav")]
pub struct ColumnIter {
    col: Py<Column>,
    next: std::sync::atomic::AtomicUsize,
}

#[pymethods]
impl ColumnIter {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&self) -> Option<f64> {
        use std::sync::atomic::Ordering;
        let col = self.col.get();
        let i = self.next.fetch_add(1, Ordering::Relaxed);
        if i < col.len {
            Some(col.value(i))
        } else {
            self.next.store(col.len, Ordering::Relaxed);
            None
        }
    }
}

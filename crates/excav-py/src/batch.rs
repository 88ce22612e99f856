//! `Batch`: n digs stepped together from Python ([`excav_core::fleet`]),
//! the lockstep lanes on every core with the GIL released, and the lanes'
//! current step as live, read-only, zero-copy numpy arrays.
//!
//! Arrays handed out are views of the fleet's own columns (numpy reads them
//! through `__array_interface__`; the pointer is an integer, and the view's
//! `base` keeps the columns alive). Arrays taken in (`tau`, `accommodation`)
//! are read in place through theirs: the crate's `unsafe` code, two
//! blocks in `lane_array` (a C-contiguous array read as a slice, any other
//! element by element).

use crate::convert::{floats, integer, short_repr, type_name};
use crate::errors::{nopanic, param_err, to_py};
use crate::scenario::{PyScenario, scenario_arg};
use crate::sim::{Live, PySimulatorState, apply_controller};
use excav_core::fleet::{F64s, Fleet, Given, Status, View};
use excav_core::sweep::{Lanes, SweepSpec, Vary, check_vary};
use excav_core::{ControllerKind, Error, Metrics, Scenario, Simulator};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// numpy type strings, native-endian.
const F8: &str = if cfg!(target_endian = "little") {
    "<f8"
} else {
    ">f8"
};
const U8: &str = if cfg!(target_endian = "little") {
    "<u8"
} else {
    ">u8"
};
const U4: &str = if cfg!(target_endian = "little") {
    "<u4"
} else {
    ">u4"
};

/// An array of a batch (VIEWS): name, the fleet's view (None: the status,
/// always current), columns (1: shape (n,)), type string and item size
/// (bytes).
type ViewSpec = (&'static str, Option<View>, usize, &'static str, usize);

/// The arrays of a batch.
const VIEWS: [ViewSpec; 16] = [
    ("t", Some(View::T), 1, F8, 8),
    ("step", Some(View::Step), 1, U8, 8),
    ("q", Some(View::Q), 3, F8, 8),
    ("qd", Some(View::Qd), 3, F8, 8),
    ("tau", Some(View::Tau), 3, F8, 8),
    ("tip", Some(View::Tip), 2, F8, 8),
    ("tip_des", Some(View::TipDes), 2, F8, 8),
    ("tip_cmd", Some(View::TipCmd), 2, F8, 8),
    ("force", Some(View::Force), 2, F8, 8),
    ("force_sensor", Some(View::ForceSensor), 2, F8, 8),
    ("setpoint", Some(View::Setpoint), 2, F8, 8),
    ("accommodation", Some(View::Accommodation), 2, F8, 8),
    ("depth_err", Some(View::DepthErr), 1, F8, 8),
    ("in_soil", Some(View::InSoil), 1, "|b1", 1),
    ("failures", Some(View::Failures), 1, U4, 4),
    ("status", None, 1, "|u1", 1),
];

/// One array over a batch's columns, as numpy reads it.
#[pyclass(frozen, module = "excav._excav", name = "_BatchView")]
pub struct BatchView {
    /// Keeps the columns alive.
    _owner: Arc<dyn std::any::Any + Send + Sync>,
    ptr: usize,
    n: usize,
    cols: usize,
    typestr: &'static str,
    itemsize: usize,
}

#[pymethods]
impl BatchView {
    /// The numpy array interface (version 3): read-only, lane-major
    /// columns (column k of lane i at `ptr + (k * n + i) * itemsize`).
    #[getter]
    fn __array_interface__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        if self.cols == 1 {
            d.set_item("shape", (self.n,))?;
            d.set_item("strides", (self.itemsize,))?;
        } else {
            d.set_item("shape", (self.n, self.cols))?;
            d.set_item("strides", (self.itemsize, self.itemsize * self.n))?;
        }
        d.set_item("typestr", self.typestr)?;
        d.set_item("data", (self.ptr, true))?;
        d.set_item("version", 3)?;
        Ok(d)
    }
}

/// A batch's lanes: the fleet and what each lane was built from.
struct Inner {
    fleet: Fleet,
    /// Each lane's scenario (its sample, with the batch's controller).
    scenarios: Vec<Scenario>,
    /// Each lane at step 0 (for `reset`).
    initial: Vec<Simulator>,
}

/// A key and its value for each lane.
type KeyValues = (String, Vec<f64>);

/// How lanes are drawn: the scenario, the distributions and the arrays.
struct Draw {
    base: Scenario,
    vary: Vec<Vary>,
    arrays: Vec<KeyValues>,
}

impl Draw {
    /// Lane `i`'s scenario under `seed` (sweep sample i, then the arrays).
    fn lane(&self, py: Python<'_>, n: u64, seed: u64, i: usize) -> PyResult<Scenario> {
        let spec = SweepSpec {
            base: self.base.clone(),
            controllers: vec![self.base.controller],
            vary: self.vary.clone(),
            samples: n,
            seed,
            range: (0, n),
        };
        let lane_err = |e: Error| {
            let key = match &e {
                Error::InvalidParameter { key, .. } => key.clone(),
                _ => "vary".to_owned(),
            };
            param_err(py, Some(&key), &format!("vary: lane {i}: {e}"))
        };
        let (_, sc) = spec.sample(i as u64);
        let mut sc = sc.map_err(lane_err)?;
        for (key, v) in &self.arrays {
            sc.set_f64(key, v[i]).map_err(lane_err)?;
        }
        sc.validate().map_err(lane_err)?;
        Ok(sc)
    }
}

/// n digs of one scenario stepped together (on the lockstep batch engine,
/// every core, the GIL released), with the lanes' current step as live,
/// read-only numpy arrays.
#[pyclass(name = "Batch", module = "excav._excav", frozen)]
pub struct PyBatch {
    inner: Mutex<Inner>,
    draw: Draw,
    n: usize,
    lanes: Lanes,
    views: Vec<Py<PyAny>>,
    /// Whether VIEWS[i] is kept current after every call: from when it is
    /// read, while an array over it is held or it is read (see
    /// [`IDLE_CALLS`]). The fleet's own bit, mirrored so that reading a
    /// view takes no lock (another thread may be stepping).
    kept: [AtomicBool; 16],
    /// Whether VIEWS[i] was read since the last call of `step`.
    read: [AtomicBool; 16],
    /// Calls of `step` since VIEWS[i] was last held or read.
    idle: [AtomicU32; 16],
}

/// Calls of `Batch.step` after which a view that is neither held (no array
/// over it alive outside the batch) nor read is no longer kept current: a
/// program that looked at a view once does not pay for it on every call
/// after (reading it again brings it back, current).
const IDLE_CALLS: u32 = 64;

/// An integer argument in `lo..=hi`.
fn bounded(arg: &Bound<'_, PyAny>, what: &str, lo: u64, hi: u64) -> PyResult<u64> {
    let v = integer(arg, what, lo)?;
    if v > hi {
        return Err(param_err(
            arg.py(),
            Some(what),
            &format!("{what}: expected an integer in {lo}..={hi}, got {v}"),
        ));
    }
    Ok(v)
}

/// The lanes an argument names: None (all), an int, or a sequence of ints.
fn lane_list(arg: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<(Vec<usize>, bool)> {
    let Some(arg) = arg.filter(|a| !a.is_none()) else {
        return Ok(((0..n).collect(), false));
    };
    let one = |a: &Bound<'_, PyAny>| -> PyResult<usize> {
        let i: Option<i64> = if a.is_instance_of::<pyo3::types::PyBool>() {
            None
        } else {
            a.extract().ok()
        };
        match i {
            Some(i) if (0..n as i64).contains(&i) => Ok(i as usize),
            _ => Err(param_err(
                a.py(),
                Some("lanes"),
                &format!(
                    "lanes: expected lane indices in 0..{n} (an int or a sequence of ints), got {}",
                    short_repr(a)
                ),
            )),
        }
    };
    if arg.is_instance_of::<PyString>() {
        return Err(param_err(
            arg.py(),
            Some("lanes"),
            &format!("lanes: expected lane indices, got {}", short_repr(arg)),
        ));
    }
    if let Ok(i) = one(arg) {
        return Ok((vec![i], true));
    }
    let Ok(it) = arg.try_iter() else {
        return Err(one(arg).unwrap_err());
    };
    let mut out = Vec::new();
    for a in it {
        out.push(one(&a?)?);
    }
    Ok((out, false))
}

/// An `(n, cols)` input of finite floats into `out`, lane-major (value
/// `k * n + i` is component k of lane i): a float64 array (read in place)
/// or nested sequences. On an error `out` holds some of the values (a
/// call's input columns are read only by a call told they are given).
fn lane_array<'py>(
    arg: &Bound<'py, PyAny>,
    what: &str,
    n: usize,
    cols: usize,
    out: &F64s,
) -> PyResult<()> {
    let py = arg.py();
    let shape_err = |got: &str| {
        param_err(
            py,
            Some(what),
            &format!("{what}: expected shape ({n}, {cols}) (one row per lane), got {got}"),
        )
    };
    let put = |i: usize, k: usize, v: f64| out.set(k * n + i, v);
    if let Ok(ai) = arg.getattr(pyo3::intern!(py, "__array_interface__")) {
        let ai = ai
            .cast_into::<PyDict>()
            .map_err(|_| shape_err("an object with a bad __array_interface__"))?;
        let get = |k: &Bound<'py, PyString>| ai.get_item(k).ok().flatten();
        let typestr = get(pyo3::intern!(py, "typestr"));
        if !typestr.as_ref().is_some_and(|t| t.eq(F8).unwrap_or(false)) {
            let typestr: String = typestr.and_then(|t| t.extract().ok()).unwrap_or_default();
            return Err(param_err(
                py,
                Some(what),
                &format!(
                    "{what}: expected dtype float64, got {} (convert with .astype(float))",
                    arg.getattr("dtype")
                        .map_or_else(|_| typestr.clone(), |d| d.to_string())
                ),
            ));
        }
        let shape: Option<(usize, usize)> =
            get(pyo3::intern!(py, "shape")).and_then(|s| s.extract().ok());
        match shape {
            Some(sh) if sh == (n, cols) => {}
            _ => {
                let shape: Vec<usize> = get(pyo3::intern!(py, "shape"))
                    .and_then(|s| s.extract().ok())
                    .unwrap_or_default();
                return Err(shape_err(&format!("{shape:?}")));
            }
        }
        let (ptr, _ro): (usize, bool) = get(pyo3::intern!(py, "data"))
            .and_then(|d| d.extract().ok())
            .ok_or_else(|| shape_err("an array without a data pointer"))?;
        let strides = get(pyo3::intern!(py, "strides")).filter(|s| !s.is_none());
        let (s0, s1): (isize, isize) = match strides {
            Some(s) => s
                .extract()
                .map_err(|_| shape_err("an array with bad strides"))?,
            None => ((cols * 8) as isize, 8),
        };
        if get(pyo3::intern!(py, "mask")).is_some_and(|m| !m.is_none()) || ptr == 0 {
            return Err(shape_err("a masked or empty array"));
        }
        if s0 == (cols * 8) as isize && s1 == 8 && ptr % 8 == 0 {
            #[allow(unsafe_code)]
            // SAFETY: `arg` is alive (borrowed for this call, with the GIL
            // held, so no Python code runs and frees, resizes or writes it)
            // and its array interface says it holds shape (n, cols) of f64
            // at `ptr`, C-contiguous (the strides checked above): n * cols
            // values, aligned (checked above).
            let values = unsafe { std::slice::from_raw_parts(ptr as *const f64, n * cols) };
            for k in 0..cols {
                for (i, row) in values.chunks_exact(cols).enumerate() {
                    put(i, k, row[k]);
                }
            }
        } else {
            // Column by column: each column of `out` is written in order.
            for k in 0..cols {
                let column = ptr as isize + k as isize * s1;
                for i in 0..n {
                    let at = column + i as isize * s0;
                    #[allow(unsafe_code)]
                    // SAFETY: as above; `at` is element (i, k), inside the
                    // buffer by its shape and strides. It may be unaligned.
                    let v = unsafe { (at as *const f64).read_unaligned() };
                    put(i, k, v);
                }
            }
        }
    } else {
        let rows: Vec<Bound<'_, PyAny>> = match arg.try_iter() {
            Ok(it) => it.collect::<PyResult<_>>()?,
            Err(_) => return Err(shape_err(&type_name(arg))),
        };
        if rows.len() != n {
            return Err(shape_err(&format!("{} rows", rows.len())));
        }
        for (i, row) in rows.iter().enumerate() {
            let v = floats(row, what)?;
            if v.len() != cols {
                return Err(shape_err(&format!(
                    "a row of {} values at lane {i}",
                    v.len()
                )));
            }
            for (k, &v) in v.iter().enumerate() {
                put(i, k, v);
            }
        }
    }
    // A second pass, branch-free until a value that is not finite is there.
    if !(0..n * cols).fold(true, |ok, j| ok & out.get(j).is_finite()) {
        let j = (0..n * cols)
            .find(|&j| !out.get(j).is_finite())
            .expect("a value that is not finite");
        return Err(param_err(
            py,
            Some(what),
            &format!(
                "{what}: expected finite numbers, got {} at lane {}",
                out.get(j),
                j % n
            ),
        ));
    }
    Ok(())
}

impl PyBatch {
    /// The lanes, or `ExcavError` (status "busy") if another thread is stepping them.
    fn inner(&self) -> PyResult<MutexGuard<'_, Inner>> {
        match self.inner.try_lock() {
            Ok(g) => Ok(g),
            Err(std::sync::TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => {
                let e = crate::errors::ExcavError::new_err(
                    "this Batch is in use by another thread: a Batch is stepped from one \
                     thread at a time (its own threads step the lanes)",
                );
                Python::attach(|py| e.value(py).setattr("status", "busy"))?;
                Err(e)
            }
        }
    }

    fn kind(&self) -> ControllerKind {
        self.draw.base.controller
    }

    /// The vary argument as distributions and per-lane arrays.
    fn vary_arg(
        py: Python<'_>,
        vary: Option<&Bound<'_, PyAny>>,
        base: &Scenario,
        n: usize,
    ) -> PyResult<(Vec<Vary>, Vec<KeyValues>)> {
        let Some(vary) = vary.filter(|v| !v.is_none()) else {
            return Ok((Vec::new(), Vec::new()));
        };
        let mut arrays = Vec::new();
        let rest: Bound<'_, PyAny> = if let Ok(d) = vary.cast::<PyDict>() {
            let rest = PyDict::new(py);
            for (k, v) in d.iter() {
                let key: String = k.extract().map_err(|_| {
                    param_err(
                        py,
                        Some("vary"),
                        &format!("vary: keys are scenario keys (str), got {}", short_repr(&k)),
                    )
                })?;
                let per_lane = !v.is_instance_of::<PyString>()
                    && v.hasattr("__len__")?
                    && !v.hasattr("draw_text")?;
                if per_lane {
                    let what = format!("vary[{key:?}]");
                    let vals = floats(&v, &what)?;
                    if vals.len() != n {
                        return Err(param_err(
                            py,
                            Some(&key),
                            &format!(
                                "{what}: expected {n} values (one per lane), got {}",
                                vals.len()
                            ),
                        ));
                    }
                    base.get_f64(&key).map_err(|e| to_py(py, e))?;
                    arrays.push((key, vals));
                } else {
                    rest.set_item(k, v)?;
                }
            }
            rest.into_any()
        } else {
            vary.clone()
        };
        let specs: Vec<String> = py
            .import("excav._sweep")?
            .getattr("vary_specs")?
            .call1((rest,))?
            .extract()?;
        let vary = specs
            .iter()
            .map(|s| Vary::parse(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| to_py(py, e))?;
        check_vary(&vary, base).map_err(|e| to_py(py, e))?;
        if let Some((k, _)) = arrays
            .iter()
            .find(|(k, _)| vary.iter().any(|v| &v.key == k))
        {
            return Err(param_err(
                py,
                Some(k),
                &format!("vary: key {k:?} given twice"),
            ));
        }
        Ok((vary, arrays))
    }

    /// The views as numpy arrays (numpy is needed for a Batch).
    fn make_views(py: Python<'_>, fleet: &Fleet) -> PyResult<Vec<Py<PyAny>>> {
        let np = py.import("numpy").map_err(|_| {
            pyo3::exceptions::PyImportError::new_err(
                "excav.Batch needs numpy for its arrays: pip install numpy (or excav[numpy])",
            )
        })?;
        let v = fleet.views();
        let owner = fleet.views_owner();
        VIEWS
            .iter()
            .map(|&(_, view, cols, typestr, itemsize)| {
                let ptr = view.map_or_else(|| v.status_address(), |view| v.address(view));
                let view = BatchView {
                    _owner: owner.clone(),
                    ptr,
                    n: v.n,
                    cols,
                    typestr,
                    itemsize,
                };
                Ok(np.call_method1("asarray", (Py::new(py, view)?,))?.unbind())
            })
            .collect()
    }

    /// The array `name` of VIEWS. The fleet keeps a view current from the
    /// first time it is asked for, while it is held or read (a batch pays
    /// only for the views in use: [`PyBatch::drop_idle_views`]).
    fn view(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        let i = VIEWS
            .iter()
            .position(|v| v.0 == name)
            .expect("a view of VIEWS");
        if let Some(v) = VIEWS[i].1 {
            self.read[i].store(true, Ordering::Relaxed);
            if !self.kept[i].load(Ordering::Relaxed) {
                self.inner()?.fleet.keep_views(&[v]);
                self.kept[i].store(true, Ordering::Relaxed);
            }
        }
        Ok(self.views[i].clone_ref(py))
    }

    /// Stops keeping current the views neither held nor read for
    /// [`IDLE_CALLS`] calls (a view is held while an array over it, or over
    /// a slice of it, is alive: the batch's own reference is the one left
    /// otherwise).
    fn drop_idle_views(&self, _gil: Python<'_>, fleet: &Fleet) {
        for (i, spec) in VIEWS.iter().enumerate() {
            let Some(v) = spec.1 else { continue };
            if !self.kept[i].load(Ordering::Relaxed) {
                continue;
            }
            let read = self.read[i].swap(false, Ordering::Relaxed);
            #[allow(unsafe_code)]
            // SAFETY: the pointer is of an array the batch holds a strong
            // reference to, alive, and the GIL is held: reading its count
            // is what `Py_REFCNT` is for.
            let refs = unsafe { pyo3::ffi::Py_REFCNT(self.views[i].as_ptr()) };
            if read || refs > 1 {
                self.idle[i].store(0, Ordering::Relaxed);
            } else if self.idle[i].fetch_add(1, Ordering::Relaxed) + 1 >= IDLE_CALLS {
                fleet.drop_views(&[v]);
                self.kept[i].store(false, Ordering::Relaxed);
                self.idle[i].store(0, Ordering::Relaxed);
            }
        }
    }

    /// The state objects of `lanes`.
    fn states(&self, inner: &Inner, lanes: &[usize]) -> Vec<PySimulatorState> {
        lanes
            .iter()
            .map(|&i| {
                let (sim, failure) = inner.fleet.state(i);
                PySimulatorState {
                    live: Live { sim, failure },
                    scenario: inner.scenarios[i].clone(),
                }
            })
            .collect()
    }
}

#[pymethods]
impl PyBatch {
    /// Lane states: running.
    #[classattr]
    const RUNNING: u8 = Status::Running as u8;
    /// Lane states: every control period integrated.
    #[classattr]
    const DONE: u8 = Status::Done as u8;
    /// Lane states: ended by a failure (see `errors`).
    #[classattr]
    const FAILED: u8 = Status::Failed as u8;

    /// n digs of `scenario` at step 0. `vary`: None (every lane is the
    /// scenario), `{key: distribution}` or `KEY=DIST` strings as for
    /// `excav.sweep` (lane i is sweep sample i of `seed`), or `{key: array}`
    /// of n values per key (lane i gets value i); the two can be mixed.
    /// `controller` as for `Simulator`; `lanes` ("auto", or 1, 2, 4, 8,
    /// 16) as for `sweep`; `threads` (default: every core; at most one per
    /// 8 lane groups, 32 lanes at AVX2 width, as a thread woken for fewer
    /// costs more than it saves: `batch.threads` tells).
    #[new]
    #[pyo3(signature = (scenario, n, *, vary = None, seed = None, controller = None, lanes = None, threads = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        n: &Bound<'_, PyAny>,
        vary: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        controller: Option<&str>,
        lanes: Option<&Bound<'_, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut base = scenario_arg(scenario)?;
        apply_controller(py, &mut base, controller)?;
        base.validate().map_err(|e| to_py(py, e))?;
        let n = bounded(n, "n", 1, 1 << 24)? as usize;
        let seed = match seed.filter(|s| !s.is_none()) {
            Some(s) => integer(s, "seed", 0)?,
            None => 0,
        };
        let lanes = match lanes.filter(|l| !l.is_none()) {
            None => Lanes::auto(),
            Some(l) if l.is_instance_of::<PyString>() => {
                Lanes::parse("lanes", &l.extract::<String>()?).map_err(|e| to_py(py, e))?
            }
            Some(l) => Lanes::with_width("lanes", bounded(l, "lanes", 1, 16)? as usize)
                .map_err(|e| to_py(py, e))?,
        };
        let threads = match threads.filter(|t| !t.is_none()) {
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
            Some(t) => bounded(t, "threads", 1, 1024)? as usize,
        };
        let (vary, arrays) = Self::vary_arg(py, vary, &base, n)?;
        let draw = Draw { base, vary, arrays };
        let scenarios = (0..n)
            .map(|i| draw.lane(py, n as u64, seed, i))
            .collect::<PyResult<Vec<_>>>()?;
        let built = nopanic(py, || {
            scenarios
                .iter()
                .map(|s| s.build())
                .collect::<Result<Vec<_>, _>>()
        })?;
        let initial = built.map_err(|e| to_py(py, e))?;
        let sims = initial.clone();
        let fleet = nopanic(py, || Fleet::new(sims, lanes.width, lanes.isa, threads))?
            .map_err(|e| to_py(py, e))?;
        let views = Self::make_views(py, &fleet)?;
        fleet.keep_no_views();
        Ok(PyBatch {
            inner: Mutex::new(Inner {
                fleet,
                scenarios,
                initial,
            }),
            draw,
            n,
            lanes,
            views,
            kept: Default::default(),
            read: Default::default(),
            idle: Default::default(),
        })
    }

    /// Advances every running lane `k` control periods (a lane that ends
    /// stops there; `status` says so). With controller "external", `tau`
    /// (an (n, 3) float64 array, N·m) is held from now on; with a built-in
    /// controller, `accommodation` ((n, 2), m) is added to the
    /// controller's own from each lane's next command on, and stays until
    /// given again. The arrays show the new step. Ctrl-C stops a long call
    /// within a second (KeyboardInterrupt; the lanes stay at a whole step).
    #[pyo3(signature = (k = None, *, tau = None, accommodation = None))]
    fn step(
        &self,
        py: Python<'_>,
        k: Option<&Bound<'_, PyAny>>,
        tau: Option<&Bound<'_, PyAny>>,
        accommodation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let mut inner = self.inner()?;
        let k = match k {
            Some(k) => integer(k, "k", 0)?,
            None => 1,
        };
        let external = self.kind() == ControllerKind::External;
        let inner = &mut *inner;
        let tau = match tau.filter(|t| !t.is_none()) {
            Some(_) if !external => {
                return Err(param_err(
                    py,
                    Some("tau"),
                    &format!(
                        "tau: torques are given from Python only with controller=\"external\" \
                         (this batch runs {:?})",
                        self.kind().name()
                    ),
                ));
            }
            Some(t) => {
                lane_array(t, "tau", self.n, 3, &inner.fleet.inputs().tau)?;
                true
            }
            None => false,
        };
        let accommodation = match accommodation.filter(|a| !a.is_none()) {
            Some(_) if external => {
                return Err(param_err(
                    py,
                    Some("accommodation"),
                    "accommodation: an accommodation is added to a built-in controller's \
                     (pd, compliance, adaptive), not to controller=\"external\"",
                ));
            }
            Some(a) => {
                let column = &inner.fleet.inputs().accommodation;
                lane_array(a, "accommodation", self.n, 2, column)?;
                true
            }
            None => false,
        };
        let given = Given { tau, accommodation };
        let fleet = &inner.fleet;
        self.drop_idle_views(py, fleet);
        let mut interrupt = None;
        let stepped = nopanic(py, || {
            fleet.step_given(k, given, || {
                Python::attach(|py| match py.check_signals() {
                    Ok(()) => false,
                    Err(e) => {
                        interrupt = Some(e);
                        true
                    }
                })
            })
        })?;
        stepped.map_err(|e| to_py(py, e))?;
        match interrupt {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Puts `lanes` (None: all; an int or a sequence) back at step 0. With
    /// `seed`, their distributions are drawn again under that seed (lane i
    /// is then sweep sample i of `seed`; per-lane arrays keep their values).
    #[pyo3(signature = (seed = None, lanes = None))]
    fn reset(
        &self,
        py: Python<'_>,
        seed: Option<&Bound<'_, PyAny>>,
        lanes: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let mut inner = self.inner()?;
        let (lanes, _) = lane_list(lanes, self.n)?;
        let seed = match seed.filter(|s| !s.is_none()) {
            Some(s) => Some(integer(s, "seed", 0)?),
            None => None,
        };
        let inner = &mut *inner;
        if let Some(seed) = seed {
            let scenarios = lanes
                .iter()
                .map(|&i| self.draw.lane(py, self.n as u64, seed, i))
                .collect::<PyResult<Vec<_>>>()?;
            let built = nopanic(py, || {
                scenarios
                    .iter()
                    .map(|s| s.build())
                    .collect::<Result<Vec<_>, _>>()
            })?
            .map_err(|e| to_py(py, e))?;
            for ((&i, sc), sim) in lanes.iter().zip(scenarios).zip(built) {
                inner.scenarios[i] = sc;
                inner.initial[i] = sim;
            }
        }
        let (fleet, initial) = (&inner.fleet, &inner.initial);
        nopanic(py, || {
            for &i in &lanes {
                fleet.set_state(i, initial[i].clone(), None);
            }
        })
    }

    /// The state of lane `lanes` (an int: a `SimulatorState`), or of each
    /// of `lanes` (a sequence, or None for all: a list); `Simulator` of the
    /// lane's scenario (`lane_scenario(i)`) `.set_state` steps on from it as
    /// the lane does.
    #[pyo3(signature = (lanes = None))]
    fn get_state<'py>(
        &self,
        py: Python<'py>,
        lanes: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inner = self.inner()?;
        let (lanes, one) = lane_list(lanes, self.n)?;
        let states = self.states(&inner, &lanes);
        if one {
            let s = states.into_iter().next().expect("one lane");
            return Ok(Py::new(py, s)?.into_bound(py).into_any());
        }
        let list = PyList::empty(py);
        for s in states {
            list.append(Py::new(py, s)?)?;
        }
        Ok(list.into_any())
    }

    /// Puts lane `lanes` (an int) in `state`, or each of `lanes` (a
    /// sequence, or None for all) in the matching state of the sequence
    /// `state`. A state must be of the lane's scenario (`lane_scenario(i)`).
    #[pyo3(signature = (state, lanes = None))]
    fn set_state(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        lanes: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let inner = self.inner()?;
        let (lanes, one) = lane_list(lanes, self.n)?;
        let items: Vec<Bound<'_, PyAny>> = if one {
            vec![state.clone()]
        } else if state.is_instance_of::<PySimulatorState>() {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "set_state(state, lanes): with several lanes, state is a sequence of \
                 SimulatorState (one per lane); for one lane pass lanes=i",
            ));
        } else {
            state
                .try_iter()
                .map_err(|_| {
                    pyo3::exceptions::PyTypeError::new_err(format!(
                        "set_state(state, lanes): state must be a sequence of SimulatorState, not {}",
                        type_name(state)
                    ))
                })?
                .collect::<PyResult<_>>()?
        };
        if items.len() != lanes.len() {
            return Err(param_err(
                py,
                Some("state"),
                &format!(
                    "set_state: {} states for {} lanes (one per lane)",
                    items.len(),
                    lanes.len()
                ),
            ));
        }
        let mut lives = Vec::with_capacity(lanes.len());
        for (&i, st) in lanes.iter().zip(&items) {
            let Ok(st) = st.cast::<PySimulatorState>() else {
                return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "set_state: a state must be a SimulatorState (from get_state()), not {}",
                    type_name(st)
                )));
            };
            let st = st.get();
            if st.scenario != inner.scenarios[i] {
                return Err(param_err(
                    py,
                    Some("state"),
                    &format!(
                        "set_state: the state for lane {i} is of another scenario or \
                         controller; allowed: a state of lane_scenario({i})"
                    ),
                ));
            }
            lives.push(st.live.clone());
        }
        let fleet = &inner.fleet;
        nopanic(py, || {
            for (&i, live) in lanes.iter().zip(lives) {
                fleet.set_state(i, live.sim, live.failure);
            }
        })
    }

    /// Lane `i`'s scenario (its drawn sample, with the batch's controller).
    fn lane_scenario(&self, i: &Bound<'_, PyAny>) -> PyResult<PyScenario> {
        let inner = self.inner()?;
        let (lanes, _) = lane_list(Some(i), self.n)?;
        if lanes.len() != 1 {
            return Err(param_err(
                i.py(),
                Some("i"),
                "lane_scenario(i): one lane index",
            ));
        }
        Ok(PyScenario {
            inner: inner.scenarios[lanes[0]].clone(),
        })
    }

    /// Every lane's metrics so far, as numpy arrays of n values by name
    /// (`excav.METRICS`, and `t_end`), with `status` ("running", "ok" or
    /// the failure's) and `error` (None, or the failure) as lists.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let inner = self.inner()?;
        let fleet = &inner.fleet;
        let all: Vec<(Metrics, Status, Option<Error>)> = nopanic(py, || {
            (0..self.n)
                .map(|i| (fleet.metrics(i), fleet.views().status(i), fleet.failure(i)))
                .collect()
        })?;
        let np = py.import("numpy")?;
        let d = PyDict::new(py);
        for (k, name) in Metrics::NAMES.iter().enumerate() {
            let v: Vec<f64> = all.iter().map(|(m, _, _)| m.values()[k]).collect();
            d.set_item(*name, np.call_method1("array", (v,))?)?;
        }
        let t_end: Vec<f64> = all.iter().map(|(m, _, _)| m.t_end).collect();
        d.set_item("t_end", np.call_method1("array", (t_end,))?)?;
        let status: Vec<&str> = all
            .iter()
            .map(|(_, s, e)| match (s, e) {
                (_, Some(e)) => e.status(),
                (Status::Running, None) => "running",
                _ => "ok",
            })
            .collect();
        let error: Vec<Option<String>> = all
            .iter()
            .map(|(_, _, e)| e.as_ref().map(|e| e.to_string()))
            .collect();
        d.set_item("status", status)?;
        d.set_item("error", error)?;
        Ok(d)
    }

    /// Each lane's failure (None where it has not failed).
    #[getter]
    fn errors(&self) -> PyResult<Vec<Option<String>>> {
        let inner = self.inner()?;
        Ok((0..self.n)
            .map(|i| inner.fleet.failure(i).map(|e| e.to_string()))
            .collect())
    }

    /// Whether no lane is running (every one done or failed).
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        let inner = self.inner()?;
        let v = inner.fleet.views();
        Ok((0..self.n).all(|i| v.status(i) != Status::Running))
    }

    /// Lanes.
    fn __len__(&self) -> usize {
        self.n
    }

    /// Lanes.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// The controller closing every lane's loop.
    #[getter]
    fn controller(&self) -> &'static str {
        self.kind().name()
    }

    /// The scenario the lanes are drawn from.
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.draw.base.clone(),
        }
    }

    /// Digs stepped in lockstep on a thread (1: the scalar loop).
    #[getter]
    fn lanes(&self) -> usize {
        self.lanes.width
    }

    /// The instruction set of the lane kernel ("baseline", "avx2", "avx512").
    #[getter]
    fn isa(&self) -> &'static str {
        if self.lanes.width == 1 {
            "scalar"
        } else {
            self.lanes.isa.name()
        }
    }

    /// Threads stepping the lanes (the caller's and the batch's own).
    #[getter]
    fn threads(&self) -> PyResult<usize> {
        Ok(self.inner()?.fleet.threads())
    }

    /// Lanes running in a lockstep batch now (the others run one at a time).
    #[getter]
    fn batched(&self) -> PyResult<usize> {
        Ok(self.inner()?.fleet.batched())
    }

    /// Each lane's control period, s (a list).
    #[getter]
    fn dt(&self) -> PyResult<Vec<f64>> {
        Ok(self
            .inner()?
            .initial
            .iter()
            .map(|s| s.config().dt)
            .collect())
    }

    /// Each lane's control periods in the whole run (a list).
    #[getter]
    fn n_steps(&self) -> PyResult<Vec<u64>> {
        Ok(self
            .inner()?
            .initial
            .iter()
            .map(|s| s.config().n_steps)
            .collect())
    }

    /// Time now, s (n,).
    #[getter]
    fn t(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "t")
    }
    /// Control steps taken (n,).
    #[getter]
    fn step_index(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "step")
    }
    /// Joint angles, rad (n, 3).
    #[getter]
    fn q(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "q")
    }
    /// Joint rates, rad/s (n, 3).
    #[getter]
    fn qd(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "qd")
    }
    /// Torque held over the coming period, N·m (n, 3).
    #[getter]
    fn tau(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "tau")
    }
    /// Bucket tip, m (n, 2).
    #[getter]
    fn tip(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "tip")
    }
    /// Desired tip, m (n, 2).
    #[getter]
    fn tip_des(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "tip_des")
    }
    /// Commanded tip x_d − x_f, m (n, 2).
    #[getter]
    fn tip_cmd(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "tip_cmd")
    }
    /// Measured tip force F_c (bucket on soil), N (n, 2).
    #[getter]
    fn force(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "force")
    }
    /// The force sensor's reading of F_c, N (n, 2).
    #[getter]
    fn force_sensor(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "force_sensor")
    }
    /// Soil set point ρ_env, m (n, 2).
    #[getter]
    fn setpoint(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "setpoint")
    }
    /// Accommodation (x_f, y_f), outside offset included, m (n, 2).
    #[getter]
    fn accommodation(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "accommodation")
    }
    /// Depth error y_tip − y_des, m (n,).
    #[getter]
    fn depth_err(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "depth_err")
    }
    /// Whether the tip is in soil (n,).
    #[getter]
    fn in_soil(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "in_soil")
    }
    /// Soil failures so far (n,).
    #[getter]
    fn failures(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "failures")
    }
    /// Each lane's state: `Batch.RUNNING`, `DONE` or `FAILED` (n,).
    #[getter]
    fn status(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.view(py, "status")
    }

    fn __repr__(&self) -> String {
        format!(
            "<excav.Batch n={} controller={} lanes={} ({})>",
            self.n,
            self.kind().name(),
            self.lanes.width,
            self.isa()
        )
    }
}

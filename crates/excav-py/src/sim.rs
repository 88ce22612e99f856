//! `simulate` → `Run` (a whole dig as columns), and `Simulator` (stepping,
//! with torques from Python for the `external` controller).

use crate::arm::PyArm;
use crate::column::{Block, Column};
use crate::convert::{fixed, integer};
use crate::errors::{detached, nopanic, nopanic_if, param_err, to_py};
use crate::scenario::{PyScenario, scenario_arg};
use excav_core::record::mcap::McapRecorder;
use excav_core::record::{COLUMNS, ColumnBlock, meta_text, push_f64, row_values};
use excav_core::{ControllerKind, Error, Metrics, Recorder, Scenario, Simulator, StepRecord};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

/// Control steps between two checks for Ctrl-C (tens of ms of simulation).
const CHUNK_STEPS: u64 = 20_000;

/// The fewest control periods a `Simulator.step` call runs with the GIL
/// released (fewer take well under 100 µs; releasing it for one period
/// would add about a quarter to the call).
const DETACH_STEPS: u64 = 64;

const NCOL: usize = COLUMNS.len();

/// Applies a controller name (None: keep the scenario's `control.controller`).
pub fn apply_controller(
    py: Python<'_>,
    sc: &mut Scenario,
    controller: Option<&str>,
) -> PyResult<()> {
    if let Some(name) = controller {
        sc.controller = ControllerKind::parse(name).ok_or_else(|| {
            param_err(
                py,
                Some("controller"),
                &format!(
                    "controller: expected one of {}, got {name:?}",
                    ControllerKind::CHOICES
                ),
            )
        })?;
    }
    Ok(())
}

/// The metrics as a dict: `Metrics::NAMES`, `t_end` (s), `status` and `error`.
pub fn metrics_dict<'py>(
    py: Python<'py>,
    m: &Metrics,
    status: &str,
    error: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, v) in Metrics::NAMES.iter().zip(m.values()) {
        if *name == "failures" {
            d.set_item(*name, m.failures)?;
        } else {
            d.set_item(*name, v)?;
        }
    }
    d.set_item("t_end", m.t_end)?;
    d.set_item("status", status)?;
    d.set_item("error", error)?;
    Ok(d)
}

/// The nearest of `names` to `name` (for "did you mean").
pub fn nearest<'a>(name: &str, names: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    names
        .into_iter()
        .map(|n| (excav_core::scenario::levenshtein(name, n), n))
        .min()
        .filter(|(d, _)| *d <= (name.len() / 2).max(3))
        .map(|(_, n)| n)
}

/// Runs `sim` to the end in chunks with the GIL released (Ctrl-C checked
/// between chunks), handing every `every`-th record to `sink`; the error
/// that stopped it, if any.
fn run_records(
    py: Python<'_>,
    sim: &mut Simulator,
    every: u64,
    mut sink: impl FnMut(&StepRecord) + Send,
) -> PyResult<Option<Error>> {
    if sim.step_index().is_multiple_of(every) {
        sink(sim.record());
    }
    loop {
        let outcome = nopanic(py, || {
            for _ in 0..CHUNK_STEPS {
                if sim.is_finished() {
                    return Ok(true);
                }
                let r = sim.step()?;
                if r.step.is_multiple_of(every) {
                    sink(r);
                }
            }
            Ok(sim.is_finished())
        })?;
        match outcome {
            Ok(true) => return Ok(None),
            Ok(false) => py.check_signals()?,
            Err(e) => return Ok(Some(e)),
        }
    }
}

/// Runs `sim` recording every `every`-th step straight into a column-major
/// block ([`ColumnBlock`]), compacted if the run stopped early; the block,
/// its row count and the error that stopped the run, if any.
fn run_columns(
    py: Python<'_>,
    sim: &mut Simulator,
    every: u64,
) -> PyResult<(Vec<f64>, usize, Option<Error>)> {
    let cap = ((sim.config().n_steps - sim.step_index()) / every + 1) as usize;
    let Some(mut cols) = ColumnBlock::try_new(cap) else {
        let msg = format!(
            "every = {every}: {cap} records of {NCOL} columns do not fit in memory; \
             record fewer steps (a larger every)"
        );
        return Err(param_err(py, Some("every"), &msg));
    };
    let failure = run_records(py, sim, every, |r| cols.record(r))?;
    let (block, n) = cols.finish();
    Ok((block, n, failure))
}

/// One dig: its columns (`COLUMNS`), metrics and provenance.
#[pyclass(frozen, module = "excav._excav")]
pub struct Run {
    /// Column-major block: column c is `buf[c*rows .. (c+1)*rows]`.
    buf: Block,
    rows: usize,
    metrics: Metrics,
    status: &'static str,
    error: Option<String>,
    scenario: Scenario,
    every: u64,
}

/// Simulates a whole dig and returns its records as columns.
///
/// `controller`: "pd", "compliance", "adaptive" or "external" (zero torque
/// unless stepped with a `Simulator`); None keeps the scenario's
/// `control.controller` (compliance for the built-ins). `every`: keep every
/// n-th control step (step 0 included), as the CLI's `--every`. `check`:
/// raise SimulationError if the run fails (else return the partial run with
/// `status` "diverged" or "unreachable").
#[pyfunction]
#[pyo3(signature = (scenario, *, controller = None, every = None, check = true))]
pub fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controller: Option<&str>,
    every: Option<&Bound<'_, PyAny>>,
    check: bool,
) -> PyResult<Run> {
    let mut sc = scenario_arg(scenario)?;
    apply_controller(py, &mut sc, controller)?;
    let every = match every {
        Some(e) => integer(e, "every", 1)?,
        None => 1,
    };
    let build = &sc;
    let mut sim = detached(py, || build.build())?;
    let (block, n, failure) = run_columns(py, &mut sim, every)?;
    let (status, error) = match failure {
        None => ("ok", None),
        Some(e) if check => return Err(to_py(py, e)),
        Some(e) => (e.status(), Some(e.to_string())),
    };
    let metrics = sim.metrics();
    let buf = Arc::new(block);
    Ok(Run {
        buf,
        rows: n,
        metrics,
        status,
        error,
        scenario: sc,
        every,
    })
}

impl Run {
    fn index(&self, name: &str) -> PyResult<usize> {
        COLUMNS.iter().position(|c| *c == name).ok_or_else(|| {
            let hint = match nearest(name, COLUMNS) {
                Some(n) => format!("; did you mean {n:?}?"),
                None => "; Run.columns lists them".to_owned(),
            };
            PyKeyError::new_err(format!("no column {name:?}{hint}"))
        })
    }

    fn column(&self, c: usize) -> Column {
        Column::new(self.buf.clone(), c * self.rows, self.rows, COLUMNS[c])
    }

    fn csv_text_into(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(w, "{}", COLUMNS.join(","))?;
        let mut line = String::with_capacity(1024);
        for r in 0..self.rows {
            line.clear();
            for c in 0..NCOL {
                if c > 0 {
                    line.push(',');
                }
                push_f64(&mut line, self.buf[c * self.rows + r]);
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    }
}

#[pymethods]
impl Run {
    /// Column names (the CLI's CSV header, docs/conventions.md "Names").
    #[getter]
    fn columns(&self) -> Vec<&'static str> {
        COLUMNS.to_vec()
    }

    /// The column `name` (e.g. "tip_y", m), a zero-copy read-only view.
    fn __getitem__(&self, name: &str) -> PyResult<Column> {
        Ok(self.column(self.index(name)?))
    }

    fn __contains__(&self, name: &str) -> bool {
        COLUMNS.contains(&name)
    }

    /// Number of records (rows).
    fn __len__(&self) -> usize {
        self.rows
    }

    /// Every column by name (zero-copy views; e.g. `pandas.DataFrame(run.to_dict())`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (c, name) in COLUMNS.iter().enumerate() {
            d.set_item(*name, Py::new(py, self.column(c))?)?;
        }
        Ok(d)
    }

    /// Every column as a pandas DataFrame (one row per record, the columns
    /// of `columns` in order, `t_s` in s among them). pandas is optional.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::convert::data_frame(&self.to_dict(py)?, "Run.to_pandas", Some("record"))
    }

    /// Metrics (docs/conventions.md "Metrics of a run"): max_depth_err, rms_depth_err,
    /// final_x_err (m), peak_force_x/y (N), failures, max_x_f/y_f (m),
    /// joint_work (J), compliance_x/y (m/N), t_end (s), status, error.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metrics_dict(py, &self.metrics, self.status, self.error.as_deref())
    }

    /// "ok", or why the run failed ("diverged", "unreachable").
    #[getter]
    fn status(&self) -> &'static str {
        self.status
    }

    /// The failure message, or None.
    #[getter]
    fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// The scenario that ran (its `control.controller` is the controller used).
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.scenario.clone(),
        }
    }

    /// The controller that ran.
    #[getter]
    fn controller(&self) -> &'static str {
        self.scenario.controller.name()
    }

    /// Records kept: every n-th control step.
    #[getter]
    fn every(&self) -> u64 {
        self.every
    }

    /// Writes the CSV of `excav run --csv PATH --every N` (the same bytes) and
    /// its `PATH.meta` sidecar (provenance + scenario; `--scenario PATH.meta` reruns it).
    fn write_csv(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let meta = meta_text(
            &self.scenario.to_text(),
            &[
                (
                    "command",
                    format!(
                        "excav.simulate(scenario, controller={:?}, every={}).write_csv(...)",
                        self.controller(),
                        self.every
                    ),
                ),
                ("controller", self.controller().to_owned()),
                ("every", self.every.to_string()),
            ],
        );
        detached(py, || {
            excav_core::record::write_with_meta(&path, &meta, |w| self.csv_text_into(w))
        })
    }

    /// Writes an MCAP log for Foxglove, the file of `excav run --mcap PATH
    /// --mcap-every N` (N defaults to this run's `every`). The simulator is
    /// deterministic: this re-runs the same dig with the MCAP recorder attached.
    /// `start` is the log time of t = 0 (`excav run --mcap-start`): "epoch"
    /// (the default), "now", Unix seconds (a number or its text), or a UTC
    /// time "YYYY-MM-DDTHH:MM:SS[.f]Z".
    #[pyo3(signature = (path, *, every = None, start = None))]
    fn write_mcap(
        &self,
        py: Python<'_>,
        path: PathBuf,
        every: Option<&Bound<'_, PyAny>>,
        start: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let every = match every {
            Some(e) => integer(e, "every", 1)?,
            None => self.every,
        };
        let start_text = match start {
            None => "epoch".to_owned(),
            Some(v) if v.is_instance_of::<pyo3::types::PyString>() => v.extract::<String>()?,
            // Unix seconds as an int or a float: written out exactly (an
            // int) or to the ns (a float), then parsed as the text form.
            Some(v) if v.is_instance_of::<pyo3::types::PyBool>() => {
                return Err(pyo3::exceptions::PyTypeError::new_err(
                    "start: a bool is not a time; give \"epoch\", \"now\", Unix seconds or \"YYYY-MM-DDTHH:MM:SSZ\"",
                ));
            }
            Some(v) if v.is_instance_of::<pyo3::types::PyInt>() => v.str()?.to_string(),
            Some(v) if v.is_instance_of::<pyo3::types::PyFloat>() => {
                let x: f64 = v.extract()?;
                if x.is_finite() && x >= 0.0 {
                    format!("{x:.9}")
                } else {
                    format!("{x}")
                }
            }
            Some(v) => {
                return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "start: expected a str or Unix seconds (int or float), got {}",
                    v.get_type().name()?
                )));
            }
        };
        let start_ns = excav_core::record::mcap::parse_start_time("start", &start_text)
            .map_err(|e| crate::errors::to_py(py, e))?;
        let sc = &self.scenario;
        let provenance = [
            (
                "command",
                format!(
                    "excav.simulate(scenario, controller={:?}).write_mcap(..., every={every})",
                    self.controller()
                ),
            ),
            ("controller", self.controller().to_owned()),
            ("mcap_every", every.to_string()),
            ("mcap_start_ns", start_ns.to_string()),
        ];
        detached(py, || {
            let mut sim = sc.build()?;
            let mut rec = McapRecorder::for_simulator(&path, &sim, &sc.to_text(), &provenance)?
                .starting_at(start_ns);
            sim.run(every, &mut rec)?;
            rec.finish()
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "<excav.Run controller={} status={} rows={} every={} max_depth_err={:.4} m>",
            self.controller(),
            self.status,
            self.rows,
            self.every,
            self.metrics.max_depth_err
        )
    }
}

/// The names of a step's state, in order (SI units): see [`state_value`].
const STATE_KEYS: [&str; 15] = [
    "t",
    "step",
    "q",
    "qd",
    "tau",
    "tip",
    "tip_des",
    "tip_cmd",
    "force",
    "force_bk",
    "setpoint",
    "depth_err",
    "accommodation",
    "in_soil",
    "failures",
];

/// The value of state key `key` of record `r` (a float, an int, a bool or a
/// list of floats); None for another key.
fn state_value<'py>(
    py: Python<'py>,
    r: &StepRecord,
    key: &str,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let v2 = |v: &nalgebra::Vector2<f64>| vec![v[0], v[1]].into_pyobject(py).map(|o| o.into_any());
    let v3 = |v: &nalgebra::Vector3<f64>| {
        vec![v[0], v[1], v[2]]
            .into_pyobject(py)
            .map(|o| o.into_any())
    };
    Ok(Some(match key {
        "t" => r.t.into_pyobject(py)?.into_any(),
        "step" => r.step.into_pyobject(py)?.into_any(),
        "q" => v3(&r.q)?,
        "qd" => v3(&r.qd)?,
        "tau" => v3(&r.tau)?,
        "tip" => v2(&r.tip)?,
        "tip_des" => v2(&r.tip_des)?,
        "tip_cmd" => v2(&r.tip_cmd)?,
        "force" => v2(&r.force)?,
        "force_bk" => v2(&r.force_bk)?,
        "setpoint" => v2(&r.env)?,
        "depth_err" => r.depth_err.into_pyobject(py)?.into_any(),
        "accommodation" => v2(&r.ctrl.accommodation)?,
        "in_soil" => r.in_soil.into_pyobject(py)?.to_owned().into_any(),
        "failures" => r.failures.into_pyobject(py)?.into_any(),
        _ => return Ok(None),
    }))
}

/// The state of a record as a dict (SI units).
fn state_dict<'py>(py: Python<'py>, r: &StepRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for key in STATE_KEYS {
        d.set_item(key, state_value(py, r, key)?)?;
    }
    Ok(d)
}

/// The state of one step, as `Simulator.step` returns it: a read-only
/// mapping with the keys of `Simulator.state`, each value made when it is
/// read (so a step that returns it costs little).
#[pyclass(name = "StepState", module = "excav._excav", frozen, mapping)]
pub struct PyStepState {
    r: StepRecord,
}

#[pymethods]
impl PyStepState {
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        state_value(py, &self.r, key)?.ok_or_else(|| {
            let hint = nearest(key, STATE_KEYS)
                .map(|n| format!(" (did you mean {n:?}?)"))
                .unwrap_or_default();
            PyKeyError::new_err(format!("no state {key:?}{hint}"))
        })
    }

    fn __contains__(&self, key: &str) -> bool {
        STATE_KEYS.contains(&key)
    }

    fn __len__(&self) -> usize {
        STATE_KEYS.len()
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(STATE_KEYS.into_pyobject(py)?.try_iter()?.into_any())
    }

    /// The keys, in order.
    fn keys(&self) -> Vec<&'static str> {
        STATE_KEYS.to_vec()
    }

    /// The values, in the order of the keys.
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        STATE_KEYS
            .iter()
            .map(|k| Ok(state_value(py, &self.r, k)?.expect("a state key")))
            .collect()
    }

    /// (key, value) pairs, in order.
    fn items<'py>(&self, py: Python<'py>) -> PyResult<Vec<(&'static str, Bound<'py, PyAny>)>> {
        STATE_KEYS
            .iter()
            .map(|k| Ok((*k, state_value(py, &self.r, k)?.expect("a state key"))))
            .collect()
    }

    /// The value of `key`, or `default` for another key.
    #[pyo3(signature = (key, default = None))]
    fn get<'py>(
        &self,
        py: Python<'py>,
        key: &str,
        default: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        Ok(state_value(py, &self.r, key)?.or(default))
    }

    /// The state as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, &self.r)
    }

    /// Equal to a mapping with the same keys and values (a dict or another StepState).
    fn __eq__<'py>(&self, py: Python<'py>, other: &Bound<'py, PyAny>) -> PyResult<bool> {
        let other = match other.cast::<PyStepState>() {
            Ok(o) => o.get().to_dict(py)?.into_any(),
            Err(_) => other.clone(),
        };
        self.to_dict(py)?.eq(other)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("StepState({})", self.to_dict(py)?.repr()?))
    }
}

/// A dig stepped from Python, one control period (`sim.dt`) at a time.
///
/// A Simulator is used from one thread at a time: a call while another
/// thread's call is running raises `ExcavError` (status "busy") instead of
/// waiting or corrupting the run.
#[pyclass(name = "Simulator", module = "excav._excav", frozen)]
pub struct PySimulator {
    live: std::sync::Mutex<Live>,
    scenario: Scenario,
}

/// What stepping changes.
#[derive(Clone)]
pub(crate) struct Live {
    pub(crate) sim: Simulator,
    /// The error that ended the run, repeated by every later step.
    pub(crate) failure: Option<Error>,
}

impl PySimulator {
    /// The live simulator, or `ExcavError` if another thread is using it now.
    fn live(&self) -> PyResult<std::sync::MutexGuard<'_, Live>> {
        match self.live.try_lock() {
            Ok(g) => Ok(g),
            // A panic is caught inside the lock's holder: the state is whole.
            Err(std::sync::TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => {
                let e = crate::errors::ExcavError::new_err(
                    "this Simulator is in use by another thread: a Simulator is stepped \
                     from one thread at a time (give each thread its own Simulator, or \
                     guard it with a threading.Lock)",
                );
                Python::attach(|py| e.value(py).setattr("status", "busy"))?;
                Err(e)
            }
        }
    }
}

#[pymethods]
impl PySimulator {
    /// Builds the simulator at step 0 (at rest at the path start).
    /// `controller` as for `simulate`; with "external", pass the joint torques
    /// (N·m) to `step(tau=...)`.
    #[new]
    #[pyo3(signature = (scenario, *, controller = None))]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        controller: Option<&str>,
    ) -> PyResult<Self> {
        let mut sc = scenario_arg(scenario)?;
        apply_controller(py, &mut sc, controller)?;
        let build = &sc;
        let sim = detached(py, || build.build())?;
        Ok(PySimulator {
            live: std::sync::Mutex::new(Live { sim, failure: None }),
            scenario: sc,
        })
    }

    /// Advances `n` control periods (stopping at the end of the run) and
    /// returns the new `state`. With the "external" controller, `tau` (3
    /// torques, N·m) is held over these periods (and after, until given
    /// again). With a built-in controller, `accommodation` (x_f, y_f, m) is
    /// added to the controller's own from the next command on (the torque
    /// of the current period is already computed) and stays until given
    /// again. Raises SimulationError if the run fails (and again on every
    /// later step). A call of 64 periods or more releases the GIL while it
    /// runs; a shorter one keeps it (releasing it costs about as much as
    /// one period).
    #[pyo3(signature = (n = None, *, tau = None, accommodation = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        n: Option<&Bound<'_, PyAny>>,
        tau: Option<&Bound<'_, PyAny>>,
        accommodation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyStepState> {
        let mut live = self.live()?;
        if let Some(e) = &live.failure {
            return Err(to_py(py, e.clone()));
        }
        let n = match n {
            Some(n) => integer(n, "n", 0)?,
            None => 1,
        };
        if let Some(tau) = tau {
            let tau = fixed::<3>(tau, "tau")?;
            if live.sim.controller_mut().kind() != ControllerKind::External {
                return Err(param_err(
                    py,
                    Some("tau"),
                    &format!(
                        "tau: torques are set from Python only with controller=\"external\" (this simulator runs {:?})",
                        self.scenario.controller.name()
                    ),
                ));
            }
            live.sim.set_external_torque(tau);
        }
        if let Some(acc) = accommodation {
            let acc = fixed::<2>(acc, "accommodation")?;
            if live.sim.controller_mut().kind() == ControllerKind::External {
                return Err(param_err(
                    py,
                    Some("accommodation"),
                    "accommodation: an accommodation is added to a built-in controller's \
                     (pd, compliance, adaptive), not to controller=\"external\"",
                ));
            }
            live.sim.set_accommodation_offset(acc);
        }
        let (mut left, long) = (n, n >= DETACH_STEPS);
        while left > 0 && !live.sim.is_finished() {
            let chunk = left.min(CHUNK_STEPS);
            let sim = &mut live.sim;
            let res = nopanic_if(py, long, || {
                for _ in 0..chunk {
                    if sim.is_finished() {
                        break;
                    }
                    sim.step()?;
                }
                Ok::<(), Error>(())
            })?;
            if let Err(e) = res {
                live.failure = Some(e.clone());
                return Err(to_py(py, e));
            }
            left -= chunk;
            if left > 0 {
                py.check_signals()?;
            }
        }
        Ok(PyStepState {
            r: *live.sim.record(),
        })
    }

    /// The current step: t (s), step, q, qd (rad, rad/s), tau (N·m), tip,
    /// tip_des, tip_cmd (m), force, force_bk (N, bucket on soil), setpoint (m),
    /// depth_err (m), accommodation (m), in_soil, failures.
    #[getter(state)]
    fn current_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let live = self.live()?;
        state_dict(py, live.sim.record())
    }

    /// The current record as {column: value} (the names of `Run.columns`).
    #[getter]
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let live = self.live()?;
        let d = PyDict::new(py);
        for (name, v) in COLUMNS.iter().zip(row_values(live.sim.record())) {
            d.set_item(*name, v)?;
        }
        Ok(d)
    }

    /// True once the run is over: every control period integrated, or a
    /// failure (which every later step raises again).
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        let live = self.live()?;
        Ok(live.sim.is_finished() || live.failure.is_some())
    }

    /// Time now, s.
    #[getter]
    fn t(&self) -> PyResult<f64> {
        Ok(self.live()?.sim.time())
    }

    /// Control steps taken.
    #[getter]
    fn step_index(&self) -> PyResult<u64> {
        Ok(self.live()?.sim.step_index())
    }

    /// Control steps in the whole run.
    #[getter]
    fn n_steps(&self) -> PyResult<u64> {
        Ok(self.live()?.sim.config().n_steps)
    }

    /// Control period, s.
    #[getter]
    fn dt(&self) -> PyResult<f64> {
        Ok(self.live()?.sim.config().dt)
    }

    /// The controller closing the loop.
    #[getter]
    fn controller(&self) -> &'static str {
        self.scenario.controller.name()
    }

    /// The scenario this simulator was built from.
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.scenario.clone(),
        }
    }

    /// The arm model (for M, C, G, J in an external controller).
    #[getter]
    fn arm(&self) -> PyResult<PyArm> {
        Ok(PyArm {
            inner: *self.live()?.sim.arm(),
        })
    }

    /// Metrics so far; status is "running" before the end, then "ok", or the failure.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let live = self.live()?;
        let m = live.sim.metrics();
        match &live.failure {
            Some(e) => metrics_dict(py, &m, e.status(), Some(&e.to_string())),
            None if live.sim.is_finished() => metrics_dict(py, &m, "ok", None),
            None => metrics_dict(py, &m, "running", None),
        }
    }

    /// Restarts from step 0 (an external controller's torque returns to zero).
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        let mut live = self.live()?;
        let sim = &mut live.sim;
        detached(py, || sim.reset())?;
        live.failure = None;
        Ok(())
    }

    /// A snapshot of everything that determines this simulator's future:
    /// time and step, joint angles and rates, the held torque, the soil
    /// (set point, contact, carved terrain), the controller's filter and
    /// adaptation, the sensor and actuator internals, the metrics so far and
    /// a failure. `set_state` of it, on this simulator or another of the
    /// same scenario, steps on to the same bits as this one does from here.
    fn get_state(&self) -> PyResult<PySimulatorState> {
        Ok(PySimulatorState {
            live: self.live()?.clone(),
            scenario: self.scenario.clone(),
        })
    }

    /// Puts this simulator in the state `state` (from `get_state` of a
    /// simulator of the same scenario and controller).
    fn set_state(&self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let Ok(state) = state.cast::<PySimulatorState>() else {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "set_state(state): state must be a SimulatorState (from Simulator.get_state()), \
                 not {}",
                state.get_type().name()?
            )));
        };
        let py = state.py();
        let state = state.get();
        if state.scenario != self.scenario {
            return Err(param_err(
                py,
                Some("state"),
                "set_state(state): state is of another scenario or controller; allowed: \
                 a state from get_state() of a Simulator of this scenario and controller",
            ));
        }
        *self.live()? = state.live.clone();
        Ok(())
    }

    /// An independent copy, at the same state (`copy.copy`).
    fn __copy__(&self) -> PyResult<PySimulator> {
        Ok(PySimulator {
            live: std::sync::Mutex::new(self.live()?.clone()),
            scenario: self.scenario.clone(),
        })
    }

    /// The same as `__copy__`: a simulator shares nothing with its copy.
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> PyResult<PySimulator> {
        self.__copy__()
    }

    /// Pickles as the scenario's text, the state's words and the failure.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Pickled<'py>> {
        let live = self.live()?;
        pickled(py, "_simulator_from_pickle", &self.scenario, &live)
    }

    fn __repr__(&self) -> PyResult<String> {
        let live = self.live()?;
        Ok(format!(
            "<excav.Simulator controller={} t={} s step={}/{}>",
            self.scenario.controller.name(),
            live.sim.time(),
            live.sim.step_index(),
            live.sim.config().n_steps
        ))
    }
}

/// A snapshot of a `Simulator` (`Simulator.get_state()`), immutable: give
/// it to `Simulator.set_state` to go back to it.
#[pyclass(name = "SimulatorState", module = "excav._excav", frozen)]
pub struct PySimulatorState {
    pub(crate) live: Live,
    pub(crate) scenario: Scenario,
}

#[pymethods]
impl PySimulatorState {
    /// Simulated time of the snapshot, s.
    #[getter]
    fn t(&self) -> f64 {
        self.live.sim.time()
    }

    /// Control step of the snapshot.
    #[getter]
    fn step_index(&self) -> u64 {
        self.live.sim.step_index()
    }

    /// The record at the snapshot, as `Simulator.state`.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, self.live.sim.record())
    }

    /// The scenario of the simulator it was taken from.
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.scenario.clone(),
        }
    }

    /// Itself: a snapshot never changes.
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// Itself: a snapshot never changes.
    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    /// Pickles as the scenario's text, the state's words and the failure.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Pickled<'py>> {
        pickled(py, "_state_from_pickle", &self.scenario, &self.live)
    }

    fn __repr__(&self) -> String {
        format!(
            "<excav.SimulatorState controller={} t={} s step={}>",
            self.scenario.controller.name(),
            self.live.sim.time(),
            self.live.sim.step_index()
        )
    }
}

/// A run's failure as plain values: (kind, t, step, x, y).
type FailureArgs = Option<(String, f64, u64, f64, f64)>;

/// What `__reduce__` returns: the function that rebuilds the object and its
/// arguments (scenario text, the state's words as little-endian bytes, the
/// failure).
type Pickled<'py> = (
    Bound<'py, PyAny>,
    (String, Bound<'py, PyBytes>, FailureArgs),
);

/// The pickle of a simulator (or its snapshot) built from `scenario`.
fn pickled<'py>(
    py: Python<'py>,
    ctor: &str,
    scenario: &Scenario,
    live: &Live,
) -> PyResult<Pickled<'py>> {
    let failure = match &live.failure {
        None => None,
        Some(Error::Diverged { t, step }) => Some(("diverged".to_string(), *t, *step, 0.0, 0.0)),
        Some(Error::Unreachable { t, step, x, y }) => {
            Some(("unreachable".to_string(), *t, *step, *x, *y))
        }
        Some(e) => {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "cannot pickle a Simulator that failed with: {e}"
            )));
        }
    };
    let bytes: Vec<u8> = live
        .sim
        .save_state()
        .iter()
        .flat_map(|w| w.to_le_bytes())
        .collect();
    let f = py.import("excav._excav")?.getattr(ctor)?;
    Ok((f, (scenario.to_text(), PyBytes::new(py, &bytes), failure)))
}

/// The simulator (with its failure) and scenario a pickle describes.
fn unpickled(
    py: Python<'_>,
    text: &str,
    state: &[u8],
    failure: FailureArgs,
) -> PyResult<(Live, Scenario)> {
    let bad = || {
        param_err(
            py,
            Some("state"),
            "a pickled Simulator's state does not fit its scenario (another excav version?)",
        )
    };
    let sc = Scenario::from_text(text, "<pickle>").map_err(|e| to_py(py, e))?;
    let mut sim = detached(py, || sc.build())?;
    if !state.len().is_multiple_of(8) {
        return Err(bad());
    }
    let words: Vec<u64> = state
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    sim.load_state(&words).map_err(|_| bad())?;
    let failure = match failure {
        None => None,
        Some((kind, t, step, _, _)) if kind == "diverged" => Some(Error::Diverged { t, step }),
        Some((kind, t, step, x, y)) if kind == "unreachable" => {
            Some(Error::Unreachable { t, step, x, y })
        }
        Some(_) => return Err(bad()),
    };
    Ok((Live { sim, failure }, sc))
}

/// Rebuilds a pickled `Simulator`.
#[pyfunction]
pub fn _simulator_from_pickle(
    py: Python<'_>,
    text: &str,
    state: &[u8],
    failure: FailureArgs,
) -> PyResult<PySimulator> {
    let (live, scenario) = unpickled(py, text, state, failure)?;
    Ok(PySimulator {
        live: std::sync::Mutex::new(live),
        scenario,
    })
}

/// Rebuilds a pickled `SimulatorState`.
#[pyfunction]
pub fn _state_from_pickle(
    py: Python<'_>,
    text: &str,
    state: &[u8],
    failure: FailureArgs,
) -> PyResult<PySimulatorState> {
    let (live, scenario) = unpickled(py, text, state, failure)?;
    Ok(PySimulatorState { live, scenario })
}

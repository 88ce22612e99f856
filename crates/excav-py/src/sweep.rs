//! Monte Carlo sweeps: the core's [`SweepSpec`] run locally (threads, Ctrl-C
//! between samples) or by shards of sample indices (for any Python executor:
//! a shard's outcome crosses processes as plain lists), and `SweepResult`.
//!
//! Determinism is the core's: sample i depends only on (scenario, seed, i),
//! so shards merged in index order equal the local sweep exactly.

use crate::column::{Block, Column};
use crate::convert::type_name;
use crate::errors::{detached, nopanic, param_err, to_py};
use crate::scenario::{PyScenario, scenario_arg};
use crate::sim::nearest;
use excav_core::scenario::KEYS;
use excav_core::sweep::{
    Dist, DrawnValue, Lanes, PlainOutcome, ReadSample, SampleResult, Stats, SweepCsv, SweepSpec,
    Vary, default_vary, sweep_meta,
};
use excav_core::{ControllerKind, Error, Metrics, Scenario};
use pyo3::IntoPyObjectExt;
use pyo3::exceptions::{PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyList, PyString, PyTuple};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// How often a running sweep looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// The least time between two calls of a sweep's progress callback.
const PROGRESS_EVERY: Duration = Duration::from_millis(200);

/// Sweeps cancelled by their caller (`_cancel_sweep`), by token: how a
/// KeyboardInterrupt in the thread that waits on an executor stops the shards
/// running in this process's worker threads, which see no signals.
static CANCELLED: std::sync::Mutex<Vec<u64>> = std::sync::Mutex::new(Vec::new());

/// The next sweep token.
static NEXT_TOKEN: AtomicU64 = AtomicU64::new(1);

fn cancelled(token: u64) -> bool {
    CANCELLED.lock().is_ok_and(|v| v.contains(&token))
}

/// A new token for a sweep's shards (`_run_shard(..., token=)`).
#[pyfunction]
pub fn _sweep_token() -> u64 {
    NEXT_TOKEN.fetch_add(1, Ordering::Relaxed)
}

/// Stops the shards of sweep `token` running in this process (within 50 ms).
#[pyfunction]
pub fn _cancel_sweep(token: u64) {
    if let Ok(mut v) = CANCELLED.lock() {
        v.push(token);
    }
}

/// Number of metrics (`Metrics::NAMES`).
const NMETRIC: usize = Metrics::NAMES.len();

/// A successful run's metrics as stored: `Metrics::values()` (in the order
/// of `Metrics::NAMES`) and `t_end`, s — plain numbers, so shards carry them
/// across processes whatever fields `Metrics` grows.
#[derive(Debug, Clone, PartialEq)]
struct MetricRow {
    values: Vec<f64>,
    t_end: f64,
}

impl MetricRow {
    fn of(m: &Metrics) -> Self {
        MetricRow {
            values: m.values().to_vec(),
            t_end: m.t_end,
        }
    }
}

/// One (sample, controller) outcome as stored: metrics, or (status, message).
type Outcome = Result<MetricRow, (String, String)>;

/// One sample as stored.
#[derive(Debug, Clone)]
struct Row {
    drawn: Vec<DrawnValue>,
    runs: Vec<Outcome>,
}

fn row_of(r: SampleResult) -> Row {
    Row {
        drawn: r.drawn,
        runs: r
            .runs
            .into_iter()
            .map(|o| {
                o.result
                    .map(|m| MetricRow::of(&m))
                    .map_err(|e| (e.status().to_owned(), e.to_string()))
            })
            .collect(),
    }
}

/// Controller names to kinds (sweeps run closed-loop controllers only).
fn controllers_arg(py: Python<'_>, names: &[String]) -> PyResult<Vec<ControllerKind>> {
    if names.is_empty() {
        return Err(param_err(
            py,
            Some("controllers"),
            "controllers: expected one or more of pd, compliance, adaptive",
        ));
    }
    names
        .iter()
        .map(|n| {
            ControllerKind::parse(n)
                .filter(|k| *k != ControllerKind::External)
                .ok_or_else(|| {
                    param_err(
                        py,
                        Some("controllers"),
                        &format!("controllers: expected pd, compliance or adaptive, got {n:?}"),
                    )
                })
        })
        .collect()
}

/// Parses `KEY=DIST` specs (None: the core's default soil uncertainty).
fn vary_arg(vary: Option<Vec<String>>) -> Result<Vec<Vary>, Error> {
    match vary {
        None => Ok(default_vary()),
        Some(v) => v.iter().map(|s| Vary::parse(s)).collect(),
    }
}

/// The validated spec of a whole sweep (range 0..samples).
fn spec_of(
    py: Python<'_>,
    base: Scenario,
    vary: Option<Vec<String>>,
    controllers: &[String],
    samples: u64,
    seed: u64,
) -> PyResult<SweepSpec> {
    let controllers = controllers_arg(py, controllers)?;
    detached(py, move || {
        let spec = SweepSpec {
            base,
            controllers,
            vary: vary_arg(vary)?,
            samples,
            seed,
            range: (0, samples),
        };
        spec.validate()?;
        Ok(spec)
    })
}

/// Runs `spec` (its range) on `threads` threads with the GIL released; this
/// thread looks for Ctrl-C every 50 ms and, on one, cancels the workers
/// (each finishes its current sample) and raises KeyboardInterrupt.
///
/// `progress`, if given, is called as `progress(done, total)` (samples) from
/// this thread with the GIL held: at most every [`PROGRESS_EVERY`] while the
/// count moves, and once at the end; an exception it raises cancels the
/// sweep and propagates.
fn run_spec(
    py: Python<'_>,
    spec: &SweepSpec,
    threads: usize,
    lanes: &str,
    progress: Option<Py<PyAny>>,
    mut csv: Option<&mut SweepCsv>,
    token: Option<u64>,
) -> PyResult<Vec<Row>> {
    // "WIDTH" or "WIDTH:ISA" (the Python wrapper's `lanes=` and `isa=`).
    let (width, isa) = lanes.split_once(':').unwrap_or((lanes, "auto"));
    let lanes = Lanes::parse_on("lanes", width, "isa", isa).map_err(|e| to_py(py, e))?;
    let cancel = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let total = spec.range.1 - spec.range.0;
    let (interrupt, joined) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = std::sync::mpsc::channel::<()>();
            let (cancel, done) = (&cancel, &done);
            let worker = s.spawn(move || {
                let mut rows = Vec::with_capacity(total.min(1 << 16) as usize);
                let complete = spec.run_lanes(threads, lanes, cancel, |r| {
                    if let Some(csv) = csv.as_mut() {
                        csv.push(&r);
                    }
                    rows.push(row_of(r));
                    done.fetch_add(1, Ordering::Relaxed);
                });
                drop(tx);
                (complete, rows)
            });
            let mut interrupt = None;
            let (mut told, mut told_at) = (u64::MAX, std::time::Instant::now());
            loop {
                let finished = !matches!(
                    rx.recv_timeout(SIGNAL_POLL),
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout)
                );
                let n = done.load(Ordering::Relaxed);
                let report = progress.is_some()
                    && n != told
                    && (finished || told_at.elapsed() >= PROGRESS_EVERY);
                let r = Python::attach(|py| {
                    py.check_signals()?;
                    if token.is_some_and(cancelled) {
                        return Err(crate::errors::ExcavError::new_err(
                            "the sweep was cancelled by its caller",
                        ));
                    }
                    if report && let Some(f) = &progress {
                        f.call1(py, (n, total))?;
                    }
                    Ok::<(), PyErr>(())
                });
                if report {
                    (told, told_at) = (n, std::time::Instant::now());
                }
                if let Err(e) = r {
                    cancel.store(true, Ordering::Relaxed);
                    interrupt = Some(e);
                    break;
                }
                if finished {
                    break;
                }
            }
            (interrupt, worker.join())
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    match joined {
        Ok((true, rows)) => Ok(rows),
        Ok((false, _)) => Err(crate::errors::ExcavError::new_err(
            "the sweep was cancelled",
        )),
        Err(p) => Err(crate::errors::panic_err(p)),
    }
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs a whole sweep here (threads; Ctrl-C between samples); with `csv`,
/// streams its rows there (resuming the partial file with `resume`).
#[pyfunction]
#[pyo3(signature = (scenario, vary, controllers, samples, seed, threads = None, lanes = "auto", progress = None, csv = None, resume = false))]
#[allow(clippy::too_many_arguments)]
pub fn _sweep_local(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    vary: Option<Vec<String>>,
    controllers: Vec<String>,
    samples: u64,
    seed: u64,
    threads: Option<usize>,
    lanes: &str,
    progress: Option<Py<PyAny>>,
    csv: Option<PathBuf>,
    resume: bool,
) -> PyResult<SweepResult> {
    let base = scenario_arg(scenario)?;
    let spec = spec_of(py, base, vary, &controllers, samples, seed)?;
    let threads = threads.unwrap_or_else(default_threads).max(1);
    let Some(path) = csv else {
        let rows = run_spec(py, &spec, threads, lanes, progress, None, None)?;
        return SweepResult::new(py, spec, rows);
    };
    let (mut file, mut rows) = open_csv(py, &spec, &path, resume)?;
    let todo = SweepSpec {
        range: (rows.len() as u64, spec.range.1),
        ..spec.clone()
    };
    if todo.range.0 < todo.range.1 {
        match run_spec(py, &todo, threads, lanes, progress, Some(&mut file), None) {
            Ok(more) => rows.extend(more),
            Err(e) => return Err(interrupted(py, e, file)),
        }
    }
    let command = format!(
        "excav.sweep(scenario, samples={samples}, seed={seed}, csv={:?})",
        path.display().to_string()
    );
    detached(py, || file.finish(&spec, &command))?;
    SweepResult::new(py, spec, rows)
}

/// Opens the streamed CSV of `spec` (resuming its partial file with
/// `resume`): the handle and the samples already in it.
fn open_csv(
    py: Python<'_>,
    spec: &SweepSpec,
    path: &std::path::Path,
    resume: bool,
) -> PyResult<(SweepCsv, Vec<Row>)> {
    let key = |e: Error| match e {
        // Python's argument, not the CLI's flag.
        Error::InvalidParameter { value, allowed, .. } => Error::InvalidParameter {
            key: "resume".into(),
            value,
            allowed: allowed
                .replace("--resume", "resume=True")
                .replace("--csv", "csv="),
        },
        other => other,
    };
    detached(py, || {
        let (file, earlier) = SweepCsv::open(spec, path, resume).map_err(key)?;
        let rows = earlier
            .into_iter()
            .map(|r| row_of_read(spec, r))
            .collect::<Result<Vec<_>, Error>>()?;
        Ok((file, rows))
    })
}

/// A sample read back from a partial CSV, as stored: the drawn values as the
/// spec draws them, and for a run that succeeded, `t_end` = the end of its
/// run (which the CSV does not hold: a successful run reaches its last step).
fn row_of_read(spec: &SweepSpec, r: ReadSample) -> Result<Row, Error> {
    let (drawn, sc) = spec.sample(r.index);
    let mut end = None;
    let mut runs = Vec::with_capacity(r.runs.len());
    for run in r.runs {
        runs.push(match run {
            Ok(v) => {
                let t_end = match end {
                    Some(t) => t,
                    None => {
                        let sim = sc.clone()?.build()?;
                        let t = sim.config().n_steps as f64 * sim.config().dt;
                        end = Some(t);
                        t
                    }
                };
                Ok(MetricRow {
                    values: v.to_vec(),
                    t_end,
                })
            }
            Err(failed) => Err(failed),
        });
    }
    Ok(Row { drawn, runs })
}

/// `e` (a KeyboardInterrupt, an error of the progress callback) with the
/// partial file kept and named in a note.
fn interrupted(py: Python<'_>, e: PyErr, file: SweepCsv) -> PyErr {
    if let Ok(Some(p)) = file.interrupt() {
        let note = format!(
            "the rows so far are in {}: the same excav.sweep(...) call with resume=True continues",
            p.display()
        );
        let _ = e.value(py).call_method1("add_note", (note,));
    }
    e
}

/// A sweep's CSV streamed from Python while shards come back from an
/// executor, in sample order (the core's `SweepCsv`).
#[pyclass(module = "excav._excav")]
pub struct _SweepCsv {
    csv: Option<SweepCsv>,
    spec: SweepSpec,
}

/// Opens the streamed CSV of a sharded sweep: the handle, and the samples
/// already in the partial file (with `resume`) as a shard's plain data.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn _sweep_csv_open<'py>(
    py: Python<'py>,
    scenario_text: &str,
    vary: Vec<String>,
    controllers: Vec<String>,
    samples: u64,
    seed: u64,
    path: PathBuf,
    resume: bool,
) -> PyResult<(_SweepCsv, Bound<'py, PyList>)> {
    let text = scenario_text.to_owned();
    let base = detached(py, move || Scenario::from_text(&text, "<shard>"))?;
    let spec = spec_of(py, base, Some(vary), &controllers, samples, seed)?;
    let (csv, rows) = open_csv(py, &spec, &path, resume)?;
    let part = plain_part(py, 0, &rows)?;
    Ok((
        _SweepCsv {
            csv: Some(csv),
            spec,
        },
        part,
    ))
}

#[pymethods]
impl _SweepCsv {
    /// Appends a shard's samples (`_sweep_shard`'s plain data, in order).
    fn push(&mut self, py: Python<'_>, part: &Bound<'_, PyAny>) -> PyResult<()> {
        let (nvary, nctrl) = (self.spec.vary.len(), self.spec.controllers.len());
        let Some(csv) = self.csv.as_mut() else {
            return Err(crate::errors::ExcavError::new_err(
                "the sweep CSV is closed",
            ));
        };
        for item in part.try_iter()? {
            let (index, row) = row_from(py, &item?, nvary, nctrl)?;
            csv.push_plain(index, &row.drawn, plain(&self.spec.controllers, &row));
        }
        Ok(())
    }

    /// Keeps the partial file (an interrupted sweep): its path, or None.
    fn interrupt(&mut self) -> Option<PathBuf> {
        self.csv.take().and_then(|c| c.interrupt().ok().flatten())
    }

    /// Completes the file and its `.meta` (`command` for the provenance).
    fn finish(&mut self, py: Python<'_>, command: &str) -> PyResult<()> {
        let Some(csv) = self.csv.take() else {
            return Err(crate::errors::ExcavError::new_err(
                "the sweep CSV is closed",
            ));
        };
        let spec = &self.spec;
        detached(py, || csv.finish(spec, command))
    }
}

/// A row's runs as the core's plain outcomes, with their controllers.
fn plain<'a>(
    controllers: &'a [ControllerKind],
    row: &'a Row,
) -> impl Iterator<Item = (ControllerKind, PlainOutcome<'a>)> + 'a {
    controllers.iter().zip(&row.runs).map(|(c, run)| {
        let res: PlainOutcome<'_> = match run {
            Ok(m) => Ok(&m.values[..]),
            Err((status, msg)) => Err((status.as_str(), msg.as_str())),
        };
        (*c, res)
    })
}

/// Validates a sweep for sharding: returns (scenario text, `KEY=DIST` specs)
/// that every shard reads back to the same spec.
#[pyfunction]
pub fn _sweep_plan(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    vary: Option<Vec<String>>,
    controllers: Vec<String>,
    samples: u64,
    seed: u64,
) -> PyResult<(String, Vec<String>)> {
    let base = scenario_arg(scenario)?;
    let spec = spec_of(py, base, vary, &controllers, samples, seed)?;
    Ok((
        spec.base.to_text(),
        spec.vary.iter().map(Vary::text).collect(),
    ))
}

/// Runs samples start..end of a sweep and returns them as plain data: a list
/// of (index, drawn values, [(metrics or None, status, message) per controller]).
#[pyfunction]
#[pyo3(signature = (scenario_text, vary, controllers, samples, seed, start, end, threads = 1, lanes = "auto", token = None))]
#[allow(clippy::too_many_arguments)]
pub fn _sweep_shard<'py>(
    py: Python<'py>,
    scenario_text: &str,
    vary: Vec<String>,
    controllers: Vec<String>,
    samples: u64,
    seed: u64,
    start: u64,
    end: u64,
    threads: usize,
    lanes: &str,
    token: Option<u64>,
) -> PyResult<Bound<'py, PyList>> {
    let text = scenario_text.to_owned();
    let base = detached(py, move || Scenario::from_text(&text, "<shard>"))?;
    let mut spec = spec_of(py, base, Some(vary), &controllers, samples, seed)?;
    spec.range = (start, end);
    detached(py, || spec.validate())?;
    let rows = run_spec(py, &spec, threads.max(1), lanes, None, None, token)?;
    plain_part(py, start, &rows)
}

/// Rows from sample `start` on as a shard's plain data: (index, drawn
/// values, [(metrics and t_end, or None; status; message) per controller]).
fn plain_part<'py>(py: Python<'py>, start: u64, rows: &[Row]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for (i, row) in (start..).zip(rows) {
        let drawn = PyList::empty(py);
        for d in &row.drawn {
            match d {
                DrawnValue::Num(v) => drawn.append(*v)?,
                DrawnValue::Word(w) => drawn.append(w.as_str())?,
            }
        }
        let runs = PyList::empty(py);
        for o in &row.runs {
            match o {
                Ok(m) => {
                    let mut v = m.values.clone();
                    v.push(m.t_end);
                    runs.append((v, "ok", py.None()))?
                }
                Err((status, msg)) => runs.append((py.None(), status.as_str(), msg.as_str()))?,
            }
        }
        out.append((i, drawn, runs))?;
    }
    Ok(out)
}

fn bad_part(py: Python<'_>, why: &str) -> PyErr {
    param_err(py, Some("parts"), &format!("shard data: {why}"))
}

/// Reads one sample back from `_sweep_shard`'s plain data.
fn row_from(
    py: Python<'_>,
    item: &Bound<'_, PyAny>,
    nvary: usize,
    nctrl: usize,
) -> PyResult<(u64, Row)> {
    let (index, drawn, runs): (u64, Bound<'_, PyList>, Bound<'_, PyList>) = item
        .extract()
        .map_err(|_| bad_part(py, "expected (index, drawn, runs) tuples"))?;
    if drawn.len() != nvary || runs.len() != nctrl {
        return Err(bad_part(py, "wrong number of drawn values or runs"));
    }
    let mut row = Row {
        drawn: Vec::with_capacity(nvary),
        runs: Vec::with_capacity(nctrl),
    };
    for d in drawn.iter() {
        if let Ok(s) = d.cast::<PyString>() {
            row.drawn.push(DrawnValue::Word(s.to_cow()?.into_owned()));
        } else if let Ok(f) = d.cast::<PyFloat>() {
            row.drawn.push(DrawnValue::Num(f.value()));
        } else {
            return Err(bad_part(py, "drawn values are float or str"));
        }
    }
    for r in runs.iter() {
        let (m, status, msg): (Option<Vec<f64>>, String, Option<String>) = r
            .extract()
            .map_err(|_| bad_part(py, "runs are (metrics, status, message)"))?;
        row.runs.push(match m {
            Some(mut v) if v.len() == NMETRIC + 1 => {
                let t_end = v.pop().unwrap_or(f64::NAN);
                Ok(MetricRow { values: v, t_end })
            }
            Some(_) => return Err(bad_part(py, "wrong number of metrics")),
            None => Err((status, msg.unwrap_or_default())),
        });
    }
    Ok((index, row))
}

/// Merges shards (`_sweep_shard` outputs, in index order) into a SweepResult.
#[pyfunction]
pub fn _sweep_merge(
    py: Python<'_>,
    scenario_text: &str,
    vary: Vec<String>,
    controllers: Vec<String>,
    samples: u64,
    seed: u64,
    parts: Vec<Bound<'_, PyAny>>,
) -> PyResult<SweepResult> {
    let text = scenario_text.to_owned();
    let base = detached(py, move || Scenario::from_text(&text, "<shard>"))?;
    let spec = spec_of(py, base, Some(vary), &controllers, samples, seed)?;
    let (nvary, nctrl) = (spec.vary.len(), spec.controllers.len());
    let mut rows = Vec::with_capacity(samples.min(1 << 16) as usize);
    for part in parts {
        for item in part.try_iter()? {
            let (index, row) = row_from(py, &item?, nvary, nctrl)?;
            if index != rows.len() as u64 {
                return Err(bad_part(
                    py,
                    &format!("sample {index} out of order (expected {})", rows.len()),
                ));
            }
            rows.push(row);
        }
    }
    if rows.len() as u64 != samples {
        return Err(bad_part(
            py,
            &format!("{} samples merged, expected {samples}", rows.len()),
        ));
    }
    SweepResult::new(py, spec, rows)
}

/// The default varied keys as `KEY=DIST` (every soil K, B, M and S_dist coefficient ×U(0.7, 1.3)).
#[pyfunction]
pub fn _default_vary() -> Vec<String> {
    default_vary().iter().map(Vary::text).collect()
}

/// Parses `KEY=DIST` with the CLI's grammar: (key, kind, args, relative,
/// canonical text); kind is const, uniform, normal, lognormal or choice.
#[pyfunction]
pub fn _parse_vary<'py>(py: Python<'py>, spec: &str) -> PyResult<Bound<'py, PyTuple>> {
    let v = Vary::parse(spec).map_err(|e| to_py(py, e))?;
    let (kind, args): (&str, Bound<'py, PyList>) = match &v.dist {
        Dist::Const(c) => ("const", PyList::new(py, [*c])?),
        Dist::Uniform(a, b) => ("uniform", PyList::new(py, [*a, *b])?),
        Dist::Normal(a, b) => ("normal", PyList::new(py, [*a, *b])?),
        Dist::LogNormal(a, b) => ("lognormal", PyList::new(py, [*a, *b])?),
        Dist::Choice(c) => {
            let l = PyList::empty(py);
            for s in c {
                match s.parse::<f64>() {
                    Ok(x) => l.append(x)?,
                    Err(_) => l.append(s.as_str())?,
                }
            }
            ("choice", l)
        }
    };
    (v.key.clone(), kind, args, v.relative, v.text()).into_pyobject(py)
}

/// Checks a distribution's text with the CLI's grammar and returns its canonical form.
#[pyfunction]
pub fn _check_dist(py: Python<'_>, text: &str) -> PyResult<String> {
    let key = KEYS[0].key;
    match Vary::parse(&format!("{key}={text}")) {
        Ok(v) => Ok(v.text()[key.len() + 1..].to_owned()),
        Err(Error::InvalidParameter { value, allowed, .. }) => Err(param_err(
            py,
            Some("distribution"),
            &format!("invalid distribution {value:?}: allowed is {allowed}"),
        )),
        Err(e) => Err(to_py(py, e)),
    }
}

/// The outcome of a Monte Carlo sweep: per sample the drawn parameters and,
/// per controller, the metrics and status.
#[pyclass(frozen, module = "excav._excav")]
pub struct SweepResult {
    spec: SweepSpec,
    rows: Vec<Row>,
    /// Column-major numeric block: drawn values (NaN for words), then per
    /// controller the metrics of `Metrics::NAMES` (NaN where the run failed).
    block: Block,
    /// Names of the block's columns.
    names: Vec<String>,
}

impl SweepResult {
    fn new(py: Python<'_>, spec: SweepSpec, rows: Vec<Row>) -> PyResult<Self> {
        let mut names: Vec<String> = spec.vary.iter().map(|v| v.key.clone()).collect();
        for c in &spec.controllers {
            for m in Metrics::NAMES {
                names.push(format!("{}.{m}", c.name()));
            }
        }
        let n = rows.len();
        let (nvary, nctrl) = (spec.vary.len(), spec.controllers.len());
        let rows_ref = &rows;
        let block = nopanic(py, move || {
            let mut b = Vec::with_capacity((nvary + nctrl * NMETRIC) * n);
            for j in 0..nvary {
                b.extend(rows_ref.iter().map(|r| match &r.drawn[j] {
                    DrawnValue::Num(v) => *v,
                    _ => f64::NAN,
                }));
            }
            for c in 0..nctrl {
                for k in 0..NMETRIC {
                    b.extend(rows_ref.iter().map(|r| match &r.runs[c] {
                        Ok(m) => m.values[k],
                        Err(_) => f64::NAN,
                    }));
                }
            }
            Arc::new(b)
        })?;
        Ok(SweepResult {
            spec,
            rows,
            block,
            names,
        })
    }

    fn ctrl_index(&self, name: &str) -> Option<usize> {
        self.spec.controllers.iter().position(|c| c.name() == name)
    }

    /// Metric `k` of controller `c` per sample (None where the run failed).
    fn metric(&self, c: usize, k: usize) -> impl Iterator<Item = Option<f64>> + '_ {
        self.rows
            .iter()
            .map(move |r| r.runs[c].as_ref().ok().map(|m| m.values[k]))
    }

    /// The core's statistics of metric `k` for controller `c` over its successful runs.
    fn stats(&self, c: usize, k: usize) -> Stats {
        let v: Vec<f64> = self.metric(c, k).flatten().collect();
        Stats::of(&v)
    }

    /// Paired comparison of controller `c` with the baseline (controller 0)
    /// on metric `k`, over samples where both succeeded, as the core's
    /// `Summary::paired`: (pairs, share where `c` is strictly lower, median
    /// of baseline − c).
    fn paired(&self, c: usize, k: usize) -> (usize, f64, f64) {
        excav_core::sweep::paired(self.metric(0, k).zip(self.metric(c, k)))
    }

    /// Failed runs of controller `c` by status word, in order of first appearance.
    fn failures(&self, c: usize) -> Vec<(&str, usize)> {
        let mut out: Vec<(&str, usize)> = Vec::new();
        for r in &self.rows {
            if let Err((status, _)) = &r.runs[c] {
                match out.iter_mut().find(|(w, _)| w == status) {
                    Some((_, k)) => *k += 1,
                    None => out.push((status.as_str(), 1)),
                }
            }
        }
        out
    }

    fn csv_into(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(w, "{}", excav_core::sweep::csv_header(&self.spec))?;
        let mut out = String::new();
        for (i, row) in self.rows.iter().enumerate() {
            out.clear();
            excav_core::sweep::push_csv_rows(
                i as u64,
                &row.drawn,
                plain(&self.spec.controllers, row),
                &mut out,
            );
            w.write_all(out.as_bytes())?;
        }
        Ok(())
    }

    fn statuses(&self, c: usize) -> Vec<&str> {
        self.rows
            .iter()
            .map(|r| match &r.runs[c] {
                Ok(_) => "ok",
                Err((s, _)) => s.as_str(),
            })
            .collect()
    }

    fn errors(&self, c: usize) -> Vec<Option<&str>> {
        self.rows
            .iter()
            .map(|r| match &r.runs[c] {
                Ok(_) => None,
                Err((_, m)) => Some(m.as_str()),
            })
            .collect()
    }

    fn all_names(&self) -> Vec<String> {
        let nvary = self.spec.vary.len();
        let mut out: Vec<String> = self.names[..nvary].to_vec();
        for (c, k) in self.spec.controllers.iter().enumerate() {
            let base = nvary + c * NMETRIC;
            out.extend(self.names[base..base + NMETRIC].iter().cloned());
            out.push(format!("{}.status", k.name()));
            out.push(format!("{}.error", k.name()));
        }
        out
    }
}

fn same_outcome(a: &Outcome, b: &Outcome) -> bool {
    match (a, b) {
        (Ok(x), Ok(y)) => {
            x.values.len() == y.values.len()
                && x.values
                    .iter()
                    .zip(&y.values)
                    .all(|(p, q)| p.to_bits() == q.to_bits())
                && x.t_end.to_bits() == y.t_end.to_bits()
        }
        (Err(x), Err(y)) => x == y,
        _ => false,
    }
}

fn same_drawn(a: &DrawnValue, b: &DrawnValue) -> bool {
    match (a, b) {
        (DrawnValue::Num(x), DrawnValue::Num(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

#[pymethods]
impl SweepResult {
    /// Total number of samples.
    #[getter]
    fn samples(&self) -> u64 {
        self.spec.samples
    }

    /// The seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.spec.seed
    }

    /// Controllers, in order (the first is the baseline of paired comparisons).
    #[getter]
    fn controllers(&self) -> Vec<&'static str> {
        self.spec.controllers.iter().map(|c| c.name()).collect()
    }

    /// The varied keys as the CLI's `KEY=DIST` texts.
    #[getter]
    fn vary(&self) -> Vec<String> {
        self.spec.vary.iter().map(Vary::text).collect()
    }

    /// The base scenario.
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.spec.base.clone(),
        }
    }

    /// Column names: each varied key (drawn values), then per controller
    /// `CONTROLLER.METRIC` for `Metrics::NAMES`, `CONTROLLER.status` and `CONTROLLER.error`.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.all_names()
    }

    fn __len__(&self) -> usize {
        self.rows.len()
    }

    /// A column by name (or a `(controller, metric)` tuple): drawn values or
    /// metrics as a zero-copy float Column (NaN where a run failed or a drawn
    /// value is a word), a list of str for words, `status`, and `error` (str or None).
    fn __getitem__(&self, py: Python<'_>, key: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let name: String = if let Ok((c, m)) = key.extract::<(String, String)>() {
            format!("{c}.{m}")
        } else if let Ok(s) = key.extract::<String>() {
            s
        } else {
            return Err(PyTypeError::new_err(format!(
                "SweepResult keys are str or (controller, metric), not {}",
                type_name(key)
            )));
        };
        let n = self.rows.len();
        if let Some(j) = self.names.iter().position(|x| *x == name) {
            if j < self.spec.vary.len()
                && self
                    .rows
                    .iter()
                    .any(|r| matches!(r.drawn[j], DrawnValue::Word(_)))
            {
                let words: Vec<String> = self.rows.iter().map(|r| r.drawn[j].to_string()).collect();
                return words.into_py_any(py);
            }
            return Py::new(py, Column::new(self.block.clone(), j * n, n, &name)).map(Py::into_any);
        }
        if let Some((c, what)) = name.rsplit_once('.')
            && let Some(ci) = self.ctrl_index(c)
        {
            match what {
                "status" => return self.statuses(ci).into_py_any(py),
                "error" => return self.errors(ci).into_py_any(py),
                _ => {}
            }
        }
        let all = self.all_names();
        let hint = match nearest(&name, all.iter().map(String::as_str)) {
            Some(n) => format!("; did you mean {n:?}?"),
            None => "; SweepResult.columns lists them".to_owned(),
        };
        Err(PyKeyError::new_err(format!("no column {name:?}{hint}")))
    }

    fn __contains__(&self, name: &str) -> bool {
        self.all_names().iter().any(|n| n == name)
    }

    /// Every column by name (as `result[name]`).
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let d = PyDict::new(py);
        for name in slf.get().all_names() {
            let v = slf
                .get()
                .__getitem__(py, name.as_str().into_pyobject(py)?.as_any())?;
            d.set_item(name, v)?;
        }
        Ok(d)
    }

    /// Every column as a pandas DataFrame: a row per sample (index `sample`),
    /// the drawn values and `CONTROLLER.METRIC` / `.status` / `.error`
    /// columns of `columns`, NaN where a run failed. pandas is optional.
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        crate::convert::data_frame(
            &Self::to_dict(slf)?,
            "SweepResult.to_pandas",
            Some("sample"),
        )
    }

    /// Summary statistics like the CLI's table, for every metric:
    /// `{"controllers", "samples", "seed", "vary",
    ///   "stats": {controller: {metric: {n, mean, std, p5, p50, p95}}},
    ///   "failures": {controller: {status: count}},
    ///   "paired": {controller: {metric: {pairs, share_better, median_improvement}}},
    ///   "paired_metrics": [...]}`
    /// where paired compares each controller with the first on the same
    /// samples (share where it is strictly lower; median of first − it), for
    /// the metrics where lower is better only (`paired_metrics`: the tracking
    /// errors, peak forces and time saturated or blocked; signed quantities
    /// such as `compliance_y` are not ranked).
    ///
    /// If no sample of some controller succeeded, there are no statistics to
    /// give: it raises `ExcavError` (status `"failed"`) naming the controllers
    /// and their failures, as `excav sweep` exits 1. The `CONTROLLER.status`
    /// and `CONTROLLER.error` columns still tell every run's fate.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let none: Vec<String> = (0..self.spec.controllers.len())
            .filter(|&c| self.stats(c, 0).n == 0)
            .map(|c| {
                let what: Vec<String> = self
                    .failures(c)
                    .iter()
                    .map(|(w, k)| format!("{k} {w}"))
                    .collect();
                format!("{} ({})", self.spec.controllers[c].name(), what.join(", "))
            })
            .collect();
        if !none.is_empty() {
            let e = crate::errors::ExcavError::new_err(format!(
                "no sample succeeded for {}: no statistics (the CONTROLLER.status and CONTROLLER.error columns tell why)",
                none.join("; ")
            ));
            e.value(py).setattr("status", "failed")?;
            return Err(e);
        }
        let d = PyDict::new(py);
        d.set_item("controllers", self.controllers())?;
        d.set_item("samples", self.spec.samples)?;
        d.set_item("seed", self.spec.seed)?;
        d.set_item("vary", self.vary())?;
        let stats = PyDict::new(py);
        let failures = PyDict::new(py);
        let paired = PyDict::new(py);
        for (c, kind) in self.spec.controllers.iter().enumerate() {
            let per = PyDict::new(py);
            for (k, name) in Metrics::NAMES.iter().enumerate() {
                let s = self.stats(c, k);
                let e = PyDict::new(py);
                e.set_item("n", s.n)?;
                e.set_item("mean", s.mean)?;
                e.set_item("std", s.std)?;
                e.set_item("p5", s.p5)?;
                e.set_item("p50", s.p50)?;
                e.set_item("p95", s.p95)?;
                per.set_item(name, e)?;
            }
            stats.set_item(kind.name(), per)?;
            let f = PyDict::new(py);
            for (w, k) in self.failures(c) {
                f.set_item(w, k)?;
            }
            failures.set_item(kind.name(), f)?;
            if c > 0 {
                let per = PyDict::new(py);
                for (k, name) in Metrics::NAMES.iter().enumerate() {
                    if !Metrics::LOWER_IS_BETTER.contains(name) {
                        continue;
                    }
                    let (pairs, share, med) = self.paired(c, k);
                    // No pair where both succeeded: None, not NaN.
                    let some = |v: f64| (pairs > 0).then_some(v);
                    let e = PyDict::new(py);
                    e.set_item("pairs", pairs)?;
                    e.set_item("share_better", some(share))?;
                    e.set_item("median_improvement", some(med))?;
                    per.set_item(name, e)?;
                }
                paired.set_item(kind.name(), per)?;
            }
        }
        d.set_item("stats", stats)?;
        d.set_item("failures", failures)?;
        d.set_item("paired", paired)?;
        d.set_item("paired_metrics", Metrics::LOWER_IS_BETTER.to_vec())?;
        Ok(d)
    }

    /// Writes the CSV of `excav sweep --csv PATH` with the same scenario,
    /// vary, controllers, samples and seed (the same bytes), and `PATH.meta`.
    fn write_csv(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let s = &self.spec;
        let command = format!(
            "excav.sweep(scenario, samples={}, seed={}).write_csv(...)",
            s.samples, s.seed
        );
        let meta = sweep_meta(s, Some(&command));
        detached(py, || {
            excav_core::record::write_with_meta(&path, &meta, |w| self.csv_into(w))
        })
    }

    fn __eq__(&self, other: PyRef<'_, Self>) -> bool {
        let (a, b) = (&self.spec, &other.spec);
        a.base == b.base
            && a.controllers == b.controllers
            && a.vary == b.vary
            && a.samples == b.samples
            && a.seed == b.seed
            && self.rows.len() == other.rows.len()
            && self.rows.iter().zip(&other.rows).all(|(x, y)| {
                x.drawn.len() == y.drawn.len()
                    && x.drawn.iter().zip(&y.drawn).all(|(p, q)| same_drawn(p, q))
                    && x.runs.iter().zip(&y.runs).all(|(p, q)| same_outcome(p, q))
            })
    }

    fn __repr__(&self) -> String {
        format!(
            "<excav.SweepResult samples={} seed={} controllers={} vary={}>",
            self.spec.samples,
            self.spec.seed,
            self.controllers().join(","),
            self.spec.vary.len()
        )
    }
}

/// Scenario argument check used by the Python layer.
#[pyfunction]
pub fn _as_scenario(scenario: &Bound<'_, PyAny>) -> PyResult<PyScenario> {
    Ok(PyScenario {
        inner: scenario_arg(scenario)?,
    })
}

//! Monte Carlo sweeps: distributions over scenario keys, a counter-based
//! random generator (Philox4x32-10), and a deterministic multi-threaded
//! runner.
//!
//! Determinism: sample i's drawn parameters depend only on (seed, i) — the
//! generator is indexed by (sample, key index, draw) rather than stepped — so
//! a sweep's output is the same for any thread count, and `range` computes
//! just some indices, whose outputs concatenate to the whole sweep.

use crate::batch;
use crate::control::ControllerKind;
use crate::error::{Error, Result};
use crate::lanes::Isa;
use crate::scenario::{Scenario, lookup};
use crate::sim::{Metrics, Simulator};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;

pub use crate::rng::{SampleRng, philox4x32_10};

mod stream;
pub use stream::{FLUSH_PERIOD, MAX_PARTIAL_BYTES, ReadSample, ResumePoint, SweepCsv, sweep_meta};

/// A distribution of one parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Dist {
    /// Always this value.
    Const(f64),
    /// Uniform on [a, b).
    Uniform(f64, f64),
    /// Normal with mean μ and standard deviation σ.
    Normal(f64, f64),
    /// exp of a normal with mean μ and standard deviation σ (of the log).
    LogNormal(f64, f64),
    /// One of the listed values (text: numbers, or words for word keys), equally likely.
    Choice(Vec<String>),
}

impl Dist {
    /// Draws a value as text (numbers in shortest round-trip form).
    pub fn draw(&self, rng: &mut SampleRng) -> DrawnValue {
        match self {
            Dist::Const(v) => DrawnValue::Num(*v),
            Dist::Uniform(a, b) => DrawnValue::Num(a + (b - a) * rng.uniform()),
            Dist::Normal(m, s) => DrawnValue::Num(m + s * rng.normal()),
            Dist::LogNormal(m, s) => DrawnValue::Num((m + s * rng.normal()).exp()),
            Dist::Choice(v) => {
                let i = ((rng.uniform() * v.len() as f64) as usize).min(v.len() - 1);
                match v[i].parse::<f64>() {
                    Ok(x) => DrawnValue::Num(x),
                    Err(_) => DrawnValue::Word(v[i].clone()),
                }
            }
        }
    }

    /// The theoretical mean, where it exists in closed form.
    pub fn mean(&self) -> Option<f64> {
        match self {
            Dist::Const(v) => Some(*v),
            Dist::Uniform(a, b) => Some(0.5 * (a + b)),
            Dist::Normal(m, _) => Some(*m),
            Dist::LogNormal(m, s) => Some((m + 0.5 * s * s).exp()),
            Dist::Choice(_) => None,
        }
    }

    /// The theoretical variance, where it exists in closed form.
    pub fn variance(&self) -> Option<f64> {
        match self {
            Dist::Const(_) => Some(0.0),
            Dist::Uniform(a, b) => Some((b - a) * (b - a) / 12.0),
            Dist::Normal(_, s) => Some(s * s),
            Dist::LogNormal(m, s) => Some(((s * s).exp() - 1.0) * (2.0 * m + s * s).exp()),
            Dist::Choice(_) => None,
        }
    }
}

/// A drawn parameter value.
#[derive(Debug, Clone, PartialEq)]
pub enum DrawnValue {
    /// A number.
    Num(f64),
    /// A word (for word-valued keys such as `soil.setpoint`).
    Word(String),
}

impl std::fmt::Display for DrawnValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DrawnValue::Num(v) => write!(f, "{v}"),
            DrawnValue::Word(w) => f.write_str(w),
        }
    }
}

/// One varied key: `KEY=DIST` or `KEY=*DIST` (relative: multiplies the scenario's value).
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// The dotted key.
    pub key: String,
    /// The distribution.
    pub dist: Dist,
    /// Whether the draw multiplies the scenario's value.
    pub relative: bool,
}

fn bad_dist(text: &str, why: &str) -> Error {
    Error::invalid(
        "--vary",
        text,
        &format!(
            "{why}; a distribution is a number, uniform(a,b), normal(mu,sigma), \
             lognormal(mu,sigma), choice(v1,v2,...), or any of them after * to multiply \
             the scenario's value"
        ),
    )
}

impl Vary {
    /// Parses `KEY=DIST`.
    pub fn parse(spec: &str) -> Result<Self> {
        let Some((key, dist)) = spec.split_once('=') else {
            return Err(Error::invalid("--vary", spec, "KEY=DIST"));
        };
        let (key, dist) = (key.trim(), dist.trim());
        lookup(key)?;
        let (relative, body) = match dist.strip_prefix('*') {
            Some(rest) => (true, rest.trim()),
            None => (false, dist),
        };
        let d = Self::parse_dist(body).map_err(|why| bad_dist(&format!("{key}={dist}"), &why))?;
        Ok(Vary {
            key: key.to_owned(),
            dist: d,
            relative,
        })
    }

    fn parse_dist(s: &str) -> std::result::Result<Dist, String> {
        if let Ok(v) = s.parse::<f64>() {
            return if v.is_finite() {
                Ok(Dist::Const(v))
            } else {
                Err("the number is not finite".into())
            };
        }
        let Some(open) = s.find('(') else {
            return Err("not a number nor name(args)".into());
        };
        if !s.ends_with(')') {
            return Err("missing closing parenthesis".into());
        }
        let name = s[..open].trim();
        let args: Vec<&str> = s[open + 1..s.len() - 1].split(',').map(str::trim).collect();
        if name == "choice" {
            if args.iter().any(|a| a.is_empty()) {
                return Err("choice needs one or more non-empty values".into());
            }
            return Ok(Dist::Choice(args.iter().map(|a| a.to_string()).collect()));
        }
        let nums: Vec<f64> = args
            .iter()
            .map(|a| a.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| format!("{} takes finite numbers", crate::error::cut(name)))?;
        if nums.len() != 2 {
            return Err(format!(
                "{} takes exactly 2 numbers",
                crate::error::cut(name)
            ));
        }
        let (a, b) = (nums[0], nums[1]);
        match name {
            "uniform" if a <= b => Ok(Dist::Uniform(a, b)),
            "uniform" => Err("uniform(a,b) needs a <= b".into()),
            "normal" | "lognormal" if b < 0.0 => Err(format!("{name} needs sigma >= 0")),
            "normal" => Ok(Dist::Normal(a, b)),
            "lognormal" => Ok(Dist::LogNormal(a, b)),
            other => Err(format!(
                "unknown distribution {:?}",
                crate::error::cut(other)
            )),
        }
    }

    /// Checks that every value the distribution can draw fits the key of
    /// `base`, before any run: a numeric distribution (and any relative one)
    /// needs a numeric scalar key, and each `choice` value must be one the
    /// key accepts (a word of a word key, a number of a numeric one).
    pub fn check_against(&self, base: &Scenario) -> Result<()> {
        let numeric = base.get_f64(&self.key).is_ok();
        let current = base.get(&self.key).unwrap_or_default();
        match &self.dist {
            Dist::Choice(values) if !self.relative || numeric => {
                for value in values {
                    let mut sc = base.clone();
                    if let Err(e) = sc.set(&self.key, value) {
                        let why = match e {
                            Error::InvalidParameter { allowed, .. } => allowed,
                            other => other.to_string(),
                        };
                        return Err(Error::invalid(
                            "--vary",
                            self.text(),
                            &format!("choice values that {} accepts ({value:?}: {why})", self.key),
                        ));
                    }
                }
                Ok(())
            }
            _ if numeric => Ok(()),
            _ if current.contains(',') => Err(Error::invalid(
                "--vary",
                self.text(),
                &format!(
                    "a key with one number or word; {} is a vector ({current}), which a sweep \
                     cannot draw: set it with --set {}=...",
                    self.key, self.key
                ),
            )),
            _ => Err(Error::invalid(
                "--vary",
                self.text(),
                &format!(
                    "a numeric distribution on a numeric scalar key; {} is a word key \
                     (now {current:?}): draw it with {}=choice(WORD1,WORD2,...)",
                    self.key, self.key
                ),
            )),
        }
    }

    /// The text form, `KEY=DIST`.
    pub fn text(&self) -> String {
        let d = match &self.dist {
            Dist::Const(v) => format!("{v}"),
            Dist::Uniform(a, b) => format!("uniform({a},{b})"),
            Dist::Normal(a, b) => format!("normal({a},{b})"),
            Dist::LogNormal(a, b) => format!("lognormal({a},{b})"),
            Dist::Choice(v) => format!("choice({})", v.join(",")),
        };
        format!("{}={}{}", self.key, if self.relative { "*" } else { "" }, d)
    }
}

/// The default soil uncertainty: every soil K, B, M and the S_dist
/// coefficients × uniform(0.7, 1.3).
pub fn default_vary() -> Vec<Vary> {
    [
        "soil.k_x",
        "soil.k_y",
        "soil.b_x",
        "soil.b_y",
        "soil.m_x",
        "soil.m_y",
        "soil.s_dist_slope",
        "soil.s_dist_offset",
    ]
    .iter()
    .map(|k| Vary {
        key: (*k).to_owned(),
        dist: Dist::Uniform(0.7, 1.3),
        relative: true,
    })
    .collect()
}

/// Checks varied keys against the scenario `base`: each key once, and each
/// distribution fits its key ([`Vary::check_against`]).
pub fn check_vary(vary: &[Vary], base: &Scenario) -> Result<()> {
    for (i, v) in vary.iter().enumerate() {
        if vary[..i].iter().any(|w| w.key == v.key) {
            return Err(Error::invalid("--vary", &v.key, "each key at most once"));
        }
        v.check_against(base)?;
    }
    Ok(())
}

/// A whole sweep: base scenario, controllers, varied keys, sample count, seed, range.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// The scenario every sample starts from.
    pub base: Scenario,
    /// Controllers run on every sample (the first is the baseline of paired comparisons).
    pub controllers: Vec<ControllerKind>,
    /// Varied keys, in column order.
    pub vary: Vec<Vary>,
    /// Total sample count of the sweep.
    pub samples: u64,
    /// Seed.
    pub seed: u64,
    /// Sample indices computed here: start..end (a shard of 0..samples).
    pub range: (u64, u64),
}

/// One (sample, controller) outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Controller.
    pub controller: ControllerKind,
    /// Metrics, or why the run failed.
    pub result: std::result::Result<Metrics, Error>,
}

/// Everything computed for one sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleResult {
    /// Sample index.
    pub index: u64,
    /// Drawn values (in the order of `SweepSpec::vary`), or why the draw was invalid.
    pub drawn: Vec<DrawnValue>,
    /// One outcome per controller.
    pub runs: Vec<RunOutcome>,
}

impl SweepSpec {
    /// Checks the spec: keys, relative forms on numeric keys, the range, and that
    /// the base scenario builds for every controller.
    pub fn validate(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(Error::invalid("--samples", 0, "an integer >= 1"));
        }
        let (a, b) = self.range;
        if a >= b || b > self.samples {
            return Err(Error::invalid(
                "--range",
                format!("{a}..{b}"),
                &format!(
                    "START..END with 0 <= START < END <= samples = {}",
                    self.samples
                ),
            ));
        }
        if self.controllers.is_empty() {
            return Err(Error::invalid(
                "--controllers",
                "",
                "one or more of pd, compliance, adaptive",
            ));
        }
        check_vary(&self.vary, &self.base)?;
        for &c in &self.controllers {
            if c == ControllerKind::External {
                return Err(Error::invalid(
                    "--controllers",
                    "external",
                    "pd, compliance, adaptive",
                ));
            }
            let mut sc = self.base.clone();
            sc.controller = c;
            sc.validate()?;
        }
        Ok(())
    }

    /// The drawn values of sample `i` and the scenario they make.
    pub fn sample(&self, i: u64) -> (Vec<DrawnValue>, Result<Scenario>) {
        let mut sc = self.base.clone();
        let mut drawn = Vec::with_capacity(self.vary.len());
        let mut err = None;
        for (j, v) in self.vary.iter().enumerate() {
            let mut rng = SampleRng::new(self.seed, i, j as u32);
            let mut d = v.dist.draw(&mut rng);
            if v.relative
                && let (DrawnValue::Num(x), Ok(base)) = (&d, self.base.get_f64(&v.key))
            {
                d = DrawnValue::Num(base * x);
            }
            let res = match &d {
                DrawnValue::Num(x) => sc
                    .set_f64(&v.key, *x)
                    .or_else(|_| sc.set(&v.key, &d.to_string())),
                DrawnValue::Word(w) => sc.set(&v.key, w),
            };
            if let Err(e) = res {
                err.get_or_insert(e);
            }
            drawn.push(d);
        }
        (
            drawn,
            match err {
                Some(e) => Err(e),
                None => Ok(sc),
            },
        )
    }

    /// Runs every controller on sample `i`.
    pub fn run_sample(&self, i: u64) -> SampleResult {
        let (drawn, sc) = self.sample(i);
        let runs = self
            .controllers
            .iter()
            .map(|&c| RunOutcome {
                controller: c,
                result: sc.clone().and_then(|mut s| {
                    s.controller = c;
                    s.build()?.run(u64::MAX, &mut ())
                }),
            })
            .collect();
        SampleResult {
            index: i,
            drawn,
            runs,
        }
    }

    /// Runs the range on `threads` threads (scoped, an atomic work counter),
    /// handing results to `sink` in index order as they complete. Stops early
    /// (returning `false`) if `cancel` becomes true. One dig at a time per
    /// thread: [`SweepSpec::run_lanes`] with [`Lanes::SCALAR`].
    pub fn run<F: FnMut(SampleResult)>(
        &self,
        threads: usize,
        cancel: &AtomicBool,
        sink: F,
    ) -> bool {
        self.run_lanes(threads, Lanes::SCALAR, cancel, sink)
    }

    /// [`SweepSpec::run`] with each thread stepping `lanes` digs in
    /// lockstep (the batch engine, [`crate::batch`]) wherever the lane
    /// kernel covers them, the others one at a time. The results are the
    /// same bits whatever `threads` and `lanes`.
    pub fn run_lanes<F: FnMut(SampleResult)>(
        &self,
        threads: usize,
        lanes: Lanes,
        cancel: &AtomicBool,
        mut sink: F,
    ) -> bool {
        let (start, end) = self.range;
        let next = AtomicU64::new(start);
        let threads = threads.max(1).min((end - start) as usize);
        // Samples a thread claims at once: enough to fill its batches twice.
        let chunk = if lanes.width > 1 {
            2 * lanes.width as u64
        } else {
            1
        };
        let (tx, rx) = mpsc::channel::<SampleResult>();
        std::thread::scope(|s| {
            for _ in 0..threads {
                let tx = tx.clone();
                let next = &next;
                s.spawn(move || {
                    loop {
                        if cancel.load(Ordering::Relaxed) {
                            break;
                        }
                        let i = next.fetch_add(chunk, Ordering::Relaxed);
                        if i >= end {
                            break;
                        }
                        let results = if lanes.width > 1 {
                            self.run_chunk(i..(i + chunk).min(end), lanes, cancel)
                        } else {
                            vec![self.run_sample(i)]
                        };
                        for r in results {
                            if tx.send(r).is_err() {
                                return;
                            }
                        }
                    }
                });
            }
            drop(tx);
            let mut pending = std::collections::BTreeMap::new();
            let mut want = start;
            for r in rx {
                pending.insert(r.index, r);
                while let Some(r) = pending.remove(&want) {
                    sink(r);
                    want += 1;
                }
            }
            want == end
        })
    }

    /// Every controller on the samples `range`: the digs the lane kernel
    /// covers in batches of `lanes` (one batch run per controller and
    /// substep count), the rest one at a time. Samples left incomplete by a
    /// cancellation are not returned.
    fn run_chunk(
        &self,
        range: std::ops::Range<u64>,
        lanes: Lanes,
        cancel: &AtomicBool,
    ) -> Vec<SampleResult> {
        let nc = self.controllers.len();
        let mut results: Vec<SampleResult> = Vec::with_capacity(range.clone().count());
        let mut slots: Vec<Option<std::result::Result<Metrics, Error>>> = Vec::new();
        // Batchable digs per (controller, substeps): (slot, simulator).
        let mut queues: Vec<BatchQueue> = Vec::new();
        for i in range {
            let (drawn, sc) = self.sample(i);
            for &c in &self.controllers {
                let slot = slots.len();
                let built = sc.clone().and_then(|mut s| {
                    s.controller = c;
                    s.build()
                });
                let outcome = match built {
                    Err(e) => Some(Err(e)),
                    Ok(sim) if batch::lane_kernel_covers(&sim) => {
                        let n = sim.config().substeps;
                        match queues.iter_mut().find(|q| q.0 == c && q.1 == n) {
                            Some(q) => q.2.push((slot, sim)),
                            None => queues.push((c, n, vec![(slot, sim)])),
                        }
                        None
                    }
                    Ok(mut sim) => Some(sim.run(u64::MAX, &mut ())),
                };
                slots.push(outcome);
            }
            results.push(SampleResult {
                index: i,
                drawn,
                runs: Vec::with_capacity(nc),
            });
        }
        struct Queue<'a> {
            jobs: std::vec::IntoIter<(usize, Simulator)>,
            slots: &'a mut [Option<std::result::Result<Metrics, Error>>],
            cancel: &'a AtomicBool,
        }
        impl batch::Jobs for Queue<'_> {
            fn next(&mut self) -> Option<(usize, Simulator)> {
                if self.cancel.load(Ordering::Relaxed) {
                    return None;
                }
                self.jobs.next()
            }
            fn done(&mut self, id: usize, result: Result<Metrics>) {
                self.slots[id] = Some(result);
            }
        }
        for (kind, substeps, jobs) in queues {
            let mut q = Queue {
                jobs: jobs.into_iter(),
                slots: &mut slots,
                cancel,
            };
            batch::run_batch(lanes.isa, lanes.width, kind, substeps, &mut q);
        }
        let mut slots = slots.into_iter();
        results.retain_mut(|r| {
            for &c in &self.controllers {
                match slots.next().flatten() {
                    Some(result) => r.runs.push(RunOutcome {
                        controller: c,
                        result,
                    }),
                    None => return false,
                }
            }
            true
        });
        results
    }
}

/// Digs waiting for a batch: their controller, plant substeps, and (result
/// slot, simulator at step 0).
type BatchQueue = (ControllerKind, u32, Vec<(usize, Simulator)>);

/// How a sweep steps its digs: how many in lockstep on a thread, compiled
/// for which instruction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lanes {
    /// Digs stepped in lockstep (1: the scalar loop; else 2, 4, 8 or 16).
    pub width: usize,
    /// The instruction set of the lane kernel.
    pub isa: Isa,
}

impl Lanes {
    /// One dig at a time: the scalar loop.
    pub const SCALAR: Lanes = Lanes {
        width: 1,
        isa: Isa::Baseline,
    };

    /// The widths `--lanes` accepts besides `auto`.
    pub const WIDTHS: [usize; 5] = [1, 2, 4, 8, 16];

    /// The widest instruction set this CPU runs, with one register of digs
    /// (2 on the SSE2 baseline, 4 with AVX2, 8 with AVX-512): wider batches
    /// run out of registers (docs/performance.md, "Lockstep lanes").
    pub fn auto() -> Lanes {
        let isa = Isa::detect();
        Lanes {
            width: isa.register_lanes().clamp(2, 16),
            isa,
        }
    }

    /// `width` digs compiled for the widest instruction set this CPU runs;
    /// an error naming `key` for a width not in [`Lanes::WIDTHS`].
    pub fn with_width(key: &str, width: usize) -> Result<Lanes> {
        if !Self::WIDTHS.contains(&width) {
            return Err(Error::invalid(key, width, "auto, 1, 2, 4, 8 or 16"));
        }
        Ok(if width == 1 {
            Lanes::SCALAR
        } else {
            Lanes {
                width,
                isa: Isa::detect(),
            }
        })
    }

    /// "auto" or a width, as `--lanes` takes it; the error names `key`.
    pub fn parse(key: &str, text: &str) -> Result<Lanes> {
        if text == "auto" {
            return Ok(Lanes::auto());
        }
        match text.parse::<usize>() {
            Ok(w) => Self::with_width(key, w),
            Err(_) => Err(Error::invalid(key, text, "auto, 1, 2, 4, 8 or 16")),
        }
    }

    /// As [`Lanes::parse`] (`text` under `key`), compiled for the
    /// instruction set named `isa` (under `isa_key`): `"auto"` is the
    /// widest this CPU runs, otherwise a name of [`Isa::name`] that this CPU
    /// runs (`"sse2"` narrows an AVX2 machine's kernel to the baseline), and
    /// `auto` lanes are then one register of it. The scalar loop (width 1)
    /// ignores it.
    pub fn parse_on(key: &str, text: &str, isa_key: &str, isa: &str) -> Result<Lanes> {
        let mut lanes = Self::parse(key, text)?;
        if isa == "auto" {
            return Ok(lanes);
        }
        let Some(set) = Isa::named(isa).filter(|i| i.available()) else {
            let runs: Vec<&str> = Isa::ALL
                .into_iter()
                .filter(|i| i.available())
                .map(Isa::name)
                .collect();
            let allowed = format!(
                "auto, or an instruction set this CPU runs: {}",
                runs.join(", ")
            );
            return Err(Error::invalid(isa_key, isa, &allowed));
        };
        if lanes.width > 1 {
            if text == "auto" {
                lanes.width = set.register_lanes().clamp(2, 16);
            }
            lanes.isa = set;
        }
        Ok(lanes)
    }

    /// How a report prints it: "8 lanes, avx2" or "1 lane (scalar)".
    pub fn describe(&self) -> String {
        if self.width == 1 {
            "1 lane (scalar)".into()
        } else {
            format!("{} lanes, {}", self.width, self.isa.name())
        }
    }
}

/// The long-form CSV header of a sweep: `sample, controller`, the varied
/// keys, the metrics of [`Metrics::NAMES`], `status`, `error`.
pub fn csv_header(spec: &SweepSpec) -> String {
    let mut h = vec!["sample".to_owned(), "controller".to_owned()];
    h.extend(spec.vary.iter().map(|v| v.key.clone()));
    h.extend(Metrics::NAMES.iter().map(|n| n.to_string()));
    h.push("status".into());
    h.push("error".into());
    h.join(",")
}

/// Quotes a CSV field if it needs it (RFC 4180).
pub fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

/// One (sample, controller) outcome as plain data: the metric values (in the
/// order of [`Metrics::NAMES`]) or (status, message).
pub type PlainOutcome<'a> = std::result::Result<&'a [f64], (&'a str, &'a str)>;

/// Appends the CSV rows of one sample (one per controller) to `out`.
pub fn push_csv_rows<'a>(
    index: u64,
    drawn: &[DrawnValue],
    runs: impl Iterator<Item = (ControllerKind, PlainOutcome<'a>)>,
    out: &mut String,
) {
    for (controller, run) in runs {
        out.push_str(&index.to_string());
        out.push(',');
        out.push_str(controller.name());
        for d in drawn {
            out.push(',');
            out.push_str(&csv_field(&d.to_string()));
        }
        match run {
            Ok(values) => {
                for v in values {
                    out.push(',');
                    crate::record::push_f64(out, *v);
                }
                out.push_str(",ok,");
            }
            Err((status, msg)) => {
                for _ in Metrics::NAMES {
                    out.push(',');
                }
                out.push(',');
                out.push_str(status);
                out.push(',');
                out.push_str(&csv_field(msg));
            }
        }
        out.push('\n');
    }
}

/// Appends the CSV rows of a computed sample to `out`.
pub fn push_sample_rows(r: &SampleResult, out: &mut String) {
    for o in &r.runs {
        let (values, message);
        let res: PlainOutcome<'_> = match &o.result {
            Ok(m) => {
                values = m.values();
                Ok(&values[..])
            }
            Err(e) => {
                message = e.to_string();
                Err((e.status(), message.as_str()))
            }
        };
        push_csv_rows(r.index, &r.drawn, std::iter::once((o.controller, res)), out);
    }
}

/// Summary statistics of one metric.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// 5th percentile (linear interpolation).
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
}

/// The `p`-quantile (0..1) of sorted values, linear interpolation between order statistics.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

impl Stats {
    /// Statistics of `values`.
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Stats::default();
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        let mut s = values.to_vec();
        s.sort_by(f64::total_cmp);
        Stats {
            n,
            mean,
            std: var.sqrt(),
            p5: quantile(&s, 0.05),
            p50: quantile(&s, 0.5),
            p95: quantile(&s, 0.95),
        }
    }
}

/// Accumulates a sweep's metrics (O(samples) memory) for the summary.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Controllers, in order.
    pub controllers: Vec<ControllerKind>,
    /// Per controller, per sample: the metric values (order of
    /// [`Metrics::NAMES`]), or None when the run failed.
    pub metrics: Vec<Vec<Option<[f64; Metrics::NAMES.len()]>>>,
    /// Per controller: failed runs by status word.
    pub failures: Vec<Vec<(String, usize)>>,
}

impl Summary {
    /// An empty summary for `controllers`.
    pub fn new(controllers: &[ControllerKind]) -> Self {
        Summary {
            controllers: controllers.to_vec(),
            metrics: vec![Vec::new(); controllers.len()],
            failures: vec![Vec::new(); controllers.len()],
        }
    }

    /// Adds one sample.
    pub fn add(&mut self, r: &SampleResult) {
        self.add_outcomes(r.runs.iter().map(|run| match &run.result {
            Ok(m) => Ok(m.values()),
            Err(e) => Err(e.status()),
        }));
    }

    /// Adds one sample read back from a CSV (a resumed sweep).
    pub fn add_read(&mut self, r: &ReadSample) {
        self.add_outcomes(r.runs.iter().map(|run| match run {
            Ok(v) => Ok(*v),
            Err((status, _)) => Err(status.as_str()),
        }));
    }

    /// Adds one sample's outcomes, one per controller: values or status word.
    fn add_outcomes<'a>(
        &mut self,
        runs: impl Iterator<Item = std::result::Result<[f64; Metrics::NAMES.len()], &'a str>>,
    ) {
        for (c, run) in runs.enumerate() {
            match run {
                Ok(v) => self.metrics[c].push(Some(v)),
                Err(st) => {
                    self.metrics[c].push(None);
                    match self.failures[c].iter_mut().find(|(s, _)| *s == st) {
                        Some((_, n)) => *n += 1,
                        None => self.failures[c].push((st.to_owned(), 1)),
                    }
                }
            }
        }
    }

    /// How many samples of controller index `c` succeeded.
    pub fn succeeded(&self, c: usize) -> usize {
        self.metrics[c].iter().flatten().count()
    }

    /// Statistics of metric `name` (one of [`Metrics::NAMES`]) for controller index `c`.
    pub fn stats(&self, c: usize, name: &str) -> Stats {
        let Some(k) = Metrics::NAMES.iter().position(|n| *n == name) else {
            return Stats::default();
        };
        let v: Vec<f64> = self.metrics[c].iter().flatten().map(|m| m[k]).collect();
        Stats::of(&v)
    }

    /// Paired comparison on metric `name` between the baseline (controller 0)
    /// and controller `c`, over samples where both succeeded: (pairs, share
    /// where `c` is strictly lower, median of baseline − c).
    pub fn paired(&self, c: usize, name: &str) -> (usize, f64, f64) {
        let Some(k) = Metrics::NAMES.iter().position(|n| *n == name) else {
            return (0, f64::NAN, f64::NAN);
        };
        let value = |m: &Option<[f64; Metrics::NAMES.len()]>| m.map(|m| m[k]);
        paired(
            self.metrics[0]
                .iter()
                .zip(&self.metrics[c])
                .map(|(a, b)| (value(a), value(b))),
        )
    }
}

/// Paired comparison of (baseline, other) values, over the pairs where both
/// exist: (pairs, share where other is strictly lower, median of baseline − other).
pub fn paired(pairs: impl Iterator<Item = (Option<f64>, Option<f64>)>) -> (usize, f64, f64) {
    let mut diffs: Vec<f64> = pairs.filter_map(|(a, b)| Some(a? - b?)).collect();
    let n = diffs.len();
    if n == 0 {
        return (0, f64::NAN, f64::NAN);
    }
    let wins = diffs.iter().filter(|d| **d > 0.0).count();
    diffs.sort_by(f64::total_cmp);
    (n, wins as f64 / n as f64, quantile(&diffs, 0.5))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dist_grammar() {
        assert_eq!(
            Vary::parse("soil.k_x=*uniform(0.7, 1.3)").unwrap().dist,
            Dist::Uniform(0.7, 1.3)
        );
        assert!(Vary::parse("soil.k_x=uniform(2,1)").is_err());
        assert!(Vary::parse("soil.k_x=normal(1,-1)").is_err());
        assert!(Vary::parse("soil.k_x=gamma(1,1)").is_err());
        assert!(Vary::parse("soil.kx=1").is_err());
        assert_eq!(
            Vary::parse("soil.setpoint=choice(fixed,moving)")
                .unwrap()
                .dist,
            Dist::Choice(vec!["fixed".into(), "moving".into()])
        );
    }
}

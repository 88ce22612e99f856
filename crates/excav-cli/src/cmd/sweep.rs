//! `excav sweep`: Monte Carlo soil sweeps with a paired summary.

use super::{Failure, command_line, load_scenario, out};
use crate::args::ScenarioArgs;
use crate::sweep_args::SweepArgs;
use excav_core::sweep::{Summary, SweepCsv, SweepSpec, Vary, default_vary};
use excav_core::{ControllerKind, Error};
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Builds the validated sweep spec from the arguments.
pub fn spec(a: &SweepArgs) -> Result<SweepSpec, Error> {
    let base = load_scenario(&ScenarioArgs {
        scenario: a.scenario.clone(),
        sets: a.sets.clone(),
    })?;
    let controllers = a
        .controllers
        .iter()
        .map(|c| {
            ControllerKind::parse(c)
                .filter(|k| *k != ControllerKind::External)
                .ok_or_else(|| Error::invalid("--controllers", c, "pd, compliance, adaptive"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let vary = if a.vary.is_empty() {
        default_vary()
    } else {
        a.vary
            .iter()
            .map(|v| Vary::parse(v))
            .collect::<Result<_, _>>()?
    };
    let s = SweepSpec {
        base,
        controllers,
        vary,
        samples: a.samples,
        seed: a.seed,
        range: a.range.unwrap_or((0, a.samples)),
    };
    s.validate()?;
    if let Some(by) = &a.by
        && !s.vary.iter().any(|v| &v.key == by)
    {
        return Err(Error::invalid(
            "--by",
            by,
            &format!(
                "one of the varied keys ({})",
                s.vary
                    .iter()
                    .map(|v| v.key.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    Ok(s)
}

/// How a sweep reports its progress on stderr.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ProgressMode {
    /// Nothing (`--quiet`, or not a terminal without `--progress`).
    Off,
    /// A bar redrawn in place (a terminal).
    Bar,
    /// A line every [`LINE_PERIOD`] and at the end (`--progress` on a file or pipe).
    Lines,
}

/// The interval of progress lines on a non-terminal.
const LINE_PERIOD: Duration = Duration::from_secs(5);

struct Progress {
    mode: ProgressMode,
    start: Instant,
    last: Instant,
    total: u64,
}

impl Progress {
    fn new(quiet: bool, forced: bool, terminal: bool, total: u64) -> Self {
        let mode = if quiet {
            ProgressMode::Off
        } else if terminal {
            ProgressMode::Bar
        } else if forced {
            ProgressMode::Lines
        } else {
            ProgressMode::Off
        };
        Progress {
            mode,
            start: Instant::now(),
            last: Instant::now(),
            total,
        }
    }

    /// The count, share, rate and ETA after `done` of `total` samples.
    fn status(&self, done: u64) -> String {
        let el = self.start.elapsed().as_secs_f64();
        let rate = done as f64 / el.max(1e-9);
        let eta = (self.total - done) as f64 / rate.max(1e-9);
        let frac = done as f64 / self.total.max(1) as f64;
        format!(
            "{:3.0}% {done}/{} samples  {rate:.1}/s  ETA {eta:.0} s",
            frac * 100.0,
            self.total
        )
    }

    fn tick(&mut self, done: u64) {
        let period = match self.mode {
            ProgressMode::Off => return,
            ProgressMode::Bar => Duration::from_millis(100),
            ProgressMode::Lines => LINE_PERIOD,
        };
        if self.last.elapsed() < period && done < self.total {
            return;
        }
        self.last = Instant::now();
        let status = self.status(done);
        let mut e = std::io::stderr().lock();
        let _ = match self.mode {
            ProgressMode::Bar => {
                let frac = done as f64 / self.total.max(1) as f64;
                let bar = "#".repeat((frac * 30.0) as usize);
                write!(e, "\r[{bar:<30}] {status} ")
            }
            _ => writeln!(
                e,
                "progress: {status}  (elapsed {:.0} s)",
                self.start.elapsed().as_secs_f64()
            ),
        };
        let _ = e.flush();
    }

    fn clear(&self) {
        if self.mode == ProgressMode::Bar {
            let _ = write!(std::io::stderr().lock(), "\r\x1b[2K");
        }
    }
}

/// Runs the sweep, streams the CSV, prints the summary.
pub fn run(a: &SweepArgs) -> Result<(), Failure> {
    let s = spec(a)?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let (mut file, earlier) = match &a.csv {
        Some(p) => {
            let (f, earlier) = SweepCsv::open(&s, p, a.resume)?;
            (Some(f), earlier)
        }
        None => (None, Vec::new()),
    };
    let mut summary = Summary::new(&s.controllers);
    let by_index =
        a.by.as_ref()
            .and_then(|k| s.vary.iter().position(|v| &v.key == k));
    let mut groups: Vec<(String, Summary)> = Vec::new();
    let group_of = |key: &str, groups: &mut Vec<(String, Summary)>| -> usize {
        match groups.iter().position(|(g, _)| g == key) {
            Some(p) => p,
            None => {
                groups.push((key.to_owned(), Summary::new(&s.controllers)));
                groups.len() - 1
            }
        }
    };
    for r in &earlier {
        summary.add_read(r);
        if let Some(j) = by_index {
            let g = group_of(&r.drawn[j], &mut groups);
            groups[g].1.add_read(r);
        }
    }
    if !earlier.is_empty() && !a.quiet {
        eprintln!(
            "resuming after {} complete samples of {}",
            earlier.len(),
            s.range.1 - s.range.0
        );
    }
    let todo = SweepSpec {
        range: (s.range.0 + earlier.len() as u64, s.range.1),
        ..s.clone()
    };
    let total = s.range.1 - s.range.0;
    let mut prog = Progress::new(a.quiet, a.progress, std::io::stderr().is_terminal(), total);
    let cancel = excav_core::os::interrupted();
    let mut done = earlier.len() as u64;
    let t0 = Instant::now();
    let complete = todo.range.0 >= todo.range.1
        || todo.run_lanes(threads, a.lanes, cancel, |r| {
            summary.add(&r);
            if let Some(j) = by_index {
                let g = group_of(&r.drawn[j].to_string(), &mut groups);
                groups[g].1.add(&r);
            }
            if let Some(f) = file.as_mut() {
                f.push(&r);
            }
            done += 1;
            prog.tick(done);
        });
    prog.clear();
    let wall = t0.elapsed().as_secs_f64();
    if !complete {
        let kept = match file {
            Some(f) => f.interrupt()?,
            None => None,
        };
        let how = match kept {
            Some(p) => format!(
                "; the rows so far are in {}: rerun the same command with --resume to continue",
                p.display()
            ),
            None => String::new(),
        };
        return Err(Failure::Interrupted(format!(
            "interrupted after {done} of {total} samples{how}"
        )));
    }
    if let Some(f) = file {
        f.finish(&s, &command_line())?;
    }
    let ran = todo.range.1.saturating_sub(todo.range.0);
    let mut text = report(a, &s, &summary, (wall, ran), threads);
    if let Some(by) = &a.by {
        text.push_str(&grouped(by, &s, &mut groups));
    }
    out(&text)?;
    let none: Vec<&str> = (0..s.controllers.len())
        .filter(|&c| summary.succeeded(c) == 0)
        .map(|c| s.controllers[c].name())
        .collect();
    if none.is_empty() {
        Ok(())
    } else {
        Err(Failure::Reported(format!(
            "no sample succeeded for {}: see the failed runs above",
            none.join(", ")
        )))
    }
}

/// The summary per drawn value of the `--by` key.
fn grouped(by: &str, s: &SweepSpec, groups: &mut [(String, Summary)]) -> String {
    groups.sort_by(|a, b| match (a.0.parse::<f64>(), b.0.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.total_cmp(&y),
        _ => a.0.cmp(&b.0),
    });
    let mut o = format!(
        "\nby {by}:\n{:>14} {:<12} {:>5} {:>12} {:>12} {:>12} {:>12}\n",
        by, "controller", "ok", "max|e| mean", "max|e| p50", "max|e| p95", "rms e mean"
    );
    for (g, sum) in groups.iter() {
        for (c, kind) in s.controllers.iter().enumerate() {
            let m = sum.stats(c, "max_depth_err");
            let r = sum.stats(c, "rms_depth_err");
            if m.n == 0 {
                o.push_str(&format!(
                    "{:>14} {:<12} {:>5} no sample succeeded\n",
                    g,
                    kind.name(),
                    0
                ));
                continue;
            }
            o.push_str(&format!(
                "{:>14} {:<12} {:>5} {:>10.3}cm {:>10.3}cm {:>10.3}cm {:>10.3}cm\n",
                g,
                kind.name(),
                m.n,
                m.mean * 100.0,
                m.p50 * 100.0,
                m.p95 * 100.0,
                r.mean * 100.0
            ));
        }
    }
    o
}

/// The summary table; `(wall, ran)`: the seconds this process took and the
/// samples it ran in them (fewer than the range after a resume).
pub fn report(
    a: &SweepArgs,
    s: &SweepSpec,
    sum: &Summary,
    (wall, n): (f64, u64),
    threads: usize,
) -> String {
    let mut o = format!(
        "excav sweep: scenario {}, samples {}..{} of {}, seed {}, {} thread(s) x {}, {:.1} s ({:.0} runs/s)\n",
        a.scenario,
        s.range.0,
        s.range.1,
        s.samples,
        s.seed,
        threads,
        a.lanes.describe(),
        wall,
        (n as f64 * s.controllers.len() as f64) / wall.max(1e-9)
    );
    o.push_str("varied: ");
    o.push_str(&s.vary.iter().map(Vary::text).collect::<Vec<_>>().join("  "));
    o.push_str("\n\n");
    // A trench's tracking errors are its depth's; any other path's, those
    // normal to and along it (docs/paths.md).
    let tracking = if s.base.path.kind == excav_core::PathKind::Trench {
        [
            ("max_depth_err", "cm", 100.0),
            ("rms_depth_err", "cm", 100.0),
            ("final_x_err", "cm", 100.0),
        ]
    } else {
        [
            ("max_normal_err", "cm", 100.0),
            ("rms_normal_err", "cm", 100.0),
            ("max_lag", "cm", 100.0),
        ]
    };
    let metrics: [(&str, &str, f64); 6] = [
        tracking[0],
        tracking[1],
        tracking[2],
        ("peak_force_x", "N", 1.0),
        ("peak_force_y", "N", 1.0),
        ("failures", "", 1.0),
    ];
    o.push_str(&format!(
        "{:<12} {:<18} {:>5} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "controller", "metric", "ok", "mean", "std", "p5", "p50", "p95"
    ));
    for (c, kind) in s.controllers.iter().enumerate() {
        let failed: usize = sum.failures[c].iter().map(|(_, k)| k).sum();
        let what = sum.failures[c]
            .iter()
            .map(|(w, k)| format!("{k} {w}"))
            .collect::<Vec<_>>()
            .join(", ");
        if sum.succeeded(c) == 0 {
            o.push_str(&format!(
                "{:<12} no sample succeeded: {failed} of {n} failed ({what}); no statistics\n",
                kind.name(),
            ));
            continue;
        }
        for (name, unit, scale) in metrics {
            let st = sum.stats(c, name);
            let label = if unit.is_empty() {
                name.to_string()
            } else {
                format!("{name} [{unit}]")
            };
            o.push_str(&format!(
                "{:<12} {:<18} {:>5} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3}\n",
                kind.name(),
                label,
                st.n,
                st.mean * scale,
                st.std * scale,
                st.p5 * scale,
                st.p50 * scale,
                st.p95 * scale
            ));
        }
        if failed > 0 {
            o.push_str(&format!("{:<12} failed runs: {what}\n", kind.name()));
        }
    }
    if s.controllers.len() > 1 {
        let base = s.controllers[0].name();
        o.push_str(&format!(
            "\npaired on the same soils, against {base} (lower is better on each):\n"
        ));
        for (c, kind) in s.controllers.iter().enumerate().skip(1) {
            for (name, unit, scale) in &metrics[..3] {
                let (pairs, share, med) = sum.paired(c, name);
                if pairs == 0 {
                    o.push_str(&format!(
                        "  {:<11} against {base} on {name}: no sample where both succeeded\n",
                        kind.name()
                    ));
                    continue;
                }
                o.push_str(&format!(
                    "  {:<11} beats {base} on {:<14} in {:5.1}% of {pairs} samples; median improvement {:.3} {unit}\n",
                    kind.name(),
                    name,
                    share * 100.0,
                    med * scale
                ));
            }
        }
    }
    o
}

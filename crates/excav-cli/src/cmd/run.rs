//! `excav run`: one dig, its metrics, optionally a CSV with its `.meta` sidecar
//! and an MCAP log, both recorded from the same run.

use super::{Failure, command_line, load_scenario_with_meta, out};
use crate::args::RunArgs;
use excav_core::record::mcap::{McapRecorder, parse_start_time};
use excav_core::record::{AtomicFile, CsvRecorder, meta_path, meta_text};
use excav_core::{ControllerKind, Error, Metrics, Recorder, Scenario, StepRecord};

/// Runs one dig.
pub fn run(a: RunArgs) -> Result<(), Failure> {
    let (mut sc, meta) = load_scenario_with_meta(&a.scenario)?;
    let every = match a.every {
        Some(n) => n,
        None => match meta.iter().find(|(k, _)| k == "every") {
            Some((_, v)) => v
                .parse::<u64>()
                .ok()
                .filter(|&n| n >= 1)
                .ok_or_else(|| Error::invalid("meta.every", v, "an integer >= 1"))?,
            None => 1,
        },
    };
    if let Some(c) = &a.controller {
        sc.controller = ControllerKind::parse(c)
            .ok_or_else(|| Error::invalid("--controller", c, ControllerKind::CHOICES))?;
    }
    if sc.controller == ControllerKind::External {
        // Without a caller to supply the torques the arm would fall limp.
        let key = if a.controller.is_some() {
            "--controller"
        } else {
            "control.controller"
        };
        return Err(Error::invalid(
            key,
            "external",
            "pd | compliance | adaptive (`external` takes its joint torques from a caller: \
             use the Python API, excav.Simulator(scenario, controller=\"external\").step(tau=...))",
        )
        .into());
    }
    let mcap_start = parse_start_time("--mcap-start", &a.mcap_start)?;
    let mut sim = sc.build()?;
    let provenance = |every_key: &'static str, n: u64| {
        [
            ("command", command_line()),
            ("controller", sc.controller.name().to_owned()),
            (every_key, n.to_string()),
        ]
    };
    // Every output is checked (distinct, writable) before the run.
    let csv_meta = a
        .csv
        .as_ref()
        .filter(|p| !excav_core::record::is_stream(p))
        .map(|p| meta_path(p));
    let mut outputs: Vec<(&str, &std::path::Path)> = Vec::new();
    if let Some(p) = &a.csv {
        outputs.push(("--csv", p));
    }
    if let Some(p) = &csv_meta {
        outputs.push(("--csv's .meta", p));
    }
    let mcap_partial = match &a.mcap {
        Some(p) => Some(excav_core::record::partial_path(p)?),
        None => None,
    };
    if let (Some(p), Some(q)) = (&a.mcap, &mcap_partial) {
        outputs.push(("--mcap", p));
        outputs.push(("--mcap's .partial", q));
    }
    excav_core::record::check_distinct(&outputs)?;
    let mut csv = match &a.csv {
        Some(path) => Some(CsvRecorder::create(path)?),
        None => None,
    };
    let meta_file = match &csv_meta {
        Some(p) => Some(AtomicFile::create(p)?),
        None => None,
    };
    let mut mcap = match &a.mcap {
        Some(path) => {
            let mut p = provenance("mcap_every", a.mcap_every).to_vec();
            p.push(("mcap_start_ns", mcap_start.to_string()));
            Some(
                McapRecorder::for_simulator(path, &sim, &sc.to_text(), &p)?.starting_at(mcap_start),
            )
        }
        None => None,
    };
    let mut sinks = FanOut {
        csv: csv.as_mut().map(|r| (r, every)),
        mcap: mcap.as_mut().map(|r| (r, a.mcap_every)),
    };
    let result = sim.run_until(sinks.step_gcd(), &mut sinks, excav_core::os::interrupted());
    let metrics = match result {
        Ok(Some(m)) => m,
        Ok(None) => {
            // Interrupted: the CSV goes (unnamed until committed), the MCAP
            // log so far stays as NAME.partial for `excav mcap recover`.
            let mut what = format!("interrupted at t = {:.3} s", sim.time());
            if let Some(p) = &a.csv {
                what.push_str(&format!("; {} not written", p.display()));
            }
            if let (Some(rec), Some(path)) = (mcap, &a.mcap) {
                let partial = rec.keep_partial()?;
                what.push_str(&format!(
                    "; the log so far is {}: `excav mcap recover {} {}` makes it a valid MCAP",
                    partial.display(),
                    partial.display(),
                    path.display()
                ));
            }
            return Err(Failure::Interrupted(what));
        }
        Err(e) => {
            // The recorders drop unfinished: nothing is written.
            let status = format!("{} ({e})", e.status());
            let _ = out(&report(&a.scenario.scenario, &sc, &sim.metrics(), &status));
            return Err(Failure::Simulation(e));
        }
    };
    // The log, the CSV and its sidecar in one commit: all appear, or none.
    let mut files = Vec::new();
    if let Some(rec) = mcap {
        files.push(rec.finish_file()?);
    }
    if let Some(rec) = csv {
        files.push(rec.into_file()?);
        if let Some(mut f) = meta_file {
            f.write_text(&meta_text(&sc.to_text(), &provenance("every", every)))?;
            files.push(f);
        }
    }
    AtomicFile::commit_all(files)?;
    out(&report(&a.scenario.scenario, &sc, &metrics, "ok"))
}

/// The metrics table of one run.
pub fn report(name: &str, sc: &Scenario, m: &Metrics, status: &str) -> String {
    format!(
        "scenario        {name}\n\
         controller      {}\n\
         status          {status}\n\
         max_depth_err   {:.4} m   (path phase 0-{} s)\n\
         rms_depth_err   {:.4} m\n\
         final_x_err     {:.4} m   (at t = {} s)\n\
         peak_force_x    {:.1} N\n\
         peak_force_y    {:.1} N\n\
         failures        {}\n\
         max_x_f         {:.4} m\n\
         max_y_f         {:.4} m\n\
         joint_work      {:.2} J\n\
         compliance_x    {:.3e} m/N (apparent, path phase)\n\
         compliance_y    {:.3e} m/N\n\
         time_saturated  {:.3} s\n\
         rock_breakouts  {}\n\
         blocked_time    {:.3} s\n\
         max_normal_err  {:.4} m   (normal to the path; on a trench, the depth error)\n\
         rms_normal_err  {:.4} m\n\
         max_lag         {:.4} m   (along the path)\n\
         rms_lag         {:.4} m\n",
        sc.controller.name(),
        m.max_depth_err,
        sc.run_length() - sc.path.hold,
        m.rms_depth_err,
        m.final_x_err,
        m.t_end,
        m.peak_force_x,
        m.peak_force_y,
        m.failures,
        m.max_accommodation_x,
        m.max_accommodation_y,
        m.joint_work,
        m.compliance_x,
        m.compliance_y,
        m.time_saturated,
        m.rock_breakouts,
        m.blocked_time,
        m.max_normal_err,
        m.rms_normal_err,
        m.max_lag,
        m.rms_lag,
    )
}

/// Hands each record to the CSV and the MCAP recorder, each at its own `every`.
struct FanOut<'a> {
    csv: Option<(&'a mut CsvRecorder, u64)>,
    mcap: Option<(&'a mut McapRecorder, u64)>,
}

impl FanOut<'_> {
    /// The record interval that serves both: the gcd of their `every`s (1 if none).
    fn step_gcd(&self) -> u64 {
        fn gcd(a: u64, b: u64) -> u64 {
            if b == 0 { a } else { gcd(b, a % b) }
        }
        let a = self.csv.as_ref().map_or(0, |c| c.1);
        let b = self.mcap.as_ref().map_or(0, |m| m.1);
        gcd(a, b).max(1)
    }
}

impl Recorder for FanOut<'_> {
    fn terrain(&mut self, terrain: &excav_core::soil::Terrain) {
        // Only the MCAP scene draws the carved surface.
        if let Some((rec, _)) = &mut self.mcap {
            rec.terrain(terrain);
        }
    }

    fn record(&mut self, r: &StepRecord) {
        if let Some((rec, every)) = &mut self.csv
            && r.step.is_multiple_of(*every)
        {
            rec.record(r);
        }
        if let Some((rec, every)) = &mut self.mcap
            && r.step.is_multiple_of(*every)
        {
            rec.record(r);
        }
    }
}

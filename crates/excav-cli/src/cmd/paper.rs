//! `excav paper`: the paper's cases in one table, with a verdict per claim.

use super::{Failure, command_line, out};
use crate::args::PaperArgs;
use excav_core::paper::{self, CASES, Case};
use excav_core::record::{AtomicFile, CsvRecorder, meta_path, meta_text};
use excav_core::{Error, Scenario};

/// Runs every case, the stiffness study, and prints the verdicts.
pub fn run(a: &PaperArgs) -> Result<(), Failure> {
    // Validate the overrides once, with a clear error, before any work.
    let mut probe = Scenario::paper_moving();
    for (k, v) in &a.sets {
        probe.set(k, v)?;
    }
    if let Some(dir) = &a.csv_dir {
        std::fs::create_dir_all(dir).map_err(|e| Error::Io {
            path: dir.display().to_string(),
            message: e.to_string(),
        })?;
    }
    let interrupted = || -> Result<(), Failure> {
        if excav_core::os::interrupted().load(std::sync::atomic::Ordering::Relaxed) {
            Err(Failure::Interrupted(
                "interrupted: no CSV written (any from an earlier run are as they were)".into(),
            ))
        } else {
            Ok(())
        }
    };
    // Every case's CSV and .meta are committed together at the end: an
    // interrupted or failed paper run replaces none of them.
    let mut files: Vec<AtomicFile> = Vec::new();
    let mut cases: Vec<Case> = Vec::new();
    for (scenario, controller) in CASES {
        interrupted()?;
        let case = match &a.csv_dir {
            Some(dir) => {
                let path = dir.join(format!("{scenario}-{}.csv", controller.name()));
                let mut rec = CsvRecorder::create(&path)?;
                let mut meta_file = AtomicFile::create(&meta_path(&path))?;
                let case = paper::run_case(scenario, controller, &a.sets, a.every, &mut rec)?;
                files.push(rec.into_file()?);
                let sc = paper::case_scenario(scenario, controller, &a.sets)?;
                let meta = meta_text(
                    &sc.to_text(),
                    &[
                        ("command", command_line()),
                        ("controller", controller.name().to_owned()),
                        ("every", a.every.to_string()),
                    ],
                );
                meta_file.write_text(&meta)?;
                files.push(meta_file);
                case
            }
            None => paper::run_case(scenario, controller, &a.sets, 1000, &mut ())?,
        };
        cases.push(case);
    }
    interrupted()?;
    let study = paper::stiffness_study(&a.sets)?;
    interrupted()?;
    AtomicFile::commit_all(files)?;
    let claims = paper::claims(&cases, &study);

    let mut s = String::from(
        "excav paper — Richardson-Little & Damaren (2008), J. Aerosp. Eng. 21(1), reproduced\n\
         (path phase 0-60 s for depth errors; final x error at 70 s; forces are the measured F_c)\n\n",
    );
    s.push_str(&format!(
        "{:<22} {:>9} {:>9} {:>10} {:>9} {:>9} {:>8} {:>9} {:>9}\n",
        "case",
        "max|e|",
        "rms e",
        "final dx",
        "peak|Fx|",
        "peak|Fy|",
        "failures",
        "max|x_f|",
        "max|y_f|"
    ));
    s.push_str(&format!(
        "{:<22} {:>9} {:>9} {:>10} {:>9} {:>9} {:>8} {:>9} {:>9}\n",
        "", "cm", "cm", "cm", "N", "N", "", "cm", "cm"
    ));
    for c in &cases {
        let m = &c.metrics;
        s.push_str(&format!(
            "{:<22} {:>9.3} {:>9.3} {:>10.2} {:>9.1} {:>9.1} {:>8} {:>9.2} {:>9.2}\n",
            format!(
                "{} / {}",
                c.scenario.trim_start_matches("paper-"),
                c.controller.name()
            ),
            m.max_depth_err * 100.0,
            m.rms_depth_err * 100.0,
            m.final_x_err * 100.0,
            m.peak_force_x,
            m.peak_force_y,
            m.failures,
            m.max_accommodation_x * 100.0,
            m.max_accommodation_y * 100.0,
        ));
    }
    s.push_str(
        "\napparent compliance C = (x_d - x)/F_hat over soil.k_x, soil.k_y x scale (moving set point), mm/N\n",
    );
    s.push_str(&format!(
        "{:>6} {:>13} {:>13} {:>13} {:>13} {:>11} {:>11}\n",
        "scale",
        "C_x nonlin",
        "C_x adaptive",
        "C_y nonlin",
        "C_y adaptive",
        "max|e| nl",
        "max|e| ad"
    ));
    for r in &study {
        s.push_str(&format!(
            "{:>6} {:>13.4} {:>13.4} {:>13.4} {:>13.4} {:>9.3}cm {:>9.3}cm\n",
            r.scale,
            r.compliance.compliance_x * 1e3,
            r.adaptive.compliance_x * 1e3,
            r.compliance.compliance_y * 1e3,
            r.adaptive.compliance_y * 1e3,
            r.compliance.max_depth_err * 100.0,
            r.adaptive.max_depth_err * 100.0,
        ));
    }
    s.push_str("\nclaims\n");
    for c in &claims {
        s.push_str(&format!(
            "  [{}] {}\n        paper: {}; ours: {}; bar: {}\n",
            if c.met { "met" } else { "NOT MET" },
            c.claim,
            c.paper,
            c.ours,
            c.bar
        ));
    }
    let failed = claims.iter().filter(|c| !c.met).count();
    if failed == 0 {
        s.push_str(&format!("\nverdict: all {} claims met\n", claims.len()));
    } else {
        s.push_str(&format!(
            "\nverdict: {failed} of {} claims NOT met\n",
            claims.len()
        ));
    }
    out(&s)?;
    if failed > 0 {
        eprintln!("error: {failed} claim(s) not met");
        return Err(Failure::ClaimsNotMet);
    }
    Ok(())
}

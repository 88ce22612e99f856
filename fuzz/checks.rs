//! The bodies of the fuzz targets, one function per target, each taking the
//! raw input bytes. Shared by the libFuzzer targets (fuzz/fuzz_targets/*.rs)
//! and the stable replay test (tests/fuzz_replay.rs), which runs them over
//! fuzz/corpus/<target>/ and fuzz/regressions/<target>/.
//!
//! Each asserts invariants, not only "no panic": an error always has a
//! short, non-empty message; whatever parses and validates builds and steps
//! finitely within the resource bounds; texts round-trip.

#![allow(dead_code)]

use excav_cli::args::{Command, ScenarioArgs};
use excav_core::Scenario;
use excav_core::error::{Error, cut};
use excav_core::scenario::{BUILTINS, MAX_PLANT_STEPS};
use excav_core::sweep::{Dist, DrawnValue, SampleRng, Vary};
use std::fmt::Display;

/// The longest error message allowed: echoed values are cut to 60
/// characters, so only the fixed wording (at most a few hundred) remains.
const MAX_MESSAGE: usize = 1200;

/// Control steps a check runs on a scenario that builds, by substeps per
/// step (kept to a few thousand plant steps: the checks must stay fast).
fn steps(substeps: u32) -> usize {
    match substeps {
        0..=16 => 3,
        17..=2000 => 1,
        _ => 0,
    }
}

/// An error message must say something and stay short whatever the input.
fn message(e: &dyn Display) -> String {
    let m = e.to_string();
    assert!(!m.trim().is_empty(), "empty error message");
    assert!(
        m.chars().count() <= MAX_MESSAGE,
        "error message of {} chars: {}",
        m.chars().count(),
        cut(&m)
    );
    m
}

/// The scenario text format: read (capped, BOM, UTF-8), parse, round-trip,
/// validate and build (the same verdict), a few bounded finite steps.
pub fn scenario(data: &[u8]) {
    let text = match Scenario::read_text(data, "<fuzz>") {
        Ok(t) => t,
        Err(e) => {
            message(&e);
            return;
        }
    };
    let sc = match Scenario::from_text(&text, "<fuzz>") {
        Ok(sc) => sc,
        Err(e) => {
            message(&e);
            assert!(matches!(e, Error::Parse { .. }), "not a Parse error: {e:?}");
            return;
        }
    };
    let back = Scenario::from_text(&sc.to_text(), "<to_text>")
        .unwrap_or_else(|e| panic!("to_text does not read back: {e}"));
    assert_eq!(back, sc, "to_text does not read back to an equal scenario");
    check_scenario(&sc);
}

/// One validation: `validate` and `build` agree; what builds is bounded
/// and steps finitely; a suggested fix fixes what it is suggested for.
fn check_scenario(sc: &Scenario) {
    let verdict = sc.validate();
    let mut sim = match sc.build() {
        Ok(sim) => {
            assert!(verdict.is_ok(), "builds but validate says {verdict:?}");
            sim
        }
        Err(e) => {
            assert_eq!(verdict, Err(e.clone()), "validate and build disagree");
            message(&e);
            // A run can fail at its first control step, which `build` takes
            // (its command then is out of reach): never later.
            if let Error::Diverged { step, .. } | Error::Unreachable { step, .. } = e {
                assert_eq!(step, 0, "build ran past step 0: {e}");
            }
            check_suggestion(sc, &e);
            return;
        }
    };
    let cfg = *sim.config();
    let work = cfg.n_steps as f64 * f64::from(cfg.substeps);
    assert!(
        work <= MAX_PLANT_STEPS + f64::from(cfg.substeps),
        "accepted a run of {work} plant steps"
    );
    assert!(cfg.dt.is_finite() && cfg.dt > 0.0);
    for _ in 0..steps(cfg.substeps) {
        if sim.is_finished() {
            break;
        }
        match sim.step() {
            Ok(r) => {
                assert!(r.t.is_finite(), "t = {}", r.t);
                assert!(
                    r.q.iter().chain(r.qd.iter()).all(|v| v.is_finite()),
                    "a non-finite state was not reported: {:?} {:?}",
                    r.q,
                    r.qd
                );
            }
            Err(e) => {
                message(&e);
                assert!(e.is_simulation_failure(), "step failed as bad input: {e}");
                break;
            }
        }
    }
}

/// When an error suggests a setting, that setting clears the error.
fn check_suggestion(sc: &Scenario, e: &Error) {
    match e {
        Error::UnstableTimeStep {
            stable_substeps, ..
        } => {
            let mut fixed = sc.clone();
            fixed
                .set("sim.substeps", &stable_substeps.to_string())
                .expect("the suggested sim.substeps parses");
            match fixed.validate() {
                Err(Error::UnstableTimeStep { .. }) => {
                    panic!("sim.substeps = {stable_substeps} is still unstable")
                }
                Err(Error::InvalidParameter { key, allowed, .. }) if key == "sim.substeps" => {
                    panic!("suggested sim.substeps = {stable_substeps} is rejected: {allowed}")
                }
                _ => {}
            }
        }
        Error::InvalidParameter { key, allowed, .. } if allowed.contains("plant steps") => {
            // "...: KEY at most V s here" or "...: KEY >= V s here".
            let Some(tail) = allowed.split(&format!(": {key} ")).nth(1) else {
                return;
            };
            let v = tail
                .trim_start_matches("at most ")
                .trim_start_matches(">= ")
                .split(' ')
                .next()
                .unwrap_or("");
            let mut fixed = sc.clone();
            fixed
                .set(key, v)
                .unwrap_or_else(|e| panic!("suggested {key} = {v} does not parse: {e}"));
            if let Err(Error::InvalidParameter { allowed, .. }) = fixed.validate() {
                assert!(
                    !allowed.contains("plant steps"),
                    "suggested {key} = {v} still breaks the bound: {allowed}"
                );
            }
        }
        _ => {}
    }
}

/// The `--vary KEY=DIST` grammar: parse, round-trip through `text()`, draws.
pub fn vary(data: &[u8]) {
    let Ok(spec) = std::str::from_utf8(data) else {
        return;
    };
    let v = match Vary::parse(spec) {
        Ok(v) => v,
        Err(e) => {
            message(&e);
            return;
        }
    };
    let text = v.text();
    let back = Vary::parse(&text).unwrap_or_else(|e| panic!("text() {text:?} does not parse: {e}"));
    assert_eq!(back, v, "text() {text:?} parses to another Vary");
    let mut rng = SampleRng::new(1, 0, 0);
    for _ in 0..4 {
        match (v.dist.draw(&mut rng), &v.dist) {
            (DrawnValue::Num(x), Dist::Const(_) | Dist::Uniform(..)) => {
                assert!(x.is_finite(), "{text}: drew {x}")
            }
            (DrawnValue::Word(w), Dist::Choice(c)) => assert!(c.contains(&w)),
            (DrawnValue::Word(w), d) => panic!("{d:?} drew the word {w:?}"),
            _ => {}
        }
    }
}

/// CLI argument parsing: NUL-separated arguments after the program name.
/// Parsing never panics, a usage error says what is wrong and shows help,
/// and a scenario with `--set`s loads or fails with a short message (only
/// built-in names: a check never opens files).
pub fn cli_args(data: &[u8]) {
    let args: Vec<String> = if data.is_empty() {
        Vec::new()
    } else {
        data.split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect()
    };
    let sets = |a: &ScenarioArgs| {
        if BUILTINS.iter().any(|b| b.0 == a.scenario)
            && let Err(e) = excav_cli::cmd::load_scenario(a)
        {
            message(&e);
        }
    };
    match excav_cli::args::parse(args) {
        Ok(Command::Run(a)) => {
            sets(&a.scenario);
            if let Some(c) = &a.controller {
                let _ = excav_core::ControllerKind::parse(c);
            }
            assert!(a.mcap_every >= 1 && a.every.is_none_or(|n| n >= 1));
        }
        Ok(Command::ScenarioShow(a)) => sets(&a),
        Ok(Command::Paper(a)) => {
            assert!(a.every >= 1);
            sets(&ScenarioArgs {
                scenario: "paper-moving".into(),
                sets: a.sets,
            })
        }
        Ok(Command::Sweep(a)) => {
            assert!(a.samples >= 1);
            if let Some((s, e)) = a.range {
                assert!(s < e, "range {s}..{e}");
            }
            for v in &a.vary {
                if let Err(e) = Vary::parse(v) {
                    message(&e);
                }
            }
            sets(&ScenarioArgs {
                scenario: a.scenario,
                sets: a.sets,
            });
        }
        Ok(Command::Help(h)) => assert!(!h.is_empty()),
        Ok(_) => {}
        Err(u) => {
            message(&u.message);
            assert!(!u.help.is_empty(), "usage error without help");
        }
    }
}

/// `.meta` sidecars read back as scenarios: `meta.*` lines never change the
/// scenario, a written sidecar reads back to its scenario and provenance,
/// and the CLI's check of `meta.every` fails cleanly.
pub fn meta(data: &[u8]) {
    let text = match Scenario::read_text(data, "<fuzz>") {
        Ok(t) => t,
        Err(e) => {
            message(&e);
            return;
        }
    };
    let meta = Scenario::meta_of_text(&text);
    if let Err(e) = excav_cli::cmd::check_meta(&meta) {
        message(&e);
    }
    // The same text with every meta line blanked parses the same (errors
    // included: the line numbers stay).
    let is_meta = |l: &str| {
        let l = l.split('#').next().unwrap_or("").trim();
        l.split_once('=')
            .is_some_and(|(k, _)| k.trim().starts_with("meta."))
    };
    // Both skip one leading byte-order mark: the blanked text keeps it.
    let body = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let bom = if body.len() < text.len() {
        "\u{feff}"
    } else {
        ""
    };
    let blanked: String = bom.to_owned()
        + &body
            .lines()
            .map(|l| if is_meta(l) { "" } else { l })
            .collect::<Vec<_>>()
            .join("\n");
    let parsed = Scenario::from_text(&text, "<fuzz>");
    assert_eq!(
        parsed,
        Scenario::from_text(&blanked, "<fuzz>"),
        "meta lines changed the scenario"
    );
    assert_eq!(
        meta.len(),
        body.lines().filter(|l| is_meta(l)).count(),
        "meta_of_text and from_text disagree on which lines are meta"
    );
    let sc = match parsed {
        Ok(sc) => sc,
        Err(e) => {
            message(&e);
            return;
        }
    };
    // A sidecar as `excav run --csv` writes it, with the input's first line
    // as the recorded command.
    let command = text.lines().next().unwrap_or("").to_owned();
    let extras = [("command", command.clone()), ("every", "7".to_owned())];
    let written = excav_core::record::meta_text(&sc.to_text(), &extras);
    let back = Scenario::from_text(&written, "<meta>")
        .unwrap_or_else(|e| panic!("a written .meta does not read back: {e}"));
    assert_eq!(back, sc, "a written .meta reads back to another scenario");
    let want = vec![
        ("excav_version".to_owned(), excav_core::VERSION.to_owned()),
        (
            "command".to_owned(),
            command.replace(['\n', '#'], " ").trim().to_owned(),
        ),
        ("every".to_owned(), "7".to_owned()),
    ];
    assert_eq!(Scenario::meta_of_text(&written), want);
    assert!(excav_cli::cmd::check_meta(&want).is_ok());
}

/// The short sweep whose partial CSV the `partial` target reads (the seeds
/// in fuzz/corpus/partial/ are its CSV, cut): `excav sweep --samples 8
/// --seed 4 --set path.duration=0.2 --set path.hold=0.05 --vary
/// 'soil.k_x=choice(-1,900,1200)'`.
fn partial_spec() -> &'static excav_core::sweep::SweepSpec {
    static SPEC: std::sync::OnceLock<excav_core::sweep::SweepSpec> = std::sync::OnceLock::new();
    SPEC.get_or_init(|| {
        let mut base = Scenario::paper_moving();
        base.path.duration = 0.2;
        base.path.hold = 0.05;
        let spec = excav_core::sweep::SweepSpec {
            base,
            controllers: vec![
                excav_core::ControllerKind::Pd,
                excav_core::ControllerKind::Compliance,
            ],
            vary: vec![Vary::parse("soil.k_x=choice(-1,900,1200)").expect("a valid spec")],
            samples: 8,
            seed: 4,
            range: (0, 8),
        };
        spec.validate().expect("a valid sweep");
        spec
    })
}

/// A sweep's partial CSV as `--resume` reads it (the CSV header, then the
/// rows): `ResumePoint::read` keeps a prefix that ends a line, holds whole
/// samples in order from the range's start with one run per controller,
/// and reads back to itself; anything else is a clean, short error.
pub fn partial(data: &[u8]) {
    use excav_core::sweep::ResumePoint;
    let spec = partial_spec();
    match ResumePoint::read(spec, data, "<fuzz>") {
        Ok(rp) => {
            let kept = rp.bytes as usize;
            assert!(kept <= data.len(), "kept {kept} of {} bytes", data.len());
            assert!(kept == 0 || data[kept - 1] == b'\n', "the cut ends a line");
            assert!(rp.samples.len() as u64 <= spec.range.1 - spec.range.0);
            for (k, s) in rp.samples.iter().enumerate() {
                assert_eq!(s.index, spec.range.0 + k as u64, "samples in order");
                assert_eq!(s.runs.len(), spec.controllers.len());
                assert_eq!(s.drawn.len(), spec.vary.len());
            }
            let again = ResumePoint::read(spec, &data[..kept], "<fuzz>")
                .unwrap_or_else(|e| panic!("the kept prefix does not read back: {e}"));
            assert_eq!(again, rp, "the kept prefix reads back to the same samples");
        }
        Err(e) => {
            message(&e);
        }
    }
}

//! The subcommands, and the shared plumbing: scenario loading, output that
//! exits quietly on a broken pipe, and exit codes.

mod paper;
mod run;
mod scenario;
mod sweep;

use crate::args::{Command, ScenarioArgs};
use excav_core::{Error, Scenario};
use std::io::Write;
use std::process::ExitCode;

/// How a command ended.
pub enum Failure {
    /// Bad input (exit 2).
    Input(Error),
    /// The simulation failed (exit 1).
    Simulation(Error),
    /// Stdout closed (exit 0 quietly).
    BrokenPipe,
    /// `excav paper` found a claim not met (exit 1; already reported).
    ClaimsNotMet,
    /// The output is printed but the command failed (exit 1): this message.
    Reported(String),
    /// SIGINT or SIGTERM stopped the command (exit 130): what was kept.
    Interrupted(String),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        if e.is_simulation_failure() {
            Failure::Simulation(e)
        } else {
            Failure::Input(e)
        }
    }
}

/// Runs a parsed command and maps the outcome to the exit code.
pub fn run(c: Command) -> ExitCode {
    if matches!(c, Command::Run(_) | Command::Paper(_) | Command::Sweep(_)) {
        // These poll the flag and stop cleanly: no partial final file, the
        // partial files that can be resumed or recovered kept and named.
        excav_core::os::catch_interrupts();
    }
    let res = match c {
        Command::Help(h) => out(&format!("{h}\n")),
        Command::Version => out(&format!("excav {}\n", excav_core::VERSION)),
        Command::Run(a) => run::run(a),
        Command::ScenarioList => scenario::list(),
        Command::ScenarioShow(a) => scenario::show(&a),
        Command::Paper(a) => paper::run(&a),
        Command::Sweep(a) => sweep::run(&a),
        Command::McapRecover { input, output } => recover(&input, &output),
    };
    match res {
        Ok(()) | Err(Failure::BrokenPipe) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(Failure::Simulation(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
        Err(Failure::ClaimsNotMet) => ExitCode::from(1),
        Err(Failure::Reported(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
        Err(Failure::Interrupted(m)) => {
            eprintln!("excav: {m}");
            ExitCode::from(130)
        }
    }
}

/// `excav mcap recover IN OUT`.
fn recover(input: &std::path::Path, output: &std::path::Path) -> Result<(), Failure> {
    excav_core::record::check_distinct(&[("IN", input), ("OUT", output)])?;
    let got = excav_core::record::mcap::recover(input, output)?;
    let how = if got.truncated {
        "up to the first record that could not be read (the chunk open when the writer stopped)"
    } else {
        "the whole input"
    };
    out(&format!(
        "recovered {} messages and {} metadata records into {}: {how}\n",
        got.messages,
        got.metadata,
        output.display()
    ))
}

/// Writes to stdout; a closed pipe ends the command quietly.
pub fn out(s: &str) -> Result<(), Failure> {
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|_| o.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(Failure::BrokenPipe),
        Err(e) => Err(Failure::Input(Error::Io {
            path: "<stdout>".into(),
            message: e.to_string(),
        })),
    }
}

/// Loads a built-in by name or a scenario file, then applies `--set` overrides.
pub fn load_scenario(a: &ScenarioArgs) -> Result<Scenario, Error> {
    Ok(load_scenario_with_meta(a)?.0)
}

/// As [`load_scenario`], also returning a file's `meta.*` provenance lines.
///
/// A file is read through [`Scenario::read_text`] (at most 1 MiB, so a
/// FIFO or `/dev/zero` given as `--scenario` fails rather than filling
/// memory; a byte-order mark skipped), and a `meta.every` it carries is
/// checked here, so `scenario show` rejects what `run` would.
pub fn load_scenario_with_meta(
    a: &ScenarioArgs,
) -> Result<(Scenario, Vec<(String, String)>), Error> {
    let is_builtin = excav_core::scenario::BUILTINS
        .iter()
        .any(|b| b.0 == a.scenario);
    let (mut sc, meta) = if is_builtin {
        (Scenario::builtin(&a.scenario)?, Vec::new())
    } else {
        let p = std::path::Path::new(&a.scenario);
        let file = std::fs::File::open(p)
            .and_then(|f| {
                if f.metadata()?.is_dir() {
                    Err(std::io::Error::other("a directory"))
                } else {
                    Ok(f)
                }
            })
            .map_err(|e| {
                let names = excav_core::scenario::BUILTINS.map(|b| b.0).join(", ");
                Error::invalid(
                    "--scenario",
                    &a.scenario,
                    &format!("a built-in name ({names}) or a readable scenario file ({e})"),
                )
            })?;
        let text = Scenario::read_text(file, &a.scenario)?;
        let meta = Scenario::meta_of_text(&text);
        let mut sc = Scenario::from_text(&text, &a.scenario)?;
        sc.resolve_files(p);
        (sc, meta)
    };
    check_meta(&meta)?;
    for (k, v) in &a.sets {
        sc.set(k, v)?;
    }
    Ok((sc, meta))
}

/// Checks the `meta.*` lines the CLI reads back (`meta.every`, the CSV row
/// interval `excav run` reuses).
pub fn check_meta(meta: &[(String, String)]) -> Result<(), Error> {
    for (k, v) in meta {
        if k == "every" && !v.parse::<u64>().is_ok_and(|n| n >= 1) {
            return Err(Error::invalid("meta.every", v, "an integer >= 1"));
        }
    }
    Ok(())
}

/// The command line as one string, for provenance.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| if a.contains(' ') { format!("'{a}'") } else { a })
        .collect::<Vec<_>>()
        .join(" ")
}

//! Command-line parsing in two stages: raw tokens into flags and positionals,
//! then a validated [`Command`]. No external crates (design card).

use std::path::PathBuf;

/// A usage error: message for `error: …`, and the help text to show.
#[derive(Debug)]
pub struct Usage {
    /// What is wrong.
    pub message: String,
    /// The help of the (sub)command concerned.
    pub help: &'static str,
}

/// A validated command.
#[derive(Debug)]
pub enum Command {
    /// Print help text and exit 0.
    Help(&'static str),
    /// Print the version.
    Version,
    /// `excav run`.
    Run(RunArgs),
    /// `excav scenario list`.
    ScenarioList,
    /// `excav scenario show NAME|FILE`.
    ScenarioShow(ScenarioArgs),
    /// `excav paper`.
    Paper(PaperArgs),
    /// `excav sweep`.
    Sweep(crate::sweep_args::SweepArgs),
    /// `excav mcap recover IN OUT`.
    McapRecover {
        /// The interrupted log (usually `NAME.mcap.partial`).
        input: PathBuf,
        /// The valid MCAP to write.
        output: PathBuf,
    },
}

/// Arguments of `excav paper`.
#[derive(Debug)]
pub struct PaperArgs {
    /// `--set` overrides applied to every case.
    pub sets: Vec<(String, String)>,
    /// `--csv-dir DIR`: one CSV (and .meta) per case.
    pub csv_dir: Option<PathBuf>,
    /// `--every N` for the CSVs.
    pub every: u64,
}

/// Which scenario, with overrides.
#[derive(Debug, Default, Clone)]
pub struct ScenarioArgs {
    /// Built-in name or file path; default `paper-moving`.
    pub scenario: String,
    /// `--set KEY=VALUE` overrides, in order.
    pub sets: Vec<(String, String)>,
}

/// Arguments of `excav run`.
#[derive(Debug)]
pub struct RunArgs {
    /// Scenario and overrides.
    pub scenario: ScenarioArgs,
    /// `--controller`, if given (else the scenario's `control.controller`).
    pub controller: Option<String>,
    /// `--csv PATH`.
    pub csv: Option<PathBuf>,
    /// `--every N` (rows every N control steps), ≥ 1; `None`: the scenario
    /// file's `meta.every`, else 1.
    pub every: Option<u64>,
    /// `--mcap PATH`: an MCAP log for Foxglove.
    pub mcap: Option<PathBuf>,
    /// `--mcap-every N` (MCAP messages every N control steps), ≥ 1; default 10.
    pub mcap_every: u64,
    /// `--mcap-start TIME`: the log time of simulated t = 0 (unparsed); default `epoch`.
    pub mcap_start: String,
}

/// Top-level help.
pub const HELP: &str = "\
excav — robotic-excavation simulator (planar 3-link arm, ratchet soil, PD and compliance control)

Usage: excav <COMMAND> [OPTIONS]

Commands:
  run        simulate one dig and print its metrics (optionally a CSV and an MCAP log)
  sweep      Monte Carlo soil sweep: paired PD vs compliance summary (the main job)
  paper      reproduce the paper's cases and check its claims, in one table
  scenario   list the built-in scenarios, or show every parameter of one
  mcap       `mcap recover IN OUT`: a valid MCAP from the log of a killed run
  help       show this help, or `excav help <COMMAND>`

Options:
  -h, --help     show help (also after any command)
  -V, --version  show the version

Exit status: 0 success, 1 simulation failure, 2 usage or input error.";

/// `excav run --help`.
pub const RUN_HELP: &str = "\
excav run — simulate one dig and print its metrics

Usage: excav run [OPTIONS]

Options:
  --scenario NAME|FILE   built-in scenario or key = value file  [default: paper-moving]
  --controller NAME      pd | compliance | adaptive | external  [default: the scenario's
                         control.controller, compliance for the built-ins]
  --set KEY=VALUE        override one parameter (repeatable; keys: `excav scenario show`)
  --csv PATH             write one row per --every control steps, and PATH.meta (provenance);
                         both appear whole when the run ends, or not at all (a stream
                         such as /dev/stdout is written as it goes, without .meta)
  --every N              CSV row every N control steps  [default: 1]
                         (a .meta file given as --scenario supplies its meta.every)
  --mcap PATH            write an MCAP log for Foxglove: joints, tip, soil, controller
                         (flat JSON, e.g. /tip.depth_err), /tf frames and a /scene of the
                         arm, bucket, ground, desired path and set point; provenance as
                         metadata; log time = --mcap-start + simulated time. Written
                         to PATH.partial and renamed when the run ends; a run stopped
                         early keeps PATH.partial (`excav mcap recover` repairs it)
  --mcap-every N         MCAP messages every N control steps  [default: 10, i.e. 100 Hz
                         at sim.dt = 1 ms]
  --mcap-start TIME      the log time of t = 0: epoch, now, Unix seconds or a UTC time
                         such as 2026-12-18T09:00:00Z  [default: epoch, 1970-01-01, so
                         that a log's bytes depend on the run alone]
  -h, --help             show this help

Metrics (docs/conventions.md): path-phase max and RMS depth error, final x error, peak |F_c| per
axis, soil failures, max accommodation, joint work, status.";

/// `excav paper --help`.
pub const PAPER_HELP: &str = "\
excav paper — the paper's cases reproduced, with a verdict per claim

Usage: excav paper [OPTIONS]

Runs paper-fixed and paper-moving, each with pd, compliance and adaptive, prints
path-phase max and RMS depth error, final x error, peak |F_c| per axis, soil
failures and max accommodation, the paper's claims with our figures and a verdict,
and the apparent compliance (x_d - x)/F_hat over soil.k_* x 0.25 .. 4.
Exits 1 if a claim is not met.

Options:
  --csv-dir DIR     write each case's CSV (and .meta) as DIR/<scenario>-<controller>.csv
  --every N         CSV row every N control steps  [default: 10, i.e. 100 Hz at
                    sim.dt = 1 ms: about 4 MB a case; --every 1 writes every step,
                    about 38 MB a case]
  --set KEY=VALUE   override a parameter in every case (repeatable)
  -h, --help        show this help";

/// `excav mcap --help`.
pub const MCAP_HELP: &str = "\
excav mcap — repair MCAP logs

Usage: excav mcap recover IN OUT

`recover` writes OUT, a valid MCAP (summary and indexes included) holding
every schema, channel, provenance record and message of IN up to the first
record that cannot be read. A run interrupted or killed while writing
`--mcap NAME.mcap` leaves `NAME.mcap.partial`, complete up to its last chunk
(chunks end every simulated second): `excav mcap recover NAME.mcap.partial
NAME.mcap` makes it a log Foxglove and the mcap tools open.";

/// `excav scenario --help`.
pub const SCENARIO_HELP: &str = "\
excav scenario — the built-in scenarios and their parameters

Usage: excav scenario list
       excav scenario show NAME|FILE [--set KEY=VALUE]...

`show` prints every parameter as `key = value` lines with units in comments;
that text is a scenario file (`--scenario FILE` reads it back).";

/// `s` quoted, cut to a sane length (`excav_core::error::cut`): how a usage
/// error echoes what the user typed.
pub(crate) fn echo(s: &str) -> String {
    format!("{:?}", excav_core::error::cut(s))
}

pub(crate) fn usage(message: impl Into<String>, help: &'static str) -> Usage {
    Usage {
        message: message.into(),
        help,
    }
}

/// A flag-value pair or a positional, from raw tokens.
pub(crate) struct Tokens {
    pub(crate) items: std::vec::IntoIter<String>,
    pub(crate) help: &'static str,
}

impl Tokens {
    pub(crate) fn next_item(&mut self) -> Option<(String, Option<String>)> {
        let arg = self.items.next()?;
        if arg.starts_with("--")
            && let Some((f, v)) = arg.split_once('=')
        {
            return Some((f.to_owned(), Some(v.to_owned())));
        }
        Some((arg, None))
    }

    pub(crate) fn value(&mut self, flag: &str, inline: Option<String>) -> Result<String, Usage> {
        if let Some(v) = inline {
            return Ok(v);
        }
        match self.items.as_slice().first() {
            // A value never starts with `--`: that is the next flag.
            Some(v) if !v.starts_with("--") => Ok(self.items.next().unwrap_or_default()),
            _ => Err(usage(format!("{flag} needs a value"), self.help)),
        }
    }
}

pub(crate) fn parse_set(v: &str, help: &'static str) -> Result<(String, String), Usage> {
    match v.split_once('=') {
        Some((k, val)) if !k.trim().is_empty() => Ok((k.trim().to_owned(), val.trim().to_owned())),
        _ => Err(usage(
            format!("--set expects KEY=VALUE, found {}", echo(v)),
            help,
        )),
    }
}

pub(crate) fn parse_u64_min1(flag: &str, v: &str, help: &'static str) -> Result<u64, Usage> {
    match v.parse::<u64>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(usage(
            format!("{flag} {}: expected an integer >= 1", echo(v)),
            help,
        )),
    }
}

/// Parses the arguments after the program name.
pub fn parse(args: Vec<String>) -> Result<Command, Usage> {
    let mut it = args.into_iter();
    let Some(cmd) = it.next() else {
        return Err(usage("no command given", HELP));
    };
    let rest: Vec<String> = it.collect();
    match cmd.as_str() {
        "-h" | "--help" => Ok(Command::Help(HELP)),
        "-V" | "--version" => Ok(Command::Version),
        "help" => match rest.first().map(String::as_str) {
            None | Some("-h" | "--help") => Ok(Command::Help(HELP)),
            Some("run") => Ok(Command::Help(RUN_HELP)),
            Some("scenario") => Ok(Command::Help(SCENARIO_HELP)),
            Some("paper") => Ok(Command::Help(PAPER_HELP)),
            Some("sweep") => Ok(Command::Help(crate::sweep_args::SWEEP_HELP)),
            Some("mcap") => Ok(Command::Help(MCAP_HELP)),
            Some(other) => Err(usage(format!("unknown command {}", echo(other)), HELP)),
        },
        "run" => parse_run(rest),
        "scenario" => parse_scenario(rest),
        "paper" => parse_paper(rest),
        "sweep" => crate::sweep_args::parse(rest),
        "mcap" => parse_mcap(rest),
        other => Err(usage(format!("unknown command {}", echo(other)), HELP)),
    }
}

fn parse_mcap(rest: Vec<String>) -> Result<Command, Usage> {
    let help = MCAP_HELP;
    if rest.iter().any(|a| a == "-h" || a == "--help") {
        return Ok(Command::Help(help));
    }
    match rest.as_slice() {
        [verb, input, output]
            if verb == "recover" && !input.starts_with('-') && !output.starts_with('-') =>
        {
            Ok(Command::McapRecover {
                input: PathBuf::from(input),
                output: PathBuf::from(output),
            })
        }
        [verb, ..] if verb == "recover" => Err(usage(
            "mcap recover takes two paths: IN (the interrupted log) and OUT",
            help,
        )),
        [] => Err(usage("mcap needs a verb: recover", help)),
        [verb, ..] => Err(usage(
            format!("unknown mcap verb {}: expected recover", echo(verb)),
            help,
        )),
    }
}

fn parse_run(rest: Vec<String>) -> Result<Command, Usage> {
    let help = RUN_HELP;
    let mut t = Tokens {
        items: rest.into_iter(),
        help,
    };
    let mut sc = ScenarioArgs {
        scenario: "paper-moving".into(),
        sets: vec![],
    };
    let mut controller = None;
    let mut csv = None;
    let mut every = None;
    let mut mcap = None;
    let mut mcap_every = 10;
    let mut mcap_start = "epoch".to_owned();
    while let Some((flag, inline)) = t.next_item() {
        match flag.as_str() {
            "-h" | "--help" => return Ok(Command::Help(help)),
            "--scenario" => sc.scenario = t.value(&flag, inline)?,
            "--controller" => controller = Some(t.value(&flag, inline)?),
            "--set" => {
                let v = t.value(&flag, inline)?;
                sc.sets.push(parse_set(&v, help)?);
            }
            "--csv" => csv = Some(PathBuf::from(t.value(&flag, inline)?)),
            "--every" => every = Some(parse_u64_min1(&flag, &t.value(&flag, inline)?, help)?),
            "--mcap" => mcap = Some(PathBuf::from(t.value(&flag, inline)?)),
            "--mcap-every" => mcap_every = parse_u64_min1(&flag, &t.value(&flag, inline)?, help)?,
            "--mcap-start" => mcap_start = t.value(&flag, inline)?,
            f if f.starts_with('-') => {
                return Err(usage(
                    format!("unknown option {}", excav_core::error::cut(f)),
                    help,
                ));
            }
            p => return Err(usage(format!("unexpected argument {}", echo(p)), help)),
        }
    }
    if mcap.is_some() && mcap == csv {
        return Err(usage("--csv and --mcap name the same file", help));
    }
    Ok(Command::Run(RunArgs {
        scenario: sc,
        controller,
        csv,
        every,
        mcap,
        mcap_every,
        mcap_start,
    }))
}

fn parse_paper(rest: Vec<String>) -> Result<Command, Usage> {
    let help = PAPER_HELP;
    let mut t = Tokens {
        items: rest.into_iter(),
        help,
    };
    let mut a = PaperArgs {
        sets: vec![],
        csv_dir: None,
        every: 10,
    };
    while let Some((flag, inline)) = t.next_item() {
        match flag.as_str() {
            "-h" | "--help" => return Ok(Command::Help(help)),
            "--set" => {
                let v = t.value(&flag, inline)?;
                a.sets.push(parse_set(&v, help)?);
            }
            "--csv-dir" => a.csv_dir = Some(PathBuf::from(t.value(&flag, inline)?)),
            "--every" => a.every = parse_u64_min1(&flag, &t.value(&flag, inline)?, help)?,
            f if f.starts_with('-') => {
                return Err(usage(
                    format!("unknown option {}", excav_core::error::cut(f)),
                    help,
                ));
            }
            p => return Err(usage(format!("unexpected argument {}", echo(p)), help)),
        }
    }
    Ok(Command::Paper(a))
}

fn parse_scenario(rest: Vec<String>) -> Result<Command, Usage> {
    let help = SCENARIO_HELP;
    let mut t = Tokens {
        items: rest.into_iter(),
        help,
    };
    let mut sub: Option<String> = None;
    let mut target: Option<String> = None;
    let mut sets = vec![];
    while let Some((flag, inline)) = t.next_item() {
        match flag.as_str() {
            "-h" | "--help" => return Ok(Command::Help(help)),
            "--set" => {
                let v = t.value(&flag, inline)?;
                sets.push(parse_set(&v, help)?);
            }
            f if f.starts_with('-') => {
                return Err(usage(
                    format!("unknown option {}", excav_core::error::cut(f)),
                    help,
                ));
            }
            p if sub.is_none() => sub = Some(p.to_owned()),
            p if target.is_none() => target = Some(p.to_owned()),
            p => return Err(usage(format!("unexpected argument {}", echo(p)), help)),
        }
    }
    match sub.as_deref() {
        Some("list") if target.is_none() && sets.is_empty() => Ok(Command::ScenarioList),
        Some("list") => Err(usage("`scenario list` takes no arguments", help)),
        Some("show") => match target {
            Some(scenario) => Ok(Command::ScenarioShow(ScenarioArgs { scenario, sets })),
            None => Err(usage("`scenario show` needs a NAME or FILE", help)),
        },
        Some(other) => Err(usage(
            format!("unknown scenario subcommand {}", echo(other)),
            help,
        )),
        None => Err(usage("`scenario` needs `list` or `show`", help)),
    }
}

//! Parsing of `excav sweep`.

use crate::args::{Command, Tokens, Usage, echo, parse_set, parse_u64_min1, usage};
use std::path::PathBuf;

/// `excav sweep --help`.
pub const SWEEP_HELP: &str = "\
excav sweep — Monte Carlo soil sweep, paired across controllers

Usage: excav sweep [OPTIONS]

Runs every controller on the same soil samples and prints, per controller,
mean / std / p5 / p50 / p95 of the path-phase max and RMS depth error, final x
error, peak force and soil failures, and, paired on the same soils, the share
of samples where each controller beats the first and the median improvement.
Output depends only on (scenario, seed, samples), never on --threads.

Options:
  --scenario NAME|FILE   base scenario  [default: paper-moving]
  --controllers LIST     comma-separated, the first is the baseline  [default: pd,compliance]
  --samples N            sweep size  [default: 200]
  --seed S               seed of the counter-based generator (Philox4x32-10)  [default: 1]
  --threads T            worker threads  [default: the available cores]
  --lanes N|auto         digs stepped in lockstep on each thread, one per SIMD lane:
                         1 (the scalar loop), 2, 4, 8 or 16, compiled for the widest
                         instruction set the CPU has (SSE2, AVX2, AVX-512); auto picks
                         one register's worth (2, 4 or 8). Digs the lane kernel does not cover run
                         one at a time. The output is the same bytes for any value
                         [default: auto]
  --isa NAME|auto        the instruction set of the lane kernel: sse2 (the x86-64
                         baseline), avx2 or avx512, one this CPU runs; for timing the
                         narrower kernels side by side (the output is the same bytes)
                         [default: auto, the widest]
  --vary KEY=DIST        a varied parameter (repeatable; replaces the default set)
                         DIST: NUMBER | uniform(a,b) | normal(mu,sigma) | lognormal(mu,sigma)
                               | choice(v1,v2,...), or *DIST to multiply the scenario's value
                         [default: every soil K, B, M and S_dist coefficient *uniform(0.7,1.3):
                          soil.k_x, soil.k_y, soil.b_x, soil.b_y, soil.m_x, soil.m_y,
                          soil.s_dist_slope, soil.s_dist_offset]
  --range START..END     compute only samples START..END-1 (a shard; shards in order
                         concatenate to the whole CSV)  [default: 0..samples]
  --csv FILE.csv         long-form rows (sample, controller, drawn parameters, metrics,
                         status, error), streamed in sample order to FILE.csv.partial
                         (flushed every 2 s) and renamed FILE.csv when complete, with
                         FILE.csv.meta; an interrupted or killed sweep keeps the partial
  --resume               continue the interrupted sweep of --csv FILE.csv from the last
                         complete sample of FILE.csv.partial (the same arguments are
                         required; the finished file is the same bytes as one
                         uninterrupted sweep)
  --by KEY               also summarise per drawn value of KEY (a varied key; best with
                         choice(...)), e.g. the depth error as a function of sensor noise
  --set KEY=VALUE        override a base-scenario parameter (repeatable)
  --progress             progress on stderr even when it is not a terminal: a line with
                         the count, rate and ETA every 5 s (for batch logs); on a terminal
                         the progress bar, which is the default there
  -q, --quiet            no progress at all
  -h, --help             show this help";

/// Arguments of `excav sweep`.
#[derive(Debug)]
pub struct SweepArgs {
    /// Scenario name or file.
    pub scenario: String,
    /// `--set` overrides.
    pub sets: Vec<(String, String)>,
    /// Controller names.
    pub controllers: Vec<String>,
    /// Sample count.
    pub samples: u64,
    /// Seed.
    pub seed: u64,
    /// Threads (None: available cores).
    pub threads: Option<usize>,
    /// `--lanes`: digs in lockstep per thread, and the instruction set.
    pub lanes: excav_core::sweep::Lanes,
    /// `--vary` specs (empty: the default soil uncertainty).
    pub vary: Vec<String>,
    /// `--range` (None: everything).
    pub range: Option<(u64, u64)>,
    /// CSV output.
    pub csv: Option<PathBuf>,
    /// No progress line.
    pub quiet: bool,
    /// `--progress`: progress lines also when stderr is not a terminal.
    pub progress: bool,
    /// `--by KEY`: group the summary by this varied key's drawn value.
    pub by: Option<String>,
    /// `--resume`: continue the sweep in `--csv`'s partial file.
    pub resume: bool,
}

fn parse_range(v: &str, help: &'static str) -> Result<(u64, u64), Usage> {
    let bad = || {
        usage(
            format!(
                "--range {}: expected START..END with integers START < END",
                echo(v)
            ),
            help,
        )
    };
    let (a, b) = v.split_once("..").ok_or_else(bad)?;
    let a: u64 = a.trim().parse().map_err(|_| bad())?;
    let b: u64 = b.trim().parse().map_err(|_| bad())?;
    if a >= b {
        return Err(bad());
    }
    Ok((a, b))
}

/// Parses the arguments after `sweep`.
pub fn parse(rest: Vec<String>) -> Result<Command, Usage> {
    let help = SWEEP_HELP;
    let mut t = Tokens {
        items: rest.into_iter(),
        help,
    };
    let mut a = SweepArgs {
        scenario: "paper-moving".into(),
        sets: vec![],
        controllers: vec!["pd".into(), "compliance".into()],
        samples: 200,
        seed: 1,
        threads: None,
        lanes: excav_core::sweep::Lanes::auto(),
        vary: vec![],
        range: None,
        csv: None,
        quiet: false,
        progress: false,
        by: None,
        resume: false,
    };
    let (mut lanes, mut isa) = ("auto".to_owned(), "auto".to_owned());
    while let Some((flag, inline)) = t.next_item() {
        match flag.as_str() {
            "-h" | "--help" => return Ok(Command::Help(help)),
            "-q" | "--quiet" => a.quiet = true,
            "--progress" => a.progress = true,
            "--resume" => a.resume = true,
            "--scenario" => a.scenario = t.value(&flag, inline)?,
            "--set" => {
                let v = t.value(&flag, inline)?;
                a.sets.push(parse_set(&v, help)?);
            }
            "--controllers" => {
                a.controllers = t
                    .value(&flag, inline)?
                    .split(',')
                    .map(|s| s.trim().to_owned())
                    .collect();
            }
            "--samples" => a.samples = parse_u64_min1(&flag, &t.value(&flag, inline)?, help)?,
            "--seed" => {
                let v = t.value(&flag, inline)?;
                a.seed = v.parse().map_err(|_| {
                    usage(
                        format!("--seed {}: expected an integer 0..2^64", echo(&v)),
                        help,
                    )
                })?;
            }
            "--threads" => {
                let n = parse_u64_min1(&flag, &t.value(&flag, inline)?, help)?;
                a.threads = Some(n.min(1024) as usize);
            }
            "--lanes" => lanes = t.value(&flag, inline)?,
            "--isa" => isa = t.value(&flag, inline)?,
            "--vary" => a.vary.push(t.value(&flag, inline)?),
            "--range" => a.range = Some(parse_range(&t.value(&flag, inline)?, help)?),
            "--csv" => a.csv = Some(PathBuf::from(t.value(&flag, inline)?)),
            "--by" => a.by = Some(t.value(&flag, inline)?),
            f if f.starts_with('-') => {
                return Err(usage(
                    format!("unknown option {}", excav_core::error::cut(f)),
                    help,
                ));
            }
            p => return Err(usage(format!("unexpected argument {}", echo(p)), help)),
        }
    }
    a.lanes = excav_core::sweep::Lanes::parse_on("--lanes", &lanes, "--isa", &isa)
        .map_err(|e| usage(e.to_string(), help))?;
    if a.resume && a.csv.is_none() {
        return Err(usage(
            "--resume continues the partial file of --csv FILE.csv: give the same --csv",
            help,
        ));
    }
    Ok(Command::Sweep(a))
}

//! `excav`: the command-line front of the excav simulator.
//!
//! `main` parses (two stages, [`args`]), runs ([`cmd`]) and maps the outcome to
//! an exit code: 0 success, 1 simulation failure, 2 usage or input error.

#![forbid(unsafe_code)]

use excav_cli::{args, cmd};
use std::process::ExitCode;

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    match args::parse(argv) {
        Ok(c) => cmd::run(c),
        Err(u) => {
            eprintln!("error: {}\n\n{}", u.message, u.help);
            ExitCode::from(2)
        }
    }
}

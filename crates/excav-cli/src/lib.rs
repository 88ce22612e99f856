//! The command-line front of the excav simulator as a library: argument
//! parsing ([`args`], [`sweep_args`]) and the subcommands ([`cmd`]), so that
//! the `excav` binary and the fuzz targets (fuzz/) share one parser.

#![forbid(unsafe_code)]

pub mod args;
pub mod cmd;
pub mod sweep_args;

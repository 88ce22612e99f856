//! Fuzz target `cli_args`: the check `checks::cli_args` (fuzz/checks.rs) on libFuzzer's input.

#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::cli_args(data));

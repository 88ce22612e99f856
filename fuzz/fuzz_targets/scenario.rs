//! Fuzz target `scenario`: the check `checks::scenario` (fuzz/checks.rs) on libFuzzer's input.

#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::scenario(data));

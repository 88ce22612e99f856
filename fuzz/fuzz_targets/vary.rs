//! Fuzz target `vary`: the check `checks::vary` (fuzz/checks.rs) on libFuzzer's input.

#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::vary(data));

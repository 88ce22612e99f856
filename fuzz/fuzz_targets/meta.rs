//! Fuzz target `meta`: the check `checks::meta` (fuzz/checks.rs) on libFuzzer's input.

#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::meta(data));

//! Replays the fuzz corpora on stable Rust, so CI keeps every input the
//! fuzzers found interesting and every regression (docs/reliability.md
//! "Fuzzing"): each file of fuzz/corpus/<target>/ and
//! fuzz/regressions/<target>/ goes through the same check as the libFuzzer
//! target (fuzz/checks.rs).

#[path = "../fuzz/checks.rs"]
mod checks;

use std::path::Path;

/// Runs `check` on every file of the target's corpus and regressions; the
/// corpus must not be empty.
fn replay(target: &str, check: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut n = 0;
    for dir in ["corpus", "regressions"] {
        let dir = root.join(dir).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut files: Vec<_> = entries.map(|e| e.unwrap().path()).collect();
        files.sort();
        for f in files {
            let data = std::fs::read(&f).unwrap();
            // A failing input names itself (the panic message alone may not).
            let r = std::panic::catch_unwind(|| check(&data));
            assert!(r.is_ok(), "fuzz check {target} failed on {}", f.display());
            n += 1;
        }
    }
    assert!(n >= 10, "only {n} inputs for fuzz target {target}");
}

#[test]
fn scenario_corpus() {
    replay("scenario", checks::scenario);
}

#[test]
fn vary_corpus() {
    replay("vary", checks::vary);
}

#[test]
fn cli_args_corpus() {
    replay("cli_args", checks::cli_args);
}

#[test]
fn meta_corpus() {
    replay("meta", checks::meta);
}

#[test]
fn partial_corpus() {
    replay("partial", checks::partial);
}

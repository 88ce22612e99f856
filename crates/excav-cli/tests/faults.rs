//! Fault injection on the real binary: SIGINT, SIGTERM and SIGKILL at random
//! points of `run --csv --mcap`, `sweep --csv` and `paper --csv-dir`, each
//! over old outputs, then the invariants of docs/reliability.md:
//!
//! - the command either finished (every output complete, the same bytes as
//!   an uninterrupted run) or left every old output exactly as it was;
//! - no temporary of any name is left; the only new files are the
//!   documented partial files (`NAME.mcap.partial`, a sweep's
//!   `NAME.csv.partial` and its `.meta`);
//! - an MCAP partial recovers to a valid MCAP holding a prefix of the run's
//!   messages; a sweep partial resumes to the same bytes as an
//!   uninterrupted sweep.
//!
//! `EXCAV_FAULT_ROUNDS` (default 12 per command) sets the rounds; the delays
//! come from a fixed-seed generator, spread over the command's measured
//! duration, so a failure reproduces.

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::Tmp;

/// Every file under `dir` (relative names) with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let name = p.strip_prefix(dir).unwrap().display().to_string();
                out.insert(name, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// A small fixed-seed generator (SplitMix64) for the delays and signals.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rounds() -> usize {
    std::env::var("EXCAV_FAULT_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12)
}

/// Runs `args` in `dir` to the end: (exit code, wall time).
fn run_whole(dir: &Path, args: &[&str]) -> (i32, Duration) {
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        o.status.code().is_some(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().unwrap(), t0.elapsed())
}

/// How a faulted run ended.
#[derive(Debug, PartialEq)]
enum End {
    /// Finished before the signal (exit 0).
    Finished,
    /// Stopped by the signal (handled: exit 130; or killed by it).
    Stopped,
}

/// Starts `args` in `dir`, sends `sig` after `delay`, and classifies the end.
fn run_faulted(dir: &Path, args: &[&str], sig: &str, delay: Duration) -> (End, String) {
    let child = Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    let _ = Command::new("kill")
        .args([&format!("-{sig}"), &child.id().to_string()])
        .stderr(Stdio::null())
        .status();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let end = match (o.status.code(), o.status.signal()) {
        (Some(0), _) => End::Finished,
        (Some(130), _) if sig != "KILL" => End::Stopped,
        (None, Some(s)) if [2, 9, 15].contains(&s) => End::Stopped,
        other => panic!("{args:?} after {sig} at {delay:?}: unexpected end {other:?}: {err}"),
    };
    (end, err)
}

const SIGNALS: [&str; 3] = ["INT", "TERM", "KILL"];

/// No file whose name marks a temporary.
fn assert_no_temporaries(files: &BTreeMap<String, Vec<u8>>, what: &str) {
    for name in files.keys() {
        assert!(
            !name.contains(".tmp") && !name.starts_with('.') && !name.contains("/."),
            "{what}: a temporary was left: {name}"
        );
    }
}

/// The messages of an MCAP file (topic, log time, data), checking its summary.
fn mcap_messages(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    let summary = mcap::Summary::read(bytes)
        .expect("a readable MCAP")
        .expect("with a summary");
    let msgs: Vec<_> = mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect();
    assert_eq!(summary.stats.unwrap().message_count, msgs.len() as u64);
    msgs
}

#[test]
fn run_outputs_survive_signals_at_random_points() {
    let d = Tmp::new("faults-run");
    let args = [
        "run",
        "--csv",
        "out.csv",
        "--mcap",
        "out.mcap",
        "--every",
        "10",
        "--mcap-every",
        "10",
    ];
    // The reference: the same run, uninterrupted.
    let (code, wall) = run_whole(&d.0, &args);
    assert_eq!(code, 0);
    let reference = snapshot(&d.0);
    assert_eq!(
        reference.keys().collect::<Vec<_>>(),
        ["out.csv", "out.csv.meta", "out.mcap"]
    );
    let ref_msgs = mcap_messages(&reference["out.mcap"]);
    let old: BTreeMap<String, Vec<u8>> = ["out.csv", "out.csv.meta", "out.mcap"]
        .iter()
        .map(|n| (n.to_string(), format!("old {n}\n").into_bytes()))
        .collect();
    let mut rng = Rng(0x5EED_0001);
    let (mut finished, mut stopped, mut recovered) = (0, 0, 0);
    for round in 0..rounds() {
        for (n, b) in &old {
            std::fs::write(d.0.join(n), b).unwrap();
        }
        let sig = SIGNALS[round % 3];
        let delay = wall.mul_f64(1.2 * rng.unit());
        let (end, err) = run_faulted(&d.0, &args, sig, delay);
        let mut now = snapshot(&d.0);
        let what = format!("round {round}, {sig} after {delay:?} ({end:?}): {err}");
        assert_no_temporaries(&now, &what);
        match end {
            End::Finished => {
                finished += 1;
                // Equal bytes but the meta's command line, which is the same here.
                assert_eq!(now, reference, "{what}");
            }
            End::Stopped => {
                stopped += 1;
                if let Some(partial) = now.remove("out.mcap.partial") {
                    let o = Command::new(env!("CARGO_BIN_EXE_excav"))
                        .args(["mcap", "recover", "out.mcap.partial", "rec.mcap"])
                        .current_dir(&d.0)
                        .output()
                        .unwrap();
                    assert!(o.status.success(), "{what}: recover: {o:?}");
                    let rec = std::fs::read(d.0.join("rec.mcap")).unwrap();
                    let msgs = mcap_messages(&rec);
                    assert!(msgs.len() <= ref_msgs.len(), "{what}");
                    assert_eq!(msgs[..], ref_msgs[..msgs.len()], "{what}: a prefix");
                    if sig != "KILL" {
                        assert!(
                            err.contains("excav mcap recover"),
                            "{what}: says how to recover"
                        );
                    }
                    assert!(!partial.is_empty() || sig == "KILL", "{what}: an empty log");
                    std::fs::remove_file(d.0.join("out.mcap.partial")).unwrap();
                    std::fs::remove_file(d.0.join("rec.mcap")).unwrap();
                    recovered += 1;
                }
                assert_eq!(now, old, "{what}: the old outputs are intact");
            }
        }
    }
    eprintln!("run: {finished} finished, {stopped} stopped ({recovered} MCAP partials recovered)");
}

#[test]
fn sweep_csv_survives_signals_and_resumes_to_the_same_bytes() {
    let d = Tmp::new("faults-sweep");
    let args = [
        "sweep",
        "--samples",
        "120",
        "--set",
        "path.duration=3",
        "--set",
        "path.hold=0.5",
        "--csv",
        "s.csv",
        "--quiet",
    ];
    let (code, wall) = run_whole(&d.0, &args);
    assert_eq!(code, 0);
    let reference = std::fs::read(d.0.join("s.csv")).unwrap();
    let old = b"old sweep\n".to_vec();
    let mut rng = Rng(0x5EED_0002);
    let (mut finished, mut stopped, mut resumed) = (0, 0, 0);
    for round in 0..rounds() {
        std::fs::write(d.0.join("s.csv"), &old).unwrap();
        let _ = std::fs::remove_file(d.0.join("s.csv.meta"));
        let sig = SIGNALS[round % 3];
        let delay = wall.mul_f64(1.2 * rng.unit());
        let (end, err) = run_faulted(&d.0, &args, sig, delay);
        let now = snapshot(&d.0);
        let what = format!("round {round}, {sig} after {delay:?} ({end:?}): {err}");
        assert_no_temporaries(&now, &what);
        match end {
            End::Finished => {
                finished += 1;
                assert_eq!(now["s.csv"], reference, "{what}");
                assert!(now.contains_key("s.csv.meta"), "{what}");
                assert_eq!(now.len(), 2, "{what}: {:?}", now.keys());
            }
            End::Stopped => {
                stopped += 1;
                assert_eq!(now["s.csv"], old, "{what}: the old CSV is intact");
                let partial = now.contains_key("s.csv.partial");
                for name in now.keys() {
                    assert!(
                        ["s.csv", "s.csv.partial", "s.csv.partial.meta"].contains(&name.as_str()),
                        "{what}: unexpected {name}"
                    );
                }
                if sig != "KILL" && partial {
                    assert!(err.contains("--resume"), "{what}: says how to resume");
                }
                // Resume (or start afresh if the kill came before any partial).
                let mut again: Vec<&str> = args.to_vec();
                if partial {
                    again.push("--resume");
                    resumed += 1;
                }
                let (code, _) = run_whole(&d.0, &again);
                assert_eq!(code, 0, "{what}");
                let after = snapshot(&d.0);
                assert_eq!(
                    after["s.csv"], reference,
                    "{what}: resumed to the same bytes"
                );
                assert_eq!(
                    after.keys().collect::<Vec<_>>(),
                    ["s.csv", "s.csv.meta"],
                    "{what}"
                );
            }
        }
    }
    eprintln!("sweep: {finished} finished, {stopped} stopped ({resumed} resumed)");
}

#[test]
fn paper_csvs_are_all_replaced_or_none() {
    let d = Tmp::new("faults-paper");
    let args = ["paper", "--csv-dir", "csv", "--every", "100"];
    let (code, wall) = run_whole(&d.0, &args);
    assert_eq!(code, 0);
    let reference = snapshot(&d.0);
    assert_eq!(reference.len(), 12, "{:?}", reference.keys());
    let old: BTreeMap<String, Vec<u8>> = reference
        .keys()
        .map(|n| (n.clone(), format!("old {n}\n").into_bytes()))
        .collect();
    let mut rng = Rng(0x5EED_0003);
    let (mut finished, mut stopped) = (0, 0);
    for round in 0..rounds() {
        for (n, b) in &old {
            std::fs::write(d.0.join(n), b).unwrap();
        }
        let sig = SIGNALS[round % 3];
        let delay = wall.mul_f64(1.2 * rng.unit());
        let (end, err) = run_faulted(&d.0, &args, sig, delay);
        let now = snapshot(&d.0);
        let what = format!("round {round}, {sig} after {delay:?} ({end:?}): {err}");
        assert_no_temporaries(&now, &what);
        let expect = if end == End::Finished {
            finished += 1;
            &reference
        } else {
            stopped += 1;
            &old
        };
        // The .meta files carry the command line, the same in every round.
        assert!(now == *expect, "{what}: all replaced or none");
    }
    eprintln!("paper: {finished} finished, {stopped} stopped");
}

//! Outputs and sweep verdicts on the real binary: `--csv /dev/stdout`,
//! symbolic links written through, two outputs that are one file refused,
//! a sweep that resumes only its own partial file, a sweep in which nothing
//! succeeds exiting 1 without statistics, distributions that cannot fit
//! their key refused before any run, and `mcap recover`'s arguments.

use std::process::{Command, Output, Stdio};

mod common;
use common::Tmp;

fn excav_in(dir: &Tmp, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(args)
        .current_dir(&dir.0)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SHORT: [&str; 4] = ["--set", "path.duration=3", "--set", "path.hold=0.5"];

#[test]
fn csv_to_stdout_is_the_same_bytes_as_to_a_file() {
    let d = Tmp::new("outputs-stdout");
    let args = |csv: &'static str| {
        let mut a = vec!["run", "--every", "50", "--csv", csv];
        a.extend_from_slice(&SHORT);
        a
    };
    let o = excav_in(&d, &args("out.csv"));
    assert!(o.status.success(), "{}", stderr(&o));
    let file = std::fs::read(d.0.join("out.csv")).unwrap();
    let o = excav_in(&d, &args("/dev/stdout"));
    assert!(o.status.success(), "{}", stderr(&o));
    // stdout holds the CSV, then the metrics table.
    assert!(o.stdout.starts_with(&file), "the CSV on stdout");
    assert!(String::from_utf8_lossy(&o.stdout[file.len()..]).contains("max_depth_err"));
    assert_eq!(
        d.names(),
        ["out.csv", "out.csv.meta"],
        "no sidecar for a stream"
    );
    // A sweep's CSV too (no partial file, no resume for a stream).
    let mut s = vec!["sweep", "--samples", "3", "--csv", "/dev/stdout", "-q"];
    s.extend_from_slice(&SHORT);
    let o = excav_in(&d, &s);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("sample,controller,"));
    s.push("--resume");
    let o = excav_in(&d, &s);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("stream"), "{}", stderr(&o));
}

#[test]
fn a_symlinked_output_is_written_through_and_stays_a_link() {
    let d = Tmp::new("outputs-link");
    std::fs::write(d.0.join("real.csv"), "old\n").unwrap();
    std::os::unix::fs::symlink("real.csv", d.0.join("link.csv")).unwrap();
    let mut a = vec!["run", "--every", "50", "--csv", "link.csv"];
    a.extend_from_slice(&SHORT);
    let o = excav_in(&d, &a);
    assert!(o.status.success(), "{}", stderr(&o));
    let link = std::fs::symlink_metadata(d.0.join("link.csv")).unwrap();
    assert!(link.file_type().is_symlink());
    let text = std::fs::read_to_string(d.0.join("real.csv")).unwrap();
    assert!(text.starts_with("t_s,q1,"), "{text:.40}");
}

#[test]
fn two_outputs_that_are_one_file_are_refused_before_running() {
    let d = Tmp::new("outputs-same");
    std::fs::create_dir(d.0.join("sub")).unwrap();
    for (csv, mcap) in [
        ("a.csv", "sub/../a.csv"),
        ("a.csv", "a.csv.meta"),
        ("b.csv", "b.csv"),
    ] {
        let o = excav_in(&d, &["run", "--csv", csv, "--mcap", mcap]);
        assert_eq!(o.status.code(), Some(2), "{csv} {mcap}: {}", stderr(&o));
        assert!(stderr(&o).contains("--mcap"), "{}", stderr(&o));
    }
    std::os::unix::fs::symlink("x.csv", d.0.join("y.mcap")).unwrap();
    let o = excav_in(&d, &["run", "--csv", "x.csv", "--mcap", "y.mcap"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = excav_in(&d, &["run", "--csv", "no/such/dir/x.csv"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    let o = excav_in(&d, &["run", "--mcap", "/dev/stdout"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    assert_eq!(d.names(), ["sub", "y.mcap"], "nothing written");
}

#[test]
fn resume_takes_only_its_own_partial_file() {
    let d = Tmp::new("outputs-resume");
    let sweep = |extra: &[&str]| {
        let mut a = vec!["sweep", "--samples", "6", "--csv", "s.csv", "-q"];
        a.extend_from_slice(&SHORT);
        a.extend_from_slice(extra);
        excav_in(&d, &a)
    };
    let o = sweep(&["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no s.csv.partial"), "{}", stderr(&o));
    let o = sweep(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let whole = std::fs::read(d.0.join("s.csv")).unwrap();
    // A partial file as a kill leaves it: the header, sample 0 and half a line.
    let text = String::from_utf8(whole.clone()).unwrap();
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let cut = format!("{}{}{}{}", lines[0], lines[1], lines[2], &lines[3][..10]);
    std::fs::write(d.0.join("s.csv.partial"), &cut).unwrap();
    std::fs::copy(d.0.join("s.csv.meta"), d.0.join("s.csv.partial.meta")).unwrap();
    std::fs::remove_file(d.0.join("s.csv")).unwrap();
    // Other arguments: refused, naming the difference.
    let o = sweep(&["--seed", "9", "--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("meta.seed = 1"), "{}", stderr(&o));
    // A row that is not this sweep's: refused, naming the line.
    let forged = cut.replacen("0,pd,", "0,compliance,", 1);
    std::fs::write(d.0.join("s.csv.partial"), &forged).unwrap();
    let o = sweep(&["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("s.csv.partial:2:"), "{}", stderr(&o));
    // Its own: resumed after sample 0, to the same bytes.
    std::fs::write(d.0.join("s.csv.partial"), &cut).unwrap();
    let o = sweep(&["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The summary counts the sample read back with the five run now.
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("pd           max_depth_err [cm]     6"),
        "{out}"
    );
    assert_eq!(std::fs::read(d.0.join("s.csv")).unwrap(), whole);
    assert_eq!(d.names(), ["s.csv", "s.csv.meta"]);
}

#[test]
fn a_sweep_in_which_nothing_succeeds_exits_1_without_statistics() {
    let d = Tmp::new("outputs-fail");
    let mut a = vec!["sweep", "--samples", "3", "--vary", "soil.k_x=-5", "-q"];
    a.extend_from_slice(&SHORT);
    let o = excav_in(&d, &a);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("pd           no sample succeeded: 3 of 3 failed (3 invalid)"),
        "{out}"
    );
    assert!(out.contains("no sample where both succeeded"), "{out}");
    assert!(!out.contains("NaN") && !out.contains("0.000"), "{out}");
    assert!(stderr(&o).contains("no sample succeeded for pd, compliance"));
}

#[test]
fn distributions_that_cannot_fit_their_key_are_refused_before_any_run() {
    let d = Tmp::new("outputs-vary");
    for (vary, needle) in [
        ("soil.model=uniform(0,1)", "choice(WORD1,WORD2,...)"),
        ("soil.model=*choice(1,2)", "word key"),
        ("soil.model=choice(ratchet,clay)", "\"clay\""),
        ("arm.link_mass=*uniform(0.9,1.1)", "--set arm.link_mass="),
        ("arm.link_mass=choice(1,2)", "3 comma-separated numbers"),
    ] {
        let o = excav_in(&d, &["sweep", "--samples", "2", "--vary", vary]);
        assert_eq!(o.status.code(), Some(2), "{vary}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{vary}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{vary}: refused before any run");
    }
}

#[test]
fn mcap_recover_checks_its_arguments() {
    let d = Tmp::new("outputs-recover");
    for (args, needle) in [
        (&["mcap"][..], "needs a verb"),
        (&["mcap", "fix", "a", "b"][..], "unknown mcap verb"),
        (&["mcap", "recover", "a"][..], "two paths"),
        (&["mcap", "recover", "a.mcap", "./a.mcap"][..], "OUT"),
        (&["mcap", "recover", "none.mcap", "b.mcap"][..], "none.mcap"),
    ] {
        let o = excav_in(&d, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    assert!(d.names().is_empty());
}

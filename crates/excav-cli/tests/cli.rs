//! End-to-end tests of the real `excav` binary: the CSV of a paper run checked
//! column by column against the printed metrics and the SPEC (header, time span,
//! start point, soil-failure sawtooth, path-phase depth error recomputed from the
//! rows), provenance reruns that reproduce the CSV byte for byte, `--every`,
//! time-step validation, every kind of bad input (exit 2, a message naming the
//! culprit, nothing on stdout, no file left), simulation failures (exit 1, time
//! and step named, no half-written CSV), `scenario list|show` round trips,
//! `--help`/`--version`, and quiet exits on a broken pipe.
//!
//! Each check recomputes its expectation from the binary's own outputs (rows
//! against the metrics table, a rerun against the first run) or from the SPEC,
//! so a wrong column, a stale metric or a leaked temporary fails here.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Command, Stdio};

mod common;
use common::Tmp;

/// The SPEC's column order (docs/conventions.md "Names"); further columns may follow.
const SPEC_COLUMNS: [&str; 21] = [
    "t_s",
    "q1",
    "q2",
    "q3",
    "qd1",
    "qd2",
    "qd3",
    "tau1",
    "tau2",
    "tau3",
    "tip_x",
    "tip_y",
    "tip_x_des",
    "tip_y_des",
    "tip_x_cmd",
    "tip_y_cmd",
    "f_x",
    "f_y",
    "env_x",
    "env_y",
    "depth_err",
];

/// Controller internals that follow the SPEC columns, in this order.
const INTERNAL_COLUMNS: [&str; 6] = ["x_f", "y_f", "fhat_x", "fhat_y", "beta_x", "beta_y"];

/// `soil.k_x` of `paper-moving` (Table 3, moving column), N/m per m width × 1 m.
const PAPER_MOVING_K_X: f64 = 1200.0;

// ---------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------

/// The outcome of one run of the binary.
struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

impl Out {
    /// Asserts exit status 0 and returns stdout.
    fn ok(self) -> String {
        assert_eq!(self.code, 0, "stderr:\n{}", self.stderr);
        self.stdout
    }
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_excav"))
}

fn excav<S: AsRef<str>>(args: &[S]) -> Out {
    let o = bin()
        .args(args.iter().map(AsRef::as_ref))
        .output()
        .expect("spawn excav");
    Out {
        code: o.status.code().expect("exited normally (not by a signal)"),
        stdout: String::from_utf8(o.stdout).expect("utf-8 stdout"),
        stderr: String::from_utf8(o.stderr).expect("utf-8 stderr"),
    }
}

/// The value of one line of the metrics table: its second field.
fn metric<'a>(stdout: &'a str, name: &str) -> &'a str {
    stdout
        .lines()
        .find_map(|l| {
            let mut it = l.split_whitespace();
            (it.next() == Some(name)).then(|| it.next()).flatten()
        })
        .unwrap_or_else(|| panic!("no `{name}` line in:\n{stdout}"))
}

fn metric_f64(stdout: &str, name: &str) -> f64 {
    let v = metric(stdout, name);
    v.parse()
        .unwrap_or_else(|_| panic!("`{name}` is not a number: {v:?}"))
}

/// The full `status` line value (it may hold spaces).
fn status(stdout: &str) -> &str {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("status"))
        .map(str::trim)
        .unwrap_or_else(|| panic!("no status line in:\n{stdout}"))
}

/// A CSV read back: header and numeric rows.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .expect("header line")
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows: Vec<Vec<f64>> = lines
            .enumerate()
            .map(|(i, l)| {
                let r: Vec<f64> = l
                    .split(',')
                    .map(|v| {
                        v.parse()
                            .unwrap_or_else(|_| panic!("row {i}: not a number: {v:?}"))
                    })
                    .collect();
                assert_eq!(r.len(), header.len(), "row {i} has the wrong width");
                r
            })
            .collect();
        Csv { header, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    }

    fn column(&self, name: &str) -> Vec<f64> {
        let c = self.col(name);
        self.rows.iter().map(|r| r[c]).collect()
    }
}

/// Number of drops by more than `threshold` between consecutive values.
fn drops_over(values: &[f64], threshold: f64) -> usize {
    values
        .windows(2)
        .filter(|w| w[0] - w[1] > threshold)
        .count()
}

/// `key = value` pairs of a scenario text, and whether each line had a comment.
fn parse_kv(text: &str) -> BTreeMap<String, (String, bool)> {
    let mut m = BTreeMap::new();
    for l in text.lines() {
        let (body, comment) = match l.split_once('#') {
            Some((b, _)) => (b, true),
            None => (l, false),
        };
        if let Some((k, v)) = body.split_once('=') {
            m.insert(k.trim().to_owned(), (v.trim().to_owned(), comment));
        }
    }
    m
}

/// The number that follows the first `pat` in `msg`.
fn number_after(msg: &str, pat: &str) -> f64 {
    let i = msg
        .find(pat)
        .unwrap_or_else(|| panic!("{pat:?} not in {msg:?}"));
    let rest = &msg[i + pat.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|_| panic!("no number after {pat:?} in {msg:?}"))
}

/// `t = T s (control step N)` from an error message.
fn time_and_step(msg: &str) -> (f64, u64) {
    let step = number_after(msg, "control step ");
    assert!(step >= 0.0 && step.fract() == 0.0, "step {step} in {msg:?}");
    (number_after(msg, "t = "), step as u64)
}

/// Asserts two files are byte-identical, reporting sizes and the first
/// differing line instead of dumping the bytes.
fn assert_same_file(a: &str, b: &str, what: &str) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    if x != y {
        let (xs, ys) = (String::from_utf8_lossy(&x), String::from_utf8_lossy(&y));
        let first = xs
            .lines()
            .zip(ys.lines())
            .enumerate()
            .find(|(_, (l, r))| l != r)
            .map(|(i, (l, r))| format!("line {}:\n  {l}\n  {r}", i + 1));
        panic!(
            "{what}: {a} ({} bytes, {} lines) differs from {b} ({} bytes, {} lines); {}",
            x.len(),
            xs.lines().count(),
            y.len(),
            ys.lines().count(),
            first.unwrap_or_else(|| "one is a prefix of the other".into())
        );
    }
}

/// Collapses runs of whitespace to one space (help text may be re-wrapped).
fn squash(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Asserts a usage/input error: exit 2, `error:` on stderr containing every
/// `needle`, no panic, and nothing on stdout.
fn assert_input_error<S: AsRef<str>>(args: &[S], needles: &[&str]) -> Out {
    let o = excav(args);
    let shown: Vec<&str> = args.iter().map(AsRef::as_ref).collect();
    assert_eq!(
        o.code, 2,
        "{shown:?}: expected exit 2\nstdout:\n{}\nstderr:\n{}",
        o.stdout, o.stderr
    );
    assert!(
        o.stderr.starts_with("error: "),
        "{shown:?}: stderr: {}",
        o.stderr
    );
    assert!(
        !o.stderr.contains("panicked"),
        "{shown:?}: stderr: {}",
        o.stderr
    );
    for n in needles {
        assert!(
            o.stderr.contains(n),
            "{shown:?}: stderr does not name {n:?}:\n{}",
            o.stderr
        );
    }
    assert!(
        o.stdout.is_empty(),
        "{shown:?}: results on stdout:\n{}",
        o.stdout
    );
    o
}

/// `excav run --csv DIR/out.csv ARGS...` must fail as bad input and leave the
/// directory empty (no CSV, no `.meta`, no temporary).
fn assert_run_input_error(args: &[&str], needles: &[&str]) {
    let dir = Tmp::new("bad");
    let mut full = vec!["run".to_owned(), "--csv".to_owned(), dir.path("out.csv")];
    full.extend(args.iter().map(|s| (*s).to_owned()));
    assert_input_error(&full, needles);
    assert!(
        dir.names().is_empty(),
        "{args:?} left files behind: {:?}",
        dir.names()
    );
}

// ---------------------------------------------------------------------------
// excav run: the paper's moving-set-point dig under PD
// ---------------------------------------------------------------------------

#[test]
fn paper_moving_pd_full_csv_matches_spec_and_metrics() {
    let dir = Tmp::new("full");
    let csv_path = dir.path("out.csv");
    let stdout = excav(&[
        "run",
        "--scenario",
        "paper-moving",
        "--controller",
        "pd",
        "--csv",
        &csv_path,
    ])
    .ok();
    assert_eq!(status(&stdout), "ok");
    assert_eq!(metric(&stdout, "controller"), "pd");

    let csv = Csv::read(Path::new(&csv_path));
    // Header: the SPEC columns in order, then the controller internals, then more.
    assert!(csv.header.len() > SPEC_COLUMNS.len() + INTERNAL_COLUMNS.len());
    assert_eq!(&csv.header[..SPEC_COLUMNS.len()], &SPEC_COLUMNS[..]);
    assert_eq!(
        &csv.header[SPEC_COLUMNS.len()..SPEC_COLUMNS.len() + INTERNAL_COLUMNS.len()],
        &INTERNAL_COLUMNS[..]
    );
    assert!(csv.rows.iter().flatten().all(|v| v.is_finite()));

    // Rows: t = 0, 0.001, ..., 70 s, one per control step.
    assert_eq!(csv.rows.len(), 70_001);
    let t = csv.column("t_s");
    assert_eq!(t[0], 0.0);
    assert!(
        (t[t.len() - 1] - 70.0).abs() < 1e-9,
        "last t = {}",
        t[t.len() - 1]
    );
    for (i, ti) in t.iter().enumerate() {
        assert!((ti - i as f64 * 1e-3).abs() < 1e-9, "row {i}: t = {ti}");
    }

    // Start at rest on the path at the paper's start point (1.0, -0.15).
    let first = &csv.rows[0];
    assert!((first[csv.col("tip_x")] - 1.0).abs() < 1e-9);
    assert!((first[csv.col("tip_y")] + 0.15).abs() < 1e-9);
    for c in ["qd1", "qd2", "qd3"] {
        assert_eq!(first[csv.col(c)], 0.0, "{c} at t = 0");
    }

    // depth_err is tip_y - tip_y_des on every row (values round-trip exactly).
    let (cy, cyd, ce) = (csv.col("tip_y"), csv.col("tip_y_des"), csv.col("depth_err"));
    for (i, r) in csv.rows.iter().enumerate() {
        assert_eq!(r[ce], r[cy] - r[cyd], "row {i}");
    }

    // Path-phase (t <= 60 s) depth metrics, recomputed from every row.
    let path: Vec<f64> = csv
        .rows
        .iter()
        .filter(|r| r[0] <= 60.0 + 1e-9)
        .map(|r| r[ce])
        .collect();
    assert_eq!(path.len(), 60_001);
    let max_e = path.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
    assert!(
        (0.015..=0.035).contains(&max_e),
        "path-phase max |depth_err| = {max_e} m (paper: about 2.5 cm)"
    );
    assert_eq!(format!("{max_e:.4}"), metric(&stdout, "max_depth_err"));
    let rms = (path.iter().map(|e| e * e).sum::<f64>() / path.len() as f64).sqrt();
    assert_eq!(format!("{rms:.4}"), metric(&stdout, "rms_depth_err"));

    // Peak forces, failures and final x error agree with the table.
    let peak = |c: &str| csv.column(c).iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert_eq!(
        format!("{:.1}", peak("f_x")),
        metric(&stdout, "peak_force_x")
    );
    assert_eq!(
        format!("{:.1}", peak("f_y")),
        metric(&stdout, "peak_force_y")
    );
    let last = &csv.rows[csv.rows.len() - 1];
    assert_eq!(
        format!("{}", last[csv.col("failures")]),
        metric(&stdout, "failures")
    );
    let final_x = (last[csv.col("tip_x")] - last[csv.col("tip_x_des")]).abs();
    assert_eq!(format!("{final_x:.4}"), metric(&stdout, "final_x_err"));
    // PD has no accommodation.
    assert!(csv.column("x_f").iter().all(|v| *v == 0.0));

    // The sidecar records provenance and the whole scenario.
    let meta_path = dir.path("out.csv.meta");
    let meta = std::fs::read_to_string(&meta_path).expect("out.csv.meta exists");
    let kv = parse_kv(&meta);
    assert_eq!(kv["meta.controller"].0, "pd");
    assert_eq!(kv["meta.every"].0, "1");
    assert_eq!(kv["meta.excav_version"].0, env!("CARGO_PKG_VERSION"));
    assert_eq!(kv["control.controller"].0, "pd");
    assert_eq!(kv["soil.setpoint"].0, "moving");

    // Rerunning the sidecar reproduces the CSV byte for byte.
    let csv2 = dir.path("out2.csv");
    let stdout2 = excav(&["run", "--scenario", &meta_path, "--csv", &csv2]).ok();
    assert_same_file(&csv_path, &csv2, "rerun from out.csv.meta");
    // And the same metrics (all lines but the scenario name).
    let body = |s: &str| s.lines().skip(1).collect::<Vec<_>>().join("\n");
    assert_eq!(body(&stdout), body(&stdout2));
    assert_eq!(
        dir.names(),
        ["out.csv", "out.csv.meta", "out2.csv", "out2.csv.meta"]
    );
}

/// The soil fails 5–9 times (SPEC prototype: 7) and each failure is a
/// sawtooth tooth of the soil spring: K_x·|tip_x − env_x| builds to K_x·S_dist
/// (≈ 75 N at 15 cm) and drops to zero when the set point jumps to the tip.
#[test]
fn paper_moving_pd_soil_spring_shows_sawtooth() {
    let dir = Tmp::new("saw");
    let csv_path = dir.path("out.csv");
    let stdout = pd_dig_every_10(&csv_path);
    let csv = Csv::read(Path::new(&csv_path));
    assert_eq!(csv.rows.len(), 7_001);

    let (cx, cenv) = (csv.col("tip_x"), csv.col("env_x"));
    let spring: Vec<f64> = csv
        .rows
        .iter()
        .map(|r| PAPER_MOVING_K_X * (r[cx] - r[cenv]).abs())
        .collect();
    let teeth = drops_over(&spring, 50.0);
    assert!((5..=9).contains(&teeth), "{teeth} spring drops > 50 N");
    let failures: usize = metric(&stdout, "failures").parse().unwrap();
    assert_eq!(teeth, failures, "one drop per soil failure");
    let counts = csv.column("failures");
    assert_eq!(counts[0], 0.0);
    assert!(
        counts
            .windows(2)
            .all(|w| w[1] == w[0] || w[1] == w[0] + 1.0),
        "the failures column counts up by one at a time"
    );
    assert_eq!(counts[counts.len() - 1], failures as f64);

    let peak_fx = csv
        .column("f_x")
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(
        (70.0..=140.0).contains(&peak_fx),
        "peak |f_x| = {peak_fx} N"
    );
    let printed = metric_f64(&stdout, "peak_force_x");
    assert!(
        (70.0..=140.0).contains(&printed),
        "peak_force_x = {printed} N"
    );
    // Rows every 10 steps can only miss the peak, never exceed it.
    assert!(peak_fx <= printed + 0.05);
}

/// `run --scenario paper-moving --controller pd --every 10 --csv PATH`; its stdout.
fn pd_dig_every_10(csv_path: &str) -> String {
    excav(&[
        "run",
        "--scenario",
        "paper-moving",
        "--controller",
        "pd",
        "--every",
        "10",
        "--csv",
        csv_path,
    ])
    .ok()
}

/// The sawtooth of the soil failures (Fig. 14).
// The measured f_x includes the carried-soil inertia (M_x = 200 kg takes up
// the released load, docs/conventions.md "Soil"), so the sawtooth of the soil failures is
// in its spring-damper part f_bk_x, logged beside it.
#[test]
fn paper_moving_pd_soil_force_drops_at_each_soil_failure() {
    let dir = Tmp::new("fx");
    let csv_path = dir.path("out.csv");
    pd_dig_every_10(&csv_path);
    let csv = Csv::read(Path::new(&csv_path));
    let fx: Vec<f64> = csv.column("f_bk_x").iter().map(|v| v.abs()).collect();
    let drops = drops_over(&fx, 50.0);
    assert!((5..=9).contains(&drops), "{drops} drops of |f_bk_x| > 50 N");
    let peak = fx.iter().cloned().fold(0.0, f64::max);
    assert!((70.0..=140.0).contains(&peak), "peak |f_bk_x| = {peak} N");
}

#[test]
fn paper_fixed_pd_does_not_reach_the_end() {
    let stdout = excav(&["run", "--scenario", "paper-fixed", "--controller", "pd"]).ok();
    assert_eq!(status(&stdout), "ok");
    let e = metric_f64(&stdout, "final_x_err");
    assert!(e > 0.20, "final_x_err = {e} m (SPEC prototype: 0.43 m)");
    assert_eq!(
        metric(&stdout, "failures"),
        "0",
        "fixed set point never fails"
    );
}

#[test]
fn every_n_sets_the_row_count() {
    let dir = Tmp::new("every");
    // 70 000 steps: rows at k = 0, N, 2N, ... <= 70 000.
    for (every, rows, last_t) in [("1000", 71, 70.0), ("3", 23_334, 69.999)] {
        let p = dir.path(&format!("e{every}.csv"));
        excav(&["run", "--controller", "pd", "--every", every, "--csv", &p]).ok();
        let t = Csv::read(Path::new(&p)).column("t_s");
        assert_eq!(t.len(), rows, "--every {every}");
        assert_eq!(t[0], 0.0);
        assert!((t[t.len() - 1] - last_t).abs() < 1e-9, "--every {every}");
        let n: f64 = every.parse().unwrap();
        assert!((t[1] - n * 1e-3).abs() < 1e-12, "--every {every}");
    }
    // `--flag=value` forms work too.
    let p = dir.path("inline.csv");
    excav(&[
        "run",
        "--every=7000",
        "--set=control.controller=pd",
        "--csv",
        &p,
    ])
    .ok();
    assert_eq!(Csv::read(Path::new(&p)).rows.len(), 11);
}

#[test]
fn coarse_dt_names_the_stable_substeps() {
    assert_run_input_error(
        &["--scenario", "paper-moving", "--set", "sim.dt=0.002"],
        &["sim.substeps = 2", "2e-3"],
    );
}

#[test]
fn coarse_dt_with_auto_substeps_runs() {
    let dir = Tmp::new("auto");
    let p = dir.path("out.csv");
    let stdout = excav(&[
        "run",
        "--scenario",
        "paper-moving",
        "--set",
        "sim.substeps=auto",
        "--set",
        "sim.dt=0.002",
        "--csv",
        &p,
    ])
    .ok();
    assert_eq!(status(&stdout), "ok");
    let t = Csv::read(Path::new(&p)).column("t_s");
    assert_eq!(t.len(), 35_001, "70 s at 2 ms");
    assert!((t[1] - 0.002).abs() < 1e-12);
    let meta = std::fs::read_to_string(dir.path("out.csv.meta")).unwrap();
    let kv = parse_kv(&meta);
    assert_eq!(kv["sim.substeps"].0, "auto");
    assert_eq!(kv["sim.dt"].0, "0.002");
}

/// The rerun from a `.meta` written at `--every 10` should write the same rows.
#[test]
fn rerun_from_meta_keeps_every() {
    let dir = Tmp::new("meta-every");
    let (a, b) = (dir.path("a.csv"), dir.path("b.csv"));
    excav(&["run", "--controller", "pd", "--every", "10", "--csv", &a]).ok();
    excav(&["run", "--scenario", &dir.path("a.csv.meta"), "--csv", &b]).ok();
    assert_same_file(&a, &b, "rerun from a.csv.meta");
}

// ---------------------------------------------------------------------------
// Bad input: exit 2, a message naming the culprit, no output, no file
// ---------------------------------------------------------------------------

#[test]
fn unknown_key_suggests_the_nearest() {
    assert_run_input_error(
        &["--set", "soil.kx=1"],
        &["\"soil.kx\"", "did you mean \"soil.k_x\""],
    );
}

#[test]
fn bad_number_is_rejected() {
    assert_run_input_error(&["--set", "soil.k_x=abc"], &["soil.k_x", "\"abc\""]);
    assert_run_input_error(
        &["--set", "control.pd.kp=1, 2"],
        &["control.pd.kp", "3 comma-separated numbers"],
    );
}

#[test]
fn negative_value_is_rejected() {
    assert_run_input_error(&["--set", "soil.k_x=-1"], &["soil.k_x", "\"-1\"", ">= 0"]);
}

#[test]
fn non_finite_values_are_rejected() {
    assert_run_input_error(&["--set", "soil.k_x=NaN"], &["soil.k_x", "NaN", "finite"]);
    assert_run_input_error(&["--set", "soil.k_y=inf"], &["soil.k_y", "inf", "finite"]);
    assert_run_input_error(
        &["--set", "path.start_x=-inf"],
        &["path.start_x", "-inf", "finite"],
    );
    // 1e400 overflows to inf; the key is named (the value is echoed as "inf").
    assert_run_input_error(&["--set", "soil.b_x=1e400"], &["soil.b_x", "finite"]);
}

#[test]
fn zero_dt_is_rejected() {
    assert_run_input_error(&["--set", "sim.dt=0"], &["sim.dt", "\"0\"", "> 0"]);
}

#[test]
fn dt_longer_than_the_run_is_rejected() {
    assert_run_input_error(&["--set", "sim.dt=100"], &["sim.dt", "100", "70 s"]);
}

#[test]
fn unreachable_path_names_the_first_unreachable_point() {
    assert_run_input_error(
        &["--set", "path.start_x=5"],
        &["unreachable", "t = 0.000 s", "(5.0000, -0.1500)"],
    );
    // A path that leaves the workspace part way: the first point is named, not
    // the end point (-2.5).
    let dir = Tmp::new("unreach");
    let o = assert_input_error(
        &[
            "run",
            "--csv",
            &dir.path("out.csv"),
            "--set",
            "path.end_x=-2.5",
        ],
        &["desired path unreachable", "-0.1500)"],
    );
    let t = number_after(&o.stderr, "t = ");
    assert!(t > 0.0 && t < 60.0, "first unreachable time {t}");
    assert!(!o.stderr.contains("-2.5000"), "{}", o.stderr);
    assert!(dir.names().is_empty());
}

#[test]
fn unknown_controller_is_rejected() {
    assert_run_input_error(
        &["--controller", "foo"],
        &["--controller", "\"foo\"", "pd | compliance"],
    );
}

#[test]
fn unknown_option_and_argument_are_rejected() {
    assert_run_input_error(
        &["--bogus"],
        &["unknown option --bogus", "Usage: excav run"],
    );
    assert_run_input_error(&["stray"], &["unexpected argument \"stray\""]);
    assert_input_error(&["frobnicate"], &["unknown command \"frobnicate\""]);
    assert_input_error::<&str>(&[], &["no command given", "Usage: excav"]);
    assert_input_error(&["scenario", "list", "extra"], &["scenario list"]);
    assert_input_error(&["scenario", "frob"], &["\"frob\""]);
    assert_input_error(&["scenario", "show"], &["NAME or FILE"]);
}

#[test]
fn missing_flag_value_is_rejected() {
    for flag in ["--controller", "--scenario", "--set", "--every"] {
        assert_run_input_error(&[flag], &[&format!("{flag} needs a value")]);
    }
    assert_input_error(&["run", "--csv"], &["--csv needs a value"]);
    assert_run_input_error(
        &["--set", "novalue"],
        &["--set", "KEY=VALUE", "\"novalue\""],
    );
}

#[test]
fn every_zero_is_rejected() {
    assert_run_input_error(&["--every", "0"], &["--every", "\"0\"", ">= 1"]);
    assert_run_input_error(&["--every", "-3"], &["--every", "\"-3\""]);
    assert_run_input_error(&["--set", "sim.substeps=0"], &["sim.substeps", "\"0\""]);
}

#[test]
fn unknown_scenario_name_is_rejected() {
    assert_run_input_error(
        &["--scenario", "paper-movin"],
        &["\"paper-movin\"", "paper-moving", "paper-fixed"],
    );
    assert_input_error(&["scenario", "show", "nosuch"], &["\"nosuch\""]);
}

#[test]
fn scenario_file_errors_name_the_line() {
    let dir = Tmp::new("files");
    let write = |name: &str, text: &str| {
        let p = dir.path(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let dup = write("dup.scn", "soil.k_x = 1\n\nsoil.k_x = 2\n");
    let num = write("num.scn", "# a comment\nsim.dt = 1e-3x\n");
    let unk = write("unk.scn", "soil.kx = 3\n");
    let cases: [(&str, Vec<String>); 3] = [
        (
            &dup,
            vec![
                format!("{dup}:3:"),
                "duplicate key \"soil.k_x\"".into(),
                "line 1".into(),
            ],
        ),
        (
            &num,
            vec![format!("{num}:2:"), "sim.dt".into(), "\"1e-3x\"".into()],
        ),
        (
            &unk,
            vec![format!("{unk}:1:"), "did you mean \"soil.k_x\"".into()],
        ),
    ];
    for (file, needles) in &cases {
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        let csv = dir.path("out.csv");
        assert_input_error(&["run", "--scenario", file, "--csv", &csv], &needles);
        assert_input_error(&["scenario", "show", file], &needles);
    }
    assert_eq!(dir.names(), ["dup.scn", "num.scn", "unk.scn"]);
}

#[test]
fn missing_or_unreadable_scenario_file_is_rejected() {
    let dir = Tmp::new("missing");
    let missing = dir.path("missing.scn");
    assert_run_input_error(&["--scenario", &missing], &[&missing]);
    assert_input_error(&["scenario", "show", &missing], &[&missing]);
    // A directory exists but is not a readable file.
    let sub = dir.path("adir");
    std::fs::create_dir(&sub).unwrap();
    assert_run_input_error(&["--scenario", &sub], &[&sub]);
}

#[test]
fn scenario_show_rejects_bad_overrides() {
    assert_input_error(
        &["scenario", "show", "paper-moving", "--set", "soil.kx=1"],
        &["did you mean \"soil.k_x\""],
    );
    assert_input_error(
        &["scenario", "show", "paper-moving", "--set", "soil.k_x=-1"],
        &["soil.k_x", "\"-1\""],
    );
}

#[test]
fn unwritable_csv_path_is_an_input_error() {
    let dir = Tmp::new("nodir");
    let p = dir.path("no/such/dir/out.csv");
    assert_input_error(&["run", "--csv", &p], &[&p]);
    assert!(dir.names().is_empty());
}

/// `--csv` naming a directory: the rename fails after the whole run, and the
/// temporary `PATH.tmp.PID` (a complete CSV) must not be left behind.
#[test]
fn csv_rename_failure_leaves_no_temporary() {
    let dir = Tmp::new("isdir");
    let p = dir.path("out.csv");
    std::fs::create_dir(&p).unwrap();
    assert_input_error(&["run", "--every", "100", "--csv", &p], &[&p]);
    assert_eq!(dir.names(), ["out.csv"], "a temporary was left behind");
}

// ---------------------------------------------------------------------------
// Simulation failures: exit 1, time and step named, no half-written CSV
// ---------------------------------------------------------------------------

/// Runs a failing dig with `--csv` and checks exit 1, the message, the status
/// line and the empty directory. Returns (t, step) of the failure.
fn assert_simulation_failure(args: &[&str], status_word: &str) -> (f64, u64) {
    let dir = Tmp::new("fail");
    let mut full = vec!["run".to_owned(), "--csv".to_owned(), dir.path("out.csv")];
    full.extend(args.iter().map(|s| (*s).to_owned()));
    let o = excav(&full);
    assert_eq!(
        o.code, 1,
        "{args:?}\nstdout:\n{}\nstderr:\n{}",
        o.stdout, o.stderr
    );
    assert!(o.stderr.starts_with("error: "), "{}", o.stderr);
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert!(o.stderr.contains(status_word), "{}", o.stderr);
    let (t, step) = time_and_step(&o.stderr);
    // The step covers (step·dt, (step+1)·dt] at the default dt = 1 ms.
    let dt = 1e-3;
    assert!(
        t >= step as f64 * dt - 1e-9 && t <= (step + 1) as f64 * dt + 1e-9,
        "t = {t} s does not fall in control step {step}"
    );
    assert!(
        status(&o.stdout).starts_with(status_word),
        "stdout:\n{}",
        o.stdout
    );
    assert!(dir.names().is_empty(), "{args:?} left {:?}", dir.names());
    (t, step)
}

#[test]
fn absurd_compliance_gains_fail_as_unreachable() {
    // Table 1 read in m instead of mm: the first accommodation throws the
    // command metres out of the workspace.
    let (_, step) =
        assert_simulation_failure(&["--set", "control.compliance.gain_scale=1"], "unreachable");
    assert!(step < 100, "fails at once, step {step}");
}

#[test]
fn fast_force_filter_fails_mid_run_and_removes_the_partial_csv() {
    // τ_f well below the SPEC's 0.05 s stability bound: the compliance loop
    // rings up during the dig, after many CSV rows have reached the disk.
    let (t, _) =
        assert_simulation_failure(&["--set", "control.compliance.tau_f=0.02"], "unreachable");
    assert!(t > 1.0 && t < 70.0, "failure at t = {t} s is not mid-run");
}

#[test]
fn stiff_pd_gains_diverge() {
    assert_simulation_failure(
        &["--controller", "pd", "--set", "control.pd.kp=1e7, 1e7, 1e7"],
        "diverged",
    );
}

// ---------------------------------------------------------------------------
// excav scenario list | show
// ---------------------------------------------------------------------------

#[test]
fn scenario_list_names_the_builtins() {
    let out = excav(&["scenario", "list"]).ok();
    let names: Vec<&str> = out
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(names.contains(&"paper-fixed"), "{out}");
    assert!(names.contains(&"paper-moving"), "{out}");
}

#[test]
fn scenario_show_prints_commented_key_values() {
    let out = excav(&["scenario", "show", "paper-moving"]).ok();
    assert!(out.starts_with("# "), "first line is a comment:\n{out}");
    let kv = parse_kv(&out);
    for (k, v) in [
        ("soil.k_x", "1200"),
        ("soil.setpoint", "moving"),
        ("control.pd.kp", "1000, 1000, 300"),
        ("sim.dt", "0.001"),
        ("control.controller", "compliance"),
    ] {
        let (got, commented) = kv
            .get(k)
            .unwrap_or_else(|| panic!("no {k} line in:\n{out}"));
        assert_eq!(got, v, "{k}");
        assert!(commented, "{k} has no unit comment");
    }
    assert!(kv.values().all(|(_, c)| *c), "every key line has a comment");

    let fixed = parse_kv(&excav(&["scenario", "show", "paper-fixed"]).ok());
    assert_eq!(fixed["soil.setpoint"].0, "fixed");

    let set = excav(&["scenario", "show", "paper-moving", "--set", "soil.k_x=1500"]).ok();
    assert_eq!(parse_kv(&set)["soil.k_x"].0, "1500");
}

#[test]
fn scenario_show_round_trips_through_a_file() {
    let dir = Tmp::new("show");
    let text = excav(&["scenario", "show", "paper-moving"]).ok();
    let file = dir.path("moving.scn");
    std::fs::write(&file, &text).unwrap();
    let again = excav(&["scenario", "show", &file]).ok();
    let tail = |s: &str| s.lines().skip(1).collect::<Vec<_>>().join("\n");
    assert_eq!(
        tail(&text),
        tail(&again),
        "only the first comment may differ"
    );
    assert_ne!(text.lines().next(), again.lines().next());

    // The file runs the same dig as the built-in.
    let run = |sc: &str| {
        let o = excav(&[
            "run",
            "--scenario",
            sc,
            "--controller",
            "pd",
            "--every",
            "1000",
        ])
        .ok();
        tail(&o)
    };
    assert_eq!(run("paper-moving"), run(&file));
}

// ---------------------------------------------------------------------------
// --help and --version
// ---------------------------------------------------------------------------

/// The commands listed under `Commands:` in the top-level help.
fn listed_commands(top: &str) -> Vec<String> {
    top.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_owned)
        .collect()
}

#[test]
fn help_everywhere_exits_zero() {
    let top = excav(&["--help"]).ok();
    assert!(top.contains("Usage: excav"), "{top}");
    assert!(top.contains("Exit status"), "{top}");
    assert_eq!(excav(&["-h"]).ok(), top);
    assert_eq!(excav(&["help"]).ok(), top);

    // Every listed command has its own help, reachable both ways.
    let commands = listed_commands(&top);
    for c in ["run", "scenario", "help"] {
        assert!(commands.iter().any(|x| x == c), "{c} not listed:\n{top}");
    }
    for c in commands.iter().filter(|c| *c != "help") {
        let h = excav(&[c.as_str(), "--help"]).ok();
        assert!(h.contains(&format!("Usage: excav {c}")), "{c} --help:\n{h}");
        assert_eq!(excav(&[c.as_str(), "-h"]).ok(), h, "{c} -h");
        assert_eq!(excav(&["help", c.as_str()]).ok(), h, "help {c}");
        // Options with a value state their default.
        if h.contains("--every") {
            let default = if c == "paper" {
                "[default: 10"
            } else {
                "[default: 1]"
            };
            assert!(squash(&h).contains(default), "{c} --help:\n{h}");
        }
    }

    let run = squash(&excav(&["run", "--help"]).ok());
    for d in [
        "[default: paper-moving]",
        "[default: 1]",
        "[default: the scenario's control.controller",
    ] {
        assert!(run.contains(d), "run --help lacks {d:?}:\n{run}");
    }
    for flag in ["--scenario", "--controller", "--set", "--csv", "--every"] {
        assert!(run.contains(flag), "run --help lacks {flag}");
    }
    // --help wins over anything else on the line.
    assert_eq!(squash(&excav(&["run", "--every", "5", "--help"]).ok()), run);

    let sc = excav(&["scenario", "--help"]).ok();
    assert!(
        sc.contains("scenario list") && sc.contains("scenario show"),
        "{sc}"
    );
    for args in [
        &["scenario", "list", "--help"][..],
        &["scenario", "show", "--help"],
    ] {
        assert_eq!(excav(args).ok(), sc, "{args:?}");
    }
}

#[test]
fn version_prints_the_crate_version() {
    let want = format!("excav {}\n", env!("CARGO_PKG_VERSION"));
    assert_eq!(excav(&["--version"]).ok(), want);
    assert_eq!(excav(&["-V"]).ok(), want);
}

// ---------------------------------------------------------------------------
// Broken pipe: quiet exit 0
// ---------------------------------------------------------------------------

/// `excav scenario show paper-moving | head -1`: read one line, close the pipe.
#[test]
fn broken_pipe_after_one_line_exits_quietly() {
    let mut child = bin()
        .args(["scenario", "show", "paper-moving"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn excav");
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // The reader (and with it the pipe) is dropped here.
    assert!(first.starts_with("# excav scenario"), "{first:?}");
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(0), "stderr: {err}");
    assert!(err.is_empty(), "stderr: {err}");
}

/// Stdout closed before the first write: every write fails with EPIPE, which
/// must end the command quietly with status 0.
#[test]
fn closed_stdout_exits_quietly() {
    for args in [
        &["scenario", "show", "paper-moving"][..],
        &["scenario", "list"],
        &["run", "--every", "1000"],
        &["--help"],
        &["--version"],
    ] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = bin()
            .args(args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: stderr: {err}");
        assert!(err.is_empty(), "{args:?}: stderr: {err}");
    }
}

#[test]
fn external_controller_is_refused_with_a_pointer_to_python() {
    let dir = Tmp::new("external");
    let csv = dir.path("x.csv");
    // From the flag, and from a scenario file's control.controller.
    let flag = excav(&["run", "--controller", "external", "--csv", &csv]);
    assert_eq!(flag.code, 2, "{}", flag.stderr);
    assert!(flag.stderr.contains("--controller") && flag.stderr.contains("external"));
    assert!(
        flag.stderr.contains("Python") && flag.stderr.contains("step(tau="),
        "{}",
        flag.stderr
    );
    let file = dir.path("ext.scenario");
    std::fs::write(&file, "control.controller = external\n").unwrap();
    let from_file = excav(&["run", "--scenario", &file]);
    assert_eq!(from_file.code, 2, "{}", from_file.stderr);
    assert!(
        from_file.stderr.contains("control.controller"),
        "{}",
        from_file.stderr
    );
    // Nothing was written: the scenario file is all there is.
    assert_eq!(dir.names(), ["ext.scenario"]);
}

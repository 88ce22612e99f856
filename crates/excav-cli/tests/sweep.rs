//! `excav sweep` on the real binary: the CSV is byte-identical for any
//! `--threads`; `--range` shards concatenate (with `cat`) to the whole file;
//! a seed's first drawn parameters are stable (golden values of the
//! Philox4x32-10 stream); a diverging sample is recorded with its reason and
//! the sweep goes on; bad input exits 2 naming the problem.

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::Tmp;

fn excav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(args)
        .output()
        .unwrap()
}

/// A short trench (3 s + 0.5 s hold) keeps each run at 3,500 steps.
const SHORT: [&str; 4] = ["--set", "path.duration=3", "--set", "path.hold=0.5"];

fn sweep_csv(dir: &Tmp, name: &str, extra: &[&str]) -> Vec<u8> {
    let p = dir.path(name);
    let mut args = vec!["sweep", "--csv", &p, "--quiet"];
    args.extend_from_slice(&SHORT);
    args.extend_from_slice(extra);
    let o = excav(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(Path::new(&format!("{p}.meta")).exists());
    std::fs::read(&p).unwrap()
}

#[test]
fn threads_do_not_change_a_byte() {
    let d = Tmp::new("sweep-threads");
    let base = ["--samples", "24", "--seed", "5"];
    let one = sweep_csv(&d, "t1.csv", &[&base[..], &["--threads", "1"]].concat());
    let two = sweep_csv(&d, "t2.csv", &[&base[..], &["--threads", "2"]].concat());
    let three = sweep_csv(&d, "t3.csv", &[&base[..], &["--threads", "3"]].concat());
    assert_eq!(one, two);
    assert_eq!(one, three);
    let text = String::from_utf8(one).unwrap();
    // Header + one row per (sample, controller), in sample order.
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 24 * 2);
    assert!(lines[0].starts_with("sample,controller,soil.k_x,"));
    assert!(lines[0].ends_with(",status,error"));
    for (k, l) in lines[1..].iter().enumerate() {
        let mut f = l.split(',');
        assert_eq!(f.next().unwrap(), (k / 2).to_string());
        assert_eq!(f.next().unwrap(), ["pd", "compliance"][k % 2]);
        assert!(l.ends_with(",ok,"), "{l}");
    }
}

#[test]
fn range_shards_concatenate_to_the_whole_sweep() {
    let d = Tmp::new("sweep-range");
    let base = ["--samples", "64", "--seed", "11"];
    let whole = sweep_csv(&d, "all.csv", &base);
    let a = sweep_csv(&d, "a.csv", &[&base[..], &["--range", "0..32"]].concat());
    let b = sweep_csv(
        &d,
        "b.csv",
        &[&base[..], &["--range", "32..64", "--threads", "1"]].concat(),
    );
    let mut cat = a.clone();
    cat.extend_from_slice(&b);
    assert_eq!(cat, whole);
    // Only the shard starting at 0 carries the header.
    assert!(!String::from_utf8(b).unwrap().starts_with("sample,"));
    let meta = std::fs::read_to_string(d.path("b.csv.meta")).unwrap();
    assert!(meta.contains("meta.range = 32..64") && meta.contains("meta.seed = 11"));
}

#[test]
fn first_rows_of_seed_1_are_stable() {
    // Golden values: the default soil uncertainty drawn for samples 0 and 1
    // under seed 1 (scenario value × uniform(0.7, 1.3) from Philox4x32-10).
    let d = Tmp::new("sweep-golden");
    let text =
        String::from_utf8(sweep_csv(&d, "g.csv", &["--samples", "2", "--seed", "1"])).unwrap();
    let drawn: Vec<Vec<String>> = text
        .lines()
        .skip(1)
        .step_by(2)
        .map(|l| l.split(',').skip(2).take(8).map(str::to_owned).collect())
        .collect();
    let golden = include_str!("golden_seed1.txt");
    let expect: Vec<Vec<String>> = golden
        .lines()
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    assert_eq!(drawn, expect, "drawn parameters of seed 1 changed");
}

#[test]
fn a_diverging_sample_is_recorded_and_the_sweep_goes_on() {
    let d = Tmp::new("sweep-diverge");
    const DIVERGING: [&str; 6] = [
        "--samples",
        "16",
        "--controllers",
        "pd",
        "--vary",
        "arm.gravity=choice(9.81,5e4)",
    ];
    let text = String::from_utf8(sweep_csv(&d, "div.csv", &DIVERGING)).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    let diverged = rows.iter().filter(|r| r.contains(",diverged,")).count();
    let ok = rows.iter().filter(|r| r.ends_with(",ok,")).count();
    assert_eq!(diverged + ok, 16);
    assert!(diverged > 0 && ok > 0, "{diverged} diverged, {ok} ok");
    // Diverging lanes retire without disturbing their neighbours: every
    // width writes the scalar loop's bytes (the errors' times and steps too).
    for lanes in ["1", "4", "16"] {
        let args = [&DIVERGING[..], &["--lanes", lanes]].concat();
        let other = sweep_csv(&d, &format!("div{lanes}.csv"), &args);
        assert!(other == text.as_bytes(), "--lanes {lanes}");
    }
    for r in rows.iter().filter(|r| r.contains(",diverged,")) {
        assert!(r.contains("5e4") || r.contains("50000"), "{r}");
        // Metrics empty, reason with the time and step.
        assert!(r.contains(",,,,,,,,,,,diverged,"), "{r}");
        assert!(r.contains("control step"), "{r}");
    }
    let o = excav(&[&["sweep", "--quiet"][..], &DIVERGING, &SHORT].concat());
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.contains(&format!("failed runs: {diverged} diverged")),
        "{out}"
    );
}

#[test]
fn bad_input_is_refused_with_a_clear_message() {
    let d = Tmp::new("sweep-bad");
    let csv = d.path("x.csv");
    for (args, needle) in [
        (vec!["--vary", "soil.kx=*uniform(0.7,1.3)"], "soil.k_x"),
        (vec!["--vary", "soil.k_x=uniform(2,1)"], "uniform(2,1)"),
        (vec!["--vary", "soil.k_x=gamma(1,2)"], "gamma(1,2)"),
        (
            vec!["--vary", "soil.setpoint=*uniform(1,2)"],
            "numeric scalar",
        ),
        (vec!["--range", "5..3"], "--range"),
        (vec!["--range", "0..500"], "--range"),
        (vec!["--samples", "0"], "--samples"),
        (vec!["--controllers", "pd,magic"], "magic"),
        (vec!["--threads", "0"], "--threads"),
        (vec!["--seed", "-1"], "--seed"),
        (vec!["--lanes", "3"], "auto, 1, 2, 4, 8 or 16"),
        (vec!["--lanes", "wide"], "--lanes"),
        (vec!["--isa", "avx9"], "\"avx9\" for --isa"),
        (vec!["--isa", "SSE2"], "an instruction set this CPU runs"),
    ] {
        let mut a = vec!["sweep", "--csv", &csv];
        a.extend(args.iter());
        let o = excav(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(o.stdout.is_empty());
        assert!(
            std::fs::read_dir(&d.0).unwrap().next().is_none(),
            "file left for {args:?}"
        );
    }
}

/// The golden sweeps behind the lockstep batch engine: the CSV bytes of a
/// default-vary sweep (all three controllers) and of a sweep varying the arm,
/// the gains, the sensor and the path per sample, as this build wrote them
/// before the batch engine existed. Any later engine (lanes, threads, ranges)
/// must reproduce them byte for byte (the lockstep lanes at every width,
/// threads, ranges).
const GOLDEN_SWEEPS: [(&str, &[&str]); 2] = [
    (
        "golden_sweep_default.csv",
        &[
            "--samples",
            "12",
            "--seed",
            "3",
            "--controllers",
            "pd,compliance,adaptive",
        ],
    ),
    (
        "golden_sweep_mixed.csv",
        &[
            "--samples",
            "12",
            "--seed",
            "4",
            "--controllers",
            "pd,compliance,adaptive",
            "--vary",
            "soil.k_x=*lognormal(0,0.3)",
            "--vary",
            "soil.setpoint=choice(fixed,moving)",
            "--vary",
            "arm.gravity=uniform(9,10.5)",
            "--vary",
            "control.compliance.tau_f=uniform(0.05,0.2)",
            "--vary",
            "path.depth=uniform(0.1,0.2)",
        ],
    ),
];

#[test]
fn golden_sweeps_are_reproduced_byte_for_byte() {
    let d = Tmp::new("sweep-golden-sweeps");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    for (name, args) in GOLDEN_SWEEPS {
        let got = sweep_csv(&d, name, args);
        let path = dir.join(name);
        if std::env::var_os("EXCAV_BLESS").is_some() {
            std::fs::write(&path, &got).unwrap();
        }
        let want = std::fs::read(&path).unwrap();
        assert!(
            got == want,
            "{name}: the sweep CSV differs from the golden file (EXCAV_BLESS=1 rewrites it)"
        );
        for lanes in ["1", "2", "4", "8", "16", "auto"] {
            let extra = [args, &["--lanes", lanes][..]].concat();
            let got = sweep_csv(&d, &format!("l{lanes}-{name}"), &extra);
            assert!(got == want, "{name}: --lanes {lanes}");
        }
        // Every instruction set this CPU runs, narrowed with --isa.
        for isa in excav_core::lanes::Isa::ALL.iter().filter(|i| i.available()) {
            let extra = [args, &["--isa", isa.name()][..]].concat();
            let got = sweep_csv(&d, &format!("i{}-{name}", isa.name()), &extra);
            assert!(got == want, "{name}: --isa {}", isa.name());
        }
        for threads in ["1", "2"] {
            let extra = [args, &["--threads", threads, "--range", "0..5"][..]].concat();
            let a = sweep_csv(&d, &format!("a{threads}-{name}"), &extra);
            let extra = [args, &["--threads", threads, "--range", "5..12"][..]].concat();
            let b = sweep_csv(&d, &format!("b{threads}-{name}"), &extra);
            assert!(
                [a, b].concat() == want,
                "{name}: shards at --threads {threads}"
            );
        }
    }
}

#[test]
fn every_builtin_sweeps_to_the_same_bytes_in_lanes() {
    // The lane kernel takes paper-moving and paper-fixed; layered-rock and
    // two-pass run through the scalar path inside the same sweep.
    let d = Tmp::new("sweep-builtins");
    for name in ["paper-moving", "paper-fixed", "layered-rock", "two-pass"] {
        let base = [
            "--scenario",
            name,
            "--samples",
            "6",
            "--controllers",
            "pd,compliance,adaptive",
        ];
        let one = sweep_csv(
            &d,
            &format!("{name}-1.csv"),
            &[&base[..], &["--lanes", "1"]].concat(),
        );
        for lanes in ["2", "auto"] {
            let many = sweep_csv(
                &d,
                &format!("{name}-{lanes}.csv"),
                &[&base[..], &["--lanes", lanes]].concat(),
            );
            assert!(many == one, "{name}: --lanes {lanes}");
        }
        if name.starts_with("paper") {
            let text = String::from_utf8(one).unwrap();
            assert!(text.lines().skip(1).all(|l| l.ends_with(",ok,")), "{name}");
        }
    }
}

#[test]
fn progress_lines_on_a_non_terminal_only_when_asked() {
    let short = [
        "sweep",
        "--samples",
        "3",
        "--controllers",
        "pd",
        "--set",
        "path.duration=3",
        "--set",
        "path.hold=0.5",
    ];
    // stderr is a pipe here: no progress unless --progress.
    let quiet = excav(&short);
    assert!(
        quiet.status.success(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
    let with = excav(&[&short[..], &["--progress"]].concat());
    assert!(with.status.success());
    let err = String::from_utf8(with.stderr).unwrap();
    let last = err.lines().last().unwrap_or_default();
    // One line each (no carriage returns), the last at 100 % with rate, ETA and elapsed.
    assert!(!err.contains('\r'), "{err:?}");
    assert!(last.starts_with("progress: 100% 3/3 samples"), "{err}");
    assert!(
        last.contains("/s") && last.contains("ETA 0 s") && last.contains("elapsed"),
        "{err}"
    );
    // The summary on stdout is the same with or without progress (the
    // header's first line holds the wall time and rate).
    let body = |o: &[u8]| {
        String::from_utf8_lossy(o)
            .lines()
            .skip(1)
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(body(&with.stdout), body(&quiet.stdout));
    let both = excav(&[&short[..], &["--progress", "--quiet"]].concat());
    assert!(both.stderr.is_empty());
}

#[test]
fn isa_narrows_the_lane_kernel_and_the_report_says_so() {
    // `--isa` picks the kernel; `auto` lanes are one register of it.
    let base = excav_core::lanes::Isa::Baseline;
    for (extra, want) in [
        (
            vec!["--isa", base.name()],
            format!("x {} lanes, {}", base.register_lanes().max(2), base.name()),
        ),
        (
            vec!["--lanes", "8", "--isa", base.name()],
            format!("x 8 lanes, {}", base.name()),
        ),
        (
            vec!["--lanes", "1", "--isa", base.name()],
            "x 1 lane (scalar)".to_owned(),
        ),
        (
            vec!["--isa", "auto"],
            format!("x {}", excav_core::sweep::Lanes::auto().describe()),
        ),
    ] {
        let o = excav(
            &[
                &["sweep", "--quiet", "--controllers", "pd"][..],
                &SHORT,
                &extra,
            ]
            .concat(),
        );
        let out = String::from_utf8(o.stdout).unwrap();
        assert!(
            o.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            out.lines().next().unwrap().contains(&want),
            "{extra:?}: {out}"
        );
    }
}

//! Paths beyond the trench on the real binary: the CSV `excav run --csv`
//! writes is a path file, and replaying it reproduces the desired path to
//! the bit; a path file named in a scenario file is read relative to it;
//! malformed path files exit 2 with the file, line and what is wrong; a
//! sweep varies path keys of the dig cycle, the same at every lane width.

use std::process::{Command, Output};

mod common;
use common::Tmp;

fn excav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = excav(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// The named columns of a run CSV, as the text of each field.
fn columns(path: &str, names: &[&str]) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).unwrap())
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            idx.iter().map(|&i| f[i].to_owned()).collect()
        })
        .collect()
}

#[test]
fn a_run_csv_replays_as_a_path_file_to_the_bit() {
    let d = Tmp::new("paths-roundtrip");
    let first = d.path("cycle.csv");
    let cycle = [
        "--scenario",
        "dig-cycle",
        "--controller",
        "pd",
        "--set",
        "path.hold=0",
    ];
    ok(&[&["run", "--csv", &first, "--every", "10"][..], &cycle].concat());
    let second = d.path("replay.csv");
    let file = format!("path.file={first}");
    ok(&[
        &["run", "--csv", &second, "--every", "10"][..],
        &cycle,
        &[
            "--set",
            "path.kind=file",
            "--set",
            "path.waypoints=none",
            "--set",
            &file,
        ],
    ]
    .concat());
    let want = ["t_s", "tip_x_des", "tip_y_des", "bucket_des"];
    let (a, b) = (columns(&first, &want), columns(&second, &want));
    assert_eq!(a.len(), 5601);
    assert!(a == b, "the replayed desired path differs");
    // The replay passes through the samples without stopping at them, so
    // the tip follows closely what it did on the waypoint path.
    let tips = ["tip_x", "tip_y"];
    let (ta, tb) = (columns(&first, &tips), columns(&second, &tips));
    let num = |v: &[String]| {
        v.iter()
            .map(|s| s.parse::<f64>().unwrap())
            .collect::<Vec<_>>()
    };
    let far = ta
        .iter()
        .zip(&tb)
        .map(|(x, y)| {
            let (x, y) = (num(x), num(y));
            (x[0] - y[0]).hypot(x[1] - y[1])
        })
        .fold(0.0, f64::max);
    assert!(far < 5e-3, "tips {far} m apart");
}

#[test]
fn a_path_file_is_read_relative_to_its_scenario_file() {
    let d = Tmp::new("paths-relative");
    d.file(
        "p.csv",
        b"t,x,y,phi_deg\n0,1.0,-0.1,-95\n5,0.9,-0.12,-100\n9,0.8,-0.1,-100\n",
    );
    let sc = d.file(
        "s.scn",
        b"path.kind = file\npath.file = p.csv\npath.hold = 0.5\n",
    );
    let out = ok(&["run", "--scenario", &sc, "--controller", "pd"]);
    assert!(out.contains("status          ok"), "{out}");
    assert!(out.contains("path phase 0-9 s"), "{out}");
}

#[test]
fn malformed_path_files_exit_2_with_the_line_and_what_is_wrong() {
    let d = Tmp::new("paths-bad");
    for (name, text, says) in [
        (
            "cols.csv",
            "t,x,y\n0,1,-0.1\n1,1,-0.1\n",
            "no column phi_deg",
        ),
        (
            "time.csv",
            "t,x,y,phi_deg\n0,1,-0.1,-90\n2,0.99,-0.1,-90\n1,0.98,-0.1,-90\n",
            ":4: time 1 s",
        ),
        (
            "num.csv",
            "t,x,y,phi_deg\n0,1,-0.1,-90\n1,x1,-0.1,-90\n",
            ":3: x = \"x1\"",
        ),
        (
            "fast.csv",
            "t,x,y,phi_deg\n0,1,-0.1,-90\n0.01,0.5,-0.1,-90\n",
            "m/s",
        ),
        (
            "far.csv",
            "t,x,y,phi_deg\n0,3,-0.1,-90\n5,1,-0.1,-90\n",
            "unreachable",
        ),
    ] {
        let p = d.file(name, text.as_bytes());
        let f = format!("path.file={p}");
        let o = excav(&["run", "--set", "path.kind=file", "--set", &f]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{name}: {err}");
        if name != "far.csv" {
            assert!(err.contains(name), "{name}: {err}");
        }
    }
}

#[test]
fn a_sweep_varies_the_dig_cycle_path_the_same_at_every_width() {
    let d = Tmp::new("paths-sweep");
    let csv = |name: &str, lanes: &str| {
        let p = d.path(name);
        ok(&[
            "sweep",
            "--scenario",
            "dig-cycle",
            "--samples",
            "6",
            "--seed",
            "2",
            "--quiet",
            "--controllers",
            "pd,adaptive",
            "--csv",
            &p,
            "--lanes",
            lanes,
            "--set",
            "path.time_scale=0.1",
            "--vary",
            "path.offset_y=uniform(-0.03,0.01)",
        ]);
        std::fs::read(&p).unwrap()
    };
    let one = csv("l1.csv", "1");
    assert!(
        one == csv("auto.csv", "auto"),
        "--lanes auto differs from --lanes 1"
    );
    let text = String::from_utf8(one).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 12);
    assert!(rows.iter().all(|r| r.ends_with(",ok,")), "{text}");
    let mut offsets: Vec<&str> = rows.iter().map(|r| r.split(',').nth(2).unwrap()).collect();
    offsets.dedup();
    assert!(offsets.len() >= 6, "the offsets drawn: {offsets:?}");
    // The summary of a path other than the trench: its errors normal to and
    // along the path, paired.
    let out = ok(&[
        "sweep",
        "--scenario",
        "dig-cycle",
        "--samples",
        "2",
        "--controllers",
        "pd,adaptive",
        "--set",
        "path.time_scale=0.1",
        "--csv",
        &d.path("s.csv"),
    ]);
    assert!(
        out.contains("max_normal_err [cm]") && out.contains("max_lag [cm]"),
        "{out}"
    );
    assert!(out.contains("beats pd on max_normal_err"), "{out}");
    assert!(!out.contains("max_depth_err"), "{out}");
}

//! One validation on the real binary (docs/reliability.md "Validation"):
//! `scenario show` rejects whatever `run` rejects, with the same message;
//! scenario files are read with a size cap (an endless stream fails at
//! once); a byte-order mark is accepted and an empty file is an error; huge
//! values are echoed cut.

use std::process::{Command, Output};

mod common;
use common::Tmp;

fn excav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(args)
        .output()
        .expect("excav runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn show_rejects_what_run_rejects_with_the_same_error() {
    let sets: [&[&str]; 7] = [
        &["path.start_x=5"],                         // unreachable path
        &["sim.dt=0.002"],                           // unstable plant step
        &["sim.dt=1e-300"],                          // endless run
        &["path.duration=1e308", "path.hold=1e308"], // overflowing run length
        &["soil.rock=true", "soil.rock.depth_top=0.5"],
        &["arm.link_length=1e200, 1, 0.2"],
        &["soil.surface=1, 0, 0.5, -0.1"],
    ];
    for set in sets {
        let mut tail = Vec::new();
        for s in set {
            tail.extend(["--set", s]);
        }
        let run = excav(&[&["run"][..], &tail].concat());
        let show = excav(&[&["scenario", "show", "paper-moving"][..], &tail].concat());
        assert_eq!(run.status.code(), Some(2), "run {set:?}: {}", stderr(&run));
        assert_eq!(show.status.code(), Some(2), "show {set:?} accepted");
        assert_eq!(stderr(&run), stderr(&show), "{set:?}");
        assert!(show.stdout.is_empty());
    }
}

#[test]
fn a_bad_meta_every_is_rejected_by_show_too() {
    let d = Tmp::new("validation-meta");
    let p = d.file("bad-every.meta", b"meta.every = 0\nbase = paper-fixed\n");
    for args in [vec!["run", "--scenario", &p], vec!["scenario", "show", &p]] {
        let o = excav(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains("meta.every"), "{}", stderr(&o));
    }
}

#[test]
fn scenario_files_are_capped_bom_ok_empty_refused() {
    // An endless stream: refused at the cap, promptly.
    let t = std::time::Instant::now();
    let o = excav(&["scenario", "show", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("/dev/zero") && e.contains("1 MiB"), "{e}");
    assert!(t.elapsed().as_secs() < 20);
    // A file just over the cap, of comments.
    let d = Tmp::new("validation-files");
    let big = d.file("big.scn", &vec![b'#'; (1 << 20) + 1]);
    let o = excav(&["scenario", "show", &big]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("1 MiB"), "{}", stderr(&o));
    // A byte-order mark is skipped.
    let bom = d.file("bom.scn", b"\xef\xbb\xbfsoil.k_x = 1500\n");
    let o = excav(&["scenario", "show", &bom]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("soil.k_x = 1500 "));
    // Empty, or only comments: an error saying so.
    for (name, text) in [("empty.scn", &b""[..]), ("comments.scn", b"# nothing\n\n")] {
        let p = d.file(name, text);
        let o = excav(&["run", "--scenario", &p]);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("empty"), "{}", stderr(&o));
    }
}

#[test]
fn huge_values_are_echoed_cut() {
    let huge = "7".repeat(50_000);
    let set = format!("soil.k_x={huge}x");
    let vary = format!("soil.k_x=uniform({huge}x,1)");
    let cases: [Vec<&str>; 4] = [
        vec!["run", "--set", &set],
        vec!["run", "--every", &huge],
        vec!["sweep", "--vary", &vary, "--samples", "1"],
        vec!["scenario", "show", "paper-moving", &huge],
    ];
    for args in cases {
        let o = excav(&args);
        assert_eq!(o.status.code(), Some(2), "{}", &args[0]);
        let first = stderr(&o).lines().next().unwrap_or("").to_owned();
        assert!(
            first.len() < 400,
            "{} chars: {}",
            first.len(),
            &first[..200]
        );
        assert!(first.contains('…'), "{first}");
    }
}

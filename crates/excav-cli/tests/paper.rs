//! `excav paper` on the real binary: every claim is met, and the table's
//! metrics recomputed from the per-case CSVs it writes (an independent
//! reading of the same rows, with docs/conventions.md's metric definitions) agree with
//! the printed values to the printed precision.

use std::path::PathBuf;
use std::process::Command;

fn column(header: &[&str], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let i = header.iter().position(|h| *h == name).unwrap();
    rows.iter().map(|r| r[i]).collect()
}

#[test]
fn paper_table_agrees_with_its_csvs() {
    let dir: PathBuf = std::env::temp_dir().join(format!("excav-paper-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(["paper", "--every", "1", "--csv-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("verdict: all 8 claims met"), "{stdout}");
    assert!(!stdout.contains("NOT MET"));

    let mut checked = 0;
    for line in stdout.lines() {
        let parts: Vec<&str> = line.split_whitespace().collect();
        // Table rows: "<set> / <controller>" then 8 numbers.
        if parts.len() != 11 || parts[1] != "/" {
            continue;
        }
        let (set, ctrl) = (parts[0], parts[2]);
        let printed: Vec<f64> = parts[3..].iter().map(|v| v.parse().unwrap()).collect();
        let path = dir.join(format!("paper-{set}-{ctrl}.csv"));
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(dir.join(format!("paper-{set}-{ctrl}.csv.meta")).exists());
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 70_001);
        let t = column(&header, &rows, "t_s");
        let tip_y = column(&header, &rows, "tip_y");
        let y_des = column(&header, &rows, "tip_y_des");
        let e: Vec<f64> = tip_y
            .iter()
            .zip(&y_des)
            .zip(&t)
            .filter(|&(_, &t)| t <= 60.0 + 1e-9)
            .map(|((y, yd), _)| y - yd)
            .collect();
        let max_e = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
        let last = rows.len() - 1;
        let dx = (column(&header, &rows, "tip_x")[last]
            - column(&header, &rows, "tip_x_des")[last])
            .abs();
        let peak = |c: &str| {
            column(&header, &rows, c)
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
        };
        let failures = column(&header, &rows, "failures")[last];
        let ours = [
            max_e * 100.0,
            rms * 100.0,
            dx * 100.0,
            peak("f_x"),
            peak("f_y"),
            failures,
            peak("x_f") * 100.0,
            peak("y_f") * 100.0,
        ];
        let precision = [3, 3, 2, 1, 1, 0, 2, 2];
        for (k, ((p, o), d)) in printed.iter().zip(ours).zip(precision).enumerate() {
            let tol = 0.5 * 10f64.powi(-d) + 1e-9;
            assert!(
                (p - o).abs() <= tol,
                "{set}/{ctrl} column {k}: printed {p}, from CSV {o}"
            );
        }
        checked += 1;
    }
    assert_eq!(checked, 6, "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn paper_csvs_default_to_every_tenth_step() {
    // Every step of six 70 s cases was 230 MB; the default is 100 Hz.
    let dir: PathBuf = std::env::temp_dir().join(format!("excav-paper10-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_excav"))
        .args(["paper", "--csv-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("paper-moving-pd.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 7_001);
    // Rows at t = 0, 0.01, 0.02, ... s.
    let t: Vec<f64> = rows[..3]
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(t, [0.0, 0.01, 0.02]);
    let meta = std::fs::read_to_string(dir.join("paper-moving-pd.csv.meta")).unwrap();
    assert!(meta.contains("meta.every = 10"), "{meta}");
    let _ = std::fs::remove_dir_all(&dir);
}

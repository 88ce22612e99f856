//! Path files (`path.kind = file`): a CSV of timed tip points and bucket
//! angles, read and checked once, shared by every run that uses it.
//!
//! The format (docs/paths.md): `#` comments and blank lines anywhere; a
//! header line naming the columns; then one row per point. The columns are
//! found by name, in any order, and others are ignored:
//!
//! - time, s: `t` or `t_s`;
//! - tip x and y, m: `x` and `y`, or `tip_x_des` and `tip_y_des`;
//! - bucket absolute angle: `phi_deg` (degrees) or `bucket_des` (rad).
//!
//! So the CSV that `excav run --csv` writes is itself a path file (its
//! desired path). Times must rise strictly; between two rows the tip may move
//! at most [`MAX_TIP_SPEED`] and the bucket turn at most [`MAX_BUCKET_RATE`].
//! Reachability is checked with the rest of the path, before any run
//! ([`crate::Scenario::check_path`]).

use crate::control::Waypoints;
use crate::error::{Error, Result};
use std::sync::{Arc, Mutex, OnceLock};

/// The fastest tip motion between two rows of a path file, m/s.
pub const MAX_TIP_SPEED: f64 = 2.0;

/// The fastest bucket turn between two rows of a path file, rad/s (360°/s).
pub const MAX_BUCKET_RATE: f64 = 2.0 * std::f64::consts::PI;

/// The largest path file read, bytes (256 MiB: 10^6 rows of a run CSV).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// The points (t s, x m, y m, φ rad) of the path file `text` read from
/// `source` (named in errors), checked as the module docs say.
pub fn parse(text: &str, source: &str) -> Result<Vec<[f64; 4]>> {
    let perr = |line: usize, message: String| Error::Parse {
        source: source.to_owned(),
        line,
        message,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = rows.next() else {
        return Err(perr(
            1,
            "an empty path file: expected a header (t, x, y, phi_deg) and rows".into(),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |alts: &[(&str, f64)]| {
        alts.iter()
            .find_map(|&(a, scale)| names.iter().position(|n| *n == a).map(|i| (i, scale)))
    };
    let deg = std::f64::consts::PI / 180.0;
    let cols = [
        find(&[("t", 1.0), ("t_s", 1.0)]),
        find(&[("x", 1.0), ("tip_x_des", 1.0)]),
        find(&[("y", 1.0), ("tip_y_des", 1.0)]),
        find(&[("phi_deg", deg), ("bucket_des", 1.0)]),
    ];
    let wanted = [
        "t (or t_s)",
        "x (or tip_x_des)",
        "y (or tip_y_des)",
        "phi_deg (or bucket_des, rad)",
    ];
    if let Some(k) = cols.iter().position(Option::is_none) {
        return Err(perr(
            hline,
            format!(
                "the header {:?} has no column {}: expected columns t, x, y, phi_deg",
                crate::error::cut(header),
                wanted[k]
            ),
        ));
    }
    let cols = cols.map(|c| c.unwrap_or((0, 1.0)));
    let mut out: Vec<[f64; 4]> = Vec::new();
    for (line, row) in rows {
        let f: Vec<&str> = row.split(',').map(str::trim).collect();
        if f.len() != names.len() {
            return Err(perr(
                line,
                format!("{} fields where the header has {}", f.len(), names.len()),
            ));
        }
        let mut p = [0.0; 4];
        for (k, &(i, scale)) in cols.iter().enumerate() {
            let v: f64 = f[i].parse().map_err(|_| {
                perr(
                    line,
                    format!(
                        "{} = {:?} is not a number",
                        names[i],
                        crate::error::cut(f[i])
                    ),
                )
            })?;
            if !v.is_finite() {
                return Err(perr(line, format!("{} = {v} is not finite", names[i])));
            }
            p[k] = v * scale;
        }
        if let Some(prev) = out.last() {
            let dt = p[0] - prev[0];
            if !(dt > 0.0) {
                return Err(perr(
                    line,
                    format!(
                        "time {} s does not come after the previous row's {} s: times must rise strictly",
                        p[0], prev[0]
                    ),
                ));
            }
            let speed = (p[1] - prev[1]).hypot(p[2] - prev[2]) / dt;
            if !(speed <= MAX_TIP_SPEED) {
                return Err(perr(
                    line,
                    format!(
                        "the tip moves at {speed:.4} m/s from the previous row: at most {MAX_TIP_SPEED} m/s"
                    ),
                ));
            }
            let turn = (p[3] - prev[3]).abs() / dt;
            if !(turn <= MAX_BUCKET_RATE) {
                return Err(perr(
                    line,
                    format!(
                        "the bucket turns at {:.1} deg/s from the previous row: at most {:.0} deg/s",
                        turn.to_degrees(),
                        MAX_BUCKET_RATE.to_degrees()
                    ),
                ));
            }
        } else if p[0] < 0.0 {
            return Err(perr(
                line,
                format!("time {} s is negative: a path starts at t >= 0", p[0]),
            ));
        }
        out.push(p);
    }
    if out.len() < 2 {
        return Err(perr(
            hline,
            format!("{} rows: a path file needs at least 2", out.len()),
        ));
    }
    Ok(out)
}

/// Reads and checks the path file at `path` (see [`parse`]) into the path
/// that passes through its points ([`Waypoints::passing`]).
pub fn read(path: &std::path::Path) -> Result<Waypoints> {
    use std::io::Read;
    let name = path.display().to_string();
    let io = |e: std::io::Error| Error::Io {
        path: name.clone(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut text = String::new();
    let n = file
        .take(MAX_FILE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(io)?;
    if n as u64 > MAX_FILE_BYTES {
        return Err(Error::Io {
            path: name,
            message: format!("larger than the {MAX_FILE_BYTES} bytes a path file may have"),
        });
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let points = parse(text, &name)?;
    Waypoints::passing(&points).ok_or_else(|| Error::Parse {
        source: name,
        line: 1,
        message: "the points do not make a path (times must rise strictly)".into(),
    })
}

/// Path files read so far in this process, by path and modification time and
/// length: a sweep builds a run per sample, and reads its file once.
type Cache = Mutex<
    Vec<(
        std::path::PathBuf,
        Option<std::time::SystemTime>,
        u64,
        Arc<Waypoints>,
    )>,
>;

/// [`read`], once per file (and again when it changes on disk).
pub fn load(path: &std::path::Path) -> Result<Arc<Waypoints>> {
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let meta = std::fs::metadata(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let (mtime, len) = (meta.modified().ok(), meta.len());
    let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
    let hit = |c: &Cache| {
        let c = c.lock().unwrap_or_else(|e| e.into_inner());
        c.iter()
            .find(|(p, m, l, _)| p == path && *m == mtime && *l == len && mtime.is_some())
            .map(|e| Arc::clone(&e.3))
    };
    if let Some(w) = hit(cache) {
        return Ok(w);
    }
    let w = Arc::new(read(path)?);
    let mut c = cache.lock().unwrap_or_else(|e| e.into_inner());
    c.retain(|(p, ..)| p != path);
    // A handful of files at most in practice; keep the last few.
    if c.len() >= 8 {
        c.remove(0);
    }
    c.push((path.to_path_buf(), mtime, len, Arc::clone(&w)));
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_of(e: Error) -> (usize, String) {
        match e {
            Error::Parse { line, message, .. } => (line, message),
            other => panic!("not a parse error: {other}"),
        }
    }

    #[test]
    fn reads_columns_by_name_in_either_form() {
        let a = parse(
            "# a path\nt,x,y,phi_deg\n0,1,-0.1,-90\n2,0.9,-0.1,-80\n",
            "a",
        )
        .unwrap();
        assert_eq!(a[1], [2.0, 0.9, -0.1, -80f64.to_radians()]);
        let b = parse(
            "q1,t_s,tip_y_des,bucket_des,tip_x_des\n5,0,-0.1,-1.5,1\n5,1,-0.1,-1.5,0.99\n",
            "b",
        )
        .unwrap();
        assert_eq!(b[1], [1.0, 0.99, -0.1, -1.5]);
    }

    #[test]
    fn malformed_files_get_the_line_and_what_is_wrong() {
        let bad = |text: &str| line_of(parse(text, "f").unwrap_err());
        assert_eq!(bad("").0, 1);
        let (l, m) = bad("t,x,y\n0,1,0\n");
        assert!(l == 1 && m.contains("phi_deg"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n1,1,0\n");
        assert!(l == 3 && m.contains("3 fields"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n1,abc,0,-90\n");
        assert!(l == 3 && m.contains("\"abc\""), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n1,1,0,-90\n1,1,0,-90\n");
        assert!(l == 4 && m.contains("rise strictly"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n0.1,0.5,0,-90\n");
        assert!(l == 3 && m.contains("m/s"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n0.1,1,0,0\n");
        assert!(l == 3 && m.contains("deg/s"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n-1,1,0,-90\n0,1,0,-90\n");
        assert!(l == 2 && m.contains("negative"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n");
        assert!(l == 1 && m.contains("at least 2"), "{m}");
        let (l, m) = bad("t,x,y,phi_deg\n0,1,0,-90\n1,inf,0,-90\n");
        assert!(l == 3 && m.contains("not finite"), "{m}");
    }
}

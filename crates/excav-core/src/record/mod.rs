//! Recorders and writers shared by the CLI and Python: the CSV columns of
//! docs/conventions.md "Names", crash-safe output files ([`AtomicFile`],
//! [`PartialFile`]), and `.meta` provenance sidecars.

use crate::error::Result;
use crate::sim::{Recorder, StepRecord};
use std::io::Write;
use std::path::{Path, PathBuf};

mod file;
pub mod json;
#[cfg(feature = "mcap")]
pub mod mcap;

use file::io_err;
pub use file::{AtomicFile, PartialFile, check_distinct, is_stream, partial_path, write_with_meta};

/// Column names of a run's CSV, MCAP fields and Python columns, in order.
pub const COLUMNS: [&str; 42] = [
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
    "x_f",
    "y_f",
    "fhat_x",
    "fhat_y",
    "beta_x",
    "beta_y",
    "d_x",
    "d_y",
    "kp_x",
    "kp_y",
    "kv_x",
    "kv_y",
    "f_bk_x",
    "f_bk_y",
    "f_sensor_x",
    "f_sensor_y",
    "in_soil",
    "failures",
    "bucket_des",
    "normal_err",
    "lag",
];

/// The values of one record in the order of [`COLUMNS`].
pub fn row_values(r: &StepRecord) -> [f64; COLUMNS.len()] {
    let c = &r.ctrl;
    [
        r.t,
        r.q[0],
        r.q[1],
        r.q[2],
        r.qd[0],
        r.qd[1],
        r.qd[2],
        r.tau[0],
        r.tau[1],
        r.tau[2],
        r.tip[0],
        r.tip[1],
        r.tip_des[0],
        r.tip_des[1],
        r.tip_cmd[0],
        r.tip_cmd[1],
        r.force[0],
        r.force[1],
        r.env[0],
        r.env[1],
        r.depth_err,
        c.accommodation[0],
        c.accommodation[1],
        c.fhat[0],
        c.fhat[1],
        c.beta[0],
        c.beta[1],
        c.gains[0][0],
        c.gains[0][1],
        c.gains[1][0],
        c.gains[1][1],
        c.gains[2][0],
        c.gains[2][1],
        r.force_bk[0],
        r.force_bk[1],
        r.force_sensor[0],
        r.force_sensor[1],
        f64::from(u8::from(r.in_soil)),
        f64::from(r.failures),
        r.bucket_des,
        r.normal_err,
        r.lag,
    ]
}

/// Streams step records to a CSV file with the [`COLUMNS`] header.
#[derive(Debug)]
pub struct CsvRecorder {
    file: AtomicFile,
    err: Option<std::io::Error>,
    line: String,
}

impl CsvRecorder {
    /// Opens `path` (atomically) and writes the header.
    pub fn create(path: &Path) -> Result<Self> {
        let mut file = AtomicFile::create(path)?;
        writeln!(file.writer(), "{}", COLUMNS.join(",")).map_err(|e| io_err(path, e))?;
        Ok(CsvRecorder {
            file,
            err: None,
            line: String::with_capacity(1024),
        })
    }

    /// Finishes the file: the first write error, if any, or the rename.
    pub fn finish(self) -> Result<()> {
        self.into_file()?.commit()
    }

    /// The written, uncommitted file (to commit with others,
    /// [`AtomicFile::commit_all`]), or the first write error.
    pub fn into_file(self) -> Result<AtomicFile> {
        match self.err {
            Some(e) => Err(io_err(self.file.path(), e)),
            None => Ok(self.file),
        }
    }
}

/// Appends `v` to `out` in the shortest text that reads back to the same f64.
pub fn push_f64(out: &mut String, v: f64) {
    use std::fmt::Write as _;
    let _ = write!(out, "{v}");
}

impl Recorder for CsvRecorder {
    fn record(&mut self, r: &StepRecord) {
        if self.err.is_some() {
            return;
        }
        self.line.clear();
        for (i, v) in row_values(r).iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            push_f64(&mut self.line, *v);
        }
        self.line.push('\n');
        if let Err(e) = self.file.writer().write_all(self.line.as_bytes()) {
            self.err = Some(e);
        }
    }
}

/// Records step records into one column-major block of f64 — column c of
/// [`COLUMNS`] at `c * capacity..` — for at most `capacity` records (later
/// ones are dropped): what the Python binding hands out as zero-copy columns.
#[derive(Debug, Clone)]
pub struct ColumnBlock {
    block: Vec<f64>,
    capacity: usize,
    rows: usize,
}

/// The largest [`ColumnBlock`], bytes (2 GiB, about 6.9 million records:
/// 1.9 h of simulated time at every control step of 1 ms). Checked before
/// allocating, since an over-committing allocator grants more than it can
/// back and the process is killed only when the block is filled.
pub const MAX_COLUMN_BYTES: usize = 2 << 30;

impl ColumnBlock {
    /// A zeroed block for up to `capacity` records; `None` if it is over
    /// [`MAX_COLUMN_BYTES`] or does not fit in memory.
    pub fn try_new(capacity: usize) -> Option<Self> {
        let len = capacity.checked_mul(COLUMNS.len())?;
        if len.checked_mul(std::mem::size_of::<f64>())? > MAX_COLUMN_BYTES {
            return None;
        }
        let mut block = Vec::new();
        block.try_reserve_exact(len).ok()?;
        block.resize(len, 0.0);
        Some(ColumnBlock {
            block,
            capacity,
            rows: 0,
        })
    }

    /// The records written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The block compacted to the records written (column c at `c * rows..`)
    /// and that row count.
    pub fn finish(mut self) -> (Vec<f64>, usize) {
        let n = self.rows;
        if n < self.capacity {
            for c in 1..COLUMNS.len() {
                self.block
                    .copy_within(c * self.capacity..c * self.capacity + n, c * n);
            }
            self.block.truncate(n * COLUMNS.len());
        }
        (self.block, n)
    }
}

impl Recorder for ColumnBlock {
    #[inline]
    fn record(&mut self, r: &StepRecord) {
        if self.rows < self.capacity {
            for (c, v) in row_values(r).into_iter().enumerate() {
                self.block[c * self.capacity + self.rows] = v;
            }
            self.rows += 1;
        }
    }
}

/// The `.meta` sidecar path for an output file: `PATH.meta`.
pub fn meta_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".meta");
    path.with_file_name(name)
}

/// Provenance text: `meta.*` lines (version, command, extras) then the full
/// scenario, in the scenario format (so `--scenario PATH.meta` reruns it).
pub fn meta_text(scenario_text: &str, extras: &[(&str, String)]) -> String {
    let mut s = String::from("# excav provenance: rerun with --scenario THIS_FILE\n");
    s.push_str(&format!("meta.excav_version = {}\n", crate::VERSION));
    for (k, v) in extras {
        s.push_str(&format!("meta.{k} = {}\n", v.replace(['\n', '#'], " ")));
    }
    s.push('\n');
    s.push_str(scenario_text);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_block_is_column_major_and_compacts_an_early_stop() {
        let recs: Vec<StepRecord> = (0..3)
            .map(|k| StepRecord {
                t: k as f64,
                depth_err: 10.0 + k as f64,
                failures: 7,
                ..StepRecord::default()
            })
            .collect();
        let mut cols = ColumnBlock::try_new(5).unwrap();
        for r in &recs {
            cols.record(r);
        }
        assert_eq!(cols.rows(), 3);
        let (block, n) = cols.finish();
        assert_eq!((n, block.len()), (3, 3 * COLUMNS.len()));
        for (c, _) in COLUMNS.iter().enumerate() {
            for (k, r) in recs.iter().enumerate() {
                assert_eq!(
                    block[c * n + k].to_bits(),
                    row_values(r)[c].to_bits(),
                    "{c} {k}"
                );
            }
        }
        // Beyond its capacity a block drops records; one that cannot be
        // allocated is refused.
        let mut full = ColumnBlock::try_new(1).unwrap();
        recs.iter().for_each(|r| full.record(r));
        assert_eq!(full.finish().0[0], 0.0);
        assert!(ColumnBlock::try_new(usize::MAX / 2).is_none());
    }
}

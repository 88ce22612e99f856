//! A sweep's CSV streamed crash-safely, and resumed after an interruption.
//!
//! [`SweepCsv`] writes the rows in sample order to `FILE.partial` (handed to
//! the OS every [`FLUSH_PERIOD`]) beside `FILE.partial.meta`, which records
//! the sweep's arguments. When the sweep completes, the partial file is
//! renamed to `FILE` and `FILE.meta` is written. A sweep that is killed or
//! interrupted keeps both partial files; [`SweepCsv::open`] with `resume`
//! checks that they were written by the same sweep, cuts the partial file to
//! its last complete sample ([`ResumePoint`]) and carries on appending, so
//! the finished file is the same bytes as one uninterrupted sweep.

use super::{
    DrawnValue, PlainOutcome, SampleResult, SweepSpec, Vary, csv_header, push_csv_rows,
    push_sample_rows,
};
use crate::control::ControllerKind;
use crate::error::{Error, Result};
use crate::record::{AtomicFile, PartialFile, meta_path, meta_text};
use crate::sim::Metrics;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often a streamed sweep CSV hands its rows to the OS: what a kill can lose.
pub const FLUSH_PERIOD: Duration = Duration::from_secs(2);

/// The largest partial file a resume reads, bytes (1 GiB: about ten million rows).
pub const MAX_PARTIAL_BYTES: u64 = 1 << 30;

/// A sample read back from a sweep CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadSample {
    /// Sample index.
    pub index: u64,
    /// The drawn values, as written (in the order of `SweepSpec::vary`).
    pub drawn: Vec<String>,
    /// Per controller: the metric values (order of [`Metrics::NAMES`]) or (status, message).
    pub runs: Vec<std::result::Result<[f64; Metrics::NAMES.len()], (String, String)>>,
}

/// The complete samples at the head of a partial sweep CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct ResumePoint {
    /// The samples, in order from `spec.range.0`.
    pub samples: Vec<ReadSample>,
    /// Bytes holding the header and those samples: the file is cut there.
    pub bytes: u64,
}

/// Splits CSV records (RFC 4180 quotes) off the head of `text`: (fields,
/// end offset) of each record that ends with a newline; an unterminated tail
/// is left out.
fn records(text: &str) -> Vec<(Vec<String>, usize)> {
    let mut out = Vec::new();
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = text.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek().map(|p| p.1) == Some('"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => quoted = true,
            (false, ',') => fields.push(std::mem::take(&mut field)),
            (false, '\n') => {
                fields.push(std::mem::take(&mut field));
                out.push((std::mem::take(&mut fields), i + 1));
            }
            (false, c) => field.push(c),
        }
    }
    out
}

impl ResumePoint {
    /// Reads the partial CSV `csv` of `spec` (named `source` in errors): the
    /// header, then whole samples (one row per controller, indices from
    /// `spec.range.0`, drawn values equal to what `spec` draws). A sample cut
    /// by the kill is dropped; anything else that does not fit is an error.
    pub fn read(spec: &SweepSpec, csv: &[u8], source: &str) -> Result<Self> {
        let bad = |line: usize, message: String| Error::Parse {
            source: source.to_owned(),
            line,
            message: format!("{message}; this is not the partial file of this sweep"),
        };
        // A kill can cut a multi-byte character: read the valid head.
        let text = match std::str::from_utf8(csv) {
            Ok(t) => t,
            Err(e) => std::str::from_utf8(&csv[..e.valid_up_to()]).expect("valid up to here"),
        };
        let mut recs = records(text).into_iter();
        let mut bytes = 0usize;
        let mut line = 1usize;
        if spec.range.0 == 0 {
            let header = csv_header(spec);
            match recs.next() {
                None => {
                    return Ok(ResumePoint {
                        samples: Vec::new(),
                        bytes: 0,
                    });
                }
                Some((_, end)) if text[..end].trim_end_matches('\n') == header => bytes = end,
                Some((f, _)) => {
                    return Err(bad(
                        1,
                        format!(
                            "the header is {:?}, expected {:?}",
                            crate::error::cut(&f.join(",")),
                            crate::error::cut(&header)
                        ),
                    ));
                }
            }
            line = 2;
        }
        let nc = spec.controllers.len();
        let nv = spec.vary.len();
        let width = 2 + nv + Metrics::NAMES.len() + 2;
        let mut samples = Vec::new();
        let mut group: Vec<(Vec<String>, usize)> = Vec::with_capacity(nc);
        for rec in recs {
            group.push(rec);
            if group.len() < nc {
                continue;
            }
            let index = spec.range.0 + samples.len() as u64;
            if index >= spec.range.1 {
                return Err(bad(
                    line,
                    format!("rows beyond the last sample {}", spec.range.1 - 1),
                ));
            }
            let drawn_now: Vec<String> =
                spec.sample(index).0.iter().map(|d| d.to_string()).collect();
            let mut runs = Vec::with_capacity(nc);
            for (c, (f, _)) in group.iter().enumerate() {
                let here = line + c;
                if f.len() != width {
                    return Err(bad(here, format!("{} fields, expected {width}", f.len())));
                }
                if f[0] != index.to_string() {
                    return Err(bad(
                        here,
                        format!("sample {:?}, expected {index}", crate::error::cut(&f[0])),
                    ));
                }
                let kind = spec.controllers[c].name();
                if f[1] != kind {
                    return Err(bad(
                        here,
                        format!("controller {:?}, expected {kind}", crate::error::cut(&f[1])),
                    ));
                }
                if f[2..2 + nv] != drawn_now[..] {
                    return Err(bad(
                        here,
                        format!(
                            "drawn values {:?}, but this sweep draws {:?} for sample {index}",
                            crate::error::cut(&f[2..2 + nv].join(",")),
                            crate::error::cut(&drawn_now.join(","))
                        ),
                    ));
                }
                let m = &f[2 + nv..2 + nv + Metrics::NAMES.len()];
                let (status, message) = (&f[width - 2], &f[width - 1]);
                let run = if status == "ok" && !message.is_empty() {
                    return Err(bad(here, "an error message on a run that succeeded".into()));
                } else if status == "ok" {
                    let mut v = [0.0; Metrics::NAMES.len()];
                    for (x, t) in v.iter_mut().zip(m) {
                        *x = t.parse::<f64>().map_err(|_| {
                            bad(
                                here,
                                format!("metric {:?} is not a number", crate::error::cut(t)),
                            )
                        })?;
                    }
                    Ok(v)
                } else if m.iter().all(String::is_empty) && !status.is_empty() {
                    Err((status.clone(), message.clone()))
                } else {
                    return Err(bad(
                        here,
                        format!("status {:?} with metrics", crate::error::cut(status)),
                    ));
                };
                runs.push(run);
            }
            bytes = group[nc - 1].1;
            line += nc;
            samples.push(ReadSample {
                index,
                drawn: drawn_now,
                runs,
            });
            group.clear();
        }
        Ok(ResumePoint {
            samples,
            bytes: bytes as u64,
        })
    }
}

/// The provenance of a sweep's CSV: its arguments, then its scenario (what
/// `FILE.meta` holds, less the command line).
pub fn sweep_meta(spec: &SweepSpec, command: Option<&str>) -> String {
    let mut extras = Vec::new();
    if let Some(c) = command {
        extras.push(("command", c.to_owned()));
    }
    extras.extend([
        (
            "controllers",
            spec.controllers
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(","),
        ),
        ("samples", spec.samples.to_string()),
        ("seed", spec.seed.to_string()),
        ("range", format!("{}..{}", spec.range.0, spec.range.1)),
        (
            "vary",
            spec.vary
                .iter()
                .map(Vary::text)
                .collect::<Vec<_>>()
                .join(" "),
        ),
    ]);
    meta_text(&spec.base.to_text(), &extras)
}

/// Checks that the partial file's provenance `found` (read from `source`)
/// is that of `spec`, naming the first difference.
fn check_same_sweep(spec: &SweepSpec, found: &str, source: &str) -> Result<()> {
    let want = sweep_meta(spec, None);
    let mut a = want.lines();
    let mut b = found.lines().filter(|l| !l.starts_with("meta.command ="));
    loop {
        match (a.next(), b.next()) {
            (None, None) => return Ok(()),
            (x, y) if x == y => continue,
            (x, y) => {
                return Err(Error::invalid(
                    "--resume",
                    source,
                    &format!(
                        "the partial file of a sweep with the same arguments, scenario and \
                         excav version; it was written with `{}` where these arguments give \
                         `{}` (rerun with its arguments, or without --resume to start afresh)",
                        crate::error::cut(y.unwrap_or("(nothing)")),
                        crate::error::cut(x.unwrap_or("(nothing)"))
                    ),
                ));
            }
        }
    }
}

/// Reads at most [`MAX_PARTIAL_BYTES`] of `path`.
fn read_capped(path: &Path, what: &str) -> Result<Vec<u8>> {
    use std::io::Read;
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        message: format!("{what}: {e}"),
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let mut buf = Vec::new();
    f.take(MAX_PARTIAL_BYTES + 1)
        .read_to_end(&mut buf)
        .map_err(io)?;
    if buf.len() as u64 > MAX_PARTIAL_BYTES {
        return Err(Error::Io {
            path: path.display().to_string(),
            message: format!("{what}: larger than {MAX_PARTIAL_BYTES} bytes"),
        });
    }
    Ok(buf)
}

/// Where a streamed sweep CSV goes.
#[derive(Debug)]
enum Out {
    /// `FILE.partial`, renamed at the end, with `FILE.partial.meta` beside it.
    Partial(PartialFile, PathBuf),
    /// A stream (`/dev/stdout`, a pipe): written straight through, no sidecar.
    Stream(AtomicFile),
}

/// A sweep's CSV streamed in sample order (see the module docs).
#[derive(Debug)]
pub struct SweepCsv {
    out: Out,
    path: PathBuf,
    /// `FILE.meta`, opened up front so a bad path fails before any run.
    meta: Option<AtomicFile>,
    last_flush: Instant,
    line: String,
    err: Option<std::io::Error>,
}

impl SweepCsv {
    /// Opens the CSV of `spec` at `path`; with `resume`, continues its
    /// partial file and returns the samples already there (the sweep then
    /// runs from `spec.range.0 + samples.len()`).
    pub fn open(spec: &SweepSpec, path: &Path, resume: bool) -> Result<(Self, Vec<ReadSample>)> {
        if crate::record::is_stream(path) {
            if resume {
                return Err(Error::invalid(
                    "--resume",
                    path.display(),
                    "a --csv file path (a stream such as /dev/stdout keeps no partial file)",
                ));
            }
            let mut f = AtomicFile::create(path)?;
            let mut err = None;
            if spec.range.0 == 0 {
                err = writeln!(f.writer(), "{}", csv_header(spec)).err();
            }
            let csv = SweepCsv {
                out: Out::Stream(f),
                path: path.to_path_buf(),
                meta: None,
                last_flush: Instant::now(),
                line: String::new(),
                err,
            };
            return Ok((csv, Vec::new()));
        }
        let meta = AtomicFile::create(&meta_path(path))?;
        let partial_path = crate::record::partial_path(path)?;
        let partial_meta = meta_path(&partial_path);
        let (mut file, samples, fresh) = if resume {
            let name = partial_path.display().to_string();
            if !partial_path.exists() {
                return Err(Error::invalid(
                    "--resume",
                    path.display(),
                    &format!(
                        "the --csv of an interrupted sweep (there is no {name}: run without --resume)"
                    ),
                ));
            }
            let found = read_capped(&partial_meta, "the partial file's provenance")?;
            check_same_sweep(spec, &String::from_utf8_lossy(&found), &name)?;
            let csv = read_capped(&partial_path, "the partial file")?;
            let rp = ResumePoint::read(spec, &csv, &name)?;
            let file = PartialFile::resume(path, rp.bytes)?;
            (file, rp.samples, rp.bytes == 0)
        } else {
            // The provenance first: a partial file never exists without it.
            AtomicFile::write_all(&partial_meta, &sweep_meta(spec, None))?;
            let file = PartialFile::create(path)?;
            (file, Vec::new(), true)
        };
        let mut err = None;
        if fresh && spec.range.0 == 0 {
            err = writeln!(file.writer(), "{}", csv_header(spec)).err();
        }
        let csv = SweepCsv {
            out: Out::Partial(file, partial_meta),
            path: path.to_path_buf(),
            meta: Some(meta),
            last_flush: Instant::now(),
            line: String::with_capacity(4096),
            err,
        };
        Ok((csv, samples))
    }

    fn writer(&mut self) -> &mut std::io::BufWriter<std::fs::File> {
        match &mut self.out {
            Out::Partial(f, _) => f.writer(),
            Out::Stream(f) => f.writer(),
        }
    }

    /// Appends a sample's rows; hands them to the OS every [`FLUSH_PERIOD`].
    pub fn push(&mut self, r: &SampleResult) {
        self.append(|line| push_sample_rows(r, line));
    }

    /// Appends the rows of sample `index` given as plain data (a shard's
    /// results), as [`SweepCsv::push`].
    pub fn push_plain<'a>(
        &mut self,
        index: u64,
        drawn: &[DrawnValue],
        runs: impl Iterator<Item = (ControllerKind, PlainOutcome<'a>)>,
    ) {
        self.append(|line| push_csv_rows(index, drawn, runs, line));
    }

    fn append(&mut self, fill: impl FnOnce(&mut String)) {
        if self.err.is_some() {
            return;
        }
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        fill(&mut line);
        let mut res = self.writer().write_all(line.as_bytes());
        self.line = line;
        if res.is_ok() && self.last_flush.elapsed() >= FLUSH_PERIOD {
            self.last_flush = Instant::now();
            res = self.writer().flush();
        }
        if let Err(e) = res {
            self.err = Some(e);
        }
    }

    fn io_error(&self, e: &std::io::Error) -> Error {
        Error::Io {
            path: self.path.display().to_string(),
            message: e.to_string(),
        }
    }

    /// Stops here: flushes the rows so far and keeps the partial file for a
    /// resume; returns its path (None for a stream).
    pub fn interrupt(mut self) -> Result<Option<PathBuf>> {
        let flushed = self.writer().flush();
        if let Some(e) = self.err.take().or(flushed.err()) {
            return Err(self.io_error(&e));
        }
        Ok(match &self.out {
            Out::Partial(f, _) => Some(f.partial().to_path_buf()),
            Out::Stream(_) => None,
        })
    }

    /// Completes the file: renames the partial file into place, writes
    /// `FILE.meta` (with `command`), removes the partial provenance.
    pub fn finish(mut self, spec: &SweepSpec, command: &str) -> Result<()> {
        if let Some(e) = self.err.take() {
            return Err(self.io_error(&e));
        }
        let meta = self.meta.take();
        match self.out {
            Out::Stream(f) => f.commit(),
            Out::Partial(f, partial_meta) => {
                let mut meta = meta.expect("a file output has a sidecar");
                meta.write_text(&sweep_meta(spec, Some(command)))?;
                f.finish()?;
                meta.commit()?;
                let _ = std::fs::remove_file(partial_meta);
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sweep::Dist;

    #[test]
    fn records_follow_rfc_4180_and_leave_out_an_unterminated_tail() {
        let text = "a,\"b,c\",\"say \"\"hi\"\"\"\n\"two\nlines\",x\ncut,her";
        let r = records(text);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].0, ["a", "b,c", "say \"hi\""]);
        assert_eq!(r[1].0, ["two\nlines", "x"]);
        assert_eq!(r[1].1, text.find("cut").unwrap());
    }

    /// A short sweep with a failing sample (k_x drawn negative) and its CSV.
    fn short_sweep() -> (SweepSpec, String) {
        let mut base = Scenario::paper_moving();
        base.path.duration = 0.2;
        base.path.hold = 0.05;
        let spec = SweepSpec {
            base,
            controllers: vec![ControllerKind::Pd, ControllerKind::Compliance],
            vary: vec![Vary {
                key: "soil.k_x".into(),
                dist: Dist::Choice(vec!["-1".into(), "900".into(), "1200".into()]),
                relative: false,
            }],
            samples: 6,
            seed: 4,
            range: (0, 6),
        };
        spec.validate().unwrap();
        let mut csv = csv_header(&spec) + "\n";
        let never = std::sync::atomic::AtomicBool::new(false);
        spec.run(1, &never, |r| push_sample_rows(&r, &mut csv));
        (spec, csv)
    }

    #[test]
    fn a_partial_csv_cut_anywhere_resumes_from_its_last_whole_sample() {
        let (spec, csv) = short_sweep();
        let whole = ResumePoint::read(&spec, csv.as_bytes(), "s").unwrap();
        assert_eq!(whole.samples.len(), 6);
        assert_eq!(whole.bytes as usize, csv.len());
        assert!(
            whole.samples.iter().any(|s| s.runs[0].is_err()),
            "a failed run is read back"
        );
        // Sample ends, as byte offsets: after the header, then every 2 rows.
        let ends: Vec<usize> = csv
            .match_indices('\n')
            .map(|(i, _)| i + 1)
            .enumerate()
            .filter(|(k, _)| k % 2 == 0)
            .map(|(_, e)| e)
            .collect();
        for cut in 0..=csv.len() {
            let rp = ResumePoint::read(&spec, &csv.as_bytes()[..cut], "s").unwrap();
            let complete = ends.iter().filter(|&&e| e <= cut).count();
            // The header alone is no sample; before it, nothing is kept.
            assert_eq!(rp.samples.len(), complete.saturating_sub(1), "cut {cut}");
            assert_eq!(rp.samples[..], whole.samples[..rp.samples.len()]);
            let kept = if complete == 0 { 0 } else { ends[complete - 1] };
            assert_eq!(rp.bytes as usize, kept, "cut {cut}");
        }
    }

    #[test]
    fn a_partial_csv_of_another_sweep_is_refused() {
        let (spec, csv) = short_sweep();
        let other = SweepSpec {
            seed: 5,
            ..spec.clone()
        };
        let e = ResumePoint::read(&other, csv.as_bytes(), "s.partial").unwrap_err();
        assert!(e.to_string().contains("drawn values"), "{e}");
        let e = check_same_sweep(&other, &sweep_meta(&spec, Some("x")), "m").unwrap_err();
        assert!(e.to_string().contains("meta.seed = 4"), "{e}");
        check_same_sweep(&spec, &sweep_meta(&spec, Some("any command")), "m").unwrap();
        let fewer = SweepSpec {
            controllers: vec![ControllerKind::Pd],
            ..spec.clone()
        };
        assert!(ResumePoint::read(&fewer, csv.as_bytes(), "s").is_err());
        let bad = csv.replacen("ok,", "ok,x", 1);
        assert!(ResumePoint::read(&spec, bad.as_bytes(), "s").is_err());
    }
}

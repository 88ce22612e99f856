//! Crash-safe output files.
//!
//! - [`AtomicFile`]: an output that appears whole or not at all, and never
//!   replaces the old file until the new one is complete. On Linux it is
//!   written to an unnamed file (`O_TMPFILE`) in the output's directory and
//!   linked into place at [`AtomicFile::commit`]: a process that is killed,
//!   even by SIGKILL, leaves nothing behind, because the kernel frees an
//!   unnamed file with its last descriptor. Where `O_TMPFILE` is not
//!   available (another OS, a file system without it), a hidden named
//!   temporary `.NAME.tmp.PID` is used and removed on drop.
//! - [`PartialFile`]: an output written in place under a visible
//!   `NAME.partial`, for the outputs that can be continued (a sweep's CSV)
//!   or recovered (an MCAP log) after a kill; renamed to `NAME` when done.
//! - [`check_distinct`]: two outputs that are the same file are refused
//!   before anything is written.
//!
//! Outputs that are not regular files (`/dev/stdout`, a FIFO, a terminal)
//! are written straight through. A symbolic link is written through: the
//! file it points to is replaced, the link is kept.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// An I/O error on the output `path`.
pub(crate) fn io_err(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Where an output's bytes go.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// A regular file (existing or not) at this path, symbolic links resolved.
    File(PathBuf),
    /// Not a regular file (a device, a FIFO, `/proc/self/fd/N`): written directly.
    Stream,
}

/// Follows `path` through symbolic links to the file an output replaces.
fn resolve(path: &Path) -> std::io::Result<Target> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        // `/dev/stdout` and friends are links into /proc whose targets
        // ("pipe:[42]") are not paths: write to them as streams.
        if p.starts_with("/proc") || p.starts_with("/dev/fd") {
            return Ok(Target::Stream);
        }
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            Ok(m) if m.is_dir() => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "is a directory, not a file",
                ));
            }
            Ok(m) if m.is_file() => return Ok(Target::File(p)),
            Ok(_) => return Ok(Target::Stream),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Target::File(p)),
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// Whether `path` is an output written straight through (`/dev/stdout`, a
/// FIFO, a device), which has no sidecars and no partial file.
pub fn is_stream(path: &Path) -> bool {
    matches!(resolve(path), Ok(Target::Stream))
}

/// The directory of a file path ("." for a bare name).
fn dir_of(p: &Path) -> &Path {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// `dir/.NAME.tmp.PID` (with `.K` for the K-th staged link of a commit).
fn hidden_temp(target: &Path, k: Option<usize>) -> PathBuf {
    let mut name = std::ffi::OsString::from(".");
    name.push(target.file_name().unwrap_or_default());
    name.push(format!(".tmp.{}", std::process::id()));
    if let Some(k) = k {
        name.push(format!(".{k}"));
    }
    dir_of(target).join(name)
}

/// Removes the hidden temporaries of `target` left by processes no longer
/// alive (a kill in the instant between a commit's link and its rename, or a
/// kill on a file system without unnamed files). Linux only (it asks /proc).
fn remove_stale_temps(target: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Some(name) = target.file_name().and_then(|n| n.to_str()) else {
        return;
    };
    let prefix = format!(".{name}.tmp.");
    let Ok(entries) = std::fs::read_dir(dir_of(target)) else {
        return;
    };
    for e in entries.flatten() {
        let fname = e.file_name();
        let Some(rest) = fname.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        let pid = rest.split('.').next().unwrap_or("");
        if !pid.is_empty()
            && pid.bytes().all(|b| b.is_ascii_digit())
            && !Path::new("/proc").join(pid).exists()
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// How an [`AtomicFile`] holds its bytes until commit.
#[derive(Debug)]
enum Holder {
    /// An unnamed file in the target's directory (Linux `O_TMPFILE`).
    Unnamed,
    /// A hidden named temporary, removed on drop.
    Named(PathBuf),
    /// Written straight to a stream.
    Stream,
}

/// An output file that appears complete at [`AtomicFile::commit`] or not at
/// all (see the module docs); dropped uncommitted, it leaves no trace and
/// the old file, if any, is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    /// The path the user gave (for messages).
    path: PathBuf,
    /// The file replaced at commit (the user's path, symbolic links resolved).
    target: PathBuf,
    holder: Holder,
    w: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Opens an output for `path`: checks that it can be written (its
    /// directory exists and is writable, it is not a directory) before
    /// anything is written, and keeps the old file's permissions.
    pub fn create(path: &Path) -> Result<Self> {
        let err = |e| io_err(path, e);
        let target = match resolve(path).map_err(err)? {
            Target::Stream => {
                let f = OpenOptions::new().write(true).open(path).map_err(err)?;
                return Ok(AtomicFile {
                    path: path.to_path_buf(),
                    target: path.to_path_buf(),
                    holder: Holder::Stream,
                    w: Some(BufWriter::new(f)),
                });
            }
            Target::File(t) => t,
        };
        let dir = dir_of(&target);
        if !dir.is_dir() {
            return Err(Error::Io {
                path: path.display().to_string(),
                message: format!("the directory {} does not exist", dir.display()),
            });
        }
        let perms = std::fs::metadata(&target).ok().map(|m| m.permissions());
        remove_stale_temps(&target);
        let (f, holder) = match open_unnamed(dir) {
            Some(f) => (f, Holder::Unnamed),
            None => {
                let tmp = hidden_temp(&target, None);
                let f = File::create(&tmp).map_err(err)?;
                (f, Holder::Named(tmp))
            }
        };
        if let Some(p) = perms {
            f.set_permissions(p).map_err(err)?;
        }
        Ok(AtomicFile {
            path: path.to_path_buf(),
            target,
            holder,
            w: Some(BufWriter::new(f)),
        })
    }

    /// The path the output was opened for.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The buffered writer of the output.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.w.as_mut().expect("writer present until commit")
    }

    /// Flushes, syncs and puts the file in place.
    pub fn commit(self) -> Result<()> {
        Self::commit_all(vec![self])
    }

    /// Commits several outputs together (a CSV and its `.meta` sidecar): all
    /// are flushed and synced, then staged under hidden names, then renamed
    /// into place, so an error before the renames leaves every old file as
    /// it was and no new one beside it.
    pub fn commit_all(mut files: Vec<AtomicFile>) -> Result<()> {
        let mut flushed = Vec::with_capacity(files.len());
        for f in &mut files {
            let w = f.w.take().expect("writer present until commit");
            let sync = !matches!(f.holder, Holder::Stream);
            flushed.push(flush_sync(w, sync, &f.path)?);
        }
        // Stage: the unnamed files get hidden names (the named ones have one).
        let mut staged: Vec<Option<PathBuf>> = Vec::with_capacity(files.len());
        let mut fail = None;
        for (k, (f, file)) in files.iter().zip(&flushed).enumerate() {
            match &f.holder {
                Holder::Stream => staged.push(None),
                Holder::Named(tmp) => staged.push(Some(tmp.clone())),
                Holder::Unnamed => {
                    let name = hidden_temp(&f.target, Some(k));
                    let _ = std::fs::remove_file(&name);
                    match crate::os::link_unnamed(raw_fd(file), &name) {
                        Ok(()) => staged.push(Some(name)),
                        Err(e) => {
                            fail = Some(io_err(&f.path, e));
                            break;
                        }
                    }
                }
            }
        }
        let mut result = match fail {
            Some(e) => Err(e),
            None => Ok(()),
        };
        for (f, s) in files.iter().zip(&staged) {
            if let (Ok(()), Some(s)) = (&result, s)
                && let Err(e) = std::fs::rename(s, &f.target)
            {
                result = Err(io_err(&f.path, e));
            }
        }
        // Whatever was staged and not renamed goes (named temporaries too).
        for s in staged.iter().flatten() {
            let _ = std::fs::remove_file(s);
        }
        for f in &mut files {
            f.holder = Holder::Stream; // nothing left for drop to remove
        }
        result
    }

    /// Appends `text`; an error names the output.
    pub fn write_text(&mut self, text: &str) -> Result<()> {
        let w = self.w.as_mut().expect("writer present until commit");
        w.write_all(text.as_bytes())
            .map_err(|e| io_err(&self.path, e))
    }

    /// Writes a whole text file atomically.
    pub fn write_all(path: &Path, text: &str) -> Result<()> {
        let mut f = Self::create(path)?;
        f.write_text(text)?;
        f.commit()
    }
}

/// Flushes `w` and, with `sync`, hands the file's bytes to the disk; the
/// file, or an error naming `path`.
fn flush_sync(w: BufWriter<File>, sync: bool, path: &Path) -> Result<File> {
    let f = w.into_inner().map_err(|e| io_err(path, e.into_error()))?;
    if sync {
        f.sync_all().map_err(|e| io_err(path, e))?;
    }
    Ok(f)
}

/// An unnamed file in `dir`, where the OS and the file system have them and
/// /proc can name it for the link at commit.
#[cfg(unix)]
fn open_unnamed(dir: &Path) -> Option<File> {
    use std::os::unix::fs::OpenOptionsExt;
    let flag = crate::os::O_TMPFILE?;
    let f = OpenOptions::new()
        .write(true)
        .mode(0o666)
        .custom_flags(flag)
        .open(dir)
        .ok()?;
    Path::new(&format!("/proc/self/fd/{}", raw_fd(&f)))
        .exists()
        .then_some(f)
}

/// Unnamed files are a Linux feature.
#[cfg(not(unix))]
fn open_unnamed(_dir: &Path) -> Option<File> {
    None
}

/// The descriptor number of `f`.
#[cfg(unix)]
fn raw_fd(f: &File) -> i32 {
    std::os::fd::AsRawFd::as_raw_fd(f)
}

/// No descriptors to link where there are no unnamed files.
#[cfg(not(unix))]
fn raw_fd(_f: &File) -> i32 {
    -1
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Holder::Named(tmp) = &self.holder {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// The regular file an output `path` names (symbolic links resolved), or an
/// error for a stream such as `/dev/stdout`.
fn file_target(path: &Path) -> Result<PathBuf> {
    match resolve(path).map_err(|e| io_err(path, e))? {
        Target::File(t) => Ok(t),
        Target::Stream => Err(Error::Io {
            path: path.display().to_string(),
            message: "not a regular file: this output is written to NAME.partial and \
                      renamed into place, so it needs a file path"
                .into(),
        }),
    }
}

/// `NAME.partial` beside `target`.
fn partial_of(target: &Path) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    target.with_file_name(name)
}

/// Writes an output and its `.meta` sidecar (`meta`) as one commit
/// ([`AtomicFile::commit_all`]): both paths are checked before `body`
/// writes, and a stream output (`/dev/stdout`) gets no sidecar.
pub fn write_with_meta(
    path: &Path,
    meta: &str,
    body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let mut files = vec![AtomicFile::create(path)?];
    if !is_stream(path) {
        files.push(AtomicFile::create(&super::meta_path(path))?);
    }
    body(files[0].writer()).map_err(|e| io_err(path, e))?;
    if let Some(m) = files.get_mut(1) {
        m.write_text(meta)?;
    }
    AtomicFile::commit_all(files)
}

/// `NAME.partial` beside `path`'s target (symbolic links resolved).
pub fn partial_path(path: &Path) -> Result<PathBuf> {
    Ok(partial_of(&file_target(path)?))
}

/// An output written in place under a visible `NAME.partial` and renamed
/// to `NAME` by [`PartialFile::finish`]: what a killed process leaves is the
/// partial file, complete up to its last [`PartialFile::flush`], for a
/// resume or a recovery. Dropped unfinished, the partial file stays unless
/// [`PartialFile::discard`] is called.
#[derive(Debug)]
pub struct PartialFile {
    path: PathBuf,
    target: PathBuf,
    partial: PathBuf,
    w: Option<BufWriter<File>>,
}

impl PartialFile {
    /// Creates (truncates) `NAME.partial` for the output `path`.
    pub fn create(path: &Path) -> Result<Self> {
        Self::open(path, None)
    }

    /// Opens the existing `NAME.partial` of `path`, cut to its first `keep`
    /// bytes, to append to it.
    pub fn resume(path: &Path, keep: u64) -> Result<Self> {
        Self::open(path, Some(keep))
    }

    fn open(path: &Path, keep: Option<u64>) -> Result<Self> {
        let target = file_target(path)?;
        let partial = partial_of(&target);
        let err = |e| io_err(&partial, e);
        let f = match keep {
            None => File::create(&partial).map_err(err)?,
            Some(n) => {
                let mut f = OpenOptions::new().write(true).open(&partial).map_err(err)?;
                f.set_len(n).map_err(err)?;
                std::io::Seek::seek(&mut f, std::io::SeekFrom::Start(n)).map_err(err)?;
                f
            }
        };
        Ok(PartialFile {
            path: path.to_path_buf(),
            target,
            partial,
            w: Some(BufWriter::new(f)),
        })
    }

    /// The partial file's path.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// The buffered writer of the partial file.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.w.as_mut().expect("writer present until finish")
    }

    /// Hands what is buffered to the OS, so a kill from now on keeps it.
    pub fn flush(&mut self) -> Result<()> {
        let w = self.w.as_mut().expect("writer present until finish");
        w.flush().map_err(|e| io_err(&self.partial, e))
    }

    /// Flushes, syncs and renames the partial file to the output's name.
    pub fn finish(self) -> Result<()> {
        self.into_atomic().commit()
    }

    /// The partial file as an output renamed to its name at
    /// [`AtomicFile::commit`], or with others at [`AtomicFile::commit_all`]
    /// (a run's log and CSV appear together); dropped uncommitted, the
    /// partial file goes.
    pub fn into_atomic(mut self) -> AtomicFile {
        AtomicFile {
            path: self.path.clone(),
            target: self.target.clone(),
            holder: Holder::Named(self.partial.clone()),
            w: self.w.take(),
        }
    }

    /// Removes the partial file (a run that failed: there is nothing to keep).
    pub fn discard(mut self) {
        self.w.take();
        let _ = std::fs::remove_file(&self.partial);
    }
}

/// Refuses outputs that would be the same file (after symbolic links and
/// `..`): each is (what names it, e.g. `--csv`, and the path).
pub fn check_distinct(outputs: &[(&str, &Path)]) -> Result<()> {
    let identity = |p: &Path| -> PathBuf {
        let t = match resolve(p) {
            Ok(Target::File(t)) => t,
            _ => p.to_path_buf(),
        };
        let dir = std::fs::canonicalize(dir_of(&t)).unwrap_or_else(|_| dir_of(&t).to_path_buf());
        dir.join(t.file_name().unwrap_or_default())
    };
    let ids: Vec<PathBuf> = outputs.iter().map(|(_, p)| identity(p)).collect();
    for i in 0..ids.len() {
        for j in 0..i {
            if ids[i] == ids[j] {
                return Err(Error::invalid(
                    outputs[i].0,
                    outputs[i].1.display().to_string(),
                    &format!(
                        "a file other than {} {} (both would write {})",
                        outputs[j].0,
                        outputs[j].1.display(),
                        ids[i].display()
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    /// A fresh directory under the system temp dir, removed on drop.
    struct Dir(PathBuf);
    impl Dir {
        fn new(tag: &str) -> Self {
            let p = std::env::temp_dir().join(format!("excav-file-{tag}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            Dir(p)
        }
        fn names(&self) -> Vec<String> {
            let mut v: Vec<String> = std::fs::read_dir(&self.0)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn an_uncommitted_file_leaves_the_old_one_and_no_trace() {
        let d = Dir::new("drop");
        let p = d.0.join("out.csv");
        std::fs::write(&p, "old\n").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.writer().write_all(b"new but unfinished\n").unwrap();
            f.writer().flush().unwrap();
            // Nothing visible while it is written, on Linux.
            if crate::os::O_TMPFILE.is_some() {
                assert_eq!(d.names(), ["out.csv"]);
            }
        }
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old\n");
        assert_eq!(d.names(), ["out.csv"]);
    }

    #[test]
    fn commit_replaces_the_file_and_keeps_its_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let d = Dir::new("commit");
        let p = d.0.join("out.csv");
        std::fs::write(&p, "old\n").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.writer().write_all(b"new\n").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(d.names(), ["out.csv"]);
    }

    #[test]
    fn a_symlinked_output_is_written_through() {
        let d = Dir::new("link");
        let real = d.0.join("real.csv");
        std::fs::write(&real, "old\n").unwrap();
        let link = d.0.join("link.csv");
        std::os::unix::fs::symlink("real.csv", &link).unwrap();
        AtomicFile::write_all(&link, "new\n").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new\n");
        // A dangling link makes its target.
        let dangling = d.0.join("dangling.csv");
        std::os::unix::fs::symlink("made.csv", &dangling).unwrap();
        AtomicFile::write_all(&dangling, "made\n").unwrap();
        assert_eq!(
            std::fs::read_to_string(d.0.join("made.csv")).unwrap(),
            "made\n"
        );
        assert_eq!(
            d.names(),
            ["dangling.csv", "link.csv", "made.csv", "real.csv"]
        );
    }

    #[test]
    fn commit_all_renames_together_or_not_at_all() {
        let d = Dir::new("all");
        let csv = d.0.join("a.csv");
        let meta = d.0.join("a.csv.meta");
        std::fs::write(&csv, "old csv\n").unwrap();
        std::fs::write(&meta, "old meta\n").unwrap();
        let mut a = AtomicFile::create(&csv).unwrap();
        let mut b = AtomicFile::create(&meta).unwrap();
        a.writer().write_all(b"new csv\n").unwrap();
        b.writer().write_all(b"new meta\n").unwrap();
        AtomicFile::commit_all(vec![a, b]).unwrap();
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "new csv\n");
        assert_eq!(std::fs::read_to_string(&meta).unwrap(), "new meta\n");
        assert_eq!(d.names(), ["a.csv", "a.csv.meta"]);
    }

    #[test]
    fn bad_outputs_are_refused_before_writing() {
        let d = Dir::new("bad");
        let e = AtomicFile::create(&d.0.join("no/such/dir/x.csv")).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        let e = AtomicFile::create(&d.0).unwrap_err();
        assert!(e.to_string().contains("directory"), "{e}");
        let a = d.0.join("x.csv");
        let b = d.0.join(".").join("x.csv");
        let e = check_distinct(&[("--csv", &a), ("--mcap", &b)]).unwrap_err();
        assert!(e.to_string().contains("--mcap"), "{e}");
        let link = d.0.join("l.csv");
        std::os::unix::fs::symlink("x.csv", &link).unwrap();
        assert!(check_distinct(&[("--csv", &a), ("--mcap", &link)]).is_err());
        check_distinct(&[("--csv", &a), ("--mcap", &d.0.join("x.mcap"))]).unwrap();
    }

    #[test]
    fn a_stream_output_is_written_directly() {
        // /dev/null is a character device: written through, nothing created.
        let mut f = AtomicFile::create(Path::new("/dev/null")).unwrap();
        f.writer().write_all(b"discarded\n").unwrap();
        f.commit().unwrap();
    }

    #[test]
    fn stale_temps_of_dead_processes_are_removed() {
        let d = Dir::new("stale");
        let p = d.0.join("out.csv");
        // PID 0 never names a process in /proc; PID 1 always does.
        std::fs::write(d.0.join(".out.csv.tmp.0.3"), "left by a kill").unwrap();
        std::fs::write(d.0.join(".out.csv.tmp.1"), "a live process's").unwrap();
        AtomicFile::write_all(&p, "x\n").unwrap();
        assert_eq!(d.names(), [".out.csv.tmp.1", "out.csv"]);
    }

    #[test]
    fn a_partial_file_resumes_and_finishes() {
        let d = Dir::new("partial");
        let p = d.0.join("s.csv");
        let mut f = PartialFile::create(&p).unwrap();
        f.writer().write_all(b"header\nrow 0\nrow 1 cut").unwrap();
        f.flush().unwrap();
        drop(f);
        assert_eq!(d.names(), ["s.csv.partial"]);
        let mut f = PartialFile::resume(&p, 13).unwrap();
        f.writer().write_all(b"row 1\n").unwrap();
        f.finish().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "header\nrow 0\nrow 1\n"
        );
        assert_eq!(d.names(), ["s.csv"]);
        let f = PartialFile::create(&p).unwrap();
        f.discard();
        assert_eq!(d.names(), ["s.csv"]);
    }
}

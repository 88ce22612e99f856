//! The two operating-system calls std does not offer, in one place: linking
//! an unnamed file into a directory (what makes outputs crash-safe,
//! [`crate::record::AtomicFile`]) and catching SIGINT/SIGTERM as a flag (what
//! lets the command-line tool stop cleanly). The design card allows no `libc`
//! crate, so each is a direct declaration of the C library's function; this
//! module holds every `unsafe` block of the crate outside the lane dispatch.
//!
//! Both are Linux-only (x86-64 and AArch64, where the flag values below
//! hold); elsewhere [`O_TMPFILE`] is `None`, [`link_unnamed`] reports
//! `Unsupported` and [`catch_interrupts`] does nothing, and the callers fall
//! back to named temporaries and the default signal action.

use std::sync::atomic::{AtomicBool, Ordering};

/// The `open` flag of an unnamed file in a directory (`O_TMPFILE`), where known.
#[cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]
pub const O_TMPFILE: Option<i32> = Some(0o20200000);
/// The `open` flag of an unnamed file in a directory (`O_TMPFILE`), where known.
#[cfg(not(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
)))]
pub const O_TMPFILE: Option<i32> = None;

/// Set by the SIGINT/SIGTERM handler of [`catch_interrupts`].
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// True once SIGINT or SIGTERM has arrived (after [`catch_interrupts`]).
pub fn interrupted() -> &'static AtomicBool {
    &INTERRUPTED
}

#[cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]
mod linux {
    use std::ffi::{CString, c_char, c_int};
    use std::os::unix::ffi::OsStrExt;
    use std::path::Path;

    const AT_FDCWD: c_int = -100;
    const AT_SYMLINK_FOLLOW: c_int = 0x400;
    const SIGINT: c_int = 2;
    const SIGTERM: c_int = 15;
    /// `SIG_DFL`, the default action, as a `sighandler_t`.
    const SIG_DFL: usize = 0;
    /// `SIG_IGN`, ignore the signal, as a `sighandler_t`.
    const SIG_IGN: usize = 1;

    // SAFETY: the declarations match the C library's (POSIX) prototypes on
    // Linux: linkat(int, const char *, int, const char *, int) -> int and
    // signal(int, sighandler_t) -> sighandler_t, a handler being a pointer.
    #[allow(unsafe_code)]
    unsafe extern "C" {
        fn linkat(
            olddirfd: c_int,
            oldpath: *const c_char,
            newdirfd: c_int,
            newpath: *const c_char,
            flags: c_int,
        ) -> c_int;
        fn signal(signum: c_int, handler: usize) -> usize;
    }

    pub fn link_unnamed(fd: i32, to: &Path) -> std::io::Result<()> {
        let from = CString::new(format!("/proc/self/fd/{fd}")).expect("no NUL in a number");
        let to = CString::new(to.as_os_str().as_bytes())
            .map_err(|_| std::io::Error::other("a path with a NUL byte"))?;
        #[allow(unsafe_code)]
        // SAFETY: both arguments are NUL-terminated strings owned by this
        // frame and alive for the whole call; linkat only reads them and
        // keeps no pointer. Errors come back as -1 with errno set.
        let r = unsafe {
            linkat(
                AT_FDCWD,
                from.as_ptr(),
                AT_FDCWD,
                to.as_ptr(),
                AT_SYMLINK_FOLLOW,
            )
        };
        if r == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }

    /// The handler: raise the flag, and restore the default action so that
    /// a second signal ends the process at once.
    extern "C" fn on_signal(sig: c_int) {
        super::INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
        #[allow(unsafe_code)]
        // SAFETY: signal() is async-signal-safe (POSIX lists it), and
        // SIG_DFL is a valid disposition for every signal.
        unsafe {
            signal(sig, SIG_DFL);
        }
    }

    pub fn catch_interrupts() {
        let handler = on_signal as extern "C" fn(c_int) as usize;
        for sig in [SIGINT, SIGTERM] {
            #[allow(unsafe_code)]
            // SAFETY: `handler` is an `extern "C" fn(c_int)` with the
            // signature signal() expects, valid for the whole program; it
            // only stores to an atomic and calls signal(), both
            // async-signal-safe.
            unsafe {
                // A signal ignored when we started (a background job, nohup)
                // stays ignored.
                if signal(sig, handler) == SIG_IGN {
                    signal(sig, SIG_IGN);
                }
            }
        }
    }
}

/// Links the unnamed file open as descriptor `fd` (made with [`O_TMPFILE`])
/// to the new name `to`, which must not exist.
pub fn link_unnamed(fd: i32, to: &std::path::Path) -> std::io::Result<()> {
    #[cfg(all(
        target_os = "linux",
        any(target_arch = "x86_64", target_arch = "aarch64")
    ))]
    return linux::link_unnamed(fd, to);
    #[cfg(not(all(
        target_os = "linux",
        any(target_arch = "x86_64", target_arch = "aarch64")
    )))]
    {
        let _ = (fd, to);
        Err(std::io::ErrorKind::Unsupported.into())
    }
}

/// Catches SIGINT and SIGTERM from now on: the first raises [`interrupted`]
/// (the caller polls it and stops cleanly), the second ends the process. A
/// signal that was ignored when the process started stays ignored.
/// For programs that own their signals (the CLI), never a library's caller.
pub fn catch_interrupts() {
    INTERRUPTED.store(false, Ordering::SeqCst);
    #[cfg(all(
        target_os = "linux",
        any(target_arch = "x86_64", target_arch = "aarch64")
    ))]
    linux::catch_interrupts();
}

//! The one error type of excav-core.

use std::fmt;

/// Everything that can go wrong in excav: bad input (caught once, at scenario
/// build time) or numerical breakdown during a run (which allocates nothing).
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A parameter value is outside what the model allows.
    InvalidParameter {
        /// Dotted key of the parameter, e.g. `soil.k_x`.
        key: String,
        /// The offending value as text.
        value: String,
        /// What is allowed, e.g. `a finite number > 0`.
        allowed: String,
    },
    /// A key that no scenario has.
    UnknownKey {
        /// The key as given.
        key: String,
        /// The nearest known key, if one is close.
        suggestion: Option<String>,
    },
    /// A line of a scenario file could not be read.
    Parse {
        /// Where the text came from (a path or `<text>`).
        source: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A point of the desired path cannot be reached by the arm (found before running).
    PathUnreachable {
        /// Path time of the first unreachable point, s.
        t: f64,
        /// Tip x of that point, m.
        x: f64,
        /// Tip y of that point, m.
        y: f64,
        /// Bucket absolute angle, rad.
        phi: f64,
    },
    /// The plant step is too coarse for the stiffest soil–arm mode (checked before running).
    UnstableTimeStep {
        /// Plant step dt/substeps that was requested, s.
        h: f64,
        /// Which mode limits it, e.g. `soil y (B/m_eff = 1429 1/s)`.
        mode: String,
        /// The smallest number of plant substeps per control period that is stable.
        stable_substeps: u32,
    },
    /// The state stopped being finite or bounded during a run.
    Diverged {
        /// Simulated time, s.
        t: f64,
        /// Control step index.
        step: u64,
    },
    /// The commanded tip point left the workspace during a run (compliance accommodation).
    Unreachable {
        /// Simulated time, s.
        t: f64,
        /// Control step index.
        step: u64,
        /// Commanded tip x, m.
        x: f64,
        /// Commanded tip y, m.
        y: f64,
    },
    /// A file could not be read or written.
    Io {
        /// The file path.
        path: String,
        /// The system's message.
        message: String,
    },
}

/// The longest echo of a user's value in an error message, in characters.
pub const ECHO_CHARS: usize = 60;

/// `s` cut to [`ECHO_CHARS`] characters, with `…` and the full length when
/// cut: how every error echoes a value the user gave, so a huge value is not
/// repeated in full.
pub fn cut(s: &str) -> String {
    match s.char_indices().nth(ECHO_CHARS) {
        None => s.to_owned(),
        Some((end, _)) => format!("{}… ({} chars)", &s[..end], s.chars().count()),
    }
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`]; the value is [`cut`].
    pub fn invalid(key: &str, value: impl fmt::Display, allowed: &str) -> Self {
        Error::InvalidParameter {
            key: cut(key),
            value: cut(&value.to_string()),
            allowed: allowed.to_owned(),
        }
    }

    /// The run status word of docs/conventions.md ("Metrics of a run"): `diverged`,
    /// `unreachable`, `invalid` (a parameter out of range) or `error`.
    pub fn status(&self) -> &'static str {
        match self {
            Error::Diverged { .. } => "diverged",
            Error::Unreachable { .. } | Error::PathUnreachable { .. } => "unreachable",
            Error::InvalidParameter { .. }
            | Error::UnknownKey { .. }
            | Error::Parse { .. }
            | Error::UnstableTimeStep { .. } => "invalid",
            Error::Io { .. } => "error",
        }
    }

    /// True for failures of a simulation (as opposed to bad input).
    pub fn is_simulation_failure(&self) -> bool {
        matches!(self, Error::Diverged { .. } | Error::Unreachable { .. })
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidParameter {
                key,
                value,
                allowed,
            } => write!(f, "invalid value {value:?} for {key}: allowed is {allowed}"),
            Error::UnknownKey { key, suggestion } => {
                write!(f, "unknown key {key:?}")?;
                match suggestion {
                    Some(s) => write!(f, " (did you mean {s:?}?)"),
                    None => write!(f, " (`excav scenario show paper-moving` lists every key)"),
                }
            }
            Error::Parse {
                source,
                line,
                message,
            } => write!(f, "{source}:{line}: {message}"),
            Error::PathUnreachable { t, x, y, phi } => write!(
                f,
                "desired path unreachable at t = {t:.3} s: tip ({x:.4}, {y:.4}) m with bucket angle {:.2} deg is outside the arm's workspace",
                phi.to_degrees()
            ),
            Error::UnstableTimeStep {
                h,
                mode,
                stable_substeps,
            } => write!(
                f,
                "plant step {h:e} s is unstable for RK4 against the stiffest soil-arm mode, {mode}: \
                 use sim.substeps = {stable_substeps} (or more), or sim.substeps = auto"
            ),
            Error::Diverged { t, step } => {
                write!(
                    f,
                    "simulation diverged at t = {t:.4} s (control step {step})"
                )
            }
            Error::Unreachable { t, step, x, y } => write!(
                f,
                "commanded tip ({x:.4}, {y:.4}) m unreachable at t = {t:.4} s (control step {step})"
            ),
            Error::Io { path, message } => write!(f, "{path}: {message}"),
        }
    }
}

impl std::error::Error for Error {}

/// Result with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

//! The library's one error type. It names nothing else in the crate: each
//! variant carries the data its message needs.

use std::path::PathBuf;

/// Everything that can go wrong, with the data to say where.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scenario is not valid TOML or does not match the schema (unknown
    /// key, wrong type). `message` carries toml's line, column and excerpt.
    #[error("{file}: {message}")]
    ScenarioSyntax { file: String, message: String },

    /// The scenario parses but describes something impossible.
    #[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    ScenarioInvalid {
        file: String,
        /// 1-based line of the offending entry, where known.
        line: Option<usize>,
        message: String,
    },

    /// `--scenario` names neither a file nor a built-in scenario.
    #[error("no scenario file or built-in scenario named `{name}` (built-ins: {list})", list = builtins.join(", "))]
    UnknownScenario {
        name: String,
        /// The names that would have been accepted.
        builtins: &'static [&'static str],
    },

    /// A valid request this build cannot serve yet or in this combination.
    #[error("{0}")]
    Unsupported(String),

    /// The output directory holds what an earlier run wrote; refused so the
    /// two are not mixed (`--force` replaces them).
    #[error("{} already holds output of an earlier run ({}); pass --force to replace it, or choose another --out", dir.display(), names.join(", "))]
    OutputExists { dir: PathBuf, names: Vec<String> },

    /// The output directory is being written by a run that is still going.
    #[error("{} is being written by a running stereoservo (process {process}): wait for it to end, or choose another --out", dir.display())]
    OutputInUse { dir: PathBuf, process: u32 },

    /// The output directory holds what a killed run left: its lock (and
    /// its `.partial` outputs).
    #[error("{} holds an interrupted run ({}): --force replaces it, stereoservo recover {} keeps what it wrote", dir.display(), match (process, started) {
        (Some(p), Some(s)) => format!("process {p}, started {s}"),
        (Some(p), None) => format!("process {p}"),
        _ => "its lock unreadable".to_string(),
    }, dir.display())]
    InterruptedRun {
        dir: PathBuf,
        process: Option<u32>,
        started: Option<String>,
    },

    /// `sweep --resume` into a directory whose sweep was started with
    /// other arguments: what differs, each in a few words.
    #[error("{} holds another sweep ({}): resume it with the arguments it was started with, or pass --force to replace it", dir.display(), differences.join("; "))]
    SweepDiffers { dir: PathBuf, differences: Vec<String> },

    /// No GPU adapter, or the GPU failed (device lost, out of memory).
    #[error("{0}")]
    Gpu(String),

    /// A NaN or infinity appeared in the simulation state.
    #[error("{robot} at t = {t:.4} s: {quantity} is not finite ({value:?})")]
    NonFinite {
        robot: String,
        t: f64,
        quantity: &'static str,
        value: Vec<f64>,
    },

    /// A control law gave no usable command (a non-finite torque or rate,
    /// or it panicked).
    #[error("{robot} at t = {t:.4} s: {what} (law `{law}`)")]
    LawFailed {
        robot: String,
        t: f64,
        law: String,
        what: String,
    },

    /// The run was stopped (Ctrl-C) at simulated time `t`.
    #[error("interrupted at t = {t:.3} s; the outputs hold everything up to then")]
    Interrupted { t: f64 },

    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// Process exit code: 2 for bad input, 1 for a runtime failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::ScenarioSyntax { .. }
            | Error::ScenarioInvalid { .. }
            | Error::UnknownScenario { .. }
            | Error::Unsupported(_)
            | Error::OutputExists { .. }
            | Error::SweepDiffers { .. }
            | Error::OutputInUse { .. }
            | Error::InterruptedRun { .. } => 2,
            Error::Gpu(_)
            | Error::NonFinite { .. }
            | Error::LawFailed { .. }
            | Error::Interrupted { .. }
            | Error::Io { .. } => 1,
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

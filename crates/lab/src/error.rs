//! The error type of the application layer.

use std::path::PathBuf;

/// What settings, sessions, reports and experiments can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// From `rfx-core`.
    #[error(transparent)]
    Core(#[from] rfx_core::Error),
    /// From `rfx-sim`.
    #[error(transparent)]
    Sim(#[from] rfx_sim::Error),
    /// Settings that could not be read: bad syntax, an unknown key, a value out of range.
    #[error("config: {0}")]
    Config(String),
    /// A setting of the wrong type (a string or a fraction where a count is expected, say);
    /// apart from [`Error::Config`] so that Python can raise it as a `TypeError`.
    #[error("config: {0}")]
    ConfigType(String),
    /// A settings file that could not be read (missing, a directory, no permission).
    #[error("config file {}: {source}", path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An output path that cannot be written (checked before a run starts), or writing it
    /// failed.
    #[error("{what} {}: {reason}", path.display())]
    Output {
        /// Which output (`"--out"`, `"metrics file"`).
        what: &'static str,
        /// The path.
        path: PathBuf,
        /// What is wrong, with the operating system's error, and what is expected.
        reason: String,
    },
    /// A run that stopped with an error (its own, or its log's) after producing `result`:
    /// the episodes it finished and the log, so that a front end can still write them.
    #[error("{}", stopped(error, log_error))]
    Stopped {
        /// Why the run stopped (or, if it finished, why its log could not be).
        error: Box<Error>,
        /// The log's own failure when the run also failed.
        log_error: Option<Box<Error>>,
        /// What the run produced.
        result: Box<crate::run_result::RunResult>,
    },
    /// Writing output failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

fn stopped(error: &Error, log_error: &Option<Box<Error>>) -> String {
    match log_error {
        Some(l) => format!("{error}; and the run log could not be finished: {l}"),
        None => error.to_string(),
    }
}

impl Error {
    /// The error that caused this one: for [`Error::Stopped`] the run's own.
    pub fn cause(&self) -> &Error {
        match self {
            Error::Stopped { error, .. } => error.cause(),
            e => e,
        }
    }

    /// An I/O error on `path`.
    pub fn file(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::File {
            path: path.into(),
            source,
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

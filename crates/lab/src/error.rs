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
    /// Writing output failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

impl Error {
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

//! The error type of the `rfx` facade and CLI.

/// What the CLI and the facade's helpers can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// From `rfx-core`.
    #[error(transparent)]
    Core(#[from] rfx_core::Error),
    /// From `rfx-sim`.
    #[error(transparent)]
    Sim(#[from] rfx_sim::Error),
    /// A configuration file could not be read as explorer settings.
    #[error("config: {0}")]
    Config(String),
    /// Writing output failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

//! The error type of `rfx-core`.

/// Everything that can go wrong in `rfx-core`, with the data needed to say what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A slice or batch had the wrong number of values.
    #[error("{what}: expected {expected} values, got {got}")]
    Dimension {
        /// What was being checked (for example `"action"`).
        what: &'static str,
        /// The number of values required.
        expected: usize,
        /// The number of values received.
        got: usize,
    },
    /// A value was NaN or infinite where a finite number is required.
    #[error("{what}: value {value} at index {index} is not finite")]
    NonFinite {
        /// What was being checked.
        what: &'static str,
        /// Position of the offending value.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// An option or parameter outside its valid range.
    #[error("invalid {name} = {value}: expected {expected}")]
    InvalidOption {
        /// The option's name, as the user wrote it.
        name: String,
        /// The value received, formatted.
        value: String,
        /// A description of the valid values.
        expected: String,
    },
    /// A name (environment, policy, strategy, ...) that is not one of the known choices.
    #[error("unknown {kind} '{name}'; valid choices: {}", .valid.join(", "))]
    UnknownName {
        /// The kind of thing named (for example `"policy"`).
        kind: &'static str,
        /// The name received.
        name: String,
        /// Every valid name.
        valid: Vec<String>,
    },
    /// `step` was called after the episode ended.
    #[error("the episode of '{system}' has terminated; call reset before stepping again")]
    EpisodeTerminated {
        /// The system's name.
        system: String,
    },
    /// A model or estimator was given no data.
    #[error("{what}: no data; at least one row is required")]
    EmptyData {
        /// What was empty.
        what: &'static str,
    },
    /// A model was queried before it was fitted.
    #[error("model '{model}' has not been fitted; call fit first")]
    NotFitted {
        /// The model's name.
        model: &'static str,
    },
    /// A kernel matrix stayed non-positive-definite after the largest allowed jitter.
    #[error(
        "{what}: the kernel matrix is not positive definite even with jitter {jitter:e}; \
         check for duplicated inputs with conflicting targets or a lengthscale near zero"
    )]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// The largest jitter tried.
        jitter: f64,
    },
    /// A numerical computation produced a non-finite or otherwise unusable result.
    #[error("{what}: {reason}")]
    Numerical {
        /// Which computation.
        what: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// A planner, controller or policy search found no usable answer: a candidate scored
    /// NaN, the QP solver stopped without a solution, or no round ran.
    #[error("{planner}: {reason}")]
    Plan {
        /// Which planner or solver.
        planner: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// A task's reward function (one a user wrote, in Python say) failed or returned
    /// something other than one finite reward per row.
    #[error("task '{task}': {reason}")]
    Task {
        /// The task's name.
        task: String,
        /// What went wrong.
        reason: String,
    },
    /// A system implementation failed for a reason of its own (a physics engine, a Python
    /// environment); the original error is kept as the source.
    #[error("system '{system}' failed: {source}")]
    System {
        /// The system's name.
        system: String,
        /// The implementation's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// A run log could not be created, written or read.
    #[error("run log {path}: {problem}: {detail}")]
    Log {
        /// The file.
        path: String,
        /// What kind of failure.
        problem: LogProblem,
        /// Details (the underlying error, what was expected).
        detail: String,
    },
    /// A size the user set needs more memory than this machine has, overflows 64 bits, or
    /// its allocation failed; see [`crate::memory`].
    #[error("{}", memory_message(setting, *bytes, *available))]
    Memory {
        /// The settings and their values, e.g.
        /// `episodes × steps = 1000000000 × 200 = 200000000000 transitions`.
        setting: String,
        /// The bytes needed in all; `None` when the size overflows 64 bits.
        bytes: Option<u64>,
        /// The machine's memory in bytes, when known.
        available: Option<u64>,
    },
    /// A run was stopped by its caller (an event handler asked to stop, or Ctrl-C).
    #[error("the run was interrupted: {reason}")]
    Interrupted {
        /// Why.
        reason: String,
    },
}

/// What went wrong with a run log; see [`Error::Log`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum LogProblem {
    /// The file (or its `.part`) could not be created: missing directory, no permission, or a
    /// log already there.
    Create,
    /// The file could not be read (missing, no permission).
    Read,
    /// Writing failed during the run (a full disk, say); what was flushed stays readable.
    Write,
    /// The file is not an MCAP file (wrong magic bytes).
    NotMcap,
    /// The file ends early (a crashed or running writer); open it with recovery to read
    /// every complete chunk.
    Truncated,
    /// A record is damaged, or a message is not what its channel's schema says.
    Corrupt,
    /// The file was written by a newer rfx whose log schema this version does not know.
    NewerSchema,
}

impl std::fmt::Display for LogProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LogProblem::Create => "cannot create",
            LogProblem::Read => "cannot read",
            LogProblem::Write => "write failed",
            LogProblem::NotMcap => "not an MCAP file",
            LogProblem::Truncated => "truncated",
            LogProblem::Corrupt => "corrupt",
            LogProblem::NewerSchema => "newer schema version",
        })
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `bytes` in binary units with three significant digits (`14.9 TiB`).
pub fn format_bytes(bytes: u64) -> String {
    const UNITS: [&str; 6] = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    if bytes < 1024 {
        return format!("{bytes} B");
    }
    let mut value = bytes as f64;
    let mut unit = "B";
    for u in UNITS {
        if value < 1024.0 {
            break;
        }
        value /= 1024.0;
        unit = u;
    }
    format!("{value:.1} {unit}")
}

/// The message of [`Error::Memory`]: what the settings need, and what this machine has.
pub(crate) fn memory_message(setting: &str, bytes: Option<u64>, available: Option<u64>) -> String {
    let needed = match bytes {
        Some(b) => format!("{setting} would need {} of memory", format_bytes(b)),
        None => format!("{setting} would need more than 16 EiB of memory (the size overflows)"),
    };
    match (bytes, available) {
        (Some(b), Some(a)) if b <= a => format!(
            "{needed}; its allocation failed (this machine has {})",
            format_bytes(a)
        ),
        (_, Some(a)) => format!("{needed}; this machine has {}", format_bytes(a)),
        (_, None) => format!("{needed}; the allocation failed"),
    }
}

impl Error {
    /// Builds an [`Error::InvalidOption`].
    pub fn invalid(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        Error::InvalidOption {
            name: name.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }

    /// The error of a nested setting as seen from its parent: an [`Error::InvalidOption`]'s
    /// name gains `prefix.` (`horizon` of the planner `icem` becomes `icem.horizon`), so that
    /// each `validate` names its own fields and the caller adds where they sit.
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Error::InvalidOption {
                name,
                value,
                expected,
            } => Error::InvalidOption {
                name: format!("{prefix}.{name}"),
                value,
                expected,
            },
            other => other,
        }
    }

    /// Builds an [`Error::UnknownName`] from the valid choices.
    pub fn unknown(kind: &'static str, name: &str, valid: &[&str]) -> Self {
        Error::UnknownName {
            kind,
            name: name.to_string(),
            valid: valid.iter().map(|s| s.to_string()).collect(),
        }
    }
}

/// Checks that `values` has `expected` entries, all finite.
pub fn check_finite(what: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::Dimension {
            what,
            expected,
            got: values.len(),
        });
    }
    check_all_finite(what, values)
}

/// Checks that every value is finite, whatever their number.
pub fn check_all_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

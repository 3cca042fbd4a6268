//! The error type of `rfx-sim`.

/// Everything that can go wrong building or running a simulator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A physical parameter or option outside its valid range.
    #[error("invalid {name} = {value}: expected {expected}")]
    InvalidParameter {
        /// The parameter's name.
        name: String,
        /// The value received, formatted.
        value: String,
        /// A description of the valid values.
        expected: String,
    },
    /// The physics engine refused to build the world (a joint or body could not be created).
    #[error("physics engine: {0}")]
    Physics(String),
    /// An error of `rfx-core` (shapes, names, termination).
    #[error(transparent)]
    Core(#[from] rfx_core::Error),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn invalid(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            name: name.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "a finite number > 0"))
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "a finite number >= 0"))
    }
}

/// Checks the options every built-in system shares: its parameter randomisation (`slider`:
/// whether the system has a cart, whose parameters it may randomise), observation noise on
/// `observation_dim` values, the disturbance bound and the rapier sub-steps (1 to 1000).
pub(crate) fn check_shared_options(
    randomization: &crate::randomize::Randomization,
    slider: bool,
    noise: Option<&crate::noise::ObservationNoise>,
    observation_dim: usize,
    disturbance_bound: f64,
    substeps: usize,
) -> Result<()> {
    randomization.validate(slider)?;
    if let Some(noise) = noise {
        noise.validate(observation_dim)?;
    }
    non_negative("disturbance_bound", disturbance_bound)?;
    if substeps == 0 || substeps > 1000 {
        return Err(Error::invalid("substeps", substeps, "1 to 1000"));
    }
    Ok(())
}

/// Wraps a simulator error raised while stepping into the core error every `System` returns.
pub(crate) fn into_core(system: &str, e: Error) -> rfx_core::Error {
    match e {
        Error::Core(inner) => inner,
        other => rfx_core::Error::System {
            system: system.to_string(),
            source: Box::new(other),
        },
    }
}

//! The crate's error type. `InvalidInput` becomes a Python `ValueError`;
//! the numerical failures become subclasses of `railvib.RailvibError`.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum RailvibError {
    /// A parameter is outside its valid range.
    #[error("{parameter} = {value}: {requirement}")]
    InvalidInput {
        parameter: String,
        value: String,
        requirement: String,
    },
    /// A linear system could not be factorised (singular or not positive definite).
    #[error("singular system: {0}")]
    Singular(String),
    /// An iteration (Newton, root search) did not converge.
    #[error("no convergence: {0}")]
    NoConvergence(String),
    /// The operating system refused a resource (threads).
    #[error("system: {0}")]
    System(String),
}

pub type Result<T> = std::result::Result<T, RailvibError>;

impl RailvibError {
    /// Build an `InvalidInput` error naming the parameter, its value and the valid range.
    pub fn invalid(parameter: &str, value: impl std::fmt::Display, requirement: &str) -> Self {
        RailvibError::InvalidInput {
            parameter: parameter.to_string(),
            value: value.to_string(),
            requirement: requirement.to_string(),
        }
    }
}

/// Check that `value` is finite and strictly positive.
pub fn require_positive(parameter: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(RailvibError::invalid(parameter, value, "must be finite and > 0"))
    }
}

/// Check that `value` is finite and >= 0.
pub fn require_non_negative(parameter: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(RailvibError::invalid(parameter, value, "must be finite and >= 0"))
    }
}

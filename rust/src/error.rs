//! The crate's error type. `InvalidInput` becomes a Python `ValueError`;
//! the numerical failures become subclasses of `railvib.RailvibError`; a
//! refused allocation a `MemoryError`; a failed thread a `RuntimeError`
//! (see [`RailvibError::python_kind`]).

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
    /// The operating system refused a resource (threads), or a worker
    /// thread stopped or panicked: says what failed.
    #[error("system: {0}")]
    System(String),
    /// A buffer too large to allocate: the quantity and the bytes requested
    /// (`None` when the byte count itself overflows).
    #[error("{}", out_of_memory_message(.quantity, .bytes))]
    OutOfMemory { quantity: String, bytes: Option<usize> },
}

fn out_of_memory_message(quantity: &str, bytes: &Option<usize>) -> String {
    match bytes {
        Some(b) => format!(
            "out of memory: {quantity} needs {b} bytes ({:.3} GB), more than can be allocated; reduce the problem size",
            *b as f64 / 1e9
        ),
        None => format!("out of memory: {quantity} needs more than {} bytes (the size overflows); reduce the problem size", usize::MAX),
    }
}

/// The Python exception an error becomes (the mapping of `crate::py`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PythonKind {
    ValueError,
    SingularMatrixError,
    ConvergenceError,
    RuntimeError,
    MemoryError,
}

pub type Result<T> = std::result::Result<T, RailvibError>;

impl RailvibError {
    /// The Python exception this error is raised as.
    pub fn python_kind(&self) -> PythonKind {
        match self {
            RailvibError::InvalidInput { .. } => PythonKind::ValueError,
            RailvibError::Singular(_) => PythonKind::SingularMatrixError,
            RailvibError::NoConvergence(_) => PythonKind::ConvergenceError,
            RailvibError::System(_) => PythonKind::RuntimeError,
            RailvibError::OutOfMemory { .. } => PythonKind::MemoryError,
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_error_maps_to_its_python_exception() {
        assert_eq!(RailvibError::invalid("x", 1, "must be > 2").python_kind(), PythonKind::ValueError);
        assert_eq!(RailvibError::Singular("k".into()).python_kind(), PythonKind::SingularMatrixError);
        assert_eq!(RailvibError::NoConvergence("newton".into()).python_kind(), PythonKind::ConvergenceError);
        let thread = RailvibError::System("could not start the look-ahead thread: refused".into());
        assert_eq!(thread.python_kind(), PythonKind::RuntimeError);
        assert!(thread.to_string().contains("look-ahead thread"), "{thread}");
        let oom = RailvibError::OutOfMemory { quantity: "record buffer".into(), bytes: Some(48_000_000_000) };
        assert_eq!(oom.python_kind(), PythonKind::MemoryError);
        assert!(oom.to_string().contains("record buffer") && oom.to_string().contains("48000000000 bytes"), "{oom}");
    }
}

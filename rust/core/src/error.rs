//! The one error type of the numeric core. Every fallible entry point returns
//! `Result<_, CoreError>`; the bindings map each variant to a Python exception
//! class of `rad_wrappers.error`. Messages name the argument and the fix.

use thiserror::Error;

/// Errors of the numeric core. Each variant carries the argument's name so the
/// message can say which argument was wrong and how to fix it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    /// A numeric argument outside its domain (negative or NaN eps, k < 1, …).
    #[error("invalid value for `{arg}`: {reason}")]
    InvalidValue { arg: &'static str, reason: String },

    /// An array whose shape does not match what the call needs.
    #[error("wrong shape for `{arg}`: expected {expected}, got {got}")]
    Shape {
        arg: &'static str,
        expected: String,
        got: String,
    },

    /// A name that is not one of the accepted choices (norm, mode, …).
    #[error("unknown {arg} `{got}`: choose one of {choices}")]
    UnknownChoice {
        arg: &'static str,
        got: String,
        choices: &'static str,
    },

    /// An observation lying outside the bounds its neighbourhood is clipped to.
    #[error("`{arg}` lies outside the observation space bounds at row {row}, feature {feature} (value {value}, bounds [{low}, {high}]): pass observations from the space the sampler was built for")]
    OutOfBounds {
        arg: &'static str,
        row: usize,
        feature: usize,
        value: f64,
        low: f64,
        high: f64,
    },
}

impl CoreError {
    /// Shorthand for [`CoreError::InvalidValue`].
    pub fn invalid(arg: &'static str, reason: impl Into<String>) -> Self {
        CoreError::InvalidValue {
            arg,
            reason: reason.into(),
        }
    }

    /// Shorthand for [`CoreError::Shape`].
    pub fn shape(arg: &'static str, expected: impl Into<String>, got: impl Into<String>) -> Self {
        CoreError::Shape {
            arg,
            expected: expected.into(),
            got: got.into(),
        }
    }
}

/// Result alias of the core.
pub type CoreResult<T> = Result<T, CoreError>;

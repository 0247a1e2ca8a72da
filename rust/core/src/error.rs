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

    /// An array of a dtype the call cannot take (`got` describes it, `expected` lists the dtypes).
    #[error("wrong dtype for `{arg}`: got {got}; pass {expected}")]
    Dtype {
        arg: &'static str,
        expected: String,
        got: String,
    },

    /// A bug inside the core (a panic caught at the boundary, a lock poisoned by one), not a bad
    /// argument: there is nothing the caller can fix but report it.
    #[error("internal error in the Rust core: {what}; please report it")]
    Internal { what: String },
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

impl CoreError {
    /// Shorthand for [`CoreError::Dtype`].
    pub fn dtype(arg: &'static str, expected: impl Into<String>, got: impl Into<String>) -> Self {
        CoreError::Dtype {
            arg,
            expected: expected.into(),
            got: got.into(),
        }
    }

    /// Shorthand for [`CoreError::Internal`].
    pub fn internal(what: impl Into<String>) -> Self {
        CoreError::Internal { what: what.into() }
    }

    /// The argument at fault; `None` for an internal error, which no argument caused.
    pub fn arg(&self) -> Option<&'static str> {
        match self {
            CoreError::InvalidValue { arg, .. }
            | CoreError::Shape { arg, .. }
            | CoreError::UnknownChoice { arg, .. }
            | CoreError::OutOfBounds { arg, .. }
            | CoreError::Dtype { arg, .. } => Some(arg),
            CoreError::Internal { .. } => None,
        }
    }
}

/// The most values one call may allocate for its output or scratch (2^31: 16 GiB of float64,
/// 2 GiB of uint8). Every allocation sized by a caller's arguments (`k · N · D` samples,
/// `max_sequences · n` forced actions, ...) is checked against it before allocating, so a
/// mistaken argument gives an [`CoreError::InvalidValue`] naming it and the size instead of
/// aborting the process on a failed allocation. A fixed constant, not an env var: the same
/// call must fail or succeed on every machine.
pub const MAX_ELEMENTS: usize = 1 << 31;

/// A byte count in a human unit (`352 GB`), for size messages.
fn human_bytes(bytes: f64) -> String {
    const UNITS: [&str; 6] = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = bytes;
    let mut unit = 0;
    while v >= 1000.0 && unit + 1 < UNITS.len() {
        v /= 1000.0;
        unit += 1;
    }
    if unit + 1 == UNITS.len() && v >= 1000.0 {
        return format!("{bytes:.1e} B");
    }
    format!("{v:.0} {}", UNITS[unit])
}

/// The product of `factors` (named by `what`, e.g. `"k * N * D"`) as an element count of
/// `elem_bytes` bytes each, if it is at most [`MAX_ELEMENTS`]; else an
/// [`CoreError::InvalidValue`] on `arg` that names the product, its size and the limit.
/// Computed with checked arithmetic, so no product overflows.
pub fn checked_size(arg: &'static str, what: &str, factors: &[usize], elem_bytes: usize) -> CoreResult<usize> {
    let exact = factors.iter().try_fold(1usize, |acc, &f| acc.checked_mul(f));
    match exact {
        Some(n) if n <= MAX_ELEMENTS => Ok(n),
        _ => {
            let approx: f64 = factors.iter().map(|&f| f as f64).product();
            let values = factors.iter().map(|f| f.to_string()).collect::<Vec<_>>().join(" * ");
            Err(CoreError::invalid(
                arg,
                format!(
                    "{what} = {values} = {approx:.2e} values ({}) exceeds the limit of 2^31 = {MAX_ELEMENTS} values per call: pass a smaller `{arg}`",
                    human_bytes(approx * elem_bytes as f64)
                ),
            ))
        }
    }
}

/// Result alias of the core.
pub type CoreResult<T> = Result<T, CoreError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_names_its_argument_and_says_what_to_do() {
        let all = [
            CoreError::invalid("k", "it is 0"),
            CoreError::shape("obs", "[N, 3]", "[2, 4]"),
            CoreError::UnknownChoice { arg: "norm", got: "l1".into(), choices: "'linf', 'l2'" },
            CoreError::OutOfBounds { arg: "obs", row: 1, feature: 2, value: 3.0, low: -1.0, high: 1.0 },
            CoreError::dtype("obs", "float32, float64 or uint8", "int32"),
            CoreError::internal("the sampler's lock is poisoned"),
        ];
        let args: Vec<Option<&str>> = all.iter().map(CoreError::arg).collect();
        assert_eq!(args, vec![Some("k"), Some("obs"), Some("norm"), Some("obs"), Some("obs"), None]);
        for e in &all {
            let msg = e.to_string();
            if let Some(arg) = e.arg() {
                assert!(msg.contains(&format!("`{arg}`")) || msg.contains(arg), "{msg}");
            }
        }
        assert!(all[4].to_string().contains("int32") && all[4].to_string().contains("float32"));
        assert!(all[5].to_string().contains("please report"));
    }

    #[test]
    fn sizes_are_checked_without_overflow() {
        assert_eq!(checked_size("k", "k * D", &[10, 3], 8), Ok(30));
        assert_eq!(checked_size("k", "k * D", &[], 8), Ok(1));
        let e = checked_size("k", "k * N * D", &[1_000_000_000, 4, 11], 8).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("`k`") && e.contains("4.40e10") && e.contains("352 GB"), "{e}");
        // A product past usize::MAX is refused, not wrapped.
        let huge = checked_size("k", "k * D", &[1 << 62, 1 << 62], 8);
        assert!(matches!(huge, Err(CoreError::InvalidValue { arg: "k", .. })), "{huge:?}");
        assert!(checked_size("n", "n", &[MAX_ELEMENTS], 1).is_ok());
        assert!(checked_size("n", "n", &[MAX_ELEMENTS + 1], 1).is_err());
    }
}

//! The twin's error type: a config the twin does not implement, or a bad argument.

/// What a twin call can fail with. The bindings map [`HighwayError::UnsupportedConfig`] onto
/// `rad_wrappers.error.UnsupportedConfigError` and [`HighwayError::InvalidArgument`] onto
/// `rad_wrappers.error.InvalidArgumentError`, each carrying `arg`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HighwayError {
    /// A config key, or a value of it, that the twin does not implement (`key` is the key
    /// path, e.g. `observation.type`).
    #[error("{msg}")]
    UnsupportedConfig { key: String, msg: String },
    /// An argument outside its domain (an action index, a malformed state).
    #[error("{msg}")]
    InvalidArgument { arg: String, msg: String },
}

impl HighwayError {
    /// An [`HighwayError::UnsupportedConfig`] on `key`.
    pub fn config(key: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::UnsupportedConfig { key: key.into(), msg: msg.into() }
    }
    /// An [`HighwayError::InvalidArgument`] on `arg`.
    pub fn invalid(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::InvalidArgument { arg: arg.into(), msg: msg.into() }
    }
    /// The key path or argument name at fault.
    pub fn arg(&self) -> &str {
        match self {
            Self::UnsupportedConfig { key, .. } => key,
            Self::InvalidArgument { arg, .. } => arg,
        }
    }
}

/// A result of a twin call.
pub type Result<T> = std::result::Result<T, HighwayError>;

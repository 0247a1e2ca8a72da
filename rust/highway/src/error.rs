//! The twin's error type: a config the twin does not implement, or a bad argument.

/// What a twin call can fail with. The bindings map [`HighwayError::UnsupportedConfig`] onto
/// `rad_wrappers.error.UnsupportedConfigError` and [`HighwayError::InvalidArgument`] onto
/// `rad_wrappers.error.InvalidArgumentError`, each carrying `arg`, and [`HighwayError::Internal`]
/// onto `rad_wrappers.error.InternalError`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HighwayError {
    /// A config key, or a value of it, that the twin does not implement (`key` is the key
    /// path, e.g. `observation.type`).
    #[error("{msg}")]
    UnsupportedConfig { key: String, msg: String },
    /// An argument outside its domain (an action index, a malformed state).
    #[error("{msg}")]
    InvalidArgument { arg: String, msg: String },
    /// A bug inside the twin (a lock poisoned by an earlier panic, a member's thread that
    /// panicked): no argument caused it. The bindings raise `rad_wrappers.error.InternalError`.
    #[error("internal error in the Rust highway twin: {msg}; please report it")]
    Internal { msg: String },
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
    /// An [`HighwayError::Internal`].
    pub fn internal(msg: impl Into<String>) -> Self {
        Self::Internal { msg: msg.into() }
    }
    /// The key path or argument name at fault (`None` for an internal error).
    pub fn arg(&self) -> Option<&str> {
        match self {
            Self::UnsupportedConfig { key, .. } => Some(key),
            Self::InvalidArgument { arg, .. } => Some(arg),
            Self::Internal { .. } => None,
        }
    }
}

/// A result of a twin call.
pub type Result<T> = std::result::Result<T, HighwayError>;

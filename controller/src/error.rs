//! Configuration errors. Every variant names the offending scenario key so that a bad
//! scenario file can be fixed without reading the code.

/// Why a controller could not be built from its configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerConfigError {
    /// A gain, coefficient or step is NaN or infinite (a limit NaN).
    #[error("controller key `{key}` must be finite, got {value}")]
    NonFinite { key: String, value: f64 },
    /// A value is finite but outside its admissible range, or a transfer function is malformed.
    #[error("controller key `{key}` is invalid: {reason}")]
    Invalid { key: String, reason: String },
    /// `kind = "external"`: the law runs in another process.
    #[error(
        "controller kind `external` is not built in-process: the orchestrator must wait for an \
         external controller process to publish commands on the bus"
    )]
    External,
}

impl ControllerConfigError {
    /// The scenario key the error is about (`None` for [`ControllerConfigError::External`]).
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::NonFinite { key, .. } | Self::Invalid { key, .. } => Some(key),
            Self::External => None,
        }
    }

    pub(crate) fn invalid(key: &str, reason: impl Into<String>) -> Self {
        Self::Invalid {
            key: key.to_owned(),
            reason: reason.into(),
        }
    }
}

/// Rejects NaN and infinities, naming `key`.
pub(crate) fn finite(key: &str, value: f64) -> Result<f64, ControllerConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ControllerConfigError::NonFinite {
            key: key.to_owned(),
            value,
        })
    }
}

/// Rejects NaN, naming `key`; an infinite limit is no limit.
pub(crate) fn not_nan(key: &str, value: f64) -> Result<f64, ControllerConfigError> {
    if value.is_nan() {
        Err(ControllerConfigError::NonFinite {
            key: key.to_owned(),
            value,
        })
    } else {
        Ok(value)
    }
}

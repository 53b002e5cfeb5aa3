//! Raw -> validated parameters: the shared error type and field checks.

/// A configuration error naming the field (dotted path) and the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The text could not be parsed (syntax, unknown key, wrong type).
    #[error("{source_name}: {message}")]
    Parse {
        /// File name or "<embedded>".
        source_name: String,
        /// Parser message (names the key and the location).
        message: String,
    },
    /// A field has an invalid value.
    #[error("invalid {field} = {value}: {reason}")]
    Invalid {
        /// Dotted field path, e.g. `radars[1].speed_m_s`.
        field: String,
        /// Offending value.
        value: String,
        /// What is required.
        reason: String,
    },
    /// A referenced file could not be used.
    #[error("{field}: {message}")]
    File {
        /// Field that referenced the file.
        field: String,
        /// What went wrong.
        message: String,
    },
}

impl ConfigError {
    /// An [`ConfigError::Invalid`] error.
    pub fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// Requires `v` finite and `> 0`.
pub fn positive(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be finite and > 0"))
    }
}

/// Requires `v` finite and `>= 0`.
pub fn non_negative(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be finite and >= 0"))
    }
}

/// Requires `v` finite.
pub fn finite(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be finite"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_checks_name_field_and_value() {
        let e = positive("uav.speed_kmh", -3.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid uav.speed_kmh = -3: must be finite and > 0"
        );
        assert!(non_negative("x", f64::NAN).is_err());
        assert!(finite("x", f64::INFINITY).is_err());
        assert_eq!(non_negative("x", 0.0).unwrap(), 0.0);
    }
}

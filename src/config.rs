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
        Err(ConfigError::invalid(
            field,
            show(v),
            "must be finite and > 0",
        ))
    }
}

/// Requires `v` finite and `>= 0`.
pub fn non_negative(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            field,
            show(v),
            "must be finite and >= 0",
        ))
    }
}

/// Requires `v` finite.
pub fn finite(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, show(v), "must be finite"))
    }
}

/// A number as an error message shows it: plain, or in exponent form when very large or small
/// (`1e308`, not 309 digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// Requires `v` finite and within `[lo, hi]` (the bound that keeps run time and memory finite,
/// or the physically plausible range).
pub fn in_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            field,
            show(v),
            format!("must be in [{}, {}]", show(lo), show(hi)),
        ))
    }
}

/// Requires `v` finite, `> 0` and at most `hi`.
pub fn positive_at_most(field: &str, v: f64, hi: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            field,
            show(v),
            format!("must be in (0, {}]", show(hi)),
        ))
    }
}

/// Requires the count `n` within `[lo, hi]`.
pub fn count_in_range(field: &str, n: usize, lo: usize, hi: usize) -> Result<usize, ConfigError> {
    if (lo..=hi).contains(&n) {
        Ok(n)
    } else {
        Err(ConfigError::invalid(
            field,
            n,
            format!("must be in {lo}..={hi}"),
        ))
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
        let e = in_range("mpc.dt_s", 1e-9, 0.1, 60.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid mpc.dt_s = 1e-9: must be in [0.1, 60]"
        );
        assert_eq!(show(1e308), "1e308");
        assert_eq!(show(-3.0), "-3");
        assert!(in_range("x", f64::NAN, 0.0, 1.0).is_err());
        assert!(positive_at_most("x", 0.0, 1.0).is_err());
        assert!(positive_at_most("x", 1.0, 1.0).is_ok());
        assert!(count_in_range("x", 0, 1, 3).is_err());
    }
}

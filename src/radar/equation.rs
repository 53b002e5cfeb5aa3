//! The radar equation with physical parameters and the threshold calibration.

use serde::{Deserialize, Serialize};

/// Boltzmann constant [J/K].
pub const BOLTZMANN_J_PER_K: f64 = 1.380_649e-23;
/// Speed of light [m/s].
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Physical radar parameters (MODEL §3). The paper gives none of them, only `η = 7132` and
/// `R_max = 40 km`; the defaults are a plausible S-band surveillance radar chosen so that the
/// calibration `Metric(R_max, σ_ref) = η` gives 7132 (see `docs/MODEL.md` §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RadarEquation {
    /// Peak transmit power `P_t` [W].
    pub peak_power_w: f64,
    /// Transmit antenna gain `G_t` [dB].
    pub gain_tx_db: f64,
    /// Receive antenna gain `G_r` [dB].
    pub gain_rx_db: f64,
    /// Carrier frequency [Hz] (`λ = c / f`).
    pub frequency_hz: f64,
    /// Coherently integrated pulses `N_coh`.
    pub n_coherent: f64,
    /// Processing gain `O_bc` [dB].
    pub processing_gain_db: f64,
    /// Equivalent noise temperature `T_0` [K].
    pub noise_temperature_k: f64,
    /// Receiver noise bandwidth `B` [Hz].
    pub bandwidth_hz: f64,
    /// Noise figure `NF` [dB].
    pub noise_figure_db: f64,
    /// System losses `L` [dB].
    pub losses_db: f64,
    /// Maximum detection range `R_max` [m] (range gate and calibration range).
    pub r_max_m: f64,
    /// Reference RCS for the calibration `σ_ref` [m²].
    pub sigma_ref_m2: f64,
}

impl Default for RadarEquation {
    fn default() -> Self {
        RadarEquation {
            peak_power_w: 57_150.0,
            gain_tx_db: 34.0,
            gain_rx_db: 34.0,
            frequency_hz: 3.0e9,
            n_coherent: 16.0,
            processing_gain_db: 10.0,
            noise_temperature_k: 290.0,
            bandwidth_hz: 1.0e6,
            noise_figure_db: 3.0,
            losses_db: 6.0,
            r_max_m: 40_000.0,
            sigma_ref_m2: 2.0,
        }
    }
}

/// An invalid radar parameter.
#[derive(Debug, thiserror::Error)]
#[error("radar: invalid {field} = {value} (must be finite and > 0)")]
pub struct RadarEquationError {
    /// Parameter name.
    pub field: &'static str,
    /// Offending value.
    pub value: f64,
}

fn db(x: f64) -> f64 {
    10f64.powf(x / 10.0)
}

impl RadarEquation {
    /// Checks every parameter, naming the first bad one.
    pub fn validate(&self) -> Result<(), RadarEquationError> {
        let positive = [
            ("peak_power_w", self.peak_power_w),
            ("frequency_hz", self.frequency_hz),
            ("n_coherent", self.n_coherent),
            ("noise_temperature_k", self.noise_temperature_k),
            ("bandwidth_hz", self.bandwidth_hz),
            ("r_max_m", self.r_max_m),
            ("sigma_ref_m2", self.sigma_ref_m2),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(RadarEquationError { field, value });
            }
        }
        let finite = [
            ("gain_tx_db", self.gain_tx_db),
            ("gain_rx_db", self.gain_rx_db),
            ("processing_gain_db", self.processing_gain_db),
            ("noise_figure_db", self.noise_figure_db),
            ("losses_db", self.losses_db),
        ];
        for (field, value) in finite {
            if !value.is_finite() {
                return Err(RadarEquationError { field, value });
            }
        }
        Ok(())
    }

    /// The constant `K` with `Metric(r, σ) = K σ / r⁴` [m²·... so that Metric is dimensionless].
    pub fn constant(&self) -> f64 {
        let lambda = SPEED_OF_LIGHT_M_S / self.frequency_hz;
        let num = db(self.processing_gain_db)
            * self.n_coherent
            * self.peak_power_w
            * db(self.gain_tx_db)
            * db(self.gain_rx_db)
            * lambda
            * lambda;
        let den = (4.0 * std::f64::consts::PI).powi(3)
            * BOLTZMANN_J_PER_K
            * self.noise_temperature_k
            * self.bandwidth_hz
            * db(self.noise_figure_db)
            * db(self.losses_db);
        num / den
    }

    /// `Metric(r, σ)` (dimensionless post-processing SNR) at slant range `r_m` [m] for RCS `σ` [m²].
    pub fn metric(&self, r_m: f64, sigma_m2: f64) -> f64 {
        self.constant() * sigma_m2 / r_m.powi(4)
    }

    /// The calibrated threshold `η = Metric(R_max, σ_ref)`.
    pub fn eta(&self) -> f64 {
        self.metric(self.r_max_m, self.sigma_ref_m2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_eta_is_papers_7132_within_one_percent() {
        let eta = RadarEquation::default().eta();
        assert!((eta / 7132.0 - 1.0).abs() < 0.01, "eta = {eta}");
    }

    #[test]
    fn calibration_invariant() {
        // Metric/η = (σ/σ_ref)(R_max/r)⁴ for any r and σ.
        let eq = RadarEquation {
            sigma_ref_m2: 2.0,
            ..Default::default()
        };
        let eta = eq.eta();
        for (r, s) in [
            (10_000.0, 0.1),
            (25_000.0, 1.0),
            (40_000.0, 2.0),
            (55_000.0, 0.7),
        ] {
            let expect = (s / 2.0) * (40_000.0f64 / r).powi(4);
            assert!((eq.metric(r, s) / eta - expect).abs() < 1e-9 * expect.max(1.0));
        }
        // With σ_ref = 2 m² (MODEL §4): side-on 1 m² is detected from R_max·(1/2)^¼ ≈ 33.6 km,
        // head-on 0.1 m² from R_max·(0.1/2)^¼ ≈ 18.9 km; σ_ref itself exactly at R_max.
        let eq = RadarEquation::default();
        assert!((eq.metric(40_000.0, 2.0) / eq.eta() - 1.0).abs() < 1e-9);
        let r_side = 40_000.0 * 0.5f64.powf(0.25);
        assert!((eq.metric(r_side, 1.0) / eq.eta() - 1.0).abs() < 1e-9);
        assert!((r_side - 33_636.0).abs() < 1.0);
        let r_head = 40_000.0 * 0.05f64.powf(0.25);
        assert!((eq.metric(r_head, 0.1) / eq.eta() - 1.0).abs() < 1e-9);
        assert!((r_head - 18_915.0).abs() < 1.0);
    }

    #[test]
    fn rejects_bad_parameters() {
        let e = RadarEquation {
            bandwidth_hz: -1.0,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.field, "bandwidth_hz");
        let e = RadarEquation {
            losses_db: f64::NAN,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.field, "losses_db");
    }
}

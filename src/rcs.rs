//! Heading-dependent radar cross-section (MODEL §4).

use serde::{Deserialize, Serialize};

use crate::geo::wrap_angle;

/// `σ(α) = σ_front + (σ_side − σ_front) sin²α`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RcsModel {
    /// RCS seen head-on or tail-on [m²] (inferred default 0.1).
    pub sigma_front_m2: f64,
    /// RCS seen broadside [m²] (inferred default 1.0); also the global planner's `σ_max`.
    pub sigma_side_m2: f64,
}

impl Default for RcsModel {
    fn default() -> Self {
        RcsModel {
            sigma_front_m2: 0.1,
            sigma_side_m2: 1.0,
        }
    }
}

impl RcsModel {
    /// `σ(α)` [m²] for an aspect angle `α` [rad] in `[0, π]`.
    #[inline]
    pub fn sigma(&self, aspect_rad: f64) -> f64 {
        let s = aspect_rad.sin();
        self.sigma_front_m2 + (self.sigma_side_m2 - self.sigma_front_m2) * s * s
    }
    /// The largest RCS over all aspects, `σ_max` [m²].
    pub fn sigma_max(&self) -> f64 {
        self.sigma_front_m2.max(self.sigma_side_m2)
    }
    /// The model with `σ_max` at every aspect (no heading-dependent RCS: `σ(α) = σ_max`
    /// exactly, since `σ_side − σ_front = 0`).
    pub fn fixed_at_max(&self) -> RcsModel {
        RcsModel {
            sigma_front_m2: self.sigma_max(),
            sigma_side_m2: self.sigma_max(),
        }
    }
}

/// Aspect angle `α = |wrap(β − ψ)|` in `[0, π]` [rad], with `β = atan2(g_r, g_c)` the azimuth of
/// the radar seen from the UAV in the grid convention and `ψ` the UAV heading (grid convention).
#[inline]
pub fn aspect_angle(uav_r: f64, uav_c: f64, psi_rad: f64, radar_r: f64, radar_c: f64) -> f64 {
    let beta = (radar_r - uav_r).atan2(radar_c - uav_c);
    wrap_angle(beta - psi_rad).abs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    #[test]
    fn sigma_at_key_aspects() {
        let m = RcsModel::default();
        assert!((m.sigma(0.0) - 0.1).abs() < 1e-12);
        assert!((m.sigma(FRAC_PI_2) - 1.0).abs() < 1e-12);
        assert!((m.sigma(PI) - 0.1).abs() < 1e-12);
        // sin²(π/4) = 1/2 -> 0.55.
        assert!((m.sigma(FRAC_PI_4) - 0.55).abs() < 1e-12);
    }

    #[test]
    fn aspect_in_all_four_quadrants() {
        // UAV at origin heading along +c (psi = 0).
        // Radar ahead (+c): 0; radar at +r (south, to the right): π/2; behind: π; at -r: π/2.
        assert!(aspect_angle(0.0, 0.0, 0.0, 0.0, 10.0).abs() < 1e-12);
        assert!((aspect_angle(0.0, 0.0, 0.0, 10.0, 0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!((aspect_angle(0.0, 0.0, 0.0, 0.0, -10.0) - PI).abs() < 1e-12);
        assert!((aspect_angle(0.0, 0.0, 0.0, -10.0, 0.0) - FRAC_PI_2).abs() < 1e-12);
        // Diagonal quadrants: radar at (+r, +c) = 45° right; UAV heading psi = 3π/4 (towards +r, -c).
        assert!((aspect_angle(0.0, 0.0, 0.0, 10.0, 10.0) - FRAC_PI_4).abs() < 1e-12);
        assert!((aspect_angle(0.0, 0.0, 3.0 * FRAC_PI_4, -10.0, 10.0) - PI).abs() < 1e-12);
        assert!((aspect_angle(0.0, 0.0, -FRAC_PI_2, -10.0, -10.0) - FRAC_PI_4).abs() < 1e-12);
        // Wrap: heading near +π, radar at azimuth near -π: aspect small.
        assert!(aspect_angle(0.0, 0.0, PI - 0.01, -0.0001, -10.0) < 0.02);
    }
}

//! The MPC cost as named, weighted terms (MODEL §7).

use serde::{Deserialize, Serialize};

/// Weights of the cost terms. Lengths in metres, rates in rad/s and m/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostWeights {
    /// `w_trk` on `‖p − p_ref‖²` [1/m²].
    pub tracking: f64,
    /// `w_alt` on `(h_AGL − h_ref)²` [1/m²].
    pub altitude: f64,
    /// `w_ω` on `ω²`.
    pub omega: f64,
    /// `w_v` on `v_z²`.
    pub climb: f64,
    /// `w_Δu` on the heading-rate change `Δω²`.
    pub delta_omega: f64,
    /// `w_Δu` on the climb-rate change `Δv_z²`.
    pub delta_climb: f64,
    /// `β` on `exp(−max(margin, 0)/κ)`.
    pub risk: f64,
    /// `w_goal` on `‖p_end − p_la‖²` [1/m²].
    pub terminal: f64,
    /// `w_stall` on `1[‖p_end − p_0‖ < θ]`.
    pub stall: f64,
    /// Strict model with a soft ceiling: on `(h_AGL − (h_max − margin))²` above the ceiling,
    /// averaged over each step's checks [1/m²] (added to the altitude term).
    pub ceiling: f64,
}

impl Default for CostWeights {
    fn default() -> Self {
        CostWeights {
            tracking: 2e-4,
            altitude: 2e-3,
            omega: 20.0,
            climb: 0.02,
            delta_omega: 10.0,
            delta_climb: 0.01,
            risk: 30.0,
            terminal: 5e-5,
            stall: 1000.0,
            ceiling: 1.0,
        }
    }
}

/// A rollout's cost split by term (for "why this command?").
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CostBreakdown {
    /// Tracking.
    pub tracking: f64,
    /// Altitude.
    pub altitude: f64,
    /// Control effort and change.
    pub smoothing: f64,
    /// Soft risk.
    pub risk: f64,
    /// Terminal look-ahead and stall terms.
    pub terminal: f64,
}

impl CostBreakdown {
    /// Sum of all terms.
    pub fn total(&self) -> f64 {
        self.tracking + self.altitude + self.smoothing + self.risk + self.terminal
    }
    /// Term-wise sum.
    pub fn add(&self, o: &CostBreakdown) -> CostBreakdown {
        CostBreakdown {
            tracking: self.tracking + o.tracking,
            altitude: self.altitude + o.altitude,
            smoothing: self.smoothing + o.smoothing,
            risk: self.risk + o.risk,
            terminal: self.terminal + o.terminal,
        }
    }
}

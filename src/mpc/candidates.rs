//! Control candidate grids.

use serde::{Deserialize, Serialize};

/// A uniform grid of `n_omega` heading rates in `[−ω_max, ω_max]` × `n_vz` climb rates in
/// `[−v_z,max, v_z,max]`; each segment of a rollout picks one pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CandidateGrid {
    /// Number of heading rates (odd, so that 0 is included).
    pub n_omega: usize,
    /// Number of climb rates (odd, so that 0 is included).
    pub n_vz: usize,
}

impl CandidateGrid {
    /// Pairs per segment.
    pub fn pairs(&self) -> usize {
        self.n_omega * self.n_vz
    }
    /// Rollouts of a two-segment horizon.
    pub fn rollouts(&self) -> usize {
        self.pairs() * self.pairs()
    }
    /// The control pairs `(ω [rad/s], v_z [m/s])`, ω-major.
    pub fn controls(&self, omega_max: f64, vz_max: f64) -> Vec<(f64, f64)> {
        let lin = |n: usize, m: f64, i: usize| {
            if n == 1 {
                0.0
            } else {
                -m + 2.0 * m * i as f64 / (n - 1) as f64
            }
        };
        let mut out = Vec::with_capacity(self.pairs());
        for i in 0..self.n_omega {
            for k in 0..self.n_vz {
                out.push((lin(self.n_omega, omega_max, i), lin(self.n_vz, vz_max, k)));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_counts_and_values() {
        let g = CandidateGrid {
            n_omega: 9,
            n_vz: 5,
        };
        assert_eq!(g.rollouts(), 2025);
        assert_eq!(
            CandidateGrid {
                n_omega: 13,
                n_vz: 5
            }
            .rollouts(),
            4225
        );
        let c = g.controls(1.0, 8.0);
        assert_eq!(c[0], (-1.0, -8.0));
        assert_eq!(c[22], (0.0, 0.0));
        assert_eq!(c[44], (1.0, 8.0));
    }
}

//! The simulated aircraft: each applied control is flown as a constant-rate arc, sampled.

use serde::Serialize;

use crate::kinematics::{AltitudeModel, Integration, UavLimits, UavState, advance_horizontal};
use crate::mpc::Control;
use crate::terrain::Terrain;

/// One plant sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time [s].
    pub t_s: f64,
    /// State.
    pub state: UavState,
    /// Height above ground [m].
    pub h_agl_m: f64,
    /// Applied control.
    pub control: Control,
}

/// The plant.
pub struct Plant<'a> {
    terrain: &'a Terrain,
    limits: UavLimits,
    model: AltitudeModel,
    /// Current state.
    pub state: UavState,
    /// Current time [s].
    pub t_s: f64,
}

impl<'a> Plant<'a> {
    /// A plant at `state`, time `t_s`.
    pub fn new(
        terrain: &'a Terrain,
        limits: UavLimits,
        model: AltitudeModel,
        state: UavState,
        t_s: f64,
    ) -> Self {
        Plant {
            terrain,
            limits,
            model,
            state,
            t_s,
        }
    }

    /// Flies `control` (saturated to the limits) for `duration_s`, appending a sample every
    /// `sample_dt_s` (the last one exactly at the end). Under `clip` the AGL is clipped at
    /// every sample.
    pub fn fly(
        &mut self,
        control: Control,
        duration_s: f64,
        sample_dt_s: f64,
        out: &mut Vec<Sample>,
    ) {
        let w = control
            .heading_rate_rad_s
            .clamp(-self.limits.omega_max_rad_s, self.limits.omega_max_rad_s);
        let vz = control
            .climb_rate_m_s
            .clamp(-self.limits.vz_max_mps, self.limits.vz_max_mps);
        let applied = Control {
            heading_rate_rad_s: w,
            climb_rate_m_s: vz,
        };
        let speed_px = self.limits.speed_mps / self.terrain.cell_size_m();
        let n = (duration_s / sample_dt_s).ceil().max(1.0) as usize;
        let start = self.state;
        let mut h = start.h_asl_m;
        let mut prev_tau = 0.0;
        for k in 1..=n {
            let tau = duration_s * k as f64 / n as f64;
            let (r, c, psi) = advance_horizontal(&start, w, speed_px, tau, Integration::Arc);
            let z = self.terrain.elevation(r, c);
            h += vz * (tau - prev_tau);
            prev_tau = tau;
            if self.model == AltitudeModel::Clip {
                h = z + (h - z).clamp(self.limits.h_min_agl_m, self.limits.h_max_agl_m);
            }
            self.state = UavState {
                r,
                c,
                psi_rad: psi,
                h_asl_m: h,
            };
            out.push(Sample {
                t_s: self.t_s + tau,
                state: self.state,
                h_agl_m: h - z,
                control: applied,
            });
        }
        self.t_s += duration_s;
    }
}

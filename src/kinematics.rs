//! UAV kinematics (MODEL §2): the paper's discrete model and the constant-rate arc.
//!
//! State `[r, c, ψ, h_ASL]` in grid coordinates; `h_AGL` is derived from the terrain. Heading
//! `ψ` goes from +column towards +row. Controls `u = [ω, v_z]` (rad/s, m/s).

use serde::{Deserialize, Serialize};

use crate::terrain::Terrain;

/// Angle wrapping lives in [`crate::geo`] (the bottom layer); re-exported for callers of the kinematics.
pub use crate::geo::wrap_angle;

/// UAV performance limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavLimits {
    /// Horizontal ground speed `v_xy` [m/s] (paper: 600 km/h = 166.67 m/s).
    pub speed_mps: f64,
    /// Maximum heading rate `ω_max` [rad/s] (paper: 25°/s).
    pub omega_max_rad_s: f64,
    /// Maximum climb/descent rate `v_z,max` [m/s] (paper: 8).
    pub vz_max_mps: f64,
    /// Minimum height above ground `h_min` [m] (paper: 35).
    pub h_min_agl_m: f64,
    /// Maximum height above ground `h_max` [m] (paper: 250).
    pub h_max_agl_m: f64,
}

impl Default for UavLimits {
    fn default() -> Self {
        UavLimits {
            speed_mps: 600.0 / 3.6,
            omega_max_rad_s: 25f64.to_radians(),
            vz_max_mps: 8.0,
            h_min_agl_m: 35.0,
            h_max_agl_m: 250.0,
        }
    }
}

/// How altitude relates to terrain (MODEL §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AltitudeModel {
    /// The paper: AGL clipped into `[h_min, h_max]` (can exceed `v_z,max` over rising terrain).
    Clip,
    /// No clip: raw AGL kept; AGL outside the bounds is a violation.
    Strict,
}

/// How a constant control is integrated over one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integration {
    /// The paper's Euler update: heading first, then a straight move along the new heading.
    Euler,
    /// The exact constant-rate arc (what the simulated plant flies).
    Arc,
}

/// UAV state in grid coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UavState {
    /// Row [cells].
    pub r: f64,
    /// Column [cells].
    pub c: f64,
    /// Heading `ψ` [rad], grid convention, in `(−π, π]`.
    pub psi_rad: f64,
    /// Altitude above sea level [m].
    pub h_asl_m: f64,
}

/// Horizontal pose after flying `(ω, v_xy)` for `tau` seconds from `(r, c, ψ)`.
/// `speed_px` is `v_xy / s` [cells/s].
#[inline]
pub fn advance_horizontal(
    s: &UavState,
    omega: f64,
    speed_px: f64,
    tau: f64,
    integration: Integration,
) -> (f64, f64, f64) {
    match integration {
        Integration::Euler => {
            let psi = wrap_angle(s.psi_rad + omega * tau);
            (
                s.r + speed_px * tau * psi.sin(),
                s.c + speed_px * tau * psi.cos(),
                psi,
            )
        }
        Integration::Arc => {
            let psi1 = s.psi_rad + omega * tau;
            if omega.abs() < 1e-9 {
                (
                    s.r + speed_px * tau * s.psi_rad.sin(),
                    s.c + speed_px * tau * s.psi_rad.cos(),
                    wrap_angle(psi1),
                )
            } else {
                let k = speed_px / omega;
                (
                    s.r - k * (psi1.cos() - s.psi_rad.cos()),
                    s.c + k * (psi1.sin() - s.psi_rad.sin()),
                    wrap_angle(psi1),
                )
            }
        }
    }
}

/// Result of one altitude update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AltitudeUpdate {
    /// New altitude ASL [m].
    pub h_asl_m: f64,
    /// New height above ground [m].
    pub h_agl_m: f64,
    /// True when the raw AGL left `[h_min, h_max]` (always false under `Clip`).
    pub violation: bool,
}

/// Vertical update at the new horizontal position: `h̃ = h + v_z τ`, then clip or check.
#[inline]
pub fn update_altitude(
    h_asl_m: f64,
    vz: f64,
    tau: f64,
    ground_m: f64,
    limits: &UavLimits,
    model: AltitudeModel,
) -> AltitudeUpdate {
    let raw_asl = h_asl_m + vz * tau;
    let raw_agl = raw_asl - ground_m;
    match model {
        AltitudeModel::Clip => {
            let agl = raw_agl.clamp(limits.h_min_agl_m, limits.h_max_agl_m);
            AltitudeUpdate {
                h_asl_m: ground_m + agl,
                h_agl_m: agl,
                violation: false,
            }
        }
        AltitudeModel::Strict => AltitudeUpdate {
            h_asl_m: raw_asl,
            h_agl_m: raw_agl,
            violation: raw_agl < limits.h_min_agl_m || raw_agl > limits.h_max_agl_m,
        },
    }
}

/// One step of the paper's discrete model (MODEL §2) with controls saturated to the limits.
/// Returns the new state and the altitude update (AGL, violation flag).
#[allow(clippy::too_many_arguments)]
pub fn step(
    s: &UavState,
    omega: f64,
    vz: f64,
    dt: f64,
    terrain: &Terrain,
    limits: &UavLimits,
    model: AltitudeModel,
    integration: Integration,
) -> (UavState, AltitudeUpdate) {
    let omega = omega.clamp(-limits.omega_max_rad_s, limits.omega_max_rad_s);
    let vz = vz.clamp(-limits.vz_max_mps, limits.vz_max_mps);
    let speed_px = limits.speed_mps / terrain.cell_size_m();
    let (r, c, psi) = advance_horizontal(s, omega, speed_px, dt, integration);
    let alt = update_altitude(s.h_asl_m, vz, dt, terrain.elevation(r, c), limits, model);
    (
        UavState {
            r,
            c,
            psi_rad: psi,
            h_asl_m: alt.h_asl_m,
        },
        alt,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Georef;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn at_50(h_asl_m: f64) -> UavState {
        UavState {
            r: 50.0,
            c: 50.0,
            psi_rad: 0.0,
            h_asl_m,
        }
    }

    /// One step of `(ω, v_z, Δt)` with `(model, integration)`.
    fn fly(
        s0: &UavState,
        (w, vz, dt): (f64, f64, f64),
        t: &Terrain,
        lim: &UavLimits,
        (model, integration): (AltitudeModel, Integration),
    ) -> (UavState, AltitudeUpdate) {
        step(s0, w, vz, dt, t, lim, model, integration)
    }

    fn limits_150() -> UavLimits {
        UavLimits {
            speed_mps: 150.0,
            omega_max_rad_s: 1.0,
            ..Default::default()
        }
    }

    fn flat(z: f32) -> Terrain {
        Terrain::new(200, 200, 30.0, vec![z; 200 * 200], Georef::synthetic()).unwrap()
    }

    #[test]
    fn heading_wrap() {
        assert!((wrap_angle(PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI / 2.0) + FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI / 2.0) - FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(7.0 * PI) - PI).abs() < 1e-9);
    }

    #[test]
    fn one_euler_step_by_hand() {
        // GIVEN 150 m/s, s = 30 m, Δt = 2 s, ψ0 = 0, ω = π/4 rad/s -> ψ1 = π/2 (south).
        // THEN Euler moves 300 m = 10 cells along +r; column unchanged.
        let t = flat(100.0);
        let lim = limits_150();
        let s0 = at_50(180.0);
        let (s1, alt) = fly(
            &s0,
            (PI / 4.0, 5.0, 2.0),
            &t,
            &lim,
            (AltitudeModel::Strict, Integration::Euler),
        );
        assert!((s1.psi_rad - FRAC_PI_2).abs() < 1e-12);
        assert!((s1.r - 60.0).abs() < 1e-9 && (s1.c - 50.0).abs() < 1e-9);
        // Vertical: 180 + 5*2 = 190 ASL, 90 AGL, inside [35, 250].
        assert!(
            (s1.h_asl_m - 190.0).abs() < 1e-12
                && (alt.h_agl_m - 90.0).abs() < 1e-12
                && !alt.violation
        );
    }

    #[test]
    fn arc_step_quarter_turn() {
        // Quarter turn at radius R = v/ω: from heading 0 at (r, c) the arc ends at (r + R, c + R) in cells.
        let t = flat(0.0);
        let lim = limits_150();
        let s0 = at_50(80.0);
        let (s1, _) = fly(
            &s0,
            (PI / 4.0, 0.0, 2.0),
            &t,
            &lim,
            (AltitudeModel::Clip, Integration::Arc),
        );
        let radius_cells = 150.0 / (PI / 4.0) / 30.0;
        assert!(
            (s1.r - (50.0 + radius_cells)).abs() < 1e-9
                && (s1.c - (50.0 + radius_cells)).abs() < 1e-9
        );
    }

    #[test]
    fn clip_versus_strict() {
        // GIVEN ground rising to 300 m under an aircraft at 180 ASL WHEN stepping level
        // THEN clip puts it at h_min AGL, strict keeps -120 AGL and flags a violation.
        let t = flat(300.0);
        let lim = UavLimits::default();
        let s0 = at_50(180.0);
        let (c1, ca) = fly(
            &s0,
            (0.0, 0.0, 3.0),
            &t,
            &lim,
            (AltitudeModel::Clip, Integration::Euler),
        );
        assert!((c1.h_asl_m - 335.0).abs() < 1e-12 && !ca.violation);
        let (s1, sa) = fly(
            &s0,
            (0.0, 0.0, 3.0),
            &t,
            &lim,
            (AltitudeModel::Strict, Integration::Euler),
        );
        assert!(
            (s1.h_asl_m - 180.0).abs() < 1e-12
                && sa.violation
                && (sa.h_agl_m + 120.0).abs() < 1e-12
        );
        // Controls are saturated to the limits.
        let (s2, _) = fly(
            &s0,
            (10.0, 0.0, 1.0),
            &t,
            &lim,
            (AltitudeModel::Clip, Integration::Euler),
        );
        assert!((s2.psi_rad - lim.omega_max_rad_s).abs() < 1e-12);
    }
}

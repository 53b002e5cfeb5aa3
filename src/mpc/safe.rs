//! Terrain-checked safe manoeuvres for when the MPC cannot run (no state, stale state, no
//! reference path, goal reached): a holding circle only where the whole circle keeps `h_min`
//! over the terrain, otherwise a climb-out at `v_z,max` on the heading with the most clearance.
//!
//! The checks use the conservative terrain bounds of [`Terrain::bounds_along`]: a circle
//! called clear keeps `h_min` at every point of its continuous path.

use serde::Serialize;

use super::Control;
use crate::kinematics::{Integration, UavLimits, UavState, advance_horizontal, wrap_angle};
use crate::terrain::{Terrain, arc_pad_cells};

/// Which safe manoeuvre was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeKind {
    /// A level holding circle whose whole path keeps `h_min` (turn sign: +1 / −1).
    Hold {
        /// +1: positive grid heading rate (clockwise on a north-up map), −1: the other way.
        direction: i8,
    },
    /// No clear circle: climbing at `v_z,max` towards the heading with the most clearance.
    ClimbOut {
        /// Heading aimed at [rad, grid convention].
        heading_rad: f64,
    },
}

/// A safe manoeuvre with its terrain clearance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SafeManoeuvre {
    /// The command.
    pub control: Control,
    /// What it is.
    pub kind: SafeKind,
    /// Lower bound of the AGL along the checked path [m] (the circle, or the climb-out's
    /// first `climb_out_horizon_s`).
    pub min_agl_bound_m: f64,
}

/// Seconds of climb-out path checked per candidate heading.
pub const CLIMB_OUT_HORIZON_S: f64 = 60.0;
/// Candidate climb-out headings.
const CLIMB_OUT_HEADINGS: usize = 16;

/// Lower bound of the AGL along `duration_s` of heading rate `omega` and climb rate `vz`
/// from `s` [m] (pieces of at most one DEM cell).
fn clearance(
    terrain: &Terrain,
    lim: &UavLimits,
    s: &UavState,
    omega: f64,
    vz: f64,
    duration_s: f64,
) -> f64 {
    let cell = terrain.cell_size_m();
    let speed_px = lim.speed_mps / cell;
    let n = ((lim.speed_mps * duration_s / cell).ceil() as usize).max(1);
    let dtau = duration_s / n as f64;
    let radius = if omega.abs() < 1e-9 {
        f64::INFINITY
    } else {
        speed_px / omega.abs()
    };
    let pad = arc_pad_cells(speed_px * dtau, radius);
    let mut prev = (s.r, s.c);
    let mut worst = f64::INFINITY;
    for k in 1..=n {
        let tau = dtau * k as f64;
        let (r, c, _) = advance_horizontal(s, omega, speed_px, tau, Integration::Arc);
        let hi = terrain.max_on_segment(prev.0, prev.1, r, c, pad);
        // Climbing (vz ≥ 0): the piece's lowest altitude is at its start.
        let h = s.h_asl_m + vz.min(0.0) * tau + vz.max(0.0) * (tau - dtau);
        worst = worst.min(h - hi);
        prev = (r, c);
    }
    worst
}

/// The safe manoeuvre from `s`: a level circle at `turn_fraction · ω_max` (the preferred sign
/// first) if its whole path keeps `h_min`, else a climb-out at `v_z,max`. `dt_s` is the
/// period the command is held for (the turn towards the climb-out heading is sized to it).
pub fn safe_manoeuvre(
    terrain: &Terrain,
    lim: &UavLimits,
    s: &UavState,
    turn_fraction: f64,
    dt_s: f64,
) -> SafeManoeuvre {
    let omega_l = (turn_fraction * lim.omega_max_rad_s).abs();
    if omega_l > 1e-9 {
        let full = std::f64::consts::TAU / omega_l;
        let mut best: Option<SafeManoeuvre> = None;
        for dir in [1i8, -1] {
            let w = dir as f64 * omega_l;
            let cl = clearance(terrain, lim, s, w, 0.0, full);
            if cl >= lim.h_min_agl_m && best.is_none_or(|b| cl > b.min_agl_bound_m + 1e-9) {
                best = Some(SafeManoeuvre {
                    control: Control {
                        heading_rate_rad_s: w,
                        climb_rate_m_s: 0.0,
                    },
                    kind: SafeKind::Hold { direction: dir },
                    min_agl_bound_m: cl,
                });
            }
        }
        if let Some(b) = best {
            return b;
        }
    }
    // Climb-out: turn at ω_max onto each candidate heading, then straight, climbing.
    let vz = lim.vz_max_mps;
    let mut best = (f64::NEG_INFINITY, 0.0f64, s.psi_rad);
    for k in 0..CLIMB_OUT_HEADINGS {
        let target =
            wrap_angle(s.psi_rad + std::f64::consts::TAU * k as f64 / CLIMB_OUT_HEADINGS as f64);
        let d = wrap_angle(target - s.psi_rad);
        let turn_s = (d.abs() / lim.omega_max_rad_s).min(CLIMB_OUT_HORIZON_S);
        let w = d.signum() * lim.omega_max_rad_s;
        let c1 = if turn_s > 1e-9 {
            clearance(terrain, lim, s, w, vz, turn_s)
        } else {
            f64::INFINITY
        };
        let speed_px = lim.speed_mps / terrain.cell_size_m();
        let (r, c, psi) = advance_horizontal(s, w, speed_px, turn_s, Integration::Arc);
        let mid = UavState {
            r,
            c,
            psi_rad: psi,
            h_asl_m: s.h_asl_m + vz * turn_s,
        };
        let c2 = clearance(
            terrain,
            lim,
            &mid,
            0.0,
            vz,
            (CLIMB_OUT_HORIZON_S - turn_s).max(1e-3),
        );
        let cl = c1.min(c2);
        // Most clearance; ties to the smaller turn.
        if cl > best.0 + 1e-9 || ((cl - best.0).abs() <= 1e-9 && d.abs() < best.1.abs()) {
            best = (cl, d, target);
        }
    }
    let (cl, d, target) = best;
    SafeManoeuvre {
        control: Control {
            heading_rate_rad_s: (d / dt_s.max(1e-3))
                .clamp(-lim.omega_max_rad_s, lim.omega_max_rad_s),
            climb_rate_m_s: vz,
        },
        kind: SafeKind::ClimbOut {
            heading_rad: target,
        },
        min_agl_bound_m: cl,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Georef;

    fn terrain(f: impl Fn(usize, usize) -> f32) -> Terrain {
        let (rows, cols) = (300, 300);
        let z = (0..rows * cols).map(|k| f(k / cols, k % cols)).collect();
        Terrain::new(rows, cols, 30.0, z, Georef::synthetic()).unwrap()
    }

    #[test]
    fn holds_over_flat_ground_and_climbs_out_towards_the_low_side() {
        let lim = UavLimits::default();
        let flat = terrain(|_, _| 100.0);
        let s = UavState {
            r: 150.0,
            c: 150.0,
            psi_rad: 0.0,
            h_asl_m: 200.0,
        };
        let m = safe_manoeuvre(&flat, &lim, &s, 0.5, 3.0);
        assert!(matches!(m.kind, SafeKind::Hold { direction: 1 }), "{m:?}");
        assert_eq!(m.control.climb_rate_m_s, 0.0);
        // A wall rising 600 m east of the aircraft (columns > 170): no circle of radius 764 m fits
        // at 100 m AGL; the climb-out turns away from the wall (no eastward component) and keeps
        // h_min along its checked path.
        let wall = terrain(|_, c| if c > 170 { 600.0 } else { 100.0 });
        let m = safe_manoeuvre(&wall, &lim, &s, 0.5, 3.0);
        match m.kind {
            SafeKind::ClimbOut { heading_rad } => {
                assert!(heading_rad.cos() < 1e-6, "{m:?}");
                assert!(m.min_agl_bound_m >= lim.h_min_agl_m, "{m:?}");
            }
            k => panic!("expected a climb-out, got {k:?}"),
        }
        assert_eq!(m.control.climb_rate_m_s, lim.vz_max_mps);
    }
}

//! Terrain-checked safe manoeuvres for when the MPC cannot run (no state, stale state, no
//! reference path, goal reached). In order of preference:
//!
//! 1. a level **holding circle** whose whole path keeps `h_min` over the terrain (the gentle
//!    `turn_fraction · ω_max` circle first, then the tightest one at `ω_max`); above the band
//!    ceiling it descends towards the band while the circle keeps `h_min + margin`;
//! 2. a **climbing holding circle**: no level circle clears, but one climbing at up to
//!    `v_z,max` clears on its way up to the altitude where the level circle keeps `h_min` —
//!    the climb stops there (the lowest such altitude is chosen: least exposure);
//! 3. a **climb-out** at `v_z,max` on the heading with the most clearance.
//!
//! The checks use the conservative terrain bounds of [`Terrain::bounds_along`]: a circle
//! called clear keeps `h_min` at every point of its continuous path. Off the map the terrain is
//! unknown and may reach the aircraft: a path that leaves the map has a clearance bound of at
//! most 0 m (as bad as touching the ground, no worse), so a circle that leaves it is never
//! clear, and a climb-out heading that leaves it ranks after every heading that stays on the
//! map above the terrain (between two such, the one that stays on the map longer).

use serde::Serialize;

use super::Control;
use crate::kinematics::{Integration, UavLimits, UavState, advance_horizontal, wrap_angle};
use crate::terrain::{Terrain, arc_pad_cells};

/// Which safe manoeuvre was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeKind {
    /// A holding circle whose whole path keeps `h_min` (turn sign: +1 / −1); level, or
    /// descending towards the band when above its ceiling.
    Hold {
        /// +1: positive grid heading rate (clockwise on a north-up map), −1: the other way.
        direction: i8,
        /// Circle radius [m].
        radius_m: f64,
    },
    /// No level circle clears: circling while climbing until the circle keeps `h_min`.
    ClimbHold {
        /// +1 / −1 as for [`SafeKind::Hold`].
        direction: i8,
        /// Circle radius [m].
        radius_m: f64,
        /// Altitude where the climb stops [m ASL].
        target_h_asl_m: f64,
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
    /// Lower bound of the AGL along the checked path [m] (the circle, including the descent or
    /// climb this command starts, or the climb-out's first [`CLIMB_OUT_HORIZON_S`] — up to
    /// where it leaves the map, when it does).
    pub min_agl_bound_m: f64,
    /// The checked path stays on the map (always, for a hold: a circle that leaves the map is
    /// never chosen; a climb-out from near the edge of a small map may leave it).
    pub on_map: bool,
}

/// Seconds of climb-out path checked per candidate heading.
pub const CLIMB_OUT_HORIZON_S: f64 = 60.0;
/// Candidate climb-out headings.
const CLIMB_OUT_HEADINGS: usize = 16;
/// A hold above the band ceiling descends while its circle keeps `h_min` plus this fraction of
/// the band width `h_max − h_min`.
pub const HOLD_DESCENT_MARGIN_FRACTION: f64 = 0.25;

/// Lower bound of the AGL along `duration_s` of heading rate `omega` and climb rate `vz`
/// from `s` [m] (pieces of at most one DEM cell), and the time the path stays on the map [s]
/// (`duration_s` when it never leaves). Off the map the bound is at most 0 m.
fn clearance_on_map(
    terrain: &Terrain,
    lim: &UavLimits,
    s: &UavState,
    omega: f64,
    vz: f64,
    duration_s: f64,
) -> (f64, f64) {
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
        if !terrain.contains(r, c) {
            return (worst.min(0.0), tau - dtau);
        }
        let hi = terrain.max_on_segment(prev.0, prev.1, r, c, pad);
        // Climbing (vz ≥ 0): the piece's lowest altitude is at its start.
        let h = s.h_asl_m + vz.min(0.0) * tau + vz.max(0.0) * (tau - dtau);
        worst = worst.min(h - hi);
        prev = (r, c);
    }
    (worst, duration_s)
}

/// [`clearance_on_map`] for a circle: `−∞` for one that leaves the map (never clear, and no
/// climb makes it clear).
fn clearance(
    terrain: &Terrain,
    lim: &UavLimits,
    s: &UavState,
    omega: f64,
    vz: f64,
    duration_s: f64,
) -> f64 {
    match clearance_on_map(terrain, lim, s, omega, vz, duration_s) {
        (worst, on_s) if on_s >= duration_s => worst,
        _ => f64::NEG_INFINITY,
    }
}

/// The holding-circle turn rates tried, gentlest first [rad/s, magnitude].
fn hold_rates(lim: &UavLimits, turn_fraction: f64) -> Vec<f64> {
    let gentle = (turn_fraction * lim.omega_max_rad_s).abs();
    let mut rates = Vec::with_capacity(2);
    if gentle > 1e-9 && gentle < lim.omega_max_rad_s - 1e-9 {
        rates.push(gentle);
    }
    if lim.omega_max_rad_s > 1e-9 {
        rates.push(lim.omega_max_rad_s);
    }
    rates
}

/// The safe manoeuvre from `s` (see the module docs for the order of preference).
/// `turn_fraction` sizes the gentle holding circle; `dt_s` is the period the command is held
/// for (descents, climb stops and the turn towards the climb-out heading are sized to it).
pub fn safe_manoeuvre(
    terrain: &Terrain,
    lim: &UavLimits,
    s: &UavState,
    turn_fraction: f64,
    dt_s: f64,
) -> SafeManoeuvre {
    let dt = dt_s.max(1e-3);
    let rates = hold_rates(lim, turn_fraction);
    // Level circle clearance per (rate, direction).
    let circles: Vec<(f64, i8, f64)> = rates
        .iter()
        .flat_map(|&w| [1i8, -1].map(move |d| (w, d)))
        .map(|(w, d)| {
            let full = std::f64::consts::TAU / w;
            (w, d, clearance(terrain, lim, s, d as f64 * w, 0.0, full))
        })
        .collect();
    let radius_m = |w: f64| lim.speed_mps / w;
    // 1. Level holds: the gentlest rate with a clear circle; the clearer direction.
    for &w in &rates {
        let best = circles
            .iter()
            .filter(|c| c.0 == w && c.2 >= lim.h_min_agl_m)
            .fold(None::<(i8, f64)>, |b, c| match b {
                Some((_, cl)) if cl + 1e-9 >= c.2 => b,
                _ => Some((c.1, c.2)),
            });
        if let Some((dir, cl)) = best {
            let agl_here = s.h_asl_m - terrain.elevation(s.r, s.c);
            let keep = lim.h_min_agl_m
                + HOLD_DESCENT_MARGIN_FRACTION * (lim.h_max_agl_m - lim.h_min_agl_m).max(0.0);
            let vz = if agl_here > lim.h_max_agl_m && cl > keep {
                -((cl - keep) / dt).min(lim.vz_max_mps)
            } else {
                0.0
            };
            return SafeManoeuvre {
                control: Control {
                    heading_rate_rad_s: dir as f64 * w,
                    climb_rate_m_s: vz,
                },
                kind: SafeKind::Hold {
                    direction: dir,
                    radius_m: radius_m(w),
                },
                min_agl_bound_m: cl + vz * dt,
                on_map: true,
            };
        }
    }
    // 2. Climbing holds: the lowest altitude at which a circle clears, if the climb there
    //    (circling at up to v_z,max) clears on its way.
    let mut climb: Option<SafeManoeuvre> = None;
    if lim.vz_max_mps > 1e-9 {
        for &(w, dir, cl) in &circles {
            let deficit = lim.h_min_agl_m - cl;
            if !deficit.is_finite() || deficit <= 0.0 {
                continue;
            }
            let vz = (deficit / dt).min(lim.vz_max_mps);
            let climb_s = deficit / vz;
            let on_way = clearance(terrain, lim, s, dir as f64 * w, vz, climb_s);
            if on_way < lim.h_min_agl_m {
                continue;
            }
            let target = s.h_asl_m + deficit;
            if climb.is_none_or(|b| match b.kind {
                SafeKind::ClimbHold { target_h_asl_m, .. } => target < target_h_asl_m - 1e-9,
                _ => false,
            }) {
                climb = Some(SafeManoeuvre {
                    control: Control {
                        heading_rate_rad_s: dir as f64 * w,
                        climb_rate_m_s: vz,
                    },
                    kind: SafeKind::ClimbHold {
                        direction: dir,
                        radius_m: radius_m(w),
                        target_h_asl_m: target,
                    },
                    min_agl_bound_m: on_way.min(lim.h_min_agl_m),
                    on_map: true,
                });
            }
        }
    }
    if let Some(m) = climb {
        return m;
    }
    // 3. Climb-out: turn at ω_max onto each candidate heading, then straight, climbing.
    let vz = lim.vz_max_mps;
    // (clearance, time on the map, turn, heading).
    let mut best = (f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0f64, s.psi_rad);
    for k in 0..CLIMB_OUT_HEADINGS {
        let target =
            wrap_angle(s.psi_rad + std::f64::consts::TAU * k as f64 / CLIMB_OUT_HEADINGS as f64);
        let d = wrap_angle(target - s.psi_rad);
        let turn_s = (d.abs() / lim.omega_max_rad_s).min(CLIMB_OUT_HORIZON_S);
        let w = d.signum() * lim.omega_max_rad_s;
        let (c1, on1) = if turn_s > 1e-9 {
            clearance_on_map(terrain, lim, s, w, vz, turn_s)
        } else if terrain.contains(s.r, s.c) {
            (f64::INFINITY, 0.0)
        } else {
            (0.0, 0.0)
        };
        let speed_px = lim.speed_mps / terrain.cell_size_m();
        let (r, c, psi) = advance_horizontal(s, w, speed_px, turn_s, Integration::Arc);
        let mid = UavState {
            r,
            c,
            psi_rad: psi,
            h_asl_m: s.h_asl_m + vz * turn_s,
        };
        let (c2, on2) = if on1 >= turn_s - 1e-9 {
            clearance_on_map(
                terrain,
                lim,
                &mid,
                0.0,
                vz,
                (CLIMB_OUT_HORIZON_S - turn_s).max(1e-3),
            )
        } else {
            (f64::INFINITY, 0.0)
        };
        let (cl, on_s) = (c1.min(c2), on1 + on2);
        // The most clearance; then the longest on the map; ties to the smaller turn.
        let better = cl > best.0 + 1e-9
            || ((cl - best.0).abs() <= 1e-9
                && (on_s > best.1 + 1e-9
                    || ((on_s - best.1).abs() <= 1e-9 && d.abs() < best.2.abs())));
        if better {
            best = (cl, on_s, d, target);
        }
    }
    let (cl, on_s, d, target) = best;
    let on = on_s >= CLIMB_OUT_HORIZON_S - 1e-6;
    SafeManoeuvre {
        control: Control {
            heading_rate_rad_s: (d / dt).clamp(-lim.omega_max_rad_s, lim.omega_max_rad_s),
            climb_rate_m_s: vz,
        },
        kind: SafeKind::ClimbOut {
            heading_rad: target,
        },
        min_agl_bound_m: cl,
        on_map: on,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Georef;

    fn terrain(f: impl Fn(usize, usize) -> f32) -> Terrain {
        terrain_sized(300, 300, f)
    }

    /// `rows × cols` cells of 30 m, elevation `f(row, col)`.
    fn terrain_sized(rows: usize, cols: usize, f: impl Fn(usize, usize) -> f32) -> Terrain {
        let z = (0..rows * cols).map(|k| f(k / cols, k % cols)).collect();
        Terrain::new(rows, cols, 30.0, z, Georef::synthetic()).unwrap()
    }

    /// Flies `secs` of safe manoeuvres re-chosen every `dt` with the strict plant in 0.1 s
    /// steps; returns (lowest bilinear AGL, highest altitude ASL, final state, kinds seen).
    fn fly(
        t: &Terrain,
        lim: &UavLimits,
        s0: UavState,
        secs: f64,
    ) -> (f64, f64, UavState, Vec<SafeKind>) {
        use crate::kinematics::{AltitudeModel, step};
        let dt = 3.0;
        let (mut s, mut lo, mut hi, mut kinds) = (s0, f64::INFINITY, s0.h_asl_m, Vec::new());
        for _ in 0..(secs / dt) as usize {
            let m = safe_manoeuvre(t, lim, &s, 0.5, dt);
            assert!(m.min_agl_bound_m >= lim.h_min_agl_m, "{m:?} from {s:?}");
            kinds.push(m.kind);
            for _ in 0..30 {
                s = step(
                    &s,
                    m.control.heading_rate_rad_s,
                    m.control.climb_rate_m_s,
                    0.1,
                    t,
                    lim,
                    AltitudeModel::Strict,
                    Integration::Arc,
                )
                .0;
                lo = lo.min(s.h_asl_m - t.elevation(s.r, s.c));
                hi = hi.max(s.h_asl_m);
            }
        }
        (lo, hi, s, kinds)
    }

    #[test]
    fn holds_over_flat_ground_and_climbs_out_along_a_canyon() {
        let lim = UavLimits::default();
        let flat = terrain(|_, _| 100.0);
        let s = UavState {
            r: 150.0,
            c: 150.0,
            psi_rad: 0.0,
            h_asl_m: 200.0,
        };
        let m = safe_manoeuvre(&flat, &lim, &s, 0.5, 3.0);
        assert!(
            matches!(m.kind, SafeKind::Hold { direction: 1, .. }),
            "{m:?}"
        );
        assert_eq!(m.control.climb_rate_m_s, 0.0);
        assert!((m.control.heading_rate_rad_s - 0.5 * lim.omega_max_rad_s).abs() < 1e-12);
        // A canyon 480 m wide running north-south with walls 500 m high: no circle fits, not
        // even a climbing one (the walls are reached a quarter turn in); the climb-out goes
        // straight on along the canyon and keeps h_min along its checked path (the canyon runs
        // 30 km, so the 60 s climb-out stays on the map).
        let canyon = terrain_sized(
            1000,
            300,
            |_, c| {
                if c.abs_diff(150) > 8 { 600.0 } else { 100.0 }
            },
        );
        let north = UavState {
            r: 900.0,
            psi_rad: -std::f64::consts::FRAC_PI_2,
            ..s
        };
        let m = safe_manoeuvre(&canyon, &lim, &north, 0.5, 3.0);
        match m.kind {
            SafeKind::ClimbOut { heading_rad } => {
                assert!((heading_rad - north.psi_rad).abs() < 1e-9, "{m:?}");
                assert!(m.min_agl_bound_m >= lim.h_min_agl_m, "{m:?}");
                assert_eq!(m.control.heading_rate_rad_s, 0.0);
            }
            k => panic!("expected a climb-out, got {k:?}"),
        }
        assert_eq!(m.control.climb_rate_m_s, lim.vz_max_mps);
    }

    #[test]
    fn a_hold_near_the_edge_of_the_map_circles_on_the_map() {
        let lim = UavLimits::default();
        let flat = terrain(|_, _| 100.0);
        // 300 m from the eastern edge, heading north: the gentle circle turning east (radius
        // ~1020 m) would leave the map; turning west it stays on it.
        let s = UavState {
            r: 150.0,
            c: 290.0,
            psi_rad: -std::f64::consts::FRAC_PI_2,
            h_asl_m: 200.0,
        };
        let m = safe_manoeuvre(&flat, &lim, &s, 0.5, 3.0);
        assert!(
            matches!(m.kind, SafeKind::Hold { direction: -1, .. }) && m.on_map,
            "{m:?}"
        );
        let mut st = s;
        let speed_px = lim.speed_mps / flat.cell_size_m();
        for _ in 0..600 {
            let (r, c, psi) = advance_horizontal(
                &st,
                m.control.heading_rate_rad_s,
                speed_px,
                0.1,
                Integration::Arc,
            );
            assert!(flat.contains(r, c), "left the map at ({r:.1}, {c:.1})");
            st = UavState {
                r,
                c,
                psi_rad: psi,
                ..st
            };
        }
    }

    #[test]
    fn a_climb_out_prefers_a_heading_that_stays_on_the_map() {
        let lim = UavLimits::default();
        // Flat ground, 18 km east-west; the aircraft 1.2 km from the western edge,
        // heading west. Two towers 2 km tall stand where the back halves of both tight circles
        // pass (no circle clears, not even a climbing one); straight on, the climb-out leaves
        // the map after 1.2 km; turned round to the east it stays on the map, clear, for its
        // whole 60 s.
        let (rows, cols) = (300usize, 600usize);
        let r_cells = lim.speed_mps / lim.omega_max_rad_s / 30.0;
        let (r0, c0) = (150.0, 40.0);
        let tower = |r: usize, c: usize| {
            [r0 - r_cells, r0 + r_cells].iter().any(|&rc| {
                (r as f64 - rc).abs() <= 0.4 * r_cells
                    && (c as f64 - (c0 + r_cells)).abs() <= 0.4 * r_cells
            })
        };
        let t = terrain_sized(rows, cols, |r, c| if tower(r, c) { 2100.0 } else { 100.0 });
        let west = UavState {
            r: r0,
            c: c0,
            psi_rad: std::f64::consts::PI,
            h_asl_m: 200.0,
        };
        let m = safe_manoeuvre(&t, &lim, &west, 1.0, 3.0);
        match m.kind {
            // Turned round (any heading from the east side: straight on leaves the map).
            SafeKind::ClimbOut { heading_rad } => {
                assert!(wrap_angle(heading_rad).abs() < 0.5, "{m:?}");
            }
            k => panic!("expected a climb-out, got {k:?}"),
        }
        assert!(m.on_map && m.min_agl_bound_m >= lim.h_min_agl_m, "{m:?}");
    }

    #[test]
    fn the_tightest_circle_holds_where_the_gentle_one_would_hit_the_wall() {
        let lim = UavLimits::default();
        // 600 m east of the aircraft: the gentle circle (radius ~1020 m) reaches it, the
        // tightest (v/ω_max ~ 510 m) does not.
        let wall = terrain(|_, c| if c > 170 { 600.0 } else { 100.0 });
        let s = UavState {
            r: 150.0,
            c: 150.0,
            psi_rad: 0.0,
            h_asl_m: 200.0,
        };
        let m = safe_manoeuvre(&wall, &lim, &s, 0.5, 3.0);
        match m.kind {
            SafeKind::Hold { radius_m, .. } => {
                assert!(
                    (radius_m - lim.speed_mps / lim.omega_max_rad_s).abs() < 1e-6,
                    "{m:?}"
                )
            }
            k => panic!("expected the tight hold, got {k:?}"),
        }
        assert_eq!(m.control.climb_rate_m_s, 0.0);
        let (lo, hi, _, _) = fly(&wall, &lim, s, 120.0);
        assert!(lo >= lim.h_min_agl_m, "lowest AGL {lo}");
        assert_eq!(hi, s.h_asl_m);
    }

    #[test]
    fn a_circle_climbs_until_it_clears_and_then_levels() {
        let lim = UavLimits::default();
        // A valley along the heading whose sides rise 0.1 m per m: the level tight circle
        // misses h_min by ~37 m at its far side; circling up at v_z,max clears on the way.
        let valley = terrain(|_, c| 100.0 + 0.1 * 30.0 * (c as f32 - 150.0).abs());
        let s = UavState {
            r: 150.0,
            c: 150.0,
            psi_rad: -std::f64::consts::FRAC_PI_2,
            h_asl_m: 200.0,
        };
        let m = safe_manoeuvre(&valley, &lim, &s, 0.5, 3.0);
        let target = match m.kind {
            SafeKind::ClimbHold { target_h_asl_m, .. } => target_h_asl_m,
            k => panic!("expected a climbing hold, got {k:?}"),
        };
        assert!(target > s.h_asl_m && target < s.h_asl_m + 60.0, "{m:?}");
        assert!(m.control.climb_rate_m_s > 0.0);
        let (lo, hi, end, kinds) = fly(&valley, &lim, s, 180.0);
        assert!(lo >= lim.h_min_agl_m, "lowest AGL {lo}");
        // The climb stopped near where the level circle clears (not a climb without end).
        assert!(hi <= target + 1.0, "highest {hi} vs target {target}");
        assert!(
            matches!(kinds.last(), Some(SafeKind::Hold { .. })),
            "{kinds:?}"
        );
        assert!((end.h_asl_m - hi).abs() < 1e-9);
    }

    #[test]
    fn a_hold_above_the_band_descends_into_it_and_never_below_h_min() {
        let lim = UavLimits::default();
        let flat = terrain(|_, _| 100.0);
        let s = UavState {
            r: 150.0,
            c: 150.0,
            psi_rad: 0.0,
            h_asl_m: 100.0 + lim.h_max_agl_m + 350.0,
        };
        let m = safe_manoeuvre(&flat, &lim, &s, 0.5, 3.0);
        assert!(matches!(m.kind, SafeKind::Hold { .. }), "{m:?}");
        assert!(m.control.climb_rate_m_s < 0.0, "{m:?}");
        let (lo, _, end, _) = fly(&flat, &lim, s, 300.0);
        let agl = end.h_asl_m - 100.0;
        assert!(lo >= lim.h_min_agl_m, "lowest AGL {lo}");
        assert!(
            agl <= lim.h_max_agl_m && agl >= lim.h_min_agl_m,
            "final AGL {agl}"
        );
    }
}

//! Flyable references (strict altitude model): the turn geometry of Risk-A*'s heading-aware
//! search, the conservative AGL-band checks of its pieces, and the filleted reference it emits.
//!
//! The search moves along straight *pieces* (one grid edge, or a turn *macro* of several
//! collinear edges). Between two pieces the heading changes by 0 or ±45°. A turn of `Δ` at a
//! node is flown as an arc of radius `R = v / (turn_rate_fraction · ω_max)` tangent to both
//! pieces, starting `t = R·tan(Δ/2)` before the node and ending `t` after it. Every piece is at
//! least `t` long and a turn macro at least `2t`, so consecutive arcs never overlap. The arc
//! lies inside the triangle (tangent point in, node, tangent point out), so a conservative
//! terrain bound over that triangle's box, with the altitude range of the three points, proves
//! the AGL band over the arc; straight parts are proven piece by piece ([`band_ok_straight`]).
//! The altitude along the filleted path is the polyline's, mapped linearly onto the arc halves,
//! so the climb gradient on an arc is the polyline's times `tan(Δ/2)/(Δ/2)` (1.055 at 45°).

use serde::Serialize;

use crate::kinematics::{Integration, UavLimits, UavState, advance_horizontal, wrap_angle};
use crate::terrain::Terrain;

/// The eight grid directions `(d_row, d_col)` in angular order (E, SE, S, SW, W, NW, N, NE:
/// each 45° clockwise on a north-up map, i.e. increasing grid heading `ψ`).
pub const DIRS: [(i32, i32); 8] = [
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
];

/// Turn geometry of the flyable search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnGeometry {
    /// Turn radius `R` [m].
    pub radius_m: f64,
    /// Tangent length of a 45° turn, `R·tan(22.5°)` [m].
    pub tangent_45_m: f64,
}

impl TurnGeometry {
    /// The geometry at the limits' speed and `turn_rate_fraction · ω_max`.
    pub fn new(lim: &UavLimits, turn_rate_fraction: f64) -> Self {
        let radius_m = lim.speed_mps / (turn_rate_fraction * lim.omega_max_rad_s);
        TurnGeometry {
            radius_m,
            tangent_45_m: radius_m * (std::f64::consts::FRAC_PI_8).tan(),
        }
    }
}

/// AGL band `[h_min, h_max]` over the straight piece from `(ra, ca, ha)` to `(rb, cb, hb)`
/// (grid coordinates, altitude linear along it): cut into pieces of at most one DEM cell, each
/// bounded by [`Terrain::bounds_along`]. True when the whole continuous piece is in the band.
pub fn band_ok_straight(
    terrain: &Terrain,
    lim: &UavLimits,
    a: (f64, f64, f64),
    b: (f64, f64, f64),
) -> bool {
    let mut bounds = Vec::new();
    piece_bounds(terrain, (a.0, a.1), (b.0, b.1), &mut bounds);
    band_ok_with(&bounds, a.2, b.2, lim)
}

/// The terrain's maximum over one piece and `Ẑ` at its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceBounds {
    /// Upper bound (exact maximum) of `Ẑ` along the piece [m].
    pub hi_m: f64,
    /// `Ẑ` at the piece's end [m].
    pub z_end_m: f64,
}

/// Terrain bounds of the `n = ⌈d_cells⌉` equal pieces of the straight segment `a → b` (grid
/// coordinates) into `out` (cleared first).
pub fn piece_bounds(terrain: &Terrain, a: (f64, f64), b: (f64, f64), out: &mut Vec<PieceBounds>) {
    out.clear();
    let d = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let n = (d.ceil() as usize).max(1);
    let mut prev = a;
    for k in 1..=n {
        let f = k as f64 / n as f64;
        let p = (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
        out.push(PieceBounds {
            hi_m: terrain.max_on_segment(prev.0, prev.1, p.0, p.1, 0.0),
            z_end_m: terrain.elevation(p.0, p.1),
        });
        prev = p;
    }
}

/// Memo of [`piece_bounds`] for one search: the bounds of a straight piece depend only on the
/// terrain and the piece's ends, and a search expands a planning cell at many layers, incoming
/// directions and time labels with the same few outgoing pieces. Keyed by planning cell and
/// move slot (`0..slots_per_cell`, chosen by the caller); the stored bounds are the values
/// [`piece_bounds`] returns, so a search with the memo makes the same decisions as one
/// without (`capacity_pieces = 0`: no memo, every piece recomputed; the exact reference path).
/// Past `capacity_pieces` stored pieces new keys are computed into a scratch buffer.
#[derive(Debug)]
pub struct PieceMemo {
    slots_per_cell: usize,
    /// Per key: `(offset + 1) << 32 | len` into `arena`, `0` = not stored (a zeroed
    /// allocation: the pages of keys never asked for are never touched).
    index: Vec<u64>,
    arena: Vec<PieceBounds>,
    scratch: Vec<PieceBounds>,
    capacity_pieces: usize,
}

impl PieceMemo {
    /// A memo over `cells` planning cells with `slots_per_cell` move slots each, storing at
    /// most `capacity_pieces` pieces (`0`: no memo).
    pub fn new(cells: usize, slots_per_cell: usize, capacity_pieces: usize) -> Self {
        let capacity_pieces = capacity_pieces.min(u32::MAX as usize - 2);
        let index = if capacity_pieces > 0 {
            vec![0u64; cells * slots_per_cell]
        } else {
            Vec::new()
        };
        PieceMemo {
            slots_per_cell,
            index,
            arena: Vec::new(),
            scratch: Vec::new(),
            capacity_pieces,
        }
    }

    /// The [`piece_bounds`] of `a → b`, the piece of move slot `slot` out of planning cell
    /// `cell` (the caller guarantees that a key always names the same piece).
    pub fn get(
        &mut self,
        terrain: &Terrain,
        cell: usize,
        slot: usize,
        a: (f64, f64),
        b: (f64, f64),
    ) -> &[PieceBounds] {
        debug_assert!(slot < self.slots_per_cell);
        let key = cell * self.slots_per_cell + slot;
        if let Some(&packed) = self.index.get(key) {
            if packed != 0 {
                let off = (packed >> 32) as usize - 1;
                return &self.arena[off..off + (packed & 0xffff_ffff) as usize];
            }
            piece_bounds(terrain, a, b, &mut self.scratch);
            if self.arena.len() + self.scratch.len() <= self.capacity_pieces {
                let off = self.arena.len();
                self.arena.extend_from_slice(&self.scratch);
                self.index[key] = ((off as u64 + 1) << 32) | self.scratch.len() as u64;
                return &self.arena[off..];
            }
            return &self.scratch;
        }
        piece_bounds(terrain, a, b, &mut self.scratch);
        &self.scratch
    }
}

/// The band test of [`band_ok_straight`] on pre-computed piece bounds, for the altitude
/// linear from `ha` to `hb` along the segment: the floor `h_min` over the whole continuous
/// segment (terrain upper bounds), the ceiling `h_max` at every piece end (`Ẑ` there: the
/// ceiling is a stay-low limit, not a safety one; a lower bound over a gorge's box would ban
/// flying over it at all).
pub fn band_ok_with(bounds: &[PieceBounds], ha: f64, hb: f64, lim: &UavLimits) -> bool {
    let n = bounds.len();
    bounds.iter().enumerate().all(|(k, pb)| {
        let h0 = ha + (hb - ha) * k as f64 / n as f64;
        let h1 = ha + (hb - ha) * (k + 1) as f64 / n as f64;
        h0.min(h1) - pb.hi_m >= lim.h_min_agl_m - 1e-9 && h1 - pb.z_end_m <= lim.h_max_agl_m + 1e-9
    })
}

/// AGL band over the arc of a turn at `node` between the tangent points `t_in` and `t_out`:
/// the arc lies in the triangle of the three points and its altitude between theirs.
pub fn band_ok_turn(
    terrain: &Terrain,
    lim: &UavLimits,
    t_in: (f64, f64, f64),
    node: (f64, f64, f64),
    t_out: (f64, f64, f64),
) -> bool {
    let pts = [t_in, node, t_out];
    let (r0, r1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        });
    let (c0, c1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let (h0, h1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.2), hi.max(p.2))
        });
    let _ = h1;
    let bd = terrain.bounds_in_box(r0, r1, c0, c1);
    // The floor over the arc; the ceiling at the three points (see `band_ok_with`).
    h0 - bd.hi_m >= lim.h_min_agl_m - 1e-9
        && pts
            .iter()
            .all(|p| p.2 - terrain.elevation(p.0, p.1) <= lim.h_max_agl_m + 1e-9)
}

/// One leg of a flyable reference: a constant heading rate and climb rate for a duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightLeg {
    /// Pose at the leg's start (grid coordinates, grid heading).
    pub start: UavState,
    /// Duration at the planned speed [s].
    pub duration_s: f64,
    /// Heading rate [rad/s] (grid convention).
    pub heading_rate_rad_s: f64,
    /// Climb rate [m/s].
    pub climb_rate_m_s: f64,
}

/// Builds the filleted legs through `poly` (grid coordinates and ASL altitude) at speed
/// `speed_mps` with turn radius `radius_m`: straight legs between tangent points, an arc at
/// every vertex whose heading changes. Where a vertex's tangent length does not fit (more than
/// half of an adjacent piece, e.g. at the start and goal stubs), the arc is shrunk to fit.
pub fn fillet_legs(
    poly: &[(f64, f64, f64)],
    cell_size_m: f64,
    speed_mps: f64,
    radius_m: f64,
) -> Vec<FlightLeg> {
    let n = poly.len();
    if n < 2 {
        return Vec::new();
    }
    let s = cell_size_m;
    let len = |a: (f64, f64, f64), b: (f64, f64, f64)| {
        ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt() * s
    };
    let heading = |a: (f64, f64, f64), b: (f64, f64, f64)| (b.0 - a.0).atan2(b.1 - a.1);
    // Tangent length at each vertex [m] (0 at the ends and where the heading does not change).
    let mut tan = vec![0.0; n];
    let mut turn = vec![0.0; n];
    for k in 1..n - 1 {
        let d = wrap_angle(heading(poly[k], poly[k + 1]) - heading(poly[k - 1], poly[k]));
        if d.abs() > 1e-9 {
            turn[k] = d;
            tan[k] = radius_m * (d.abs() / 2.0).tan();
        }
    }
    // Shrink tangents that do not fit: two tangents on one piece share it.
    for k in 1..n - 1 {
        let lin = len(poly[k - 1], poly[k]);
        let lout = len(poly[k], poly[k + 1]);
        let cap_in = if tan[k - 1] > 0.0 { lin / 2.0 } else { lin };
        let cap_out = if tan[k + 1] > 0.0 { lout / 2.0 } else { lout };
        let cap = cap_in.min(cap_out);
        if tan[k] > cap {
            tan[k] = cap;
        }
    }
    let point_along = |a: (f64, f64, f64), b: (f64, f64, f64), from_a_m: f64| {
        let l = len(a, b);
        let f = if l > 0.0 { from_a_m / l } else { 0.0 };
        (
            a.0 + f * (b.0 - a.0),
            a.1 + f * (b.1 - a.1),
            a.2 + f * (b.2 - a.2),
        )
    };
    let mut legs = Vec::new();
    let push_straight = |from: (f64, f64, f64), to: (f64, f64, f64), legs: &mut Vec<FlightLeg>| {
        let l = len(from, to);
        if l <= 1e-9 {
            return;
        }
        let dur = l / speed_mps;
        legs.push(FlightLeg {
            start: UavState {
                r: from.0,
                c: from.1,
                psi_rad: heading(from, to),
                h_asl_m: from.2,
            },
            duration_s: dur,
            heading_rate_rad_s: 0.0,
            climb_rate_m_s: (to.2 - from.2) / dur,
        });
    };
    let mut cur = poly[0];
    for k in 1..n {
        let (a, b) = (poly[k - 1], poly[k]);
        let lab = len(a, b);
        if k == n - 1 || tan[k] <= 0.0 {
            push_straight(cur, b, &mut legs);
            cur = b;
            continue;
        }
        let t = tan[k];
        let t_in = point_along(a, b, lab - t);
        let c_next = poly[k + 1];
        let t_out = point_along(b, c_next, t);
        push_straight(cur, t_in, &mut legs);
        // The arc: radius t / tan(|Δ|/2), two halves mapped onto t_in → node → t_out.
        let d = turn[k];
        let r_m = t / (d.abs() / 2.0).tan();
        let half = r_m * d.abs() / 2.0;
        let dur = half / speed_mps;
        let omega = d.signum() * speed_mps / r_m;
        let psi_in = heading(a, b);
        let mid = advance_horizontal(
            &UavState {
                r: t_in.0,
                c: t_in.1,
                psi_rad: psi_in,
                h_asl_m: t_in.2,
            },
            omega,
            speed_mps / s,
            dur,
            Integration::Arc,
        );
        legs.push(FlightLeg {
            start: UavState {
                r: t_in.0,
                c: t_in.1,
                psi_rad: psi_in,
                h_asl_m: t_in.2,
            },
            duration_s: dur,
            heading_rate_rad_s: omega,
            climb_rate_m_s: (b.2 - t_in.2) / dur,
        });
        legs.push(FlightLeg {
            start: UavState {
                r: mid.0,
                c: mid.1,
                psi_rad: mid.2,
                h_asl_m: b.2,
            },
            duration_s: dur,
            heading_rate_rad_s: omega,
            climb_rate_m_s: (t_out.2 - b.2) / dur,
        });
        cur = t_out;
    }
    legs
}

/// Points `(r, c, h_asl)` along `legs` at most `spacing_m` apart (the first leg's start and
/// every leg's end included), for resampling into a reference path.
pub fn sample_legs(
    legs: &[FlightLeg],
    cell_size_m: f64,
    speed_mps: f64,
    spacing_m: f64,
) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    if let Some(l) = legs.first() {
        out.push((l.start.r, l.start.c, l.start.h_asl_m));
    }
    for l in legs {
        let len = l.duration_s * speed_mps;
        let k = ((len / spacing_m).ceil() as usize).max(1);
        for q in 1..=k {
            let tau = l.duration_s * q as f64 / k as f64;
            let (r, c, _) = advance_horizontal(
                &l.start,
                l.heading_rate_rad_s,
                speed_mps / cell_size_m,
                tau,
                Integration::Arc,
            );
            out.push((r, c, l.start.h_asl_m + l.climb_rate_m_s * tau));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fillet_of_a_45_degree_turn_is_tangent_and_continuous() {
        // East 20 cells, then south-east 20 cells, s = 30 m, R = 300 m.
        let poly = [(0.0, 0.0, 100.0), (0.0, 20.0, 110.0), (20.0, 40.0, 120.0)];
        let legs = fillet_legs(&poly, 30.0, 150.0, 300.0);
        assert_eq!(legs.len(), 4);
        // Each leg ends where the next begins (position, heading and altitude).
        for w in legs.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (r, c, psi) = advance_horizontal(
                &a.start,
                a.heading_rate_rad_s,
                5.0,
                a.duration_s,
                Integration::Arc,
            );
            let h = a.start.h_asl_m + a.climb_rate_m_s * a.duration_s;
            assert!(
                (r - b.start.r).abs() < 1e-9 && (c - b.start.c).abs() < 1e-9,
                "{a:?} -> {b:?}"
            );
            assert!(
                wrap_angle(psi - b.start.psi_rad).abs() < 1e-9
                    && (h - b.start.h_asl_m).abs() < 1e-9
            );
        }
        let last = legs[3];
        let (r, c, psi) =
            advance_horizontal(&last.start, 0.0, 5.0, last.duration_s, Integration::Arc);
        assert!((r - 20.0).abs() < 1e-9 && (c - 40.0).abs() < 1e-9);
        assert!((psi - std::f64::consts::FRAC_PI_4).abs() < 1e-9);
        // The arc turns at v / R.
        assert!((legs[1].heading_rate_rad_s - 0.5).abs() < 1e-12);
    }
}

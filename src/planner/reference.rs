//! The reference path `Π_g`: resampled by arc length, with per-point ETA and margin.

use serde::Serialize;

/// One reference point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefPoint {
    /// Row [cells].
    pub r: f64,
    /// Column [cells].
    pub c: f64,
    /// Altitude above sea level [m].
    pub h_asl_m: f64,
    /// Horizontal arc length from the start [m].
    pub s_m: f64,
    /// Estimated time of arrival [s] (same clock as the plan's start time).
    pub eta_s: f64,
    /// Detection margin `η − M` at the ETA with `σ_max` (η when unseen).
    pub margin: f64,
}

/// A reference path resampled by horizontal arc length.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferencePath {
    /// Points, at most `step` metres apart, first = start, last = goal.
    pub points: Vec<RefPoint>,
    /// DEM cell size [m] (to convert cells to metres).
    pub cell_size_m: f64,
}

impl ReferencePath {
    /// Resamples a polyline `(r, c, h_asl)` every `step_m` metres of horizontal arc length,
    /// with ETAs at speed `speed_mps` from `t0_s`; margins are filled by `margin(r, c, h, t)`.
    pub fn from_polyline(
        poly: &[(f64, f64, f64)],
        cell_size_m: f64,
        step_m: f64,
        t0_s: f64,
        speed_mps: f64,
        mut margin: impl FnMut(f64, f64, f64, f64) -> f64,
    ) -> Self {
        let mut cum = vec![0.0];
        for w in poly.windows(2) {
            let d = ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt() * cell_size_m;
            cum.push(cum.last().unwrap() + d);
        }
        let total = *cum.last().unwrap();
        let n = ((total / step_m).ceil() as usize).max(1);
        let mut points = Vec::with_capacity(n + 1);
        let mut seg = 0;
        for k in 0..=n {
            let s = total * k as f64 / n as f64;
            while seg + 2 < cum.len() && cum[seg + 1] < s {
                seg += 1;
            }
            let (a, b) = (poly[seg], poly[(seg + 1).min(poly.len() - 1)]);
            let len = cum.get(seg + 1).copied().unwrap_or(total) - cum[seg];
            let f = if len > 0.0 {
                ((s - cum[seg]) / len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (r, c, h) = (
                a.0 + f * (b.0 - a.0),
                a.1 + f * (b.1 - a.1),
                a.2 + f * (b.2 - a.2),
            );
            let eta = t0_s + s / speed_mps;
            points.push(RefPoint {
                r,
                c,
                h_asl_m: h,
                s_m: s,
                eta_s: eta,
                margin: margin(r, c, h, eta),
            });
        }
        ReferencePath {
            points,
            cell_size_m,
        }
    }

    /// Total horizontal length [m].
    pub fn length_m(&self) -> f64 {
        self.points.last().map(|p| p.s_m).unwrap_or(0.0)
    }

    /// Interpolated `(r, c, h_asl)` at arc length `s_m` (clamped to the path).
    pub fn at(&self, s_m: f64) -> (f64, f64, f64) {
        let s = s_m.clamp(0.0, self.length_m());
        let i = self
            .points
            .partition_point(|p| p.s_m <= s)
            .clamp(1, self.points.len().max(2) - 1);
        if self.points.len() < 2 {
            let p = self.points[0];
            return (p.r, p.c, p.h_asl_m);
        }
        let (a, b) = (self.points[i - 1], self.points[i]);
        let len = b.s_m - a.s_m;
        let f = if len > 0.0 { (s - a.s_m) / len } else { 0.0 };
        (
            a.r + f * (b.r - a.r),
            a.c + f * (b.c - a.c),
            a.h_asl_m + f * (b.h_asl_m - a.h_asl_m),
        )
    }

    /// Planned time of arrival [s] at arc length `s_m` (interpolated, clamped to the path).
    pub fn eta_at(&self, s_m: f64) -> f64 {
        match self.points.as_slice() {
            [] => 0.0,
            [p] => p.eta_s,
            pts => {
                let s = s_m.clamp(0.0, self.length_m());
                let i = pts.partition_point(|p| p.s_m <= s).clamp(1, pts.len() - 1);
                let (a, b) = (pts[i - 1], pts[i]);
                let len = b.s_m - a.s_m;
                let f = if len > 0.0 { (s - a.s_m) / len } else { 0.0 };
                a.eta_s + f * (b.eta_s - a.eta_s)
            }
        }
    }

    /// How far behind this path's schedule an aircraft at `(r, c)` is at `t_s` [s]: `t_s`
    /// minus the planned ETA of the closest point (negative: ahead).
    pub fn schedule_lag_s(&self, r: f64, c: f64, t_s: f64) -> f64 {
        t_s - self.eta_at(self.closest_s(r, c, 0.0, f64::INFINITY))
    }

    /// Arc length [m] of the point of the path closest to `(r, c)`, searched only where
    /// `s ∈ [s_lo, s_hi]` (use `0, f64::INFINITY` for the whole path).
    pub fn closest_s(&self, r: f64, c: f64, s_lo: f64, s_hi: f64) -> f64 {
        let mut best = (f64::INFINITY, s_lo.clamp(0.0, self.length_m()));
        for w in self.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b.s_m < s_lo || a.s_m > s_hi {
                continue;
            }
            let (dr, dc) = (b.r - a.r, b.c - a.c);
            let l2 = dr * dr + dc * dc;
            let f = if l2 > 0.0 {
                (((r - a.r) * dr + (c - a.c) * dc) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (qr, qc) = (a.r + f * dr, a.c + f * dc);
            let d = (r - qr).powi(2) + (c - qc).powi(2);
            let s = (a.s_m + f * (b.s_m - a.s_m)).clamp(s_lo, s_hi);
            if d < best.0 {
                best = (d, s);
            }
        }
        best.1
    }

    /// Smallest per-point margin.
    pub fn min_margin(&self) -> f64 {
        self.points
            .iter()
            .map(|p| p.margin)
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_and_closest() {
        // An L: 10 cells east then 10 cells south, s = 30 m -> 600 m total.
        let poly = [(0.0, 0.0, 100.0), (0.0, 10.0, 100.0), (10.0, 10.0, 200.0)];
        let p = ReferencePath::from_polyline(&poly, 30.0, 100.0, 5.0, 150.0, |_, _, _, _| 1.0);
        assert_eq!(p.points.len(), 7);
        assert!((p.length_m() - 600.0).abs() < 1e-9);
        let mid = p.points[3];
        assert!(
            (mid.r - 0.0).abs() < 1e-9
                && (mid.c - 10.0).abs() < 1e-9
                && (mid.eta_s - 7.0).abs() < 1e-9
        );
        assert!((p.points[6].h_asl_m - 200.0).abs() < 1e-9);
        assert!((p.closest_s(5.0, 12.0, 0.0, f64::INFINITY) - 450.0).abs() < 1e-9);
        let (r, c, h) = p.at(450.0);
        assert!((r - 5.0).abs() < 1e-9 && (c - 10.0).abs() < 1e-9 && (h - 150.0).abs() < 1e-9);
    }
}

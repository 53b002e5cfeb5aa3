//! Conservative terrain bounds over areas and path pieces.
//!
//! The bilinear surface `Ẑ` (MODEL §1) over one cell `[i, i+1] × [j, j+1]` lies between the
//! smallest and the largest of its four corner samples. So the samples with row index
//! `⌊r_min⌋ ..= ⌈r_max⌉` and column index `⌊c_min⌋ ..= ⌈c_max⌉` bound `Ẑ` over the whole box
//! `[r_min, r_max] × [c_min, c_max]`: every point of a path inside the box is at most
//! [`TerrainBounds::hi_m`] and at least [`TerrainBounds::lo_m`] — a guarantee for the continuous
//! path, not only at samples. Coordinates outside the grid are clamped to its edge, as
//! [`Terrain::elevation`] does.

use super::Terrain;

/// Lower and upper bounds of the bilinear terrain over an area [m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainBounds {
    /// No point of the area has `Ẑ` below this [m].
    pub lo_m: f64,
    /// No point of the area has `Ẑ` above this [m].
    pub hi_m: f64,
}

impl TerrainBounds {
    /// The bounds of the union of two areas.
    pub fn union(self, o: TerrainBounds) -> TerrainBounds {
        TerrainBounds {
            lo_m: self.lo_m.min(o.lo_m),
            hi_m: self.hi_m.max(o.hi_m),
        }
    }
}

/// Rounding pad: the bilinear value in f64 of f32 corners may exceed a corner by rounding.
const PAD_M: f64 = 1e-6;

impl Terrain {
    /// Bounds of `Ẑ` over the box `[r0, r1] × [c0, c1]` (grid coordinates, any order).
    pub fn bounds_in_box(&self, r0: f64, r1: f64, c0: f64, c1: f64) -> TerrainBounds {
        let rows = self.rows();
        let cols = self.cols();
        let clamp_r = |r: f64| r.clamp(0.0, (rows - 1) as f64);
        let clamp_c = |c: f64| c.clamp(0.0, (cols - 1) as f64);
        let (ra, rb) = (clamp_r(r0.min(r1)), clamp_r(r0.max(r1)));
        let (ca, cb) = (clamp_c(c0.min(c1)), clamp_c(c0.max(c1)));
        let (i0, i1) = (ra.floor() as usize, (rb.ceil() as usize).min(rows - 1));
        let (j0, j1) = (ca.floor() as usize, (cb.ceil() as usize).min(cols - 1));
        let z = self.samples();
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for i in i0..=i1 {
            for &v in &z[i * cols + j0..=i * cols + j1] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        TerrainBounds {
            lo_m: lo as f64 - PAD_M,
            hi_m: hi as f64 + PAD_M,
        }
    }

    /// Bounds of `Ẑ` along the path piece from `(ra, ca)` to `(rb, cb)` that stays within
    /// `pad_cells` of the chord (0 for a straight piece; the sagitta for an arc).
    pub fn bounds_along(
        &self,
        ra: f64,
        ca: f64,
        rb: f64,
        cb: f64,
        pad_cells: f64,
    ) -> TerrainBounds {
        self.bounds_in_box(
            ra.min(rb) - pad_cells,
            ra.max(rb) + pad_cells,
            ca.min(cb) - pad_cells,
            ca.max(cb) + pad_cells,
        )
    }
}

/// The sagitta bound [cells] of an arc piece with chord `chord` flown at radius `radius`
/// (both in cells): the arc stays within this distance of its chord. `radius = ∞` for a
/// straight piece.
#[inline]
pub fn arc_pad_cells(chord: f64, radius: f64) -> f64 {
    if !radius.is_finite() || radius <= 0.0 {
        return 0.0;
    }
    if chord >= radius {
        return radius;
    }
    // s = R − √(R² − (c/2)²) ≤ c² / (4R) for c ≤ R; a small absolute pad covers rounding.
    chord * chord / (4.0 * radius) + 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Georef;
    use rand::{Rng, SeedableRng};

    #[test]
    fn bounds_hold_between_samples() {
        // White-noise terrain: the worst case for a sampled check.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (rows, cols) = (40, 50);
        let z: Vec<f32> = (0..rows * cols)
            .map(|_| rng.random_range(0.0..500.0))
            .collect();
        let t = Terrain::new(rows, cols, 30.0, z, Georef::synthetic()).unwrap();
        for _ in 0..2000 {
            let (ra, ca) = (rng.random_range(-2.0..42.0), rng.random_range(-2.0..52.0));
            let (rb, cb) = (
                ra + rng.random_range(-1.5..1.5),
                ca + rng.random_range(-1.5..1.5),
            );
            let b = t.bounds_along(ra, ca, rb, cb, 0.0);
            for k in 0..=200 {
                let f = k as f64 / 200.0;
                let e = t.elevation(ra + f * (rb - ra), ca + f * (cb - ca));
                assert!(
                    e >= b.lo_m && e <= b.hi_m,
                    "{e} outside [{}, {}]",
                    b.lo_m,
                    b.hi_m
                );
            }
        }
    }

    #[test]
    fn sagitta_bound() {
        // A quarter of a circle of radius 10 has chord 10·√2 and sagitta 10 − 10/√2 ≈ 2.93.
        let pad = arc_pad_cells(10.0 * 2f64.sqrt(), 10.0);
        assert!(pad >= 10.0 - 10.0 / 2f64.sqrt());
        assert_eq!(arc_pad_cells(1.0, f64::INFINITY), 0.0);
    }
}

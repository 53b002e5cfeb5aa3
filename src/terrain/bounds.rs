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

impl Terrain {
    /// Bounds of `Ẑ` along a path piece within `pad_cells` of the straight segment
    /// `(ra, ca) → (rb, cb)`: the upper bound from [`Terrain::max_on_segment`] (exact along the
    /// segment), the lower bound from the box of [`Terrain::bounds_along`].
    pub fn bounds_on_segment(
        &self,
        ra: f64,
        ca: f64,
        rb: f64,
        cb: f64,
        pad_cells: f64,
    ) -> TerrainBounds {
        TerrainBounds {
            lo_m: self.bounds_along(ra, ca, rb, cb, pad_cells).lo_m,
            hi_m: self.max_on_segment(ra, ca, rb, cb, pad_cells),
        }
    }

    /// The largest `Ẑ` on the straight segment `(ra, ca) → (rb, cb)` (grid coordinates), plus
    /// `pad_cells` times a bound of the terrain's slope there (for a path that stays within
    /// `pad_cells` of the segment, e.g. an arc and its chord). Exact for `pad_cells = 0`
    /// (up to a 1e-6 m rounding pad): in every cell the segment crosses, `Ẑ` along it is a
    /// quadratic in the segment parameter whose maximum is at an end or at its vertex.
    pub fn max_on_segment(&self, ra: f64, ca: f64, rb: f64, cb: f64, pad_cells: f64) -> f64 {
        let rows = self.rows();
        let cols = self.cols();
        let (rmax, cmax) = ((rows - 1) as f64, (cols - 1) as f64);
        let (ra, rb) = (ra.clamp(0.0, rmax), rb.clamp(0.0, rmax));
        let (ca, cb) = (ca.clamp(0.0, cmax), cb.clamp(0.0, cmax));
        let (dr, dc) = (rb - ra, cb - ca);
        // Parameters where the segment crosses grid lines, in order.
        let mut cuts: [f64; 64] = [0.0; 64];
        let mut n = 0;
        let mut push = |t: f64, n: &mut usize| {
            if t > 0.0 && t < 1.0 && *n < 62 {
                cuts[*n] = t;
                *n += 1;
            }
        };
        for (x0, dx) in [(ra, dr), (ca, dc)] {
            if dx.abs() > 1e-12 {
                let (lo, hi) = (x0.min(x0 + dx), x0.max(x0 + dx));
                let mut g = lo.floor() + 1.0;
                while g < hi {
                    push((g - x0) / dx, &mut n);
                    g += 1.0;
                }
            }
        }
        let wide = n >= 62;
        if wide {
            // A long segment: fall back to the box bound (still an upper bound).
            return self.bounds_along(ra, ca, rb, cb, pad_cells).hi_m;
        }
        let ts = &mut cuts[..n];
        ts.sort_by(f64::total_cmp);
        let z = self.samples();
        let mut best = f64::NEG_INFINITY;
        let mut slope = 0.0f64;
        let mut t0 = 0.0;
        for t1 in ts.iter().copied().chain(std::iter::once(1.0)) {
            let tm = 0.5 * (t0 + t1);
            let (rm, cm) = (ra + tm * dr, ca + tm * dc);
            let i = (rm.floor() as usize).min(rows - 2);
            let j = (cm.floor() as usize).min(cols - 2);
            let idx = i * cols + j;
            let (z00, z01) = (z[idx] as f64, z[idx + 1] as f64);
            let (z10, z11) = (z[idx + cols] as f64, z[idx + cols + 1] as f64);
            // Ẑ(a, b) = z00 + (z10 − z00) a + (z01 − z00) b + (z00 − z01 − z10 + z11) a b with
            // a = r − i = a0 + t dr, b = c − j = b0 + t dc.
            let (a0, b0) = (ra - i as f64, ca - j as f64);
            let (p, q, w) = (z10 - z00, z01 - z00, z00 - z01 - z10 + z11);
            let f = |t: f64| {
                let (a, b) = (a0 + t * dr, b0 + t * dc);
                z00 + p * a + q * b + w * a * b
            };
            let mut m = f(t0).max(f(t1));
            let qa = w * dr * dc;
            if qa < 0.0 {
                let qb = p * dr + q * dc + w * (a0 * dc + b0 * dr);
                let tv = -qb / (2.0 * qa);
                if tv > t0 && tv < t1 {
                    m = m.max(f(tv));
                }
            }
            best = best.max(m);
            if pad_cells > 0.0 {
                let lo = z00.min(z01).min(z10).min(z11);
                let hi = z00.max(z01).max(z10).max(z11);
                slope = slope.max(2.0 * (hi - lo));
            }
            t0 = t1;
        }
        best + slope * pad_cells + PAD_M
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

    /// White noise on a 40 × 50 grid (the worst case for a sampled check) and its RNG.
    fn noise_terrain(seed: u64) -> (Terrain, rand_chacha::ChaCha8Rng) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let z: Vec<f32> = (0..40 * 50).map(|_| rng.random_range(0.0..500.0)).collect();
        (
            Terrain::new(40, 50, 30.0, z, Georef::synthetic()).unwrap(),
            rng,
        )
    }

    #[test]
    fn bounds_hold_between_samples() {
        let (t, mut rng) = noise_terrain(3);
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
    fn segment_maximum_is_exact_and_an_upper_bound() {
        let (t, mut rng) = noise_terrain(5);
        let mut tight = 0;
        for _ in 0..3000 {
            let (ra, ca) = (rng.random_range(0.0..39.0), rng.random_range(0.0..49.0));
            let (rb, cb) = (
                (ra + rng.random_range(-6.0..6.0f64)).clamp(0.0, 39.0),
                (ca + rng.random_range(-6.0..6.0f64)).clamp(0.0, 49.0),
            );
            let m = t.max_on_segment(ra, ca, rb, cb, 0.0);
            let mut dense = f64::NEG_INFINITY;
            for k in 0..=4000 {
                let f = k as f64 / 4000.0;
                dense = dense.max(t.elevation(ra + f * (rb - ra), ca + f * (cb - ca)));
            }
            assert!(dense <= m, "dense {dense} above the bound {m}");
            // Exact: 4000 samples of a segment ≤ 8.5 cells long on a surface rising ≤ 1000 m
            // per cell miss the maximum by at most ~1 m.
            if m - dense < 1.5 {
                tight += 1;
            }
            assert!(m <= t.bounds_along(ra, ca, rb, cb, 0.0).hi_m + 1e-9);
        }
        assert_eq!(tight, 3000, "maxima more than 1.5 m above dense sampling");
    }

    #[test]
    fn sagitta_bound() {
        // A quarter of a circle of radius 10 has chord 10·√2 and sagitta 10 − 10/√2 ≈ 2.93.
        let pad = arc_pad_cells(10.0 * 2f64.sqrt(), 10.0);
        assert!(pad >= 10.0 - 10.0 / 2f64.sqrt());
        assert_eq!(arc_pad_cells(1.0, f64::INFINITY), 0.0);
    }
}

//! Terrain (MODEL §1): a DEM grid with bilinear elevation and the sampled line-of-sight test.
//!
//! Elevations are metres above the geoid, stored row-major with row 0 at the north edge.

mod geotiff;
mod nodata;
mod synthetic;

pub use geotiff::{
    DemError, DemSampleFormat, NodataPolicy, WriteCompression, read_geotiff, write_geotiff,
};
pub use synthetic::{SyntheticTerrain, SyntheticTerrainError};

use crate::geo::{Georef, GridGeometry};

/// A point with an altitude above sea level, in grid coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint3 {
    /// Row [cells].
    pub r: f64,
    /// Column [cells].
    pub c: f64,
    /// Altitude above sea level [m].
    pub h_asl_m: f64,
}

/// A digital elevation model on a square grid.
#[derive(Debug, Clone)]
pub struct Terrain {
    geometry: GridGeometry,
    z: Vec<f32>,
    georef: Georef,
    min_m: f64,
    max_m: f64,
    /// Maximum elevation per block of `BLOCK` x `BLOCK` cells (corners included), row-major.
    block_max: Vec<f32>,
    block_cols: usize,
}

/// Block size of the max pyramid used to skip LOS samples that cannot be blocked.
const BLOCK: usize = 8;

impl Terrain {
    /// Builds a terrain from row-major elevations [m]. `z.len()` must be `rows * cols`, with at
    /// least 2 rows and 2 columns, all values finite, and `cell_size_m > 0`.
    pub fn new(
        rows: usize,
        cols: usize,
        cell_size_m: f64,
        z: Vec<f32>,
        georef: Georef,
    ) -> Result<Self, DemError> {
        if rows < 2 || cols < 2 {
            return Err(DemError::TooSmall { rows, cols });
        }
        if !(cell_size_m.is_finite() && cell_size_m > 0.0) {
            return Err(DemError::BadPixelSize { value: cell_size_m });
        }
        if z.len() != rows * cols {
            return Err(DemError::Truncated {
                expected: rows * cols,
                got: z.len(),
            });
        }
        if let Some(i) = z.iter().position(|v| !v.is_finite()) {
            return Err(DemError::NonFinite {
                row: i / cols,
                col: i % cols,
            });
        }
        let (mut min_m, mut max_m) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in &z {
            min_m = min_m.min(v as f64);
            max_m = max_m.max(v as f64);
        }
        let (block_rows, block_cols) = ((rows - 1).div_ceil(BLOCK), (cols - 1).div_ceil(BLOCK));
        let mut block_max = vec![f32::NEG_INFINITY; block_rows * block_cols];
        for (bi, row) in block_max.chunks_mut(block_cols).enumerate() {
            for (bj, m) in row.iter_mut().enumerate() {
                for r in bi * BLOCK..=((bi + 1) * BLOCK).min(rows - 1) {
                    for c in bj * BLOCK..=((bj + 1) * BLOCK).min(cols - 1) {
                        *m = m.max(z[r * cols + c]);
                    }
                }
            }
        }
        Ok(Terrain {
            geometry: GridGeometry {
                rows,
                cols,
                cell_size_m,
            },
            z,
            georef,
            min_m,
            max_m,
            block_max,
            block_cols,
        })
    }

    /// Upper bound of `Ẑ` over the block containing `(r, c)` (clamped into the grid).
    #[inline]
    fn block_bound(&self, r: f64, c: f64) -> f64 {
        let rows = self.geometry.rows;
        let cols = self.geometry.cols;
        let i = ((r.clamp(0.0, (rows - 1) as f64) as usize).min(rows - 2)) / BLOCK;
        let j = ((c.clamp(0.0, (cols - 1) as f64) as usize).min(cols - 2)) / BLOCK;
        self.block_max[i * self.block_cols + j] as f64
    }

    /// Grid geometry (size, cell size, conversions).
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }
    /// Georeference of the map origin.
    pub fn georef(&self) -> &Georef {
        &self.georef
    }
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.geometry.rows
    }
    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.geometry.cols
    }
    /// Cell size [m].
    pub fn cell_size_m(&self) -> f64 {
        self.geometry.cell_size_m
    }
    /// Lowest elevation [m].
    pub fn min_elevation_m(&self) -> f64 {
        self.min_m
    }
    /// Highest elevation [m].
    pub fn max_elevation_m(&self) -> f64 {
        self.max_m
    }
    /// Row-major elevation samples [m].
    pub fn samples(&self) -> &[f32] {
        &self.z
    }
    /// Elevation of cell `(row, col)` [m]. Panics when out of range.
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.z[row * self.geometry.cols + col] as f64
    }
    /// True when `(r, c)` lies inside the sampled area.
    pub fn contains(&self, r: f64, c: f64) -> bool {
        self.geometry.contains(r, c)
    }

    /// Bilinear elevation `Ẑ(r, c)` [m] (MODEL §1). Coordinates outside the grid are clamped to
    /// its edge; callers that care check [`Terrain::contains`] first.
    #[inline]
    pub fn elevation(&self, r: f64, c: f64) -> f64 {
        let rows = self.geometry.rows;
        let cols = self.geometry.cols;
        let r = r.clamp(0.0, (rows - 1) as f64);
        let c = c.clamp(0.0, (cols - 1) as f64);
        // r, c >= 0 here, so truncation is floor (and avoids a libm call).
        let r0 = (r as usize).min(rows - 2);
        let c0 = (c as usize).min(cols - 2);
        let a = r - r0 as f64;
        let b = c - c0 as f64;
        let i = r0 * cols + c0;
        let z00 = self.z[i] as f64;
        let z01 = self.z[i + 1] as f64;
        let z10 = self.z[i + cols] as f64;
        let z11 = self.z[i + cols + 1] as f64;
        (1.0 - a) * (1.0 - b) * z00 + a * (1.0 - b) * z10 + (1.0 - a) * b * z01 + a * b * z11
    }

    /// The sampled line-of-sight test (MODEL §1) between a radar antenna and a target, both ASL.
    ///
    /// Samples `λ_i = i / (N + 1)`, `i = 1..=N`, with `N = max(1, ⌈d_px⌉)` where `d_px` is the
    /// horizontal distance in cells; the ray is blocked when any sample has
    /// `Ẑ + clearance_m >= H(λ_i)`. Returns `true` when visible (every sample clear).
    ///
    /// This is the single LOS entry point of the library: a faster implementation must give
    /// the same or a more conservative (more often visible) answer.
    #[inline]
    pub fn line_of_sight(&self, radar: GridPoint3, target: GridPoint3, clearance_m: f64) -> bool {
        let dr = target.r - radar.r;
        let dc = target.c - radar.c;
        let dh = target.h_asl_m - radar.h_asl_m;
        let d_px = (dr * dr + dc * dc).sqrt();
        let n = (d_px.ceil() as usize).max(1);
        let inv = 1.0 / (n as f64 + 1.0);
        // Walk from the target end: masking terrain is usually near a low-flying target, so a
        // blocked ray is found after few samples. The set of samples is the same either way.
        for i in (1..=n).rev() {
            let l = i as f64 * inv;
            let ray = radar.h_asl_m + l * dh;
            // Skip samples that cannot block: the ray above the highest terrain of the block
            // (an exact bound on the bilinear surface there). The set of samples is unchanged.
            let (r, c) = (radar.r + l * dr, radar.c + l * dc);
            if ray > self.block_bound(r, c) + clearance_m {
                continue;
            }
            if self.elevation(r, c) + clearance_m >= ray {
                return false;
            }
        }
        true
    }

    /// A copy of this terrain on a coarser grid: every `factor`-th sample. Used for figures.
    pub fn decimated(&self, factor: usize) -> Terrain {
        let f = factor.max(1);
        let rows = (self.rows() - 1) / f + 1;
        let cols = (self.cols() - 1) / f + 1;
        let mut z = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                z.push(self.z[i * f * self.cols() + j * f]);
            }
        }
        Terrain::new(
            rows.max(2),
            cols.max(2),
            self.cell_size_m() * f as f64,
            z,
            self.georef.clone(),
        )
        .expect("decimated terrain of a valid terrain is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Terrain {
        // z = 10 r + c on a 3x3 grid.
        let z = (0..9).map(|i| (10 * (i / 3) + i % 3) as f32).collect();
        Terrain::new(3, 3, 30.0, z, Georef::synthetic()).unwrap()
    }

    #[test]
    fn bilinear_hand_values() {
        let t = ramp();
        // GIVEN z = 10r + c (bilinear reproduces planes exactly) WHEN sampled THEN exact.
        assert!((t.elevation(0.5, 0.5) - 5.5).abs() < 1e-12);
        assert!((t.elevation(1.25, 1.75) - 14.25).abs() < 1e-12);
        assert!((t.elevation(2.0, 2.0) - 22.0).abs() < 1e-12);
        // A non-planar cell: z00=0, z01=0, z10=0, z11=4 -> centre = 1.
        let t2 = Terrain::new(2, 2, 1.0, vec![0.0, 0.0, 0.0, 4.0], Georef::synthetic()).unwrap();
        assert!((t2.elevation(0.5, 0.5) - 1.0).abs() < 1e-12);
        assert!((t2.elevation(0.25, 0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn los_blocked_and_clear() {
        // A 100 m ridge in column 5 of flat ground.
        let mut z = vec![0.0f32; 11 * 11];
        for r in 0..11 {
            z[r * 11 + 5] = 100.0;
        }
        let t = Terrain::new(11, 11, 30.0, z, Georef::synthetic()).unwrap();
        let radar = GridPoint3 {
            r: 5.0,
            c: 0.0,
            h_asl_m: 15.0,
        };
        // Target behind the ridge at 50 m: the ray at the ridge is ~32 m < 100 m: blocked.
        assert!(!t.line_of_sight(
            radar,
            GridPoint3 {
                r: 5.0,
                c: 10.0,
                h_asl_m: 50.0
            },
            0.0
        ));
        // Target at 400 m: the ray passes the ridge at ~207 m: clear.
        assert!(t.line_of_sight(
            radar,
            GridPoint3 {
                r: 5.0,
                c: 10.0,
                h_asl_m: 400.0
            },
            0.0
        ));
        // Same side of the ridge: clear.
        assert!(t.line_of_sight(
            radar,
            GridPoint3 {
                r: 5.0,
                c: 3.0,
                h_asl_m: 50.0
            },
            0.0
        ));
        // Clearance epsilon blocks a ray that grazes flat ground at 1 m.
        let flat = Terrain::new(3, 3, 30.0, vec![0.0; 9], Georef::synthetic()).unwrap();
        let a = GridPoint3 {
            r: 0.0,
            c: 0.0,
            h_asl_m: 1.0,
        };
        let b = GridPoint3 {
            r: 2.0,
            c: 2.0,
            h_asl_m: 1.0,
        };
        assert!(flat.line_of_sight(a, b, 0.0));
        assert!(!flat.line_of_sight(a, b, 2.0));
    }

    #[test]
    fn block_bound_covers_the_bilinear_surface() {
        // GIVEN a rough 37 x 29 grid WHEN sampling Ẑ densely THEN it never exceeds the block bound.
        let z: Vec<f32> = (0..37 * 29).map(|i| ((i * 7919) % 1013) as f32).collect();
        let t = Terrain::new(37, 29, 30.0, z, Georef::synthetic()).unwrap();
        for k in 0..20_000 {
            let r = (k as f64 * 0.618_033_988_7).fract() * 36.0;
            let c = (k as f64 * 0.414_213_562_3).fract() * 28.0;
            assert!(
                t.elevation(r, c) <= t.block_bound(r, c) + 1e-9,
                "at ({r}, {c})"
            );
        }
        assert!(t.elevation(36.0, 28.0) <= t.block_bound(36.0, 28.0));
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(matches!(
            Terrain::new(1, 5, 30.0, vec![0.0; 5], Georef::synthetic()),
            Err(DemError::TooSmall { .. })
        ));
        assert!(matches!(
            Terrain::new(2, 2, 0.0, vec![0.0; 4], Georef::synthetic()),
            Err(DemError::BadPixelSize { .. })
        ));
        assert!(matches!(
            Terrain::new(
                2,
                2,
                1.0,
                vec![0.0, f32::NAN, 0.0, 0.0],
                Georef::synthetic()
            ),
            Err(DemError::NonFinite { row: 0, col: 1 })
        ));
    }
}

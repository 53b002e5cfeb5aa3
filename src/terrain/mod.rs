//! Terrain (MODEL §1): a DEM grid with bilinear elevation and the sampled line-of-sight test.
//!
//! Elevations are metres above the geoid, stored row-major with row 0 at the north edge.

mod bounds;
mod geotiff;
mod nodata;
mod slope;
mod synthetic;

pub use bounds::{TerrainBounds, arc_pad_cells};
pub use geotiff::{
    DemError, DemSampleFormat, ELEVATION_RANGE_M, MAX_CELLS, NodataPolicy, WriteCompression,
    read_geotiff, read_geotiff_from, write_geotiff,
};
pub use slope::RayMotion;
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
    /// Maximum elevation per block of `BLOCK` x `BLOCK` cells (corners included), row-major,
    /// plus `BOUND_PAD_M` (so that it bounds the bilinear surface despite rounding).
    block_max: Vec<f64>,
    block_cols: usize,
    /// The same over `COARSE` x `COARSE` blocks.
    coarse_max: Vec<f64>,
    coarse_cols: usize,
    /// Per block, the largest cell slope bound over the block and its 8 neighbours
    /// [m per cell] (`slope.rs`).
    block_slope: Vec<f64>,
    /// The largest cell slope bound of the grid [m per cell].
    max_slope: f64,
    los_mode: LosMode,
}

/// Block size of the max pyramid used to skip LOS samples that cannot be blocked.
const BLOCK: usize = 8;
/// Blocks per coarse block side.
const COARSE: usize = 8;
/// Added to every block maximum: the bilinear value in f64 of f32 corners can exceed the
/// largest corner by rounding (far below 1e-6 m); the padded bound keeps the skip exact.
const BOUND_PAD_M: f64 = 1e-6;

/// Which implementation answers [`Terrain::line_of_sight`]; both give the same answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LosMode {
    /// Max-pyramid span skipping (default): samples that cannot block are skipped in runs.
    #[default]
    Fast,
    /// Every sample of MODEL §1 evaluated: the oracle of the differential tests.
    Reference,
}

impl Terrain {
    /// Builds a terrain from row-major elevations [m]. `z.len()` must be `rows * cols`, with at
    /// least 2 and at most 2³² − 1 rows and columns, all values finite, and `cell_size_m > 0`.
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
        if rows.max(cols) > u32::MAX as usize {
            return Err(DemError::SideTooLong { rows, cols });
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
        let mut block_max = vec![f64::NEG_INFINITY; block_rows * block_cols];
        for (bi, row) in block_max.chunks_mut(block_cols).enumerate() {
            for (bj, m) in row.iter_mut().enumerate() {
                let mut v = f32::NEG_INFINITY;
                for r in bi * BLOCK..=((bi + 1) * BLOCK).min(rows - 1) {
                    for c in bj * BLOCK..=((bj + 1) * BLOCK).min(cols - 1) {
                        v = v.max(z[r * cols + c]);
                    }
                }
                *m = v as f64 + BOUND_PAD_M;
            }
        }
        let (coarse_rows, coarse_cols) = (block_rows.div_ceil(COARSE), block_cols.div_ceil(COARSE));
        let mut coarse_max = vec![f64::NEG_INFINITY; coarse_rows * coarse_cols];
        for bi in 0..block_rows {
            for bj in 0..block_cols {
                let k = (bi / COARSE) * coarse_cols + bj / COARSE;
                coarse_max[k] = coarse_max[k].max(block_max[bi * block_cols + bj]);
            }
        }
        let (block_slope, max_slope) =
            slope::dilated_block_slopes(&z, rows, cols, block_rows, block_cols);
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
            coarse_max,
            coarse_cols,
            block_slope,
            max_slope,
            los_mode: LosMode::Fast,
        })
    }

    /// This terrain with LOS answered by `mode`.
    pub fn with_los_mode(mut self, mode: LosMode) -> Self {
        self.los_mode = mode;
        self
    }

    /// This terrain placed on the Earth by `georef` (synthetic terrain given a CRS and origin).
    pub fn with_georef(mut self, georef: Georef) -> Self {
        self.georef = georef;
        self
    }

    /// The LOS implementation in use.
    pub fn los_mode(&self) -> LosMode {
        self.los_mode
    }

    /// The block `(i, j)` whose bound covers the bilinear cell of `(r, c)` (clamped as
    /// [`Terrain::elevation`] clamps). Monotone in `r` and `c`.
    #[inline]
    fn block_of(&self, r: f64, c: f64) -> (usize, usize) {
        let rows = self.geometry.rows;
        let cols = self.geometry.cols;
        // Through u32 as in `elevation` (the same cell).
        let i = ((r.clamp(0.0, (rows - 1) as f64) as u32 as usize).min(rows - 2)) / BLOCK;
        let j = ((c.clamp(0.0, (cols - 1) as f64) as u32 as usize).min(cols - 2)) / BLOCK;
        (i, j)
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
        // r, c >= 0 here, so truncation is floor (and avoids a libm call); both are below
        // 2³² (the grid's sides are), so the cheaper conversion through u32 is the same (NaN
        // gives 0 either way).
        let r0 = (r as u32 as usize).min(rows - 2);
        let c0 = (c as u32 as usize).min(cols - 2);
        let a = r - r0 as f64;
        let b = c - c0 as f64;
        let i = r0 * cols + c0;
        let (top, bottom) = (&self.z[i..i + 2], &self.z[i + cols..i + cols + 2]);
        let (z00, z01) = (top[0] as f64, top[1] as f64);
        let (z10, z11) = (bottom[0] as f64, bottom[1] as f64);
        (1.0 - a) * (1.0 - b) * z00 + a * (1.0 - b) * z10 + (1.0 - a) * b * z01 + a * b * z11
    }

    /// The sampled line-of-sight test (MODEL §1) between a radar antenna and a target, both ASL.
    ///
    /// Samples `λ_i = i / (N + 1)`, `i = 1..=N`, with `N = max(1, ⌈d_px⌉)` where `d_px` is the
    /// horizontal distance in cells; the ray is blocked when any sample has
    /// `Ẑ + clearance_m >= H(λ_i)`. Returns `true` when visible (every sample clear).
    ///
    /// This is the single LOS entry point of the library. [`LosMode::Fast`] (default) and
    /// [`LosMode::Reference`] return the same answer (`tests/los_differential.rs`).
    #[inline]
    pub fn line_of_sight(&self, radar: GridPoint3, target: GridPoint3, clearance_m: f64) -> bool {
        match self.los_mode {
            LosMode::Fast => self.line_of_sight_fast(radar, target, clearance_m),
            LosMode::Reference => self.line_of_sight_reference(radar, target, clearance_m),
        }
    }

    /// The oracle: every sample of MODEL §1 evaluated in order.
    pub fn line_of_sight_reference(
        &self,
        radar: GridPoint3,
        target: GridPoint3,
        clearance_m: f64,
    ) -> bool {
        let ray = RaySamples::new(radar, target);
        (1..=ray.n).all(|i| {
            let (r, c, h) = ray.at(i);
            self.elevation(r, c) + clearance_m < h
        })
    }

    /// The fast path: the same samples, marched from the target end (masking terrain is usually
    /// near a low-flying target). A sample whose ray is above its 8 x 8-cell block maximum +
    /// clearance cannot block and is not interpolated, and the whole run of samples that stays
    /// in that block with the ray above its bound is skipped at once — or, when the ray is
    /// above the enclosing 64 x 64-cell block's maximum, the run that stays in that one (the
    /// block index is monotone and the ray linear along the ray, so a run is contiguous; its
    /// end is estimated, then fixed by testing the exact predicate). Every skipped sample is
    /// one the reference finds clear.
    pub fn line_of_sight_fast(
        &self,
        radar: GridPoint3,
        target: GridPoint3,
        clearance_m: f64,
    ) -> bool {
        self.fast_walk(&RaySamples::new(radar, target), clearance_m)
            .is_none()
    }

    /// [`Terrain::line_of_sight`] that first tests the samples near one named by `probe`: the
    /// distance from the target, in samples, of the sample that blocked an earlier ray (0:
    /// none), then the [`PROBE_WIDTH`] on either side of it (nearer ones first). When one of
    /// them blocks this ray the answer is `false` at once — a blocking sample is one the
    /// reference finds blocking (same sample, same predicate) — else the fast walk runs.
    /// `probe` becomes the distance of this ray's blocking sample (kept when the ray is
    /// visible). The same answer as [`Terrain::line_of_sight`] whatever `probe` holds; the
    /// reference mode ignores the probe.
    pub fn line_of_sight_probed(
        &self,
        radar: GridPoint3,
        target: GridPoint3,
        clearance_m: f64,
        probe: &mut u32,
    ) -> bool {
        if self.los_mode == LosMode::Reference {
            return self.line_of_sight_reference(radar, target, clearance_m);
        }
        let samples = RaySamples::new(radar, target);
        let n = samples.n;
        let back = *probe as usize;
        if back > 0 {
            for d in 0..=2 * PROBE_WIDTH {
                // back, back - 1, back + 1, back - 2, ...
                let off = d.div_ceil(2);
                let b = if d % 2 == 1 {
                    back.wrapping_sub(off)
                } else {
                    back + off
                };
                if (1..=n).contains(&b) {
                    let (r, c, ray) = samples.at(n + 1 - b);
                    if self.elevation(r, c) + clearance_m >= ray {
                        *probe = b as u32;
                        return false;
                    }
                }
            }
        }
        match self.fast_walk(&samples, clearance_m) {
            Some(i) => {
                *probe = (n + 1 - i) as u32;
                false
            }
            None => true,
        }
    }

    /// The fast path's walk: `Some(i)` for the first sample from the target end that blocks
    /// the ray, `None` when it is visible.
    fn fast_walk(&self, samples: &RaySamples, clearance_m: f64) -> Option<usize> {
        let at = |i: usize| samples.at(i);
        let mut i = samples.n;
        while i >= 1 {
            let (r, c, ray) = at(i);
            let (bi, bj) = self.block_of(r, c);
            let bound = self.block_max[bi * self.block_cols + bj] + clearance_m;
            if ray > bound {
                // Above the block's maximum: the sample cannot block. So can none of the run
                // of samples before it that stay in the block with the ray above that bound,
                // or, when the ray is above the enclosing coarse block's maximum, in the
                // coarse block with the ray above its bound: the run is skipped at once.
                let (ci, cj) = (bi / COARSE, bj / COARSE);
                let coarse = self.coarse_max[ci * self.coarse_cols + cj] + clearance_m;
                let lo = if ray <= coarse {
                    let skip = |k: usize| {
                        let (r2, c2, ray2) = at(k);
                        self.block_of(r2, c2) == (bi, bj) && ray2 > bound
                    };
                    run_start(samples, i, ((bi, bj), BLOCK as f64), bound, skip)
                } else {
                    let skip = |k: usize| {
                        let (r2, c2, ray2) = at(k);
                        let (b2i, b2j) = self.block_of(r2, c2);
                        (b2i / COARSE, b2j / COARSE) == (ci, cj) && ray2 > coarse
                    };
                    run_start(
                        samples,
                        i,
                        ((ci, cj), (BLOCK * COARSE) as f64),
                        coarse,
                        skip,
                    )
                };
                i = lo - 1;
                continue;
            }
            if self.elevation(r, c) + clearance_m >= ray {
                return Some(i);
            }
            i -= 1;
        }
        None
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

/// The first sample of the run of samples ending at `i` (walking from the target end
/// towards the radar) for which `skip` holds: the samples in one block `cell` (of `size`
/// cells a side) with the ray above `bound`. Block indices are monotone along the ray and the
/// ray altitude is monotone in the sample index, so such samples form one contiguous run;
/// its start is estimated from where the ray enters the block or drops to the bound, then
/// corrected with `skip` itself (true at `i`), so the estimate changes only the work.
fn run_start(
    samples: &RaySamples,
    i: usize,
    ((bi, bj), size): ((usize, usize), f64),
    bound: f64,
    skip: impl Fn(usize) -> bool,
) -> usize {
    let radar = samples.radar;
    let inv = samples.inv;
    let (sr, sc, sh) = (inv * samples.dr, inv * samples.dc, inv * samples.dh);
    let lower = |x0: f64, step: f64, lo_edge: f64, hi_edge: f64| -> f64 {
        if step > 0.0 {
            (lo_edge - x0) / step + 1.0
        } else if step < 0.0 {
            (hi_edge - x0) / step + 1.0
        } else {
            1.0
        }
    };
    let kr = lower(radar.r, sr, bi as f64 * size, (bi + 1) as f64 * size);
    let kc = lower(radar.c, sc, bj as f64 * size, (bj + 1) as f64 * size);
    let kh = if sh > 0.0 {
        (bound - radar.h_asl_m) / sh + 1.0
    } else {
        1.0
    };
    let est = kr.max(kc).max(kh).max(1.0);
    let mut lo = if est < i as f64 { est as usize } else { i };
    while lo < i && !skip(lo) {
        lo += 1;
    }
    while lo > 1 && skip(lo - 1) {
        lo -= 1;
    }
    lo
}

/// Samples tested on either side of a probe ([`Terrain::line_of_sight_probed`]): the ridge that
/// masked the ray to a nearby target usually lies within a few samples of where it did.
pub const PROBE_WIDTH: usize = 3;

/// The LOS samples of MODEL §1 between a radar and a target: `n = max(1, ⌈horizontal
/// distance in cells⌉)` interior points at fractions `l = i / (n + 1)`, `i = 1..=n`, each at
/// `(r, c, h) = radar + l · (target − radar)`. The reference and the fast path both use it, so
/// they test the same points.
#[derive(Debug, Clone, Copy)]
struct RaySamples {
    radar: GridPoint3,
    dr: f64,
    dc: f64,
    dh: f64,
    n: usize,
    inv: f64,
}

impl RaySamples {
    #[inline]
    fn new(radar: GridPoint3, target: GridPoint3) -> Self {
        let (dr, dc, dh) = (
            target.r - radar.r,
            target.c - radar.c,
            target.h_asl_m - radar.h_asl_m,
        );
        let n = (((dr * dr + dc * dc).sqrt()).ceil() as usize).max(1);
        RaySamples {
            radar,
            dr,
            dc,
            dh,
            n,
            inv: 1.0 / (n as f64 + 1.0),
        }
    }

    /// Sample `i` as `(r, c, ray altitude ASL)`.
    #[inline]
    fn at(&self, i: usize) -> (f64, f64, f64) {
        let l = i as f64 * self.inv;
        (
            self.radar.r + l * self.dr,
            self.radar.c + l * self.dc,
            self.radar.h_asl_m + l * self.dh,
        )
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
    fn a_side_beyond_32_bits_is_rejected_before_the_samples_are_read() {
        let long = u32::MAX as usize + 1;
        for (rows, cols) in [(2, long), (long, 2)] {
            match Terrain::new(rows, cols, 30.0, Vec::new(), Georef::synthetic()) {
                Err(DemError::SideTooLong { rows: r, cols: c }) => assert_eq!((r, c), (rows, cols)),
                other => panic!("{rows} x {cols}: {other:?}"),
            }
        }
        // The longest side allowed passes that check (and fails on the missing samples).
        let longest = u32::MAX as usize;
        assert!(matches!(
            Terrain::new(2, longest, 30.0, Vec::new(), Georef::synthetic()),
            Err(DemError::Truncated { .. })
        ));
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
    fn block_bounds_cover_the_bilinear_surface() {
        // GIVEN a rough 137 x 129 grid WHEN sampling Ẑ densely THEN it never exceeds the fine
        // block bound, nor that the coarse bound.
        let z: Vec<f32> = (0..137 * 129).map(|i| ((i * 7919) % 1013) as f32).collect();
        let t = Terrain::new(137, 129, 30.0, z, Georef::synthetic()).unwrap();
        let bounds = |r: f64, c: f64| {
            let (i, j) = t.block_of(r, c);
            let fine = t.block_max[i * t.block_cols + j];
            let coarse = t.coarse_max[(i / COARSE) * t.coarse_cols + j / COARSE];
            (fine, coarse)
        };
        for k in 0..50_000 {
            let r = (k as f64 * 0.618_033_988_7).fract() * 140.0 - 1.0;
            let c = (k as f64 * 0.414_213_562_3).fract() * 131.0 - 1.0;
            let (fine, coarse) = bounds(r, c);
            assert!(t.elevation(r, c) < fine && fine <= coarse, "at ({r}, {c})");
        }
        let (fine, _) = bounds(136.0, 128.0);
        assert!(t.elevation(136.0, 128.0) < fine);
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

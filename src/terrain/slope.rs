//! Slope bounds of the bilinear terrain and the blocking-time walk used to certify that a
//! moving ray stays blocked (used by the `certify` module).
//!
//! In one cell with corners `z00, z01, z10, z11`, `∂Ẑ/∂c` lies between `z01 − z00` and
//! `z11 − z10` and `∂Ẑ/∂r` between `z10 − z00` and `z11 − z01`, so
//! `|∇Ẑ| ≤ √(max(|z01−z00|, |z11−z10|)² + max(|z10−z00|, |z11−z01|)²)` [m per cell] there; `Ẑ`
//! is continuous, so along any straight move the change of `Ẑ` is at most the move's length
//! times the largest such bound over the cells it crosses (clamping at the map edge, as
//! [`Terrain::elevation`] does, only shortens moves).

use super::{BLOCK, GridPoint3, RaySamples, Terrain};

/// Relative pad on slope bounds (covers the rounding of the square root).
const SLOPE_PAD: f64 = 1e-9;
/// Rounding pad on a blocking margin [m].
const MARGIN_PAD_M: f64 = 1e-6;

/// Per block of `BLOCK` x `BLOCK` cells the largest cell slope bound over the block and its
/// eight neighbours [m per cell], and the largest over the whole grid.
pub(super) fn dilated_block_slopes(
    z: &[f32],
    rows: usize,
    cols: usize,
    block_rows: usize,
    block_cols: usize,
) -> (Vec<f64>, f64) {
    let mut block = vec![0.0f64; block_rows * block_cols];
    for i in 0..rows - 1 {
        for j in 0..cols - 1 {
            let k = i * cols + j;
            let (z00, z01) = (z[k] as f64, z[k + 1] as f64);
            let (z10, z11) = (z[k + cols] as f64, z[k + cols + 1] as f64);
            let gc = (z01 - z00).abs().max((z11 - z10).abs());
            let gr = (z10 - z00).abs().max((z11 - z01).abs());
            let s = (gc * gc + gr * gr).sqrt() * (1.0 + SLOPE_PAD);
            let b = (i / BLOCK) * block_cols + j / BLOCK;
            block[b] = block[b].max(s);
        }
    }
    let max = block.iter().copied().fold(0.0, f64::max);
    let mut dilated = vec![0.0f64; block.len()];
    for bi in 0..block_rows {
        for bj in 0..block_cols {
            let mut m = 0.0f64;
            for ni in bi.saturating_sub(1)..=(bi + 1).min(block_rows - 1) {
                for nj in bj.saturating_sub(1)..=(bj + 1).min(block_cols - 1) {
                    m = m.max(block[ni * block_cols + nj]);
                }
            }
            dilated[bi * block_cols + bj] = m;
        }
    }
    (dilated, max)
}

/// How the two ends of a ray move during an interval, for [`Terrain::blocked_time`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayMotion {
    /// Bound of the target's horizontal speed [cells/s].
    pub target_speed_cells_s: f64,
    /// Bound of the radar's horizontal speed [cells/s].
    pub radar_speed_cells_s: f64,
    /// Bound of the target's vertical speed [m/s].
    pub target_climb_m_s: f64,
    /// Bound of the rate of change of the antenna altitude [m/s].
    pub radar_climb_m_s: f64,
    /// Length of the interval [s] (sizes the neighbourhood the slope bounds cover).
    pub duration_s: f64,
    /// The radar may be anywhere within this distance of the given position at every instant
    /// [cells] (track uncertainty; 0: exactly there).
    pub radar_offset_cells: f64,
    /// Slope bound of the terrain under those radar positions [m per cell] (the antenna sits a
    /// constant height above it).
    pub radar_offset_slope: f64,
}

impl Terrain {
    /// Largest slope bound of `Ẑ` [m per cell] over every point within `radius_cells` of
    /// `(r, c)`: the dilated block bound when the radius is at most one block, else the
    /// grid's largest.
    #[inline]
    pub fn slope_bound_near(&self, r: f64, c: f64, radius_cells: f64) -> f64 {
        if radius_cells <= BLOCK as f64 {
            let (bi, bj) = self.block_of(r, c);
            self.block_slope[bi * self.block_cols + bj]
        } else {
            self.max_slope
        }
    }

    /// Largest slope bound of `Ẑ` over the grid [m per cell].
    pub fn max_slope_per_cell(&self) -> f64 {
        self.max_slope
    }

    /// How long a ray stays blocked, at least, when its ends move as `motion` says: the largest
    /// `g_i / Λ_i` over the `n` samples `λ_i = i / (n + 1)` of the ray from `radar` to `target`
    /// (the sample layout of [`Terrain::line_of_sight`] with `N = n`), where
    /// `g_i = Ẑ(q_i) + clearance − H(λ_i) ≥ 0` is sample `i`'s blocking margin [m] and
    /// `Λ_i = S_i (λ_i v_T + (1 − λ_i) v_R) + (1 − λ_i) v_zR + λ_i v_zT` bounds how fast it
    /// changes [m/s] (`S_i` the slope bound around the sample, velocities from `motion`). With
    /// the same `n`, sample `i` blocks for every pair of end positions reached within that time,
    /// forwards or backwards. With a radar offset `ρ` (the radar anywhere within `ρ` of its
    /// position, the sample then within `(1 − λ_i) ρ` of `q_i`), the margin is first reduced by
    /// `(1 − λ_i)(S_i + S_R) ρ`. Returns −∞ when no sample blocks, +∞ for a blocking sample that
    /// cannot change; stops early once the value reaches `need_s`.
    pub fn blocked_time(
        &self,
        radar: GridPoint3,
        target: GridPoint3,
        n: usize,
        clearance_m: f64,
        motion: &RayMotion,
        need_s: f64,
    ) -> f64 {
        let mut ray = RaySamples::new(radar, target);
        let n = n.max(1);
        ray.n = n;
        ray.inv = 1.0 / (n as f64 + 1.0);
        let mut best = f64::NEG_INFINITY;
        for i in (1..=n).rev() {
            let (r, c, h) = ray.at(i);
            let (bi, bj) = self.block_of(r, c);
            if h > self.block_max[bi * self.block_cols + bj] + clearance_m {
                continue;
            }
            let g = self.elevation(r, c) + clearance_m - h - MARGIN_PAD_M;
            if g < 0.0 {
                continue;
            }
            let lam = i as f64 * ray.inv;
            let sweep =
                lam * motion.target_speed_cells_s + (1.0 - lam) * motion.radar_speed_cells_s;
            let offset = (1.0 - lam) * motion.radar_offset_cells;
            let slope = self.slope_bound_near(r, c, sweep * motion.duration_s + offset);
            let g = g - offset * (slope + motion.radar_offset_slope);
            if g < 0.0 {
                continue;
            }
            let rate = slope * sweep
                + (1.0 - lam) * motion.radar_climb_m_s
                + lam * motion.target_climb_m_s;
            let t = if rate > 0.0 { g / rate } else { f64::INFINITY };
            if t > best {
                best = t;
                if best >= need_s {
                    return best;
                }
            }
        }
        best
    }
}

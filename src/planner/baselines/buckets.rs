//! Horizontal buckets of 3-D points for exact nearest-neighbour and radius queries (RRT*'s
//! trees): the answers are exactly those of a scan over every point — the same points in the
//! same order, ties broken by index — at a cost that grows with the points near the query.

/// A point `(r, c, h_asl_m)` in DEM grid coordinates (rows, columns, metres).
pub type Point = (f64, f64, f64);

/// Square buckets of `size` grid cells over a `rows × cols` map, each listing the indices of
/// the points that fall in it (in insertion order).
#[derive(Debug, Clone)]
pub struct Buckets {
    size: f64,
    nr: usize,
    nc: usize,
    cells: Vec<Vec<usize>>,
}

impl Buckets {
    /// Buckets of `size_cells` (≥ 1) grid cells over `rows × cols` cells.
    pub fn new(rows: usize, cols: usize, size_cells: f64) -> Buckets {
        let size = size_cells.max(1.0);
        let nr = ((rows as f64 / size).ceil() as usize).max(1);
        let nc = ((cols as f64 / size).ceil() as usize).max(1);
        Buckets {
            size,
            nr,
            nc,
            cells: vec![Vec::new(); nr * nc],
        }
    }

    fn key(&self, r: f64, c: f64) -> (usize, usize) {
        let i = ((r / self.size).floor().max(0.0) as usize).min(self.nr - 1);
        let j = ((c / self.size).floor().max(0.0) as usize).min(self.nc - 1);
        (i, j)
    }

    /// Records point `id` at `p`.
    pub fn insert(&mut self, id: usize, p: Point) {
        let (i, j) = self.key(p.0, p.1);
        self.cells[i * self.nc + j].push(id);
    }

    /// Calls `f` with every index in the buckets of rows `i0..=i1`, columns `j0..=j1`.
    fn visit(&self, (i0, i1): (usize, usize), (j0, j1): (usize, usize), mut f: impl FnMut(usize)) {
        for i in i0..=i1 {
            for j in j0..=j1 {
                self.cells[i * self.nc + j].iter().for_each(|&k| f(k));
            }
        }
    }

    /// The `k` points of `pts` nearest to `target` by `dist` (closest first, ties by index) into
    /// `out` — exactly the first `k` of every point sorted by `(dist, index)`. `dist` must be at
    /// least the horizontal distance `hypot(Δr, Δc) · cell_m` (the bound that ends the search).
    pub fn nearest(
        &self,
        pts: &[Point],
        target: Point,
        k: usize,
        cell_m: f64,
        dist: impl Fn(Point, Point) -> f64,
        out: &mut Vec<(f64, usize)>,
    ) {
        out.clear();
        let k = k.min(pts.len());
        if k == 0 {
            return;
        }
        let (bi, bj) = self.key(target.0, target.1);
        let mut ring = 0usize;
        loop {
            // Ring `ring`: the buckets at Chebyshev distance `ring` from the target's.
            let (i0, i1) = (bi.saturating_sub(ring), (bi + ring).min(self.nr - 1));
            let (j0, j1) = (bj.saturating_sub(ring), (bj + ring).min(self.nc - 1));
            for i in i0..=i1 {
                for j in j0..=j1 {
                    let on_ring = i.abs_diff(bi) == ring || j.abs_diff(bj) == ring;
                    if on_ring {
                        for &q in &self.cells[i * self.nc + j] {
                            out.push((dist(pts[q], target), q));
                        }
                    }
                }
            }
            let everything = i0 == 0 && j0 == 0 && i1 == self.nr - 1 && j1 == self.nc - 1;
            // Every point not yet seen lies outside the square of buckets searched so far, at
            // least `bound` away horizontally (0 when the target is outside its bucket).
            let bound = [
                target.0 - (bi as f64 - ring as f64) * self.size,
                (bi + ring + 1) as f64 * self.size - target.0,
                target.1 - (bj as f64 - ring as f64) * self.size,
                (bj + ring + 1) as f64 * self.size - target.1,
            ]
            .into_iter()
            .fold(f64::INFINITY, f64::min)
            .max(0.0)
                * cell_m;
            if out.len() >= k {
                let by =
                    |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
                if out.len() > k {
                    out.select_nth_unstable_by(k - 1, by);
                }
                let kth = out[..k].iter().copied().max_by(by).expect("k ≥ 1").0;
                if kth < bound || everything {
                    out.truncate(k);
                    out.sort_by(by);
                    return;
                }
            } else if everything {
                out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                return;
            }
            ring += 1;
        }
    }

    /// The indices of the points of `pts` within `radius_m` of `target` by `dist`, ascending —
    /// exactly a scan over every point. `dist` must be at least the horizontal distance.
    pub fn within(
        &self,
        pts: &[Point],
        target: Point,
        radius_m: f64,
        cell_m: f64,
        dist: impl Fn(Point, Point) -> f64,
    ) -> Vec<usize> {
        let reach = radius_m / cell_m;
        let (i0, j0) = self.key(target.0 - reach, target.1 - reach);
        let (i1, j1) = self.key(target.0 + reach, target.1 + reach);
        let mut out = Vec::new();
        self.visit((i0, i1), (j0, j1), |q| {
            if dist(pts[q], target) <= radius_m {
                out.push(q);
            }
        });
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn d(a: Point, b: Point) -> f64 {
        (((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)) * 900.0 + (a.2 - b.2).powi(2)).sqrt()
    }

    /// Against a scan over every point: random clouds (clustered, with duplicate points so
    /// that ties occur), random targets, several `k` and radii.
    #[test]
    fn queries_equal_a_full_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for round in 0..40 {
            let (rows, cols) = (rng.random_range(1..300), rng.random_range(1..300));
            let size = rng.random_range(1.0..80.0);
            let mut b = Buckets::new(rows, cols, size);
            let n = rng.random_range(0..600);
            let mut pts: Vec<Point> = Vec::new();
            for k in 0..n {
                let p = if k > 0 && rng.random::<f64>() < 0.1 {
                    pts[rng.random_range(0..k)]
                } else {
                    (
                        rng.random::<f64>() * (rows - 1) as f64,
                        rng.random::<f64>() * (cols - 1) as f64,
                        rng.random::<f64>() * 300.0,
                    )
                };
                b.insert(pts.len(), p);
                pts.push(p);
            }
            let mut got = Vec::new();
            for _ in 0..30 {
                let target = if !pts.is_empty() && rng.random::<f64>() < 0.2 {
                    pts[rng.random_range(0..pts.len())]
                } else {
                    (
                        rng.random::<f64>() * (rows - 1) as f64,
                        rng.random::<f64>() * (cols - 1) as f64,
                        rng.random::<f64>() * 300.0,
                    )
                };
                let mut all: Vec<(f64, usize)> = pts
                    .iter()
                    .enumerate()
                    .map(|(k, &p)| (d(p, target), k))
                    .collect();
                all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                for k in [1, 2, 16, 50] {
                    b.nearest(&pts, target, k, 30.0, d, &mut got);
                    assert_eq!(got, all[..k.min(all.len())], "round {round} k {k}");
                }
                for radius in [0.0, 200.0, 1600.0, 9000.0] {
                    let scan: Vec<usize> = (0..pts.len())
                        .filter(|&k| d(pts[k], target) <= radius)
                        .collect();
                    assert_eq!(b.within(&pts, target, radius, 30.0, d), scan);
                }
            }
        }
    }
}

//! The layered planning graph: a (possibly down-sampled) horizontal grid × ASL altitude layers,
//! with terrain pruning at nodes, climb pruning and terrain clearance along edges.

use crate::kinematics::UavLimits;
use crate::terrain::Terrain;

/// Index of a node `(cell, layer slot)`.
pub type NodeId = u32;

/// 8-connected moves: (d_row, d_col).
const MOVES: [(i32, i32); 8] = [
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (1, 1),
];

/// The layered graph of MODEL §6. Planning cell `(i, j)` sits on DEM sample `(i·f, j·f)`;
/// layer `l` is at `h0 + l·Δh` ASL; a cell's valid layers satisfy `h_min ≤ h − Ẑ ≤ h_max`.
pub struct LayeredGrid<'a> {
    terrain: &'a Terrain,
    /// Down-sampling factor `f` (DEM cells per planning cell).
    pub factor: usize,
    /// Planning rows.
    pub rows: usize,
    /// Planning columns.
    pub cols: usize,
    /// Layer spacing `Δh` [m].
    pub layer_spacing_m: f64,
    /// Altitude of layer 0 [m].
    pub h0_m: f64,
    /// Slots per cell.
    pub slots: usize,
    lo: Vec<i32>,
    hi: Vec<i32>,
    limits: UavLimits,
    check_edges: bool,
}

impl<'a> LayeredGrid<'a> {
    /// Builds the graph. `check_edges` enables terrain clearance sampled along every edge.
    pub fn new(
        terrain: &'a Terrain,
        factor: usize,
        layer_spacing_m: f64,
        limits: UavLimits,
        check_edges: bool,
    ) -> Self {
        let f = factor.max(1);
        let rows = (terrain.rows() - 1) / f + 1;
        let cols = (terrain.cols() - 1) / f + 1;
        let h0 = terrain.min_elevation_m() + limits.h_min_agl_m;
        let slots =
            ((limits.h_max_agl_m - limits.h_min_agl_m) / layer_spacing_m).floor() as usize + 1;
        let mut lo = Vec::with_capacity(rows * cols);
        let mut hi = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                let z = terrain.at(i * f, j * f);
                let l_lo = ((z + limits.h_min_agl_m - h0) / layer_spacing_m - 1e-9).ceil() as i32;
                let l_hi = ((z + limits.h_max_agl_m - h0) / layer_spacing_m + 1e-9).floor() as i32;
                lo.push(l_lo);
                hi.push(l_hi.min(l_lo + slots as i32 - 1));
            }
        }
        LayeredGrid {
            terrain,
            factor: f,
            rows,
            cols,
            layer_spacing_m,
            h0_m: h0,
            slots,
            lo,
            hi,
            limits,
            check_edges,
        }
    }

    /// Planning cell size [m].
    pub fn horizontal_scale_m(&self) -> f64 {
        self.terrain.cell_size_m() * self.factor as f64
    }

    /// Number of node slots (`cells × slots`).
    pub fn node_count(&self) -> usize {
        self.rows * self.cols * self.slots
    }
    /// Node of `(i, j)` at global layer `l`, if valid.
    pub fn node(&self, i: usize, j: usize, l: i32) -> Option<NodeId> {
        let cell = i * self.cols + j;
        (l >= self.lo[cell] && l <= self.hi[cell])
            .then(|| (cell * self.slots + (l - self.lo[cell]) as usize) as NodeId)
    }
    /// `(i, j, l)` of a node.
    pub fn decode(&self, n: NodeId) -> (usize, usize, i32) {
        let n = n as usize;
        let cell = n / self.slots;
        (
            cell / self.cols,
            cell % self.cols,
            self.lo[cell] + (n % self.slots) as i32,
        )
    }
    /// Valid global layer range of cell `(i, j)`.
    pub fn layer_range(&self, i: usize, j: usize) -> (i32, i32) {
        let cell = i * self.cols + j;
        (self.lo[cell], self.hi[cell])
    }
    /// DEM grid position `(r, c)` and altitude ASL of a node.
    pub fn position(&self, n: NodeId) -> (f64, f64, f64) {
        let (i, j, l) = self.decode(n);
        (
            (i * self.factor) as f64,
            (j * self.factor) as f64,
            self.h0_m + l as f64 * self.layer_spacing_m,
        )
    }
    /// Planning cell nearest to DEM position `(r, c)`.
    pub fn cell_of(&self, r: f64, c: f64) -> (usize, usize) {
        let f = self.factor as f64;
        (
            ((r / f).round().max(0.0) as usize).min(self.rows - 1),
            ((c / f).round().max(0.0) as usize).min(self.cols - 1),
        )
    }

    /// Horizontal length of one move [m] (the value `for_each_successor` reports).
    pub fn move_length_m(&self, diagonal: bool) -> f64 {
        let s = self.horizontal_scale_m();
        if diagonal {
            s * std::f64::consts::SQRT_2
        } else {
            s
        }
    }

    /// Horizontal length of the move between adjacent nodes `a → b` [m].
    pub fn move_length_between_m(&self, a: NodeId, b: NodeId) -> f64 {
        let (ia, ja, _) = self.decode(a);
        let (ib, jb, _) = self.decode(b);
        self.move_length_m(ia != ib && ja != jb)
    }

    /// Calls `visit(neighbour, horizontal_distance_m, distance_3d_m)` for every feasible edge
    /// out of `n`: 8-connected, layer change within `v_z,max · Δt`, clearance along the edge.
    pub fn for_each_successor(&self, n: NodeId, mut visit: impl FnMut(NodeId, f64, f64)) {
        let (i, j, l) = self.decode(n);
        let h = self.h0_m + l as f64 * self.layer_spacing_m;
        for (di, dj) in MOVES {
            let (ni, nj) = (i as i32 + di, j as i32 + dj);
            if ni < 0 || nj < 0 || ni >= self.rows as i32 || nj >= self.cols as i32 {
                continue;
            }
            let (ni, nj) = (ni as usize, nj as usize);
            let d_xy = self.move_length_m(di != 0 && dj != 0);
            let max_dh = self.limits.vz_max_mps * d_xy / self.limits.speed_mps;
            let k = (max_dh / self.layer_spacing_m + 1e-9).floor() as i32;
            let (lo, hi) = self.layer_range(ni, nj);
            // Terrain under the edge, sampled once for every candidate layer.
            let mut ground = [0.0f64; 64];
            let n_in = if self.check_edges {
                self.edge_ground(i, j, ni, nj, &mut ground)
            } else {
                0
            };
            for nl in (l - k).max(lo)..=(l + k).min(hi) {
                let nh = self.h0_m + nl as f64 * self.layer_spacing_m;
                if self.check_edges {
                    let clear = if n_in == usize::MAX {
                        self.edge_clear(i, j, h, ni, nj, nh)
                    } else {
                        self.edge_clear_with(h, nh, &ground[..n_in])
                    };
                    if !clear {
                        continue;
                    }
                }
                let dh = nh - h;
                let node = self.node(ni, nj, nl).expect("layer in range");
                visit(node, d_xy, (d_xy * d_xy + dh * dh).sqrt());
            }
        }
    }

    /// Terrain clearance `h(λ) − Ẑ ≥ h_min` sampled once per DEM cell along the edge.
    /// Terrain elevations at the interior edge samples `t = k / factor`, `k = 1..factor`, into
    /// `out` (`usize::MAX` when the factor exceeds its length: `edge_clear` then samples per layer).
    fn edge_ground(&self, i: usize, j: usize, ni: usize, nj: usize, out: &mut [f64; 64]) -> usize {
        let n = self.factor.max(1);
        if n > out.len() {
            return usize::MAX;
        }
        let f = self.factor as f64;
        let (r0, c0) = (i as f64 * f, j as f64 * f);
        let (r1, c1) = (ni as f64 * f, nj as f64 * f);
        for k in 1..n {
            let t = k as f64 / n as f64;
            out[k - 1] = self
                .terrain
                .elevation(r0 + t * (r1 - r0), c0 + t * (c1 - c0));
        }
        n - 1
    }

    /// The same test as `edge_clear` on pre-sampled terrain.
    fn edge_clear_with(&self, h: f64, nh: f64, ground: &[f64]) -> bool {
        let n = ground.len() + 1;
        ground.iter().enumerate().all(|(k, &z)| {
            let t = (k + 1) as f64 / n as f64;
            h + t * (nh - h) - z >= self.limits.h_min_agl_m - 1e-9
        })
    }

    fn edge_clear(&self, i: usize, j: usize, h: f64, ni: usize, nj: usize, nh: f64) -> bool {
        let f = self.factor as f64;
        let (r0, c0) = (i as f64 * f, j as f64 * f);
        let (r1, c1) = (ni as f64 * f, nj as f64 * f);
        let n = self.factor.max(1);
        (1..n).all(|k| {
            let t = k as f64 / n as f64;
            let z = self
                .terrain
                .elevation(r0 + t * (r1 - r0), c0 + t * (c1 - c0));
            h + t * (nh - h) - z >= self.limits.h_min_agl_m - 1e-9
        })
    }
}

impl LayeredGrid<'_> {
    /// 3-D distance between two nodes [m].
    pub fn distance_m(&self, a: NodeId, b: NodeId) -> f64 {
        let (ra, ca, ha) = self.position(a);
        let (rb, cb, hb) = self.position(b);
        let s = self.terrain.cell_size_m();
        (((ra - rb).powi(2) + (ca - cb).powi(2)) * s * s + (ha - hb).powi(2)).sqrt()
    }

    /// Horizontal distance between two nodes [m].
    pub fn horizontal_m(&self, a: NodeId, b: NodeId) -> f64 {
        let (ra, ca, _) = self.position(a);
        let (rb, cb, _) = self.position(b);
        ((ra - rb).powi(2) + (ca - cb).powi(2)).sqrt() * self.terrain.cell_size_m()
    }

    /// True when the straight segment between two nodes is flyable: climb gradient within
    /// `v_z,max / v_xy` and `h_min ≤ AGL ≤ h_max` sampled once per DEM cell along it
    /// (the any-angle line-of-sight test of Theta*).
    pub fn segment_feasible(&self, a: NodeId, b: NodeId) -> bool {
        let (ra, ca, ha) = self.position(a);
        let (rb, cb, hb) = self.position(b);
        let d_cells = ((ra - rb).powi(2) + (ca - cb).powi(2)).sqrt();
        let d_m = d_cells * self.terrain.cell_size_m();
        if (hb - ha).abs() > self.limits.vz_max_mps * d_m / self.limits.speed_mps + 1e-9 {
            return false;
        }
        let n = (d_cells.ceil() as usize).max(1);
        (1..n).all(|k| {
            let t = k as f64 / n as f64;
            let agl = ha + t * (hb - ha)
                - self
                    .terrain
                    .elevation(ra + t * (rb - ra), ca + t * (cb - ca));
            agl >= self.limits.h_min_agl_m - 1e-9 && agl <= self.limits.h_max_agl_m + 1e-9
        })
    }
}

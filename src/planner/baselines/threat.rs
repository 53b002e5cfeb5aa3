//! Threat zones of radars at fixed positions on the layered grid: the obstacles of the
//! geometry-oriented D* Lite replanner (MODEL §8). A node is *threatened* when some radar, at
//! the position it has now, would detect the aircraft there at its worst aspect:
//! `DetectionModel::metric_at_least(node, σ_max, sites, η)` — inside the range gate, LOS, and
//! `K σ_max / r⁴ ≥ η`. No prediction in time: that is the difference from Risk-A*.

use crate::planner::{LayeredGrid, NodeId};
use crate::radar::{DetectionModel, RadarSite};
use crate::terrain::{GridPoint3, Terrain};

/// The threatened nodes of `grid` for radars at `sites`, sorted and without duplicates.
///
/// Per planning cell the metric bound depends on the horizontal range only and the LOS test
/// samples the ray at positions set by the horizontal geometry, each ray altitude growing with
/// the target's altitude: a column visible at one layer is visible at every higher one. So
/// each radar's lowest threatened layer of a cell is found by bisection over the cell's
/// layers, and the layers above it are threatened too (checked against a test of every node
/// in `tests/baselines.rs`).
pub fn threatened_nodes(
    grid: &LayeredGrid,
    terrain: &Terrain,
    detection: &DetectionModel,
    sites: &[RadarSite],
) -> Vec<NodeId> {
    let s = terrain.cell_size_m();
    let eta = detection.eta();
    let sigma_max = detection.rcs.sigma_max();
    let f = grid.factor as f64;
    // The lowest threatened layer per cell (i32::MAX: none).
    let mut lowest = vec![i32::MAX; grid.rows * grid.cols];
    for site in sites {
        let one = std::slice::from_ref(site);
        let (gate, k) = detection.gate_and_constant(site);
        // `K σ_max / r⁴ ≥ η` ⇔ `r ≤ (K σ_max / η)^¼`; one cell of slack for rounding.
        let reach_m = gate.min((k * sigma_max / eta).powf(0.25)) + s * f;
        let reach = reach_m / (s * f);
        let (ci, cj) = (site.r / f, site.c / f);
        let i0 = (ci - reach).floor().max(0.0) as usize;
        let j0 = (cj - reach).floor().max(0.0) as usize;
        let i1 = ((ci + reach).ceil().max(0.0) as usize).min(grid.rows - 1);
        let j1 = ((cj + reach).ceil().max(0.0) as usize).min(grid.cols - 1);
        for i in i0..=i1 {
            for j in j0..=j1 {
                let (lo, hi) = grid.layer_range(i, j);
                if lo > hi {
                    continue;
                }
                let at = |l: i32| {
                    let (r, c, h) = grid.position(grid.node(i, j, l).expect("valid layer"));
                    detection.metric_at_least(
                        terrain,
                        GridPoint3 { r, c, h_asl_m: h },
                        None,
                        one,
                        eta,
                    )
                };
                if !at(hi) {
                    continue;
                }
                // Invariant: `at(b)` holds; `a` below the lowest threatened layer or `lo − 1`.
                let (mut a, mut b) = (lo - 1, hi);
                while b - a > 1 {
                    let m = a + (b - a) / 2;
                    if at(m) { b = m } else { a = m }
                }
                let cell = &mut lowest[i * grid.cols + j];
                *cell = (*cell).min(b);
            }
        }
    }
    let mut out = Vec::new();
    for i in 0..grid.rows {
        for j in 0..grid.cols {
            let from = lowest[i * grid.cols + j];
            if from == i32::MAX {
                continue;
            }
            let (_, hi) = grid.layer_range(i, j);
            out.extend((from..=hi).filter_map(|l| grid.node(i, j, l)));
        }
    }
    out.sort_unstable();
    out
}

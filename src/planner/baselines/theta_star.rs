//! Theta*: A* on the layered grid with line-of-sight parent shortcuts (any-angle paths).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::GeoPath;
use crate::planner::{LayeredGrid, NodeId};

/// Theta* from `start` to any node of the goal cell `(gi, gj)`; `None` when unreachable.
/// The heuristic is the horizontal distance to the goal cell (admissible).
pub fn theta_star(grid: &LayeredGrid, start: NodeId, goal_cell: (usize, usize)) -> Option<GeoPath> {
    let n = grid.node_count();
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![u32::MAX; n];
    let mut closed = vec![false; n];
    let mut heap = BinaryHeap::new();
    let (gi, gj) = goal_cell;
    let fs = grid.horizontal_scale_m();
    let h = |m: NodeId| {
        let (i, j, _) = grid.decode(m);
        fs * ((i as f64 - gi as f64).powi(2) + (j as f64 - gj as f64).powi(2)).sqrt()
    };
    g[start as usize] = 0.0;
    parent[start as usize] = start;
    heap.push(Reverse((h(start).to_bits(), start)));
    let mut effort = 0;
    while let Some(Reverse((_, u))) = heap.pop() {
        if closed[u as usize] {
            continue;
        }
        closed[u as usize] = true;
        effort += 1;
        let (i, j, _) = grid.decode(u);
        if (i, j) == goal_cell {
            let mut pts = vec![u];
            while let Some(&last) = pts.last() {
                let p = parent[last as usize];
                if p == last {
                    break;
                }
                pts.push(p);
            }
            pts.reverse();
            return Some(GeoPath {
                points: pts.iter().map(|&m| grid.position(m)).collect(),
                cost_m: g[u as usize],
                effort,
            });
        }
        let pu = parent[u as usize];
        grid.for_each_successor(u, |m, _dxy, d3| {
            if closed[m as usize] {
                return;
            }
            let (cand, par) = if pu != u && grid.segment_feasible(pu, m) {
                (g[pu as usize] + grid.distance_m(pu, m), pu)
            } else {
                (g[u as usize] + d3, u)
            };
            if cand < g[m as usize] {
                g[m as usize] = cand;
                parent[m as usize] = par;
                heap.push(Reverse(((cand + h(m)).to_bits(), m)));
            }
        });
    }
    None
}

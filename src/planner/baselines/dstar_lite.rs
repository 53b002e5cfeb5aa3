//! D* Lite (Koenig & Likhachev 2002, optimized version) on the layered grid: an incremental
//! geometry-only replanner. When cells become blocked or free again it repairs its search
//! instead of starting over; the start may move between replans (`k_m` bookkeeping).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::GeoPath;
use crate::planner::{LayeredGrid, NodeId};

type Key = (u64, u64);

/// D* Lite state for one goal node.
pub struct DStarLite<'g, 'a> {
    grid: &'g LayeredGrid<'a>,
    goal: NodeId,
    start: NodeId,
    g: Vec<f64>,
    rhs: Vec<f64>,
    key: Vec<Option<Key>>,
    heap: BinaryHeap<Reverse<(Key, NodeId)>>,
    k_m: f64,
    blocked: Vec<bool>,
    /// Total vertex expansions so far.
    pub expansions: usize,
}

fn key_of(a: f64, b: f64) -> Key {
    // Non-negative floats (and +inf) order like their bit patterns.
    (a.to_bits(), b.to_bits())
}

impl<'g, 'a> DStarLite<'g, 'a> {
    /// A planner from `start` to `goal` on `grid` (nothing blocked).
    pub fn new(grid: &'g LayeredGrid<'a>, start: NodeId, goal: NodeId) -> Self {
        let n = grid.node_count();
        let mut d = DStarLite {
            grid,
            goal,
            start,
            g: vec![f64::INFINITY; n],
            rhs: vec![f64::INFINITY; n],
            key: vec![None; n],
            heap: BinaryHeap::new(),
            k_m: 0.0,
            blocked: vec![false; grid.rows * grid.cols],
            expansions: 0,
        };
        d.rhs[goal as usize] = 0.0;
        let k = d.calc_key(goal);
        d.push(goal, k);
        d
    }

    fn cell(&self, n: NodeId) -> usize {
        let (i, j, _) = self.grid.decode(n);
        i * self.grid.cols + j
    }

    fn h(&self, a: NodeId, b: NodeId) -> f64 {
        self.grid.horizontal_m(a, b)
    }

    fn calc_key(&self, s: NodeId) -> Key {
        let m = self.g[s as usize].min(self.rhs[s as usize]);
        key_of(m + self.h(self.start, s) + self.k_m, m)
    }

    fn push(&mut self, s: NodeId, k: Key) {
        self.key[s as usize] = Some(k);
        self.heap.push(Reverse((k, s)));
    }

    fn neighbours(&self, s: NodeId) -> Vec<(NodeId, f64)> {
        let mut v = Vec::with_capacity(24);
        if self.blocked[self.cell(s)] {
            return v;
        }
        self.grid.for_each_successor(s, |m, _, d3| {
            if !self.blocked[self.cell(m)] {
                v.push((m, d3));
            }
        });
        v
    }

    fn update_vertex(&mut self, u: NodeId) {
        if u != self.goal {
            let best = self
                .neighbours(u)
                .iter()
                .map(|&(s, c)| c + self.g[s as usize])
                .fold(f64::INFINITY, f64::min);
            self.rhs[u as usize] = best;
        }
        if self.g[u as usize] != self.rhs[u as usize] {
            let k = self.calc_key(u);
            self.push(u, k);
        } else {
            self.key[u as usize] = None;
        }
    }

    fn top(&mut self) -> Option<(Key, NodeId)> {
        while let Some(&Reverse((k, s))) = self.heap.peek() {
            if self.key[s as usize] == Some(k) {
                return Some((k, s));
            }
            self.heap.pop();
        }
        None
    }

    /// Computes (or repairs) the shortest path to the current start.
    pub fn compute(&mut self) {
        while let Some((k_old, u)) = self.top() {
            let k_start = self.calc_key(self.start);
            let start_consistent = self.rhs[self.start as usize] == self.g[self.start as usize];
            if k_old >= k_start && start_consistent {
                break;
            }
            self.expansions += 1;
            let k_new = self.calc_key(u);
            let (gu, ru) = (self.g[u as usize], self.rhs[u as usize]);
            if k_old < k_new {
                self.push(u, k_new);
            } else if gu > ru {
                self.g[u as usize] = ru;
                self.key[u as usize] = None;
                self.heap.pop();
                for (s, _) in self.neighbours(u) {
                    self.update_vertex(s);
                }
            } else {
                self.g[u as usize] = f64::INFINITY;
                for (s, _) in self.neighbours(u) {
                    self.update_vertex(s);
                }
                self.update_vertex(u);
            }
        }
    }

    /// Cost of the current shortest path from the start [m] (infinite when none).
    pub fn cost(&self) -> f64 {
        self.rhs[self.start as usize]
    }

    /// Moves the start (the aircraft progressed) without changing the map.
    pub fn move_start(&mut self, start: NodeId) {
        self.k_m += self.h(self.start, start);
        self.start = start;
    }

    /// Blocks (`true`) or frees (`false`) horizontal planning cells and repairs the search.
    pub fn set_blocked(&mut self, cells: &[(usize, usize)], blocked: bool) {
        let mut touched = Vec::new();
        for &(i, j) in cells {
            let c = i * self.grid.cols + j;
            if self.blocked[c] == blocked {
                continue;
            }
            // Every node of the cell and its neighbours (edges are symmetric).
            let (lo, hi) = self.grid.layer_range(i, j);
            let nodes: Vec<NodeId> = (lo..=hi).filter_map(|l| self.grid.node(i, j, l)).collect();
            for &n in &nodes {
                self.grid.for_each_successor(n, |m, _, _| touched.push(m));
            }
            self.blocked[c] = blocked;
            touched.extend(nodes);
        }
        touched.sort_unstable();
        touched.dedup();
        for n in touched {
            if blocked && self.blocked[self.cell(n)] {
                self.g[n as usize] = f64::INFINITY;
            }
            self.update_vertex(n);
        }
        self.compute();
    }

    /// The current path from the start to the goal, greedily following `g`.
    pub fn path(&self) -> Option<GeoPath> {
        if !self.cost().is_finite() {
            return None;
        }
        let mut pts = vec![self.start];
        let mut cur = self.start;
        let mut cost = 0.0;
        while cur != self.goal && pts.len() <= self.grid.node_count() {
            let (next, c) = self.neighbours(cur).into_iter().min_by(|a, b| {
                (a.1 + self.g[a.0 as usize])
                    .total_cmp(&(b.1 + self.g[b.0 as usize]))
                    .then(a.0.cmp(&b.0))
            })?;
            if !self.g[next as usize].is_finite() {
                return None;
            }
            cost += c;
            cur = next;
            pts.push(cur);
        }
        Some(GeoPath {
            points: pts.iter().map(|&n| self.grid.position(n)).collect(),
            cost_m: cost,
            effort: self.expansions,
        })
    }
}

//! D* Lite (Koenig & Likhachev 2002, optimized version) on the layered grid: an incremental
//! replanner. Every node carries a cost penalty `p ≥ 0` (0 free, `+∞` blocked); the edge
//! `u → v` of 3-D length `d` costs `d · (1 + (p_u + p_v) / 2)` (symmetric, so the reverse
//! search is exact). When penalties change it repairs its search instead of starting over;
//! the start may move between replans (`k_m` bookkeeping).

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
    penalty: Vec<f64>,
    /// Total vertex expansions so far.
    pub expansions: usize,
}

/// The cost of an edge of 3-D length `d3_m` between nodes with penalties `pa`, `pb`.
#[inline]
pub fn edge_cost(d3_m: f64, pa: f64, pb: f64) -> f64 {
    d3_m * (1.0 + 0.5 * (pa + pb))
}

/// Whether `a ≥ b` for the search's termination, with first components within a relative
/// `1e-9` treated as equal (then the second decides). A node's key `min(g, rhs) + h + k_m` and
/// the start's `g + k_m` are sums rounded differently: a node on the start's straight path has
/// a key equal to the start's in exact arithmetic and may round one ulp above it, and ending
/// the search there leaves the start's `g` resting on a stale (underconsistent) value (found
/// on Big Tujunga: a 27.0 km "path" where the shortest was 33.2 km). Searching on past a tie
/// is always safe; stopping early is not.
fn key_at_least(a: Key, b: Key) -> bool {
    let (a1, b1) = (f64::from_bits(a.0), f64::from_bits(b.0));
    let tol = 1e-9 * b1.abs().max(1.0);
    if a1 > b1 + tol {
        true
    } else if a1 < b1 - tol {
        false
    } else {
        f64::from_bits(a.1) >= f64::from_bits(b.1)
    }
}

fn key_of(a: f64, b: f64) -> Key {
    // Non-negative floats (and +inf) order like their bit patterns.
    (a.to_bits(), b.to_bits())
}

impl<'g, 'a> DStarLite<'g, 'a> {
    /// A planner from `start` to `goal` on `grid` (no penalties).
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
            penalty: vec![0.0; n],
            expansions: 0,
        };
        d.rhs[goal as usize] = 0.0;
        let k = d.calc_key(goal);
        d.push(goal, k);
        d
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

    /// Successors of `s` with their edge costs (none out of or into a blocked node).
    fn neighbours(&self, s: NodeId) -> Vec<(NodeId, f64)> {
        let mut v = Vec::with_capacity(24);
        let ps = self.penalty[s as usize];
        if ps.is_infinite() {
            return v;
        }
        self.grid.for_each_successor(s, |m, _, d3| {
            let pm = self.penalty[m as usize];
            if pm.is_finite() {
                v.push((m, edge_cost(d3, ps, pm)));
            }
        });
        v
    }

    /// The one-step lookahead `min_s c(u, s) + g(s)` over the successors of `u`.
    fn lookahead(&self, u: NodeId) -> f64 {
        self.neighbours(u)
            .iter()
            .map(|&(s, c)| c + self.g[s as usize])
            .fold(f64::INFINITY, f64::min)
    }

    fn update_vertex(&mut self, u: NodeId) {
        if u != self.goal {
            self.rhs[u as usize] = self.lookahead(u);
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

    /// Computes (or repairs) the shortest path to the current start. The search then goes on
    /// until every node of the greedy walk [`DStarLite::path`] reads is consistent: the start's
    /// termination test leaves nodes whose key ties the start's unexpanded, and one of those
    /// whose `g` is stale (underconsistent after a penalty rise) could lead the walk off the
    /// shortest path (found by the property test: a path 1.66 m longer than the cost it
    /// reports). With every walked node consistent, each step falls by exactly its edge cost
    /// and the path costs what `cost` says. Searching on in key order is always safe.
    pub fn compute(&mut self) {
        loop {
            while let Some((k_old, _)) = self.top() {
                let k_start = self.calc_key(self.start);
                let start_consistent = self.rhs[self.start as usize] == self.g[self.start as usize];
                if start_consistent && key_at_least(k_old, k_start) {
                    break;
                }
                self.expand_top();
            }
            let Some(v) = self.first_inconsistent_on_walk() else {
                return;
            };
            while self.g[v as usize] != self.rhs[v as usize] {
                if !self.expand_top() {
                    return;
                }
            }
        }
    }

    /// Expands the top of the queue (`false`: the queue is empty).
    fn expand_top(&mut self) -> bool {
        let Some((k_old, u)) = self.top() else {
            return false;
        };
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
        true
    }

    /// The greedy walk from the start to the goal (`c + g` smallest, lowest id on ties) as
    /// nodes, ending early at a dead end or after more steps than nodes.
    fn walk(&self) -> Vec<(NodeId, f64)> {
        let mut out = vec![(self.start, 0.0)];
        if !self.cost().is_finite() {
            return out;
        }
        let mut cur = self.start;
        while cur != self.goal && out.len() <= self.grid.node_count() {
            let Some((next, c)) = self.neighbours(cur).into_iter().min_by(|a, b| {
                (a.1 + self.g[a.0 as usize])
                    .total_cmp(&(b.1 + self.g[b.0 as usize]))
                    .then(a.0.cmp(&b.0))
            }) else {
                break;
            };
            if !self.g[next as usize].is_finite() {
                break;
            }
            cur = next;
            out.push((cur, c));
        }
        out
    }

    /// The first node of the greedy walk that is inconsistent (`g ≠ rhs`).
    fn first_inconsistent_on_walk(&self) -> Option<NodeId> {
        self.walk()
            .into_iter()
            .map(|(n, _)| n)
            .find(|&n| self.g[n as usize] != self.rhs[n as usize])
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

    /// The goal node.
    pub fn goal(&self) -> NodeId {
        self.goal
    }

    /// The current start node.
    pub fn start(&self) -> NodeId {
        self.start
    }

    /// The penalty of node `n`.
    pub fn penalty(&self, n: NodeId) -> f64 {
        self.penalty[n as usize]
    }

    /// Blocks (`true`) or frees (`false`, penalty 0) every node of the horizontal planning
    /// cells `cells` and repairs the search.
    pub fn set_blocked(&mut self, cells: &[(usize, usize)], blocked: bool) {
        let p = if blocked { f64::INFINITY } else { 0.0 };
        let mut changes = Vec::new();
        for &(i, j) in cells {
            let (lo, hi) = self.grid.layer_range(i, j);
            changes.extend(
                (lo..=hi)
                    .filter_map(|l| self.grid.node(i, j, l))
                    .map(|n| (n, p)),
            );
        }
        self.set_penalties(&changes);
    }

    /// Sets node penalties (`(node, p)`, `p ≥ 0`, `+∞` blocks) and repairs the search: every
    /// node whose penalty changed and its neighbours get their `rhs` recomputed (edges are
    /// symmetric), then the search resumes.
    pub fn set_penalties(&mut self, changes: &[(NodeId, f64)]) {
        let mut touched = Vec::new();
        for &(n, p) in changes {
            debug_assert!(p >= 0.0, "penalty {p} < 0");
            if self.penalty[n as usize] == p {
                continue;
            }
            self.penalty[n as usize] = p;
            self.grid.for_each_successor(n, |m, _, _| touched.push(m));
            touched.push(n);
        }
        touched.sort_unstable();
        touched.dedup();
        for n in touched {
            if self.penalty[n as usize].is_infinite() {
                self.g[n as usize] = f64::INFINITY;
            }
            self.update_vertex(n);
        }
        self.compute();
    }

    /// Checks D* Lite's invariants over every node (for tests; O(nodes × degree)): each
    /// `rhs` is the one-step lookahead of its successors' `g`, and every inconsistent node
    /// (`g ≠ rhs`) is queued under a key that bounds its key now from below (the start may
    /// have moved since). Returns the first violation found.
    #[doc(hidden)]
    pub fn check_invariants(&self) -> Result<(), String> {
        let queued: std::collections::HashSet<(Key, NodeId)> =
            self.heap.iter().map(|&Reverse(e)| e).collect();
        for n in 0..self.grid.node_count() as NodeId {
            let (i, j, l) = self.grid.decode(n);
            if self.grid.node(i, j, l) != Some(n) {
                continue;
            }
            if n != self.goal {
                let best = self.lookahead(n);
                if best != self.rhs[n as usize] {
                    return Err(format!(
                        "node {n}: rhs {} but lookahead {best}",
                        self.rhs[n as usize]
                    ));
                }
            }
            if self.g[n as usize] != self.rhs[n as usize] {
                match self.key[n as usize] {
                    Some(k) if queued.contains(&(k, n)) => {
                        // A lower bound of the key now (up to rounding: `k_m` is a sum).
                        if !key_at_least(self.calc_key(n), k) {
                            return Err(format!(
                                "node {n}: queued key {:?} above its key now {:?}",
                                (f64::from_bits(k.0), f64::from_bits(k.1)),
                                {
                                    let c = self.calc_key(n);
                                    (f64::from_bits(c.0), f64::from_bits(c.1))
                                }
                            ));
                        }
                    }
                    k => {
                        return Err(format!(
                            "node {n}: g {} rhs {} not queued (key {k:?})",
                            self.g[n as usize], self.rhs[n as usize]
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The current path from the start to the goal, greedily following `g`.
    pub fn path(&self) -> Option<GeoPath> {
        if !self.cost().is_finite() {
            return None;
        }
        let walk = self.walk();
        // A consistent search's `g` falls strictly along the path; a walk that does not end at
        // the goal is a broken search, not a path.
        if walk.last().map(|w| w.0) != Some(self.goal) {
            return None;
        }
        Some(GeoPath {
            points: walk.iter().map(|&(n, _)| self.grid.position(n)).collect(),
            cost_m: walk.iter().map(|w| w.1).sum(),
            effort: self.expansions,
        })
    }
}

//! RRT* in continuous 3-D `(r, c, h_ASL)` with the same terrain-clearance and climb
//! constraints as the grid planners (kinodynamic to the climb limit: every edge keeps
//! `|Δh| ≤ v_z,max / v · Δs` and the AGL band along its whole length). Bidirectional by default:
//! a tree from the start and one from the goal grow in turn, each extension of one followed by
//! a greedy connect of the other towards it, both rewired as RRT*; the constraint is symmetric,
//! so the goal tree's edges are flyable in either direction. Seeded, so a run is reproducible
//! and a longer run with the same seed extends the same trees (its best cost never grows).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::GeoPath;
use super::buckets::{Buckets, Point};
use crate::kinematics::UavLimits;
use crate::terrain::Terrain;

/// RRT* parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RrtStarParams {
    /// Samples (iterations).
    pub samples: usize,
    /// Maximum edge length [m].
    pub step_m: f64,
    /// Rewiring radius [m].
    pub rewire_radius_m: f64,
    /// Probability of sampling the goal.
    pub goal_bias: f64,
    /// Goal acceptance radius [m].
    pub goal_radius_m: f64,
    /// Probability of sampling one step around a random tree node instead of the whole map.
    pub local_bias: f64,
    /// Nearest tree nodes tried, closest first, until one extends (1 = plain RRT*).
    pub extend_tries: usize,
    /// Grow a second tree from the goal and connect the two (`false`: one tree from the
    /// start that must reach the goal radius, the earlier baseline).
    pub bidirectional: bool,
    /// Bidirectional: extensions of the other tree towards each new node before giving up.
    pub connect_steps: usize,
    /// Rank neighbours by the climb-limited flight distance `max(horizontal, |Δh| / slope)`
    /// instead of the 3-D length (path costs stay 3-D lengths).
    pub reach_metric: bool,
    /// Seed.
    pub seed: u64,
}

impl Default for RrtStarParams {
    fn default() -> Self {
        RrtStarParams {
            samples: 20000,
            step_m: 800.0,
            rewire_radius_m: 1600.0,
            goal_bias: 0.05,
            goal_radius_m: 500.0,
            extend_tries: 16,
            local_bias: 0.5,
            bidirectional: true,
            connect_steps: 12,
            reach_metric: true,
            seed: 1,
        }
    }
}

/// One RRT* tree: points, parents (the root is its own), cost from the root [m], children
/// (for pushing a rewire's improvement down the subtree) and the buckets for neighbour queries.
struct Tree {
    pts: Vec<Point>,
    parent: Vec<usize>,
    cost: Vec<f64>,
    children: Vec<Vec<usize>>,
    buckets: Buckets,
}

impl Tree {
    fn new(root: Point, buckets: Buckets) -> Tree {
        let mut t = Tree {
            pts: Vec::new(),
            parent: Vec::new(),
            cost: Vec::new(),
            children: Vec::new(),
            buckets,
        };
        t.add(root, 0, 0.0);
        t
    }

    fn add(&mut self, p: Point, parent: usize, cost: f64) -> usize {
        let id = self.pts.len();
        self.pts.push(p);
        self.parent.push(parent);
        self.cost.push(cost);
        self.children.push(Vec::new());
        if id != parent {
            self.children[parent].push(id);
        }
        self.buckets.insert(id, p);
        id
    }

    /// Gives `k` the parent `par` at cost `cost` and lowers its subtree by the same amount.
    fn reparent(&mut self, k: usize, par: usize, cost: f64) {
        let old = self.parent[k];
        self.children[old].retain(|&x| x != k);
        self.children[par].push(k);
        self.parent[k] = par;
        let delta = self.cost[k] - cost;
        let mut stack = vec![k];
        while let Some(q) = stack.pop() {
            self.cost[q] -= delta;
            stack.extend_from_slice(&self.children[q]);
        }
    }

    /// Indices from `k` up to the root.
    fn to_root(&self, mut k: usize) -> Vec<usize> {
        let mut idx = vec![k];
        while self.parent[k] != k {
            k = self.parent[k];
            idx.push(k);
        }
        idx
    }
}

/// What every extension needs: the terrain, the limits, the parameters and a buffer.
struct Grow<'a> {
    t: &'a Terrain,
    lim: &'a UavLimits,
    p: &'a RrtStarParams,
    s: f64,
    order: Vec<(f64, usize)>,
}

impl Grow<'_> {
    /// Extends `tree` towards `target` (RRT*: the nearest nodes tried closest first, the
    /// cheapest feasible parent among the neighbours, then the neighbours rewired through the
    /// new node); the new node's index, or `None` when no extension is flyable.
    fn grow(&mut self, tree: &mut Tree, target: Point, climb: Option<f64>) -> Option<usize> {
        let (t, lim, p, s) = (self.t, self.lim, self.p, self.s);
        // The nearest tree nodes, closest first (ties by index): the first from which an
        // extension is flyable grows the tree. A single nearest node stalls the tree where
        // the terrain ahead of it rises faster than the climb limit allows.
        let slope = lim.vz_max_mps / lim.speed_mps;
        let d = |a, b| near_metric(p, s, slope, a, b);
        tree.buckets.nearest(
            &tree.pts,
            target,
            p.extend_tries.max(1),
            s,
            d,
            &mut self.order,
        );
        let (near, new) = self.order.iter().find_map(|&(_, k)| {
            let from = tree.pts[k];
            let d_h = ((target.0 - from.0).powi(2) + (target.1 - from.1).powi(2)).sqrt() * s;
            if d_h < 1.0 {
                return None;
            }
            // Extend towards the target by at most `step_m`; when that segment is not
            // flyable, by a half, a quarter, an eighth of it, each at the drawn climb rate (or
            // the target's altitude), then level, then at the steepest climb, then descent.
            // Deterministic: no random draws here.
            extend(t, lim, from, target, climb, (p.step_m / d_h).min(1.0), s).map(|n| (k, n))
        })?;
        // Choose the cheapest feasible parent among the neighbours.
        let nbrs = tree.buckets.within(&tree.pts, new, p.rewire_radius_m, s, d);
        let mut parent = None;
        let mut cost = f64::INFINITY;
        for &k in nbrs.iter().chain(std::iter::once(&near)) {
            let cand = tree.cost[k] + dist(s, tree.pts[k], new);
            if cand < cost && feasible(t, lim, tree.pts[k], new) {
                cost = cand;
                parent = Some(k);
            }
        }
        let id = tree.add(new, parent?, cost);
        // Rewire.
        for &k in &nbrs {
            let cand = cost + dist(s, new, tree.pts[k]);
            if cand + 1e-9 < tree.cost[k] && feasible(t, lim, new, tree.pts[k]) {
                tree.reparent(k, id, cand);
            }
        }
        Some(id)
    }

    /// A node of `tree` within `step_m` of `x` with a flyable straight edge to it (nearest
    /// first), if any.
    fn link(&mut self, tree: &Tree, x: Point) -> Option<usize> {
        let (t, lim, p, s) = (self.t, self.lim, self.p, self.s);
        tree.buckets.nearest(
            &tree.pts,
            x,
            p.extend_tries.max(1),
            s,
            |a, b| near_metric(p, s, lim.vz_max_mps / lim.speed_mps, a, b),
            &mut self.order,
        );
        self.order
            .iter()
            .find(|&&(d, k)| d <= p.step_m && feasible(t, lim, tree.pts[k], x))
            .map(|&(_, k)| k)
    }
}

/// The distance that ranks neighbours: the 3-D length, or with `reach_metric` the shortest
/// climb-limited flight between the points, `max(horizontal, |Δh| / slope)` (a node 200 m
/// below another is 4 km from it at a 4.8 % gradient, not 200 m). Never less than the
/// horizontal distance (what the buckets need).
fn near_metric(p: &RrtStarParams, s: f64, slope: f64, a: Point, b: Point) -> f64 {
    if p.reach_metric {
        let h = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() * s;
        h.max((a.2 - b.2).abs() / slope)
    } else {
        dist(s, a, b)
    }
}

fn dist(s: f64, a: Point, b: Point) -> f64 {
    (((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)) * s * s + (a.2 - b.2).powi(2)).sqrt()
}

fn feasible(t: &Terrain, lim: &UavLimits, a: (f64, f64, f64), b: (f64, f64, f64)) -> bool {
    let d_cells = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
    let d_m = d_cells * t.cell_size_m();
    if (b.2 - a.2).abs() > lim.vz_max_mps * d_m / lim.speed_mps + 1e-9 || !t.contains(b.0, b.1) {
        return false;
    }
    let n = (d_cells.ceil() as usize).max(1);
    (0..=n).all(|k| {
        let f = k as f64 / n as f64;
        let agl = a.2 + f * (b.2 - a.2) - t.elevation(a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
        agl >= lim.h_min_agl_m - 1e-9 && agl <= lim.h_max_agl_m + 1e-9
    })
}

/// The first flyable extension from `from` towards `target` (see the call site).
fn extend(
    t: &Terrain,
    lim: &UavLimits,
    from: (f64, f64, f64),
    target: (f64, f64, f64),
    climb: Option<f64>,
    f_max: f64,
    s: f64,
) -> Option<(f64, f64, f64)> {
    let d_h = ((target.0 - from.0).powi(2) + (target.1 - from.1).powi(2)).sqrt() * s;
    let mut f = f_max;
    for _ in 0..4 {
        let (r, c) = (
            from.0 + f * (target.0 - from.0),
            from.1 + f * (target.1 - from.1),
        );
        if t.contains(r, c) {
            let reach = lim.vz_max_mps * d_h * f / lim.speed_mps;
            let z = t.elevation(r, c);
            let band = |h: f64| {
                h.clamp(from.2 - reach, from.2 + reach)
                    .clamp(z + lim.h_min_agl_m, z + lim.h_max_agl_m)
            };
            let first = match climb {
                Some(u) => from.2 + u * reach,
                None => from.2 + f * (target.2 - from.2),
            };
            for h in [first, from.2, from.2 + reach, from.2 - reach] {
                let new = (r, c, band(h));
                if feasible(t, lim, from, new) {
                    return Some(new);
                }
            }
        }
        f *= 0.5;
    }
    None
}

/// RRT* from `start` to `goal` (`(r, c, h_asl)`, DEM grid). Returns the cheapest path found
/// — through a link between the two trees, or (either mode) a start-tree node within
/// `goal_radius_m` of the goal horizontally — or `None`.
pub fn rrt_star(
    t: &Terrain,
    lim: &UavLimits,
    start: Point,
    goal: Point,
    p: &RrtStarParams,
) -> Option<GeoPath> {
    let s = t.cell_size_m();
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let buckets = Buckets::new(t.rows(), t.cols(), p.rewire_radius_m.max(p.step_m) / s);
    let mut fwd = Tree::new(start, buckets.clone());
    let mut bwd = Tree::new(goal, buckets);
    let mut g = Grow {
        t,
        lim,
        p,
        s,
        order: Vec::new(),
    };
    // Links (start-tree node, goal-tree node) with a flyable straight edge between them.
    let mut links: Vec<(usize, usize)> = Vec::new();
    let (rows, cols) = ((t.rows() - 1) as f64, (t.cols() - 1) as f64);
    for it in 0..p.samples {
        // Every iteration draws the same number of values, whatever happens.
        let (u_goal, ur, uc, uh) = (
            rng.random::<f64>(),
            rng.random::<f64>(),
            rng.random::<f64>(),
            rng.random::<f64>(),
        );
        let forward = !p.bidirectional || it % 2 == 0;
        let (a, b) = if forward {
            (&mut fwd, &mut bwd)
        } else {
            (&mut bwd, &mut fwd)
        };
        // Towards the other tree's root: its altitude; towards a random point: a random climb
        // rate within the limit (the altitude of a far target would barely change the
        // extension's).
        let climb = (u_goal >= p.goal_bias).then_some(2.0 * uh - 1.0);
        let target = if u_goal < p.goal_bias {
            b.pts[0]
        } else if u_goal < p.goal_bias + p.local_bias {
            // Around a tree node (index from `ur`), one step away in the direction `uc`: keeps
            // growing the tree where it is instead of pulling its frontier at far targets.
            let q = a.pts[((ur * a.pts.len() as f64) as usize).min(a.pts.len() - 1)];
            let ang = uc * std::f64::consts::TAU;
            let d = p.step_m / s;
            let (r, c) = (
                (q.0 + d * ang.sin()).clamp(0.0, rows),
                (q.1 + d * ang.cos()).clamp(0.0, cols),
            );
            (r, c, q.2)
        } else {
            let (r, c) = (ur * rows, uc * cols);
            let z = t.elevation(r, c);
            (
                r,
                c,
                z + lim.h_min_agl_m + uh * (lim.h_max_agl_m - lim.h_min_agl_m),
            )
        };
        let Some(n) = g.grow(a, target, climb) else {
            continue;
        };
        if !p.bidirectional {
            continue;
        }
        // Connect: until the trees are linked, the other tree grows towards the new node
        // until it can link to it; afterwards only a direct link is tried (more routes for
        // the rewired trees to improve, at no growth).
        let x = a.pts[n];
        let steps = if links.is_empty() { p.connect_steps } else { 0 };
        for step in 0..=steps {
            if let Some(m) = g.link(b, x) {
                links.push(if forward { (n, m) } else { (m, n) });
                break;
            }
            if step == steps || g.grow(b, x, None).is_none() {
                break;
            }
        }
    }
    log::debug!(
        "RRT*: {} start-tree and {} goal-tree nodes, {} links",
        fwd.pts.len(),
        bwd.pts.len(),
        links.len()
    );
    // The cheapest ending, with the trees' final costs (a rewire may have lowered any).
    let reached = |k: usize| {
        let pt = fwd.pts[k];
        ((pt.0 - goal.0).powi(2) + (pt.1 - goal.1).powi(2)).sqrt() * s <= p.goal_radius_m
    };
    let mut best: Option<(f64, usize, Option<usize>)> = None;
    let mut offer = |cost: f64, i: usize, j: Option<usize>| {
        if best.is_none_or(|b| cost < b.0) {
            best = Some((cost, i, j));
        }
    };
    for k in (0..fwd.pts.len()).filter(|&k| reached(k)) {
        offer(fwd.cost[k], k, None);
    }
    for &(i, j) in &links {
        offer(
            fwd.cost[i] + dist(s, fwd.pts[i], bwd.pts[j]) + bwd.cost[j],
            i,
            Some(j),
        );
    }
    let (cost_m, i, j) = best?;
    let mut idx = fwd.to_root(i);
    idx.reverse();
    let mut points: Vec<Point> = idx.iter().map(|&k| fwd.pts[k]).collect();
    if let Some(j) = j {
        points.extend(bwd.to_root(j).iter().map(|&k| bwd.pts[k]));
    }
    Some(GeoPath {
        points,
        cost_m,
        effort: fwd.pts.len() + bwd.pts.len() - 1,
    })
}

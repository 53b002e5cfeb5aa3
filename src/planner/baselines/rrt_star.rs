//! RRT* in continuous 3-D `(r, c, h_ASL)` with the same terrain-clearance and climb
//! constraints as the grid planners; seeded, so a run is reproducible and a longer run with the
//! same seed extends the same tree (its best cost never grows).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::GeoPath;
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
            seed: 1,
        }
    }
}

struct Tree {
    pts: Vec<(f64, f64, f64)>,
    parent: Vec<usize>,
    cost: Vec<f64>,
}

fn dist(s: f64, a: (f64, f64, f64), b: (f64, f64, f64)) -> f64 {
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
/// that ends within `goal_radius_m` of the goal horizontally, or `None`.
pub fn rrt_star(
    t: &Terrain,
    lim: &UavLimits,
    start: (f64, f64, f64),
    goal: (f64, f64, f64),
    p: &RrtStarParams,
) -> Option<GeoPath> {
    let s = t.cell_size_m();
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let mut tree = Tree {
        pts: vec![start],
        parent: vec![0],
        cost: vec![0.0],
    };
    let mut best: Option<usize> = None;
    let (rows, cols) = ((t.rows() - 1) as f64, (t.cols() - 1) as f64);
    // Distances from the tree's nodes to the target (one buffer for every iteration).
    let mut order: Vec<(f64, usize)> = Vec::new();
    for _ in 0..p.samples {
        // Every iteration draws the same number of values, whatever happens.
        let (u_goal, ur, uc, uh) = (
            rng.random::<f64>(),
            rng.random::<f64>(),
            rng.random::<f64>(),
            rng.random::<f64>(),
        );
        // Towards the goal: its altitude; towards a random point: a random climb rate within
        // the limit (the altitude of a far target would barely change the extension's).
        let climb = (u_goal >= p.goal_bias).then_some(2.0 * uh - 1.0);
        let target = if u_goal < p.goal_bias {
            goal
        } else if u_goal < p.goal_bias + p.local_bias {
            // Around a tree node (index from `ur`), one step away in the direction `uc`: keeps
            // growing the tree where it is instead of pulling its frontier at far targets.
            let q = tree.pts[((ur * tree.pts.len() as f64) as usize).min(tree.pts.len() - 1)];
            let a = uc * std::f64::consts::TAU;
            let d = p.step_m / s;
            let (r, c) = (
                (q.0 + d * a.sin()).clamp(0.0, rows),
                (q.1 + d * a.cos()).clamp(0.0, cols),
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
        // The nearest tree nodes, closest first (ties by index): the first from which an
        // extension is flyable grows the tree. A single nearest node stalls the tree where
        // the terrain ahead of it rises faster than the climb limit allows.
        order.clear();
        order.extend(
            tree.pts
                .iter()
                .enumerate()
                .map(|(k, &q)| (dist(s, q, target), k)),
        );
        let k_try = p.extend_tries.max(1).min(order.len());
        if k_try < order.len() {
            order.select_nth_unstable_by(k_try, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        order.truncate(k_try);
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let Some((near, new)) = order.iter().find_map(|&(_, k)| {
            let from = tree.pts[k];
            let d_h = ((target.0 - from.0).powi(2) + (target.1 - from.1).powi(2)).sqrt() * s;
            if d_h < 1.0 {
                return None;
            }
            // Extend towards the target by at most `step_m`; when that segment is not
            // flyable, by a half, a quarter, an eighth of it, each at the drawn climb rate (or
            // the goal's altitude), then level, then at the steepest climb, then descent.
            // Deterministic: no random draws here.
            extend(t, lim, from, target, climb, (p.step_m / d_h).min(1.0), s).map(|n| (k, n))
        }) else {
            continue;
        };
        // Choose the cheapest feasible parent among the neighbours.
        let nbrs: Vec<usize> = (0..tree.pts.len())
            .filter(|&k| dist(s, tree.pts[k], new) <= p.rewire_radius_m)
            .collect();
        let mut parent = None;
        let mut cost = f64::INFINITY;
        for &k in nbrs.iter().chain(std::iter::once(&near)) {
            let cand = tree.cost[k] + dist(s, tree.pts[k], new);
            if cand < cost && feasible(t, lim, tree.pts[k], new) {
                cost = cand;
                parent = Some(k);
            }
        }
        let Some(par) = parent else { continue };
        let id = tree.pts.len();
        tree.pts.push(new);
        tree.parent.push(par);
        tree.cost.push(cost);
        // Rewire.
        for &k in &nbrs {
            let cand = cost + dist(s, new, tree.pts[k]);
            if cand + 1e-9 < tree.cost[k] && feasible(t, lim, new, tree.pts[k]) {
                let delta = tree.cost[k] - cand;
                tree.parent[k] = id;
                // Propagate the improvement to the subtree.
                let mut stack = vec![k];
                while let Some(q) = stack.pop() {
                    tree.cost[q] -= delta;
                    stack.extend(
                        (0..tree.pts.len()).filter(|&x| x != q && tree.parent[x] == q && x != 0),
                    );
                }
            }
        }
        let d_goal = ((new.0 - goal.0).powi(2) + (new.1 - goal.1).powi(2)).sqrt() * s;
        if d_goal <= p.goal_radius_m && best.is_none_or(|b| tree.cost[id] < tree.cost[b]) {
            best = Some(id);
        }
        // A rewire may have made another goal node cheaper.
        if let Some(b) = best {
            for (k, &pt) in tree.pts.iter().enumerate() {
                let dg = ((pt.0 - goal.0).powi(2) + (pt.1 - goal.1).powi(2)).sqrt() * s;
                if dg <= p.goal_radius_m && tree.cost[k] < tree.cost[b] {
                    best = Some(k);
                }
            }
        }
    }
    let b = best?;
    let mut idx = vec![b];
    while *idx.last().unwrap() != 0 {
        idx.push(tree.parent[*idx.last().unwrap()]);
    }
    idx.reverse();
    Some(GeoPath {
        points: idx.iter().map(|&k| tree.pts[k]).collect(),
        cost_m: tree.cost[b],
        effort: tree.pts.len(),
    })
}

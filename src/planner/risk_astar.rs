//! Risk-A* (MODEL §6, Algorithm 1): A* over the layered grid with per-node arrival time,
//! terrain / climb / radar pruning (with `σ_max`) and a soft risk cost.
//!
//! `g(q_j) = g(q_i) + w_d · d(q_i, q_j) + λ · exp(−(η − M(q_j, t̂_j)) / κ)`, heuristic
//! `w_d · s‖p − p_goal‖` (horizontal: any layer of the goal cell is accepted, so this lower
//! bound is admissible and consistent; the risk term is non-negative).
//!
//! The heuristic is the octile distance (the shortest 8-connected horizontal path, ≥ the
//! straight line) plus the risk term's floor `λ·exp(−η/κ)` (at `M = 0`) times the fewest moves
//! to the goal cell (the Chebyshev distance): every move costs at least its horizontal length
//! and that floor, and each move changes either distance by at most its own share, so the
//! heuristic stays admissible and consistent and the search returns an optimal path.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{LayeredGrid, NodeId, ReferencePath};
use crate::kinematics::{UavLimits, UavState};
use crate::radar::{DetectionModel, Forecast, RadarSite};
use crate::terrain::{GridPoint3, Terrain};

/// Risk-A* parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RiskAstarParams {
    /// DEM cells per planning cell; `0` = automatic: the smallest factor whose straight edge
    /// allows a one-layer climb (`f·s ≥ Δh·v_xy / v_z,max`).
    pub downsample: usize,
    /// Altitude layer spacing `Δh` [m].
    pub layer_spacing_m: f64,
    /// Distance weight `w_d`.
    pub distance_weight: f64,
    /// Risk weight `λ` [m-equivalent per node].
    pub risk_weight: f64,
    /// `κ = kappa_fraction · η` (inferred default 0.2, i.e. η/5).
    pub kappa_fraction: f64,
    /// Radar pruning threshold as a fraction of `η` (1.0 = the paper: prune `M ≥ η`).
    pub prune_fraction: f64,
    /// Check terrain clearance along edges (not only at nodes).
    pub check_edges: bool,
    /// Masking margin of the planner's LOS test [m] (see `DetectionModel::with_masking_margin`).
    pub masking_margin_m: f64,
    /// Within this horizontal distance of the start, radar pruning is replaced by the soft
    /// risk cost alone [m], so that an aircraft that is already exposed gets a path out
    /// (the MPC keeps the hard constraint). 0 = prune everywhere (the paper).
    pub start_escape_m: f64,
    /// Also prune edges with `M ≥ prune` at points this far apart along them [m] (σ_max);
    /// 0 = nodes only (the paper).
    pub edge_radar_spacing_m: f64,
    /// Expansion budget.
    pub max_expansions: usize,
    /// Wall-time budget [s].
    pub max_time_s: f64,
    /// Reference path resampling step [m].
    pub resample_step_m: f64,
    /// Radar forecast time quantum [s] (positions are looked up at this resolution).
    pub forecast_step_s: f64,
    /// Lazy evaluation (default): a successor is queued with the lower bound of its cost (the
    /// risk term at `M = 0`) and its radar tests (node metric, edge checks) run only when it
    /// is popped; most queued successors are never popped. `false` = the eager search (every
    /// successor tested when generated), kept as the oracle: both return an optimal path of
    /// the same cost.
    pub lazy: bool,
}

impl Default for RiskAstarParams {
    fn default() -> Self {
        RiskAstarParams {
            downsample: 0,
            layer_spacing_m: 10.0,
            distance_weight: 1.0,
            risk_weight: 3000.0,
            kappa_fraction: 0.2,
            prune_fraction: 1.0,
            check_edges: true,
            masking_margin_m: 15.0,
            start_escape_m: 1000.0,
            edge_radar_spacing_m: 100.0,
            max_expansions: 20_000_000,
            max_time_s: 120.0,
            resample_step_m: 100.0,
            forecast_step_s: 1.0,
            lazy: true,
        }
    }
}

impl RiskAstarParams {
    /// Down-sampling factor for DEM cells of `cell_size_m`: `downsample`, or when 0 the
    /// smallest factor whose straight edge allows a one-layer climb (`f·s ≥ Δh·v_xy / v_z,max`).
    pub fn factor_for(&self, cell_size_m: f64, lim: &UavLimits) -> usize {
        if self.downsample == 0 {
            ((self.layer_spacing_m * lim.speed_mps / lim.vz_max_mps) / cell_size_m)
                .ceil()
                .max(1.0) as usize
        } else {
            self.downsample
        }
    }
}

/// A planning request: plain data and a forecast, no messages.
pub struct PlanRequest<'a> {
    /// Terrain.
    pub terrain: &'a Terrain,
    /// Detection model (η, RCS: the planner uses `σ_max`).
    pub detection: &'a DetectionModel,
    /// UAV limits.
    pub limits: UavLimits,
    /// Start state (heading unused) and its time [s].
    pub start: UavState,
    /// Start time [s].
    pub start_time_s: f64,
    /// Goal `(r, c)` [cells].
    pub goal: (f64, f64),
    /// Goal height above ground [m] (the last reference point's altitude).
    pub goal_agl_m: f64,
    /// Radar positions over time.
    pub forecast: &'a dyn Forecast,
    /// Returns true when the request should stop (superseded).
    pub cancel: &'a (dyn Fn() -> bool + Sync),
}

/// A successful plan.
#[derive(Debug, Clone, Serialize)]
pub struct PlanOutcome {
    /// The reference path.
    pub path: ReferencePath,
    /// Node expansions.
    pub expansions: usize,
    /// Wall time [s].
    pub planning_time_s: f64,
    /// Path cost `g` at the goal.
    pub cost: f64,
    /// Down-sampling factor used.
    pub downsample: usize,
    /// The searched nodes of the path: `(r, c, h_asl_m, eta_s)` in DEM grid coordinates.
    pub nodes: Vec<(f64, f64, f64, f64)>,
}

/// Why planning failed (maps 1:1 to wire error codes).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// Start outside the map.
    #[error("start (r={r:.1}, c={c:.1}) is outside the map")]
    StartOutsideMap {
        /// Row.
        r: f64,
        /// Column.
        c: f64,
    },
    /// Goal outside the map.
    #[error("goal (r={r:.1}, c={c:.1}) is outside the map")]
    GoalOutsideMap {
        /// Row.
        r: f64,
        /// Column.
        c: f64,
    },
    /// Start below the minimum height above ground.
    #[error("start is in terrain: {agl_m:.1} m AGL < h_min")]
    StartInTerrain {
        /// AGL [m].
        agl_m: f64,
    },
    /// Goal height outside the AGL band.
    #[error("goal height {agl_m:.1} m AGL is outside [h_min, h_max]")]
    GoalInTerrain {
        /// AGL [m].
        agl_m: f64,
    },
    /// The reachable graph holds no path.
    #[error("no valid path ({expansions} expansions)")]
    NoValidPath {
        /// Expansions spent.
        expansions: usize,
    },
    /// Budget exhausted.
    #[error("budget exhausted after {expansions} expansions and {elapsed_s:.2} s")]
    BudgetExhausted {
        /// Expansions spent.
        expansions: usize,
        /// Time spent [s].
        elapsed_s: f64,
    },
    /// Cancelled by the caller.
    #[error("cancelled")]
    Cancelled,
}

/// A queued move into a node.
#[derive(Clone, Copy)]
struct Entry {
    /// Cost `g` on arrival; for an untested entry without the risk term.
    cost: f64,
    /// Arrival time relative to the start time [s].
    time_s: f64,
    /// The node moved from (`u32::MAX` for the start).
    parent: NodeId,
    /// Whether the move's radar tests have run (`cost` includes the risk term).
    tested: bool,
}

/// Caches radar sites per forecast time quantum.
struct SiteCache<'a> {
    forecast: &'a dyn Forecast,
    t0: f64,
    step: f64,
    slots: Vec<Option<Vec<RadarSite>>>,
}

impl SiteCache<'_> {
    /// The time quantum of `t` (sites are constant within one).
    fn slot(&self, t: f64) -> usize {
        (((t - self.t0) / self.step).round().max(0.0)) as usize
    }

    fn at(&mut self, t: f64) -> &[RadarSite] {
        let k = self.slot(t);
        if k >= self.slots.len() {
            self.slots.resize(k + 1, None);
        }
        if self.slots[k].is_none() {
            let mut v = Vec::new();
            self.forecast
                .sites_at(self.t0 + k as f64 * self.step, &mut v);
            self.slots[k] = Some(v);
        }
        self.slots[k].as_deref().unwrap()
    }
}

/// Plans a reference path with Risk-A*.
pub fn plan_risk_astar(req: &PlanRequest, p: &RiskAstarParams) -> Result<PlanOutcome, PlanError> {
    let t_start = Instant::now();
    let terrain = req.terrain;
    let lim = req.limits;
    let (sr, sc) = (req.start.r, req.start.c);
    if !terrain.contains(sr, sc) {
        return Err(PlanError::StartOutsideMap { r: sr, c: sc });
    }
    if !terrain.contains(req.goal.0, req.goal.1) {
        return Err(PlanError::GoalOutsideMap {
            r: req.goal.0,
            c: req.goal.1,
        });
    }
    let start_agl = req.start.h_asl_m - terrain.elevation(sr, sc);
    if start_agl < lim.h_min_agl_m - 1e-6 {
        return Err(PlanError::StartInTerrain { agl_m: start_agl });
    }
    if req.goal_agl_m < lim.h_min_agl_m || req.goal_agl_m > lim.h_max_agl_m {
        return Err(PlanError::GoalInTerrain {
            agl_m: req.goal_agl_m,
        });
    }
    let s = terrain.cell_size_m();
    let factor = p.factor_for(s, &lim);
    let grid = LayeredGrid::new(terrain, factor, p.layer_spacing_m, lim, p.check_edges);
    let det = req.detection.with_masking_margin(p.masking_margin_m);
    let eta = det.eta();
    let kappa = p.kappa_fraction * eta;
    let prune = p.prune_fraction * eta;
    let mut sites = SiteCache {
        forecast: req.forecast,
        t0: req.start_time_s,
        step: p.forecast_step_s.max(1e-3),
        slots: Vec::new(),
    };

    let (si, sj) = grid.cell_of(sr, sc);
    let (lo, hi) = grid.layer_range(si, sj);
    let sl = (((req.start.h_asl_m - grid.h0_m) / p.layer_spacing_m).round() as i32).clamp(lo, hi);
    let start = grid.node(si, sj, sl).expect("clamped layer is valid");
    let (gi, gj) = grid.cell_of(req.goal.0, req.goal.1);
    let fs = s * factor as f64;
    // The risk term's floor (at M = 0; the metric is never negative) times the fewest moves.
    let risk_floor = (p.risk_weight * (-(eta - 0.0) / kappa).min(50.0).exp()).max(0.0);
    let heur = |n: NodeId| {
        let (i, j, _) = grid.decode(n);
        let di = (i as f64 - gi as f64).abs();
        let dj = (j as f64 - gj as f64).abs();
        let (short, long) = (di.min(dj), di.max(dj));
        p.distance_weight * fs * ((long - short) + short * std::f64::consts::SQRT_2)
            + risk_floor * long
    };

    let nn = grid.node_count();
    // The node metric depends only on (node, time quantum): the last one is remembered per node
    // (nodes are relaxed from several parents at nearby times).
    let mut node_metric: Vec<(u32, f64)> = vec![(u32::MAX, 0.0); nn];
    // Eager search: best queued cost per node (an entry is queued only when it improves it).
    let mut best_queued = if p.lazy {
        Vec::new()
    } else {
        vec![f64::INFINITY; nn]
    };
    let mut g = vec![f64::INFINITY; nn];
    let mut time = vec![0f32; nn];
    let mut parent = vec![u32::MAX; nn];
    let mut closed = vec![false; nn];
    // Queued entries: key (f bits, node, entry index); ties resolve to the entry queued first.
    let mut entries: Vec<Entry> = Vec::new();
    let mut heap: BinaryHeap<Reverse<(u64, NodeId, u32)>> = BinaryHeap::new();
    let snap_d = ((si as f64 * factor as f64 - sr).powi(2)
        + (sj as f64 * factor as f64 - sc).powi(2))
    .sqrt()
        * s;
    entries.push(Entry {
        cost: 0.0,
        time_s: snap_d / lim.speed_mps,
        parent: u32::MAX,
        tested: true,
    });
    heap.push(Reverse((heur(start).to_bits(), start, 0)));

    // The radar tests of the move `n → m` arriving at `tm` (relative seconds): the risk term,
    // or None when the move is pruned.
    let mut radar_test = |n: NodeId, m: NodeId, tn: f64, tm: f64| -> Option<f64> {
        let (r, c, h) = grid.position(m);
        let slot = sites.slot(req.start_time_s + tm) as u32;
        let metric = match node_metric[m as usize] {
            (k, v) if k == slot => v,
            _ => {
                let here = sites.at(req.start_time_s + tm);
                let v = det.max_metric(terrain, GridPoint3 { r, c, h_asl_m: h }, None, here);
                node_metric[m as usize] = (slot, v);
                v
            }
        };
        let escaping = ((r - sr).powi(2) + (c - sc).powi(2)).sqrt() * s <= p.start_escape_m;
        if metric >= prune && !escaping {
            return None;
        }
        if p.edge_radar_spacing_m > 0.0 && !escaping {
            let (nr, nc, nh) = grid.position(n);
            let d_xy = grid.move_length_between_m(n, m);
            let k = (d_xy / p.edge_radar_spacing_m).ceil() as usize;
            for q in 1..k {
                let a = q as f64 / k as f64;
                let pt = GridPoint3 {
                    r: nr + a * (r - nr),
                    c: nc + a * (c - nc),
                    h_asl_m: nh + a * (h - nh),
                };
                let sites_q = sites.at(req.start_time_s + tn + a * (tm - tn));
                let hit = if p.prune_fraction >= 1.0 {
                    det.exceeds(terrain, pt, None, sites_q)
                } else {
                    det.metric_at_least(terrain, pt, None, sites_q, prune)
                };
                if hit {
                    return None;
                }
            }
        }
        Some(p.risk_weight * (-(eta - metric) / kappa).min(50.0).exp())
    };

    let mut expansions = 0usize;
    let mut goal_node = None;
    while let Some(Reverse((_, n, e))) = heap.pop() {
        if closed[n as usize] {
            continue;
        }
        let entry = entries[e as usize];
        if !entry.tested {
            // Lazy: the entry's cost assumed the risk floor; test the move now.
            let tn = time[entry.parent as usize] as f64;
            let Some(risk) = radar_test(entry.parent, n, tn, entry.time_s) else {
                continue;
            };
            let cost = entry.cost + risk;
            if cost > entry.cost + risk_floor {
                // Dearer than assumed: queue it again at its true cost.
                entries.push(Entry {
                    cost,
                    tested: true,
                    ..entry
                });
                heap.push(Reverse((
                    (cost + heur(n)).to_bits(),
                    n,
                    (entries.len() - 1) as u32,
                )));
                continue;
            }
            g[n as usize] = cost;
        } else {
            g[n as usize] = entry.cost;
        }
        closed[n as usize] = true;
        time[n as usize] = entry.time_s as f32;
        parent[n as usize] = entry.parent;
        expansions += 1;
        let (i, j, _) = grid.decode(n);
        if (i, j) == (gi, gj) {
            goal_node = Some(n);
            break;
        }
        // The expansion budget is exact; the clock and the cancel flag are read at the first
        // expansion and every 4096 after it.
        let check_clock = (expansions - 1).is_multiple_of(4096);
        if expansions >= p.max_expansions || check_clock {
            if check_clock && (req.cancel)() {
                return Err(PlanError::Cancelled);
            }
            let el = t_start.elapsed().as_secs_f64();
            if expansions >= p.max_expansions || el > p.max_time_s {
                return Err(PlanError::BudgetExhausted {
                    expansions,
                    elapsed_s: el,
                });
            }
        }
        let gn = g[n as usize];
        let tn = time[n as usize] as f64;
        grid.for_each_successor(n, |m, d_xy, d3| {
            if closed[m as usize] {
                return;
            }
            let tm = tn + d_xy / lim.speed_mps;
            let base = gn + p.distance_weight * d3;
            let (cost, tested) = if p.lazy {
                (base, false)
            } else {
                // Cheapest possible arrival (risk >= 0) cannot improve: skip the radar test.
                if base >= best_queued[m as usize] {
                    return;
                }
                let Some(risk) = radar_test(n, m, tn, tm) else {
                    return;
                };
                let cost = base + risk;
                if cost >= best_queued[m as usize] {
                    return;
                }
                best_queued[m as usize] = cost;
                (cost, true)
            };
            let key = if tested {
                cost + heur(m)
            } else {
                cost + risk_floor + heur(m)
            };
            entries.push(Entry {
                cost,
                time_s: tm,
                parent: n,
                tested,
            });
            heap.push(Reverse((key.to_bits(), m, (entries.len() - 1) as u32)));
        });
    }
    let Some(goal) = goal_node else {
        return Err(PlanError::NoValidPath { expansions });
    };

    // Reconstruct: actual start, grid nodes, actual goal.
    let mut nodes = vec![goal];
    while let Some(&last) = nodes.last() {
        let par = parent[last as usize];
        if par == u32::MAX {
            break;
        }
        nodes.push(par);
    }
    nodes.reverse();
    let mut poly: Vec<(f64, f64, f64)> = Vec::with_capacity(nodes.len() + 2);
    poly.push((sr, sc, req.start.h_asl_m));
    poly.extend(nodes.iter().map(|&n| grid.position(n)));
    // The goal altitude, limited to what the climb rate allows from the last node.
    let last = *poly.last().unwrap();
    let d_last = ((req.goal.0 - last.0).powi(2) + (req.goal.1 - last.1).powi(2)).sqrt() * s;
    let reach = lim.vz_max_mps * d_last / lim.speed_mps;
    let goal_h = (terrain.elevation(req.goal.0, req.goal.1) + req.goal_agl_m)
        .clamp(last.2 - reach, last.2 + reach);
    poly.push((req.goal.0, req.goal.1, goal_h));
    poly.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
    let mut buf = Vec::new();
    let path = ReferencePath::from_polyline(
        &poly,
        s,
        p.resample_step_m,
        req.start_time_s,
        lim.speed_mps,
        |r, c, h, t| {
            req.forecast.sites_at(t, &mut buf);
            eta - det
                .fused(terrain, GridPoint3 { r, c, h_asl_m: h }, None, &buf)
                .metric
        },
    );
    let node_list = nodes
        .iter()
        .map(|&n| {
            let (r, c, h) = grid.position(n);
            (r, c, h, req.start_time_s + time[n as usize] as f64)
        })
        .collect();
    Ok(PlanOutcome {
        path,
        expansions,
        planning_time_s: t_start.elapsed().as_secs_f64(),
        cost: g[goal as usize],
        downsample: factor,
        nodes: node_list,
    })
}

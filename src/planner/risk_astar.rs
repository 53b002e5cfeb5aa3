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

use std::cell::Cell;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::flyable::{
    DIRS, FlightLeg, PieceMemo, TurnGeometry, band_ok_turn, band_ok_with, fillet_legs, sample_legs,
};
use super::{LayeredGrid, NodeId, ReferencePath, split};
use crate::certify::{Certifier, ContinuousCheck, PathPiece, Uncertified};
use crate::kinematics::{AltitudeModel, Integration, UavLimits, UavState, advance_horizontal};
use crate::radar::{
    DetectionModel, Forecast, GuardedForecast, LosMemo, PointForecast, RadarSite, UncertainCover,
};
use crate::terrain::{GridPoint3, Terrain};

/// Whether Risk-A* plans a reference the aircraft can fly without help (see
/// [`super::flyable`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Flyable {
    /// `on` under the strict altitude model, `off` under clip (the paper).
    Auto,
    /// Heading-aware search: ±45° turns with a turn radius, climb within
    /// `climb_fraction · v_z,max`, the AGL band (floor and ceiling) proven over every piece
    /// and every turn arc, a filleted reference.
    On,
    /// The paper's graph: 8-connected moves, climb per edge, clearance sampled along edges.
    Off,
}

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
    /// Expansion budget (per search).
    pub max_expansions: usize,
    /// Deterministic work budget of the whole plan (its searches, the time-label fallback and
    /// the repairs): radar tests, one per node metric computed and per edge or arc point tested
    /// against the radar sites. Unlike the wall clock it does not depend on the machine or its
    /// load, so a batch run (`plan`, `simulate`, `experiment`) gives the same outcome anywhere.
    pub max_radar_tests: u64,
    /// Wall-time budget [s] (a node's real-time bound). The batch tools (`plan`, `simulate`,
    /// `experiment`) do not apply it (see [`RiskAstarParams::deterministic`]).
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
    /// Flyable references.
    pub flyable: Flyable,
    /// Flyable search: the planned climb gradient uses at most this fraction of `v_z,max`
    /// (room for the arcs' steeper gradient, ×1.055 at 45°, and for the MPC to correct).
    pub climb_fraction: f64,
    /// Flyable search: turns are planned at this fraction of `ω_max` (radius
    /// `v / (fraction · ω_max)`: 477 m at 600 km/h and 25°/s with 0.8).
    pub turn_rate_fraction: f64,
    /// The resampled reference is certified detection-free between its points
    /// ([`crate::certify`], `σ_max`, the pruning threshold; not within
    /// `start_escape_m` of the start); where it is not, the search is repeated avoiding the 3 × 3
    /// planning cells around the failure (every layer), at most `max_repairs` times, then the
    /// plan is rejected.
    pub continuous_check: ContinuousCheck,
    /// Repairs (searches repeated without a failing node) before a reference that cannot be
    /// certified is rejected.
    pub max_repairs: usize,
    /// Reference pieces whose ETA is within this many seconds of the plan's start are
    /// certified for every position an uncertain radar track may hold (MODEL §7b); later ones
    /// against the forecast positions. Default 0: the reference is a guide certified on the
    /// forecast, and the MPC's certificate covers the uncertainty on the path flown.
    pub uncertain_horizon_s: f64,
    /// The search and the reference's certificate see every uncertain radar (a track with an
    /// uncertainty or a maximum speed) anywhere within its uncertainty at the plan's start
    /// grown over this many seconds, through its seven-disc cover, at every ETA
    /// ([`GuardedForecast`]: the radius grows with the ETA up to this many seconds ahead,
    /// then stays). 36 s = the MPC's default horizon `(n1 + n2) Δt`: the MPC checks the tail
    /// of each rollout against the cover grown that far ahead (`mpc.uncertain_tail: cover`),
    /// and a reference certified only on the predicted positions can pass where every rollout
    /// that follows it is refused (RMNP seed 2, `docs/RESULTS.md` session 27). When no
    /// reference is found with the guard, the plan is repeated without it. Default 0 = off
    /// (the reference on the predicted positions; `docs/RESULTS.md` session 28 for what 36 s
    /// does). Exact radars are unaffected.
    pub uncertainty_guard_s: f64,
    /// Time labels per search state (node × heading): `1` (default) keeps the first arrival
    /// only, as the paper's A* does. With `L > 1` a state is also expanded for arrivals in
    /// other `time_label_s`-wide time buckets (bucket index mod `L`): a later arrival, by a
    /// detour, may pass where the radar has moved on, which a single label cannot find.
    pub time_labels: usize,
    /// When the search with `time_labels` finds no path, it is repeated once with this many
    /// labels (`≤ time_labels` = no second search). Same budgets (expansions, wall time).
    pub fallback_time_labels: usize,
    /// Width of a time bucket of the time labels [s].
    pub time_label_s: f64,
    /// Flyable search: the terrain bounds of each outgoing piece of a planning cell are
    /// computed once per search and reused at every layer, direction and time label
    /// ([`super::PieceMemo`], at most `memo_max_pieces` pieces, 16 bytes each).
    /// `0` recomputes every piece: the exact reference path the memo is tested against
    /// (same plans).
    pub memo_max_pieces: usize,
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
            max_radar_tests: 50_000_000,
            max_time_s: 300.0,
            resample_step_m: 100.0,
            forecast_step_s: 1.0,
            lazy: true,
            flyable: Flyable::Auto,
            climb_fraction: 0.9,
            turn_rate_fraction: 0.8,
            continuous_check: ContinuousCheck::Auto,
            max_repairs: 4,
            uncertain_horizon_s: 0.0,
            uncertainty_guard_s: 0.0,
            time_labels: 1,
            fallback_time_labels: 4,
            time_label_s: 15.0,
            memo_max_pieces: 8 << 20,
        }
    }
}

impl RiskAstarParams {
    /// These parameters without the wall-clock budget: bounded by `max_expansions` and
    /// `max_radar_tests` only, the outcome is the same on any machine under any load.
    pub fn deterministic(&self) -> RiskAstarParams {
        RiskAstarParams {
            max_time_s: f64::INFINITY,
            ..*self
        }
    }

    /// Whether the flyable search runs under `model`.
    pub fn flyable_for(&self, model: AltitudeModel) -> bool {
        match self.flyable {
            Flyable::Auto => model == AltitudeModel::Strict,
            Flyable::On => true,
            Flyable::Off => false,
        }
    }

    /// Down-sampling factor of the search under `model`: [`Self::factor_for`] for the paper's
    /// graph; for the flyable search `downsample`, or when 0 the smallest factor whose
    /// straight edge holds a 45° turn's tangent (the layer spacing then adapts, see
    /// [`Self::layer_spacing_for_model`]).
    pub fn factor_for_model(
        &self,
        cell_size_m: f64,
        lim: &UavLimits,
        model: AltitudeModel,
    ) -> usize {
        if !self.flyable_for(model) || self.downsample != 0 {
            return self.factor_for(cell_size_m, lim);
        }
        let turn = TurnGeometry::new(lim, self.turn_rate_fraction).tangent_45_m;
        (turn / cell_size_m).ceil().max(1.0) as usize
    }

    /// Altitude layer spacing of the search under `model` [m]: `layer_spacing_m`, and for the
    /// flyable search at most the climb a straight edge allows at `climb_fraction · v_z,max`
    /// (so that every straight edge can change one layer).
    pub fn layer_spacing_for_model(
        &self,
        cell_size_m: f64,
        lim: &UavLimits,
        model: AltitudeModel,
    ) -> f64 {
        if !self.flyable_for(model) {
            return self.layer_spacing_m;
        }
        let edge_m = self.factor_for_model(cell_size_m, lim, model) as f64 * cell_size_m;
        let one_edge = self.climb_fraction * lim.vz_max_mps * edge_m / lim.speed_mps;
        self.layer_spacing_m.min(one_edge)
    }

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
    /// The altitude model the reference is planned for (`planner.flyable: auto`).
    pub altitude_model: AltitudeModel,
}

/// A successful plan.
#[derive(Debug, Clone, Serialize)]
pub struct PlanOutcome {
    /// The reference path.
    pub path: ReferencePath,
    /// Node expansions.
    pub expansions: usize,
    /// Radar tests of the whole plan (see [`RiskAstarParams::max_radar_tests`]).
    pub radar_tests: u64,
    /// Wall time [s].
    pub planning_time_s: f64,
    /// Path cost `g` at the goal.
    pub cost: f64,
    /// Down-sampling factor used.
    pub downsample: usize,
    /// The searched nodes of the path: `(r, c, h_asl_m, eta_s)` in DEM grid coordinates.
    pub nodes: Vec<(f64, f64, f64, f64)>,
    /// Flyable search: the filleted reference from the first to the last searched node as
    /// constant-rate legs (the AGL band is proven over them); empty for the paper's graph.
    pub legs: Vec<FlightLeg>,
    /// Whether the flyable search ran.
    pub flyable: bool,
    /// Searches repeated because the reference could not be certified between its points.
    pub repairs: usize,
    /// The uncertainty guard the reference was planned with [s]
    /// ([`RiskAstarParams::uncertainty_guard_s`]); 0: none (no uncertain radar, the guard
    /// off, or no reference found with it).
    pub guard_s: f64,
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
    #[error(
        "no valid path ({expansions} expansions; closest approach {closest_m:.0} m from the goal at grid (r={closest_r:.0}, c={closest_c:.0}); {radar_pruned} moves pruned by the radar constraint)"
    )]
    NoValidPath {
        /// Expansions spent.
        expansions: usize,
        /// Horizontal distance from the goal of the closest node reached [m].
        closest_m: f64,
        /// Row of that node (DEM grid).
        closest_r: f64,
        /// Column of that node (DEM grid).
        closest_c: f64,
        /// Moves rejected by the radar constraint (node metric or edge checks).
        radar_pruned: usize,
    },
    /// Budget exhausted.
    #[error(
        "budget exhausted after {expansions} expansions, {radar_tests} radar tests and {elapsed_s:.2} s"
    )]
    BudgetExhausted {
        /// Expansions spent (this search).
        expansions: usize,
        /// Radar tests spent (the whole plan).
        radar_tests: u64,
        /// Time spent [s].
        elapsed_s: f64,
    },
    /// Cancelled by the caller.
    #[error("cancelled")]
    Cancelled,
    /// The reference could not be certified detection-free between its points.
    #[error(
        "the reference could not be certified detection-free between its points at s = {s_m:.0} m (radar {radar}) after {repairs} repairs"
    )]
    Uncertified {
        /// Arc length of the failing piece's start [m].
        s_m: f64,
        /// Radar index.
        radar: usize,
        /// Repairs tried.
        repairs: usize,
    },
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
            self.slots[k] = Some(split::interleaved(v));
        }
        self.slots[k].as_deref().unwrap()
    }
}

/// What a plan has spent so far, shared by its searches.
struct Spent {
    t_start: Instant,
    radar_tests: Cell<u64>,
}

/// Plans a reference path with Risk-A*; with the continuous check, a reference that cannot be
/// certified between its points is repaired (the search repeated avoiding the planning cells
/// around the failure) or rejected ([`RiskAstarParams::continuous_check`]).
///
/// Runs on a rayon worker thread (moved into the global pool when called from outside one):
/// with many radar sites each point's radar tests are split over two tasks
/// (`planner/split.rs`), and a join from a worker costs far less than one from outside the
/// pool. The plan is the same at any thread count.
///
/// With uncertain radars and `uncertainty_guard_s > 0` the search and the certificate see each
/// uncertain radar's seven-disc cover at its guard radius ([`GuardedForecast`]); when that
/// finds no certified reference, the plan is repeated on the forecast positions (with what is
/// left of `max_time_s`) and [`PlanOutcome::guard_s`] is 0.
pub fn plan_risk_astar(req: &PlanRequest, p: &RiskAstarParams) -> Result<PlanOutcome, PlanError> {
    if rayon::current_thread_index().is_none() {
        return rayon::scope(|_| plan_risk_astar(req, p));
    }
    let t_start = Instant::now();
    if p.uncertainty_guard_s > 0.0 {
        let guard = GuardedForecast::new(req.forecast, req.start_time_s, p.uncertainty_guard_s);
        if guard.any_guarded() {
            let cover = UncertainCover::new(&guard, req.terrain, req.start_time_s);
            let guarded = PlanRequest {
                forecast: &cover,
                ..*req
            };
            match plan_on(&guarded, p) {
                Ok(mut out) => {
                    out.guard_s = p.uncertainty_guard_s;
                    return Ok(out);
                }
                Err(PlanError::Cancelled) => return Err(PlanError::Cancelled),
                Err(e) => {
                    log::info!(
                        "Risk-A*: no reference with the {:.0} s uncertainty guard ({e}); planning on the forecast positions",
                        p.uncertainty_guard_s
                    );
                }
            }
            let left = RiskAstarParams {
                max_time_s: (p.max_time_s - t_start.elapsed().as_secs_f64())
                    .max(0.1 * p.max_time_s),
                ..*p
            };
            let mut out = plan_on(req, &left)?;
            out.planning_time_s = t_start.elapsed().as_secs_f64();
            return Ok(out);
        }
    }
    plan_on(req, p)
}

/// [`plan_risk_astar`] on `req`'s forecast as it is.
fn plan_on(req: &PlanRequest, p: &RiskAstarParams) -> Result<PlanOutcome, PlanError> {
    let t_start = Instant::now();
    let spent = Spent {
        t_start,
        radar_tests: Cell::new(0),
    };
    let mut forbidden: Vec<(usize, usize)> = Vec::new();
    let mut failures: Vec<(i64, i64)> = Vec::new();
    let mut repairs = 0;
    // A reference certified for the model's LOS whose points do not all pass the search's
    // point check (with the masking margin): kept if no repair gives a clean one.
    let mut certified: Option<PlanOutcome> = None;
    let mut last_failure: Option<PlanError> = None;
    loop {
        let mut out = match search_with_fallback(req, p, &forbidden, &spent) {
            Ok(o) => o,
            // A repair's search may find nothing: the best earlier outcome stands.
            Err(e) if repairs > 0 && !matches!(e, PlanError::Cancelled) => {
                return match certified {
                    Some(mut c) => {
                        c.planning_time_s = t_start.elapsed().as_secs_f64();
                        c.radar_tests = spent.radar_tests.get();
                        Ok(c)
                    }
                    None => Err(last_failure.unwrap_or(e)),
                };
            }
            Err(e) => return Err(e),
        };
        out.repairs = repairs;
        if !p.continuous_check.resolve(req.altitude_model) {
            return Ok(out);
        }
        let Err(((s_m, fail, at), point_only)) = certify_reference(req, p, &out.path) else {
            out.planning_time_s = t_start.elapsed().as_secs_f64();
            out.radar_tests = spent.radar_tests.get();
            return Ok(out);
        };
        if point_only && certified.is_none() {
            certified = Some(out.clone());
        }
        last_failure = Some(PlanError::Uncertified {
            s_m,
            radar: fail.radar,
            repairs,
        });
        if repairs >= p.max_repairs {
            return match certified {
                Some(mut c) => {
                    c.planning_time_s = t_start.elapsed().as_secs_f64();
                    c.radar_tests = spent.radar_tests.get();
                    Ok(c)
                }
                None => Err(last_failure.unwrap()),
            };
        }
        log::debug!(
            "Risk-A*: reference not certified at s = {s_m:.0} m (grid r={:.1}, c={:.1}, {:.0} m ASL; radar {}): repair {}",
            at.0,
            at.1,
            at.2,
            fail.radar,
            repairs + 1
        );
        // The visibility window lies near the failure: the next search avoids the planning
        // cells around it at every altitude layer.
        // A failure within two planning cells of an earlier one widens the avoided square
        // (3 × 3, then 5 × 5, …): the window is wider than what was avoided.
        let f = out.downsample as f64;
        let (ci, cj) = ((at.0 / f).round() as i64, (at.1 / f).round() as i64);
        let near = failures
            .iter()
            .filter(|&&(i, j)| (i - ci).abs() <= 2 && (j - cj).abs() <= 2)
            .count() as i64;
        failures.push((ci, cj));
        let w = 1 + near;
        for di in -w..=w {
            for dj in -w..=w {
                let (i, j) = (ci + di, cj + dj);
                if i >= 0 && j >= 0 && !forbidden.contains(&(i as usize, j as usize)) {
                    forbidden.push((i as usize, j as usize));
                }
            }
        }
        repairs += 1;
    }
}

/// Certifies every piece of the resampled reference (straight between its points, altitude
/// linear, at the planned speed and ETAs) outside the start's escape radius, then checks its
/// points as the search does; the first failure as (arc length [m], what failed, its grid
/// position and altitude, whether only the point check failed — the certificate holds).
fn certify_reference(
    req: &PlanRequest,
    p: &RiskAstarParams,
    path: &ReferencePath,
) -> Result<(), (RefFailure, bool)> {
    let s = req.terrain.cell_size_m();
    let (sr, sc) = (req.start.r, req.start.c);
    let escaping =
        |r: f64, c: f64| ((r - sr).powi(2) + (c - sc).powi(2)).sqrt() * s <= p.start_escape_m;
    certify_pieces(req, p, path, &escaping).map_err(|f| (f, false))?;
    let mut s0 = Vec::new();
    // Every point of the reference also passes the search's own point check (σ_max, the
    // masking margin, at its ETA): the MPC checks its rollouts with that margin, so a point the
    // certificate (model LOS) accepts but the margin does not would be a place the MPC cannot
    // follow the reference through.
    let checked = req.detection.with_masking_margin(p.masking_margin_m);
    let prune = p.prune_fraction * checked.eta();
    for q in &path.points {
        if escaping(q.r, q.c) {
            continue;
        }
        req.forecast.sites_at(q.eta_s, &mut s0);
        let f = checked.fused(
            req.terrain,
            GridPoint3 {
                r: q.r,
                c: q.c,
                h_asl_m: q.h_asl_m,
            },
            None,
            &s0,
        );
        if f.metric >= prune {
            return Err((
                (
                    q.s_m,
                    Uncertified {
                        radar: f.radar.unwrap_or(0),
                        tau_s: 0.0,
                        interval_s: 0.0,
                    },
                    (q.r, q.c, q.h_asl_m),
                ),
                true,
            ));
        }
    }
    Ok(())
}

/// Where a reference fails: (arc length [m], what failed, grid position and altitude).
type RefFailure = (f64, Uncertified, (f64, f64, f64));

/// The continuous certificate of [`certify_reference`] (pieces outside `escaping`).
fn certify_pieces(
    req: &PlanRequest,
    p: &RiskAstarParams,
    path: &ReferencePath,
    escaping: &dyn Fn(f64, f64) -> bool,
) -> Result<(), RefFailure> {
    let terrain = req.terrain;
    let s = terrain.cell_size_m();
    // The certificate is proven for the model's LOS (no masking margin): the search's
    // `masking_margin_m` is the conservatism of its point checks, the certificate covers the
    // continuous path between them.
    let det = req.detection.with_masking_margin(0.0);
    let cert = Certifier {
        terrain,
        det: &det,
        forecast: req.forecast,
        hard: p.prune_fraction * det.eta(),
        speed_mps: req.limits.speed_mps,
        integration: Integration::Arc,
        heading_aware: false,
        min_interval_s: 0.25 / req.limits.speed_mps.max(1e-3),
    };
    let point_forecast = PointForecast(req.forecast);
    let far = Certifier {
        forecast: &point_forecast,
        ..cert
    };
    let speed_px = req.limits.speed_mps / s;
    let (mut s0, mut s1) = (Vec::new(), Vec::new());
    for w in path.points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let d = (b.r - a.r).hypot(b.c - a.c);
        if d < 1e-9 || escaping(a.r, a.c) || escaping(b.r, b.c) {
            continue;
        }
        let piece = PathPiece {
            origin: UavState {
                r: a.r,
                c: a.c,
                psi_rad: (b.r - a.r).atan2(b.c - a.c),
                h_asl_m: a.h_asl_m,
            },
            omega_rad_s: 0.0,
            tau0_s: 0.0,
            tau1_s: d / speed_px,
            h0_asl_m: a.h_asl_m,
            h1_asl_m: b.h_asl_m,
            t_origin_s: a.eta_s,
        };
        req.forecast.sites_at(a.eta_s, &mut s0);
        req.forecast.sites_at(a.eta_s + d / speed_px, &mut s1);
        let by = if a.eta_s - req.start_time_s < p.uncertain_horizon_s {
            &cert
        } else {
            &far
        };
        if let Err(u) = by.certify_piece(&piece, &s0, &s1) {
            let f = u.tau_s / piece.tau1_s;
            let at = (
                a.r + f * (b.r - a.r),
                a.c + f * (b.c - a.c),
                a.h_asl_m + f * (b.h_asl_m - a.h_asl_m),
            );
            return Err((a.s_m, u, at));
        }
    }
    Ok(())
}

/// [`search`] with `time_labels`, repeated with `fallback_time_labels` when it finds no path.
fn search_with_fallback(
    req: &PlanRequest,
    p: &RiskAstarParams,
    forbidden: &[(usize, usize)],
    spent: &Spent,
) -> Result<PlanOutcome, PlanError> {
    let labels = p.time_labels.max(1);
    match search(req, p, forbidden, spent, labels) {
        Err(PlanError::NoValidPath { expansions, .. }) if p.fallback_time_labels > labels => {
            log::info!(
                "Risk-A*: no path with {labels} time label(s) per state ({expansions} expansions); searching again with {} labels of {:.0} s",
                p.fallback_time_labels,
                p.time_label_s
            );
            search(req, p, forbidden, spent, p.fallback_time_labels)
        }
        other => other,
    }
}

/// One Risk-A* search with `labels` time labels per state that never enters a planning cell
/// of `forbidden` (any layer) other than the start's and the goal's.
fn search(
    req: &PlanRequest,
    p: &RiskAstarParams,
    forbidden: &[(usize, usize)],
    spent: &Spent,
    labels: usize,
) -> Result<PlanOutcome, PlanError> {
    let t_start = spent.t_start;
    let count_test = || spent.radar_tests.set(spent.radar_tests.get() + 1);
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
    let flyable = p.flyable_for(req.altitude_model);
    let factor = p.factor_for_model(s, &lim, req.altitude_model);
    let dz = p.layer_spacing_for_model(s, &lim, req.altitude_model);
    let grid = LayeredGrid::new(terrain, factor, dz, lim, p.check_edges);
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
    let turns = TurnGeometry::new(&lim, p.turn_rate_fraction);
    let fs = s * factor as f64;
    let turn_saving_s =
        (2.0 * turns.tangent_45_m - turns.radius_m * std::f64::consts::FRAC_PI_4) / lim.speed_mps;
    // Flyable search: a state is (node, incoming direction); direction slot 8 = the start
    // (any direction out). A ±45° turn is a macro of `macro_len[d]` collinear edges.
    let slots = if flyable { 9 } else { 1 };
    let macro_len = |d: usize| -> usize {
        let l = grid.move_length_m(d % 2 == 1);
        ((2.0 * turns.tangent_45_m / l - 1e-9).ceil() as usize).max(1)
    };
    let m_max = if flyable {
        macro_len(0).max(macro_len(1))
    } else {
        1
    };
    // A search state is `(node · slots + direction) · labels + time label`; `base_of` drops the
    // label.
    // State ids are u32: fewer labels on a grid too large for the requested count.
    let base_states = grid.node_count() * slots;
    let lab = labels.clamp(1, (u32::MAX as usize / base_states.max(1)).max(1)) as u32;
    if lab as usize != labels.max(1) {
        log::warn!("Risk-A*: {labels} time labels do not fit this grid's state ids; using {lab}");
    }
    let label_s = p.time_label_s.max(1e-3);
    let base_of = |st: NodeId| st / lab;
    let node_of = |st: NodeId| st / lab / slots as u32;
    let dir_of = |st: NodeId| base_of(st) % 9;
    let label_of = |t_rel: f64| ((t_rel / label_s).floor().max(0.0) as u64 % lab as u64) as u32;

    let (si, sj) = grid.cell_of(sr, sc);
    let (lo, hi) = grid.layer_range(si, sj);
    let sl = (((req.start.h_asl_m - grid.h0_m) / dz).round() as i32).clamp(lo, hi);
    let start_node = grid.node(si, sj, sl).expect("clamped layer is valid");
    let snap_d = ((si as f64 * factor as f64 - sr).powi(2)
        + (sj as f64 * factor as f64 - sc).powi(2))
    .sqrt()
        * s;
    let t_first = snap_d / lim.speed_mps;
    let start = (start_node * slots as u32 + if flyable { 8 } else { 0 }) * lab + label_of(t_first);
    let (gi, gj) = grid.cell_of(req.goal.0, req.goal.1);
    // The forbidden planning cells as a mask (empty: none).
    let mut blocked = Vec::new();
    if !forbidden.is_empty() {
        blocked = vec![false; grid.rows * grid.cols];
        for &(i, j) in forbidden {
            if i < grid.rows && j < grid.cols {
                blocked[i * grid.cols + j] = true;
            }
        }
    }
    // The risk term's floor (at M = 0; the metric is never negative) times the fewest moves
    // (a move covers at most `m_max` cells).
    let risk_floor = (p.risk_weight * (-(eta - 0.0) / kappa).min(50.0).exp()).max(0.0);
    let heur = |n: NodeId| {
        let (i, j, _) = grid.decode(node_of(n));
        let di = (i as f64 - gi as f64).abs();
        let dj = (j as f64 - gj as f64).abs();
        let (short, long) = (di.min(dj), di.max(dj));
        p.distance_weight * fs * ((long - short) + short * std::f64::consts::SQRT_2)
            + risk_floor * long / m_max as f64
    };
    // Horizontal length of the move between two states [m].
    let move_len = |a: NodeId, b: NodeId| -> f64 {
        if flyable {
            grid.horizontal_m(node_of(a), node_of(b))
        } else {
            grid.move_length_between_m(base_of(a), base_of(b))
        }
    };

    let nn = base_states * lab as usize;
    // The node metric depends only on (node, time quantum): the last one is remembered per node
    // (nodes are relaxed from several parents at nearby times).
    // With time labels, per (node, label): arrivals in different buckets do not evict each other.
    let mut node_metric: Vec<(u32, f64)> = vec![(u32::MAX, 0.0); grid.node_count() * lab as usize];
    // Eager search: best queued cost per state (an entry is queued only when it improves it).
    let mut best_queued = if p.lazy {
        Vec::new()
    } else {
        vec![f64::INFINITY; nn]
    };
    let mut g = vec![f64::INFINITY; nn];
    let mut time = vec![0f32; nn];
    let mut parent = vec![u32::MAX; nn];
    let mut closed = vec![false; nn];
    // Queued entries: key (f bits, state, entry index); ties resolve to the entry queued first.
    let mut entries: Vec<Entry> = Vec::new();
    let mut heap: BinaryHeap<Reverse<(u64, NodeId, u32)>> = BinaryHeap::new();
    entries.push(Entry {
        cost: 0.0,
        time_s: t_first,
        parent: u32::MAX,
        tested: true,
    });
    heap.push(Reverse((heur(start).to_bits(), start, 0)));

    // The radar tests of the move `n → m` (states) arriving at `tm` (relative seconds): the
    // risk term, or None when the move is pruned.
    let mut radar_pruned = 0usize;
    // One LOS memo entry per site, carried from test to test for its probe (split.rs).
    let mut los_memo: Vec<LosMemo> = Vec::new();
    // `from`: the position of `n`'s parent (flyable search: a turn at `n` is flown as the
    // fillet arc the reference will carry, and the arc is checked instead of the corner).
    let mut radar_test =
        |n: NodeId, m: NodeId, tn: f64, tm: f64, from: Option<(f64, f64, f64)>| -> Option<f64> {
            let (r, c, h) = grid.position(node_of(m));
            let slot = sites.slot(req.start_time_s + tm) as u32;
            let cache = (node_of(m) * lab + m % lab) as usize;
            let metric = match node_metric[cache] {
                (k, v) if k == slot => v,
                _ => {
                    count_test();
                    let here = sites.at(req.start_time_s + tm);
                    let v = split::max_metric(
                        &det,
                        terrain,
                        GridPoint3 { r, c, h_asl_m: h },
                        here,
                        &mut los_memo,
                    );
                    node_metric[cache] = (slot, v);
                    v
                }
            };
            let escaping = ((r - sr).powi(2) + (c - sc).powi(2)).sqrt() * s <= p.start_escape_m;
            if metric >= prune && !escaping {
                radar_pruned += 1;
                return None;
            }
            // Whether the point at `t_rel` (seconds after the plan's start) is pruned.
            let mut hit_at = |pt: GridPoint3, t_rel: f64| {
                count_test();
                let sites_q = sites.at(req.start_time_s + t_rel);
                if p.prune_fraction >= 1.0 {
                    split::exceeds(&det, terrain, pt, sites_q, &mut los_memo)
                } else {
                    split::metric_at_least(&det, terrain, pt, sites_q, prune, &mut los_memo)
                }
            };
            if p.edge_radar_spacing_m > 0.0 && !escaping {
                let (nr, nc, nh) = grid.position(node_of(n));
                let d_xy = move_len(n, m);
                let k = (d_xy / p.edge_radar_spacing_m).ceil() as usize;
                for q in 1..k {
                    let a = q as f64 / k as f64;
                    let pt = GridPoint3 {
                        r: nr + a * (r - nr),
                        c: nc + a * (c - nc),
                        h_asl_m: nh + a * (h - nh),
                    };
                    if hit_at(pt, tn + a * (tm - tn)) {
                        radar_pruned += 1;
                        return None;
                    }
                }
                let turning = flyable && dir_of(n) != 8 && dir_of(n) != dir_of(m);
                if let (true, Some(fr)) = (turning, from) {
                    let here = (nr, nc, nh);
                    let arc_legs =
                        fillet_legs(&[fr, here, (r, c, h)], s, lim.speed_mps, turns.radius_m);
                    let l_in = ((nr - fr.0).powi(2) + (nc - fr.1).powi(2)).sqrt() * s;
                    let mut t_leg = tn - l_in / lim.speed_mps;
                    for leg in &arc_legs {
                        if leg.heading_rate_rad_s != 0.0 {
                            let len = leg.duration_s * lim.speed_mps;
                            let k = ((len / p.edge_radar_spacing_m).ceil() as usize).max(1);
                            for q in 1..=k {
                                let tau = leg.duration_s * q as f64 / k as f64;
                                let (pr, pc, _) = advance_horizontal(
                                    &leg.start,
                                    leg.heading_rate_rad_s,
                                    lim.speed_mps / s,
                                    tau,
                                    Integration::Arc,
                                );
                                let pt = GridPoint3 {
                                    r: pr,
                                    c: pc,
                                    h_asl_m: leg.start.h_asl_m + leg.climb_rate_m_s * tau,
                                };
                                if hit_at(pt, t_leg + tau) {
                                    radar_pruned += 1;
                                    return None;
                                }
                            }
                        }
                        t_leg += leg.duration_s;
                    }
                }
            }
            Some(p.risk_weight * (-(eta - metric) / kappa).min(50.0).exp())
        };

    let mut memo = PieceMemo::new(
        if flyable { grid.rows * grid.cols } else { 0 },
        16,
        if flyable { p.memo_max_pieces } else { 0 },
    );
    let mut expansions = 0usize;
    let mut goal_node = None;
    // Closest planning cell to the goal's reached so far: (distance [cells], i, j).
    let mut closest = (f64::INFINITY, si, sj);
    while let Some(Reverse((_, n, e))) = heap.pop() {
        if closed[n as usize] {
            continue;
        }
        let entry = entries[e as usize];
        if !entry.tested {
            // Lazy: the entry's cost assumed the risk floor; test the move now.
            let tn = time[entry.parent as usize] as f64;
            let grand = parent[entry.parent as usize];
            let from = (grand != u32::MAX).then(|| grid.position(node_of(grand)));
            let Some(risk) = radar_test(entry.parent, n, tn, entry.time_s, from) else {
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
        let (i, j, _) = grid.decode(node_of(n));
        if (i, j) == (gi, gj) {
            goal_node = Some(n);
            break;
        }
        let to_goal = ((i as f64 - gi as f64).powi(2) + (j as f64 - gj as f64).powi(2)).sqrt();
        if to_goal < closest.0 {
            closest = (to_goal, i, j);
        }
        // The expansion and radar-test budgets are exact (checked at every expansion); the
        // clock and the cancel flag are read at the first
        // expansion and every 4096 after it.
        let check_clock = (expansions - 1).is_multiple_of(4096);
        if expansions >= p.max_expansions
            || spent.radar_tests.get() >= p.max_radar_tests
            || check_clock
        {
            if check_clock && (req.cancel)() {
                return Err(PlanError::Cancelled);
            }
            let el = t_start.elapsed().as_secs_f64();
            let tests = spent.radar_tests.get();
            if expansions >= p.max_expansions || tests >= p.max_radar_tests || el > p.max_time_s {
                return Err(PlanError::BudgetExhausted {
                    expansions,
                    radar_tests: tests,
                    elapsed_s: el,
                });
            }
        }
        let gn = g[n as usize];
        let tn = time[n as usize] as f64;
        let from_n =
            (parent[n as usize] != u32::MAX).then(|| grid.position(node_of(parent[n as usize])));
        // `mb`: the successor's state without its time label.
        let mut relax = |mb: NodeId, d_xy: f64, d3: f64| {
            // A turn at `n` is flown as its fillet arc: the time label follows the flown
            // length (the arc is `2t − R·π/4` shorter than the corner), as the reference's ETAs do.
            let tm = tn + d_xy / lim.speed_mps
                - if flyable && dir_of(n) != 8 && mb % 9 != dir_of(n) {
                    turn_saving_s
                } else {
                    0.0
                };
            let m = mb * lab + label_of(tm);
            if closed[m as usize] {
                return;
            }
            if !blocked.is_empty() {
                let (i, j, _) = grid.decode(node_of(m));
                if blocked[i * grid.cols + j] && (i, j) != (gi, gj) && (i, j) != (si, sj) {
                    return;
                }
            }
            let base = gn + p.distance_weight * d3;
            let (cost, tested) = if p.lazy {
                (base, false)
            } else {
                // Cheapest possible arrival (risk >= 0) cannot improve: skip the radar test.
                if base >= best_queued[m as usize] {
                    return;
                }
                let Some(risk) = radar_test(n, m, tn, tm, from_n) else {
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
        };
        if flyable {
            let par = parent[n as usize];
            let from = (par != u32::MAX).then(|| grid.position(node_of(par)));
            flyable_successors(
                &grid,
                terrain,
                &lim,
                p,
                &turns,
                &macro_len,
                base_of(n),
                from,
                &mut memo,
                &mut relax,
            );
        } else {
            grid.for_each_successor(base_of(n), relax);
        }
    }
    let Some(goal) = goal_node else {
        return Err(PlanError::NoValidPath {
            expansions,
            closest_m: closest.0 * fs,
            closest_r: (closest.1 * factor) as f64,
            closest_c: (closest.2 * factor) as f64,
            radar_pruned,
        });
    };

    // Reconstruct: actual start, grid nodes, actual goal.
    let mut states = vec![goal];
    while let Some(&last) = states.last() {
        let par = parent[last as usize];
        if par == u32::MAX {
            break;
        }
        states.push(par);
    }
    states.reverse();
    let grid_poly: Vec<(f64, f64, f64)> =
        states.iter().map(|&n| grid.position(node_of(n))).collect();
    let last = *grid_poly.last().unwrap();
    // The goal altitude, limited to what the climb rate allows from the last node.
    let d_last = ((req.goal.0 - last.0).powi(2) + (req.goal.1 - last.1).powi(2)).sqrt() * s;
    let reach = lim.vz_max_mps * d_last / lim.speed_mps;
    let goal_h = (terrain.elevation(req.goal.0, req.goal.1) + req.goal_agl_m)
        .clamp(last.2 - reach, last.2 + reach);
    let legs = if flyable {
        fillet_legs(&grid_poly, s, lim.speed_mps, turns.radius_m)
    } else {
        Vec::new()
    };
    let mut poly: Vec<(f64, f64, f64)> = Vec::with_capacity(grid_poly.len() + 2);
    poly.push((sr, sc, req.start.h_asl_m));
    if flyable && !legs.is_empty() {
        poly.extend(sample_legs(
            &legs,
            s,
            lim.speed_mps,
            0.25 * p.resample_step_m,
        ));
    } else {
        poly.extend(grid_poly.iter().copied());
    }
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
    let node_list = states
        .iter()
        .map(|&n| {
            let (r, c, h) = grid.position(node_of(n));
            (r, c, h, req.start_time_s + time[n as usize] as f64)
        })
        .collect();
    Ok(PlanOutcome {
        path,
        expansions,
        radar_tests: spent.radar_tests.get(),
        planning_time_s: t_start.elapsed().as_secs_f64(),
        cost: g[goal as usize],
        downsample: factor,
        nodes: node_list,
        legs,
        flyable,
        repairs: 0,
        guard_s: 0.0,
    })
}

/// The successors of flyable state `n` (node × incoming direction; slot 8 = the start):
/// straight on by one edge, or a ±45° turn into a macro of `macro_len(d)` collinear edges
/// (from the start: one edge in any direction). Every move keeps the climb within
/// `climb_fraction · v_z,max`, the AGL band over the whole straight piece, and, for a turn,
/// the AGL band over its arc (`from` is the position of the state's parent, the start of the
/// incoming piece). Calls `visit(state, d_xy_m, d_3d_m)`.
#[allow(clippy::too_many_arguments)]
fn flyable_successors(
    grid: &LayeredGrid,
    terrain: &Terrain,
    lim: &UavLimits,
    p: &RiskAstarParams,
    turns: &TurnGeometry,
    macro_len: &dyn Fn(usize) -> usize,
    n: NodeId,
    from: Option<(f64, f64, f64)>,
    memo: &mut PieceMemo,
    visit: &mut dyn FnMut(NodeId, f64, f64),
) {
    let node = n / 9;
    let dir = (n % 9) as usize;
    let (i, j, l) = grid.decode(node);
    let here = grid.position(node);
    let mut options: [(usize, usize, bool); 8] = [(0, 0, false); 8];
    let count = if dir == 8 {
        for (d, o) in options.iter_mut().enumerate() {
            *o = (d, 1, false);
        }
        8
    } else {
        let (left, right) = ((dir + 7) % 8, (dir + 1) % 8);
        options[0] = (dir, 1, false);
        options[1] = (left, macro_len(left), true);
        options[2] = (right, macro_len(right), true);
        3
    };
    let f = grid.factor as f64;
    for &(nd, m, turning) in &options[..count] {
        let (di, dj) = DIRS[nd];
        let (ni, nj) = (
            i as i64 + m as i64 * di as i64,
            j as i64 + m as i64 * dj as i64,
        );
        if ni < 0 || nj < 0 || ni >= grid.rows as i64 || nj >= grid.cols as i64 {
            continue;
        }
        let (ni, nj) = (ni as usize, nj as usize);
        let d_xy = m as f64 * grid.move_length_m(nd % 2 == 1);
        let max_dh = p.climb_fraction * lim.vz_max_mps * d_xy / lim.speed_mps;
        let k = (max_dh / grid.layer_spacing_m + 1e-9).floor() as i32;
        let (lo, hi) = grid.layer_range(ni, nj);
        let to_rc = (ni as f64 * f, nj as f64 * f);
        // Move slot: direction × (straight edge | turn macro); a key is always the same piece.
        let slot = nd * 2 + turning as usize;
        let bounds = memo.get(terrain, i * grid.cols + j, slot, (here.0, here.1), to_rc);
        for nl in (l - k).max(lo)..=(l + k).min(hi) {
            let Some(next) = grid.node(ni, nj, nl) else {
                continue;
            };
            let nh = grid.position(next).2;
            if !band_ok_with(bounds, here.2, nh, lim) {
                continue;
            }
            if turning {
                let Some(fr) = from else { continue };
                let t = turns.tangent_45_m;
                let s = terrain.cell_size_m();
                let l_in = ((here.0 - fr.0).powi(2) + (here.1 - fr.1).powi(2)).sqrt() * s;
                if l_in + 1e-9 < t {
                    continue;
                }
                let a_in = t / l_in;
                let t_in = (
                    here.0 + a_in * (fr.0 - here.0),
                    here.1 + a_in * (fr.1 - here.1),
                    here.2 + a_in * (fr.2 - here.2),
                );
                let a_out = t / d_xy;
                let t_out = (
                    here.0 + a_out * (to_rc.0 - here.0),
                    here.1 + a_out * (to_rc.1 - here.1),
                    here.2 + a_out * (nh - here.2),
                );
                if !band_ok_turn(terrain, lim, t_in, here, t_out) {
                    continue;
                }
            }
            let dh = nh - here.2;
            visit(next * 9 + nd as u32, d_xy, (d_xy * d_xy + dh * dh).sqrt());
        }
    }
}

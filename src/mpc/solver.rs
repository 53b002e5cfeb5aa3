//! The MPC update: candidates, parallel rollouts, deterministic argmin, fallback.

use std::cell::RefCell;
use std::collections::HashMap;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::rollout::{
    Depth, Horizontal, PropagateIo, RolloutEval, SegOut, TerrainFollowParams, TerrainTrack,
    UpdateCtx, Vertical,
};
use super::stall::{StallDetector, StallParams};
use super::{CandidateGrid, CostBreakdown, CostWeights};
use crate::certify::{Certifier, ContinuousCheck};
use crate::kinematics::{AltitudeModel, Integration, UavLimits, UavState};
use crate::planner::ReferencePath;
use crate::radar::{DetectionModel, Forecast, LosMemo, PointForecast, RadarSite, UncertainCover};
use crate::terrain::Terrain;

/// How the tracking term picks its reference points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingMode {
    /// Step `j` tracks the reference point `j · v · Δt` ahead of the closest point (inferred default).
    PerStep,
    /// Every step tracks the single look-ahead point `p_la` (the paper's formula read literally).
    Lookahead,
}

/// How the vertical candidates of a segment are built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClimbLaw {
    /// `rates` under the clip model (the paper), `terrain_follow` under strict.
    Auto,
    /// `n_vz` constant climb rates uniform in `[−v_z,max, v_z,max]` per segment (the paper).
    Rates,
    /// Per segment one of `n_vz` vertical laws: the reference path's altitude profile
    /// (floored at `terrain_follow.min_agl_m` above the look-ahead terrain) and `n_vz − 1`
    /// terrain-following heights uniform in `[min_agl_m, max_agl_m]`; each step's climb rate
    /// (within `±v_z,max`) comes from the law, so a rollout can follow terrain for 36 s.
    TerrainFollow,
}

/// Whether each segment may also follow the reference path (pure pursuit) besides the
/// constant heading rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathFollowing {
    /// `off` under the clip model (the paper), `on` under strict.
    Auto,
    /// `n_omega` constant rates and the pursuit law per segment (`(n_omega + 1) · n_vz`
    /// pairs): a rollout can follow a meandering valley for the whole horizon.
    On,
    /// The `n_omega` constant rates only (the paper).
    Off,
}

/// What the MPC checks the tail of a rollout against (the intervals past
/// `uncertain_horizon_s`) when radars are uncertain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UncertainTail {
    /// The seven-disc cover's sites, as exact points (the default): the tail keeps clear of
    /// where each radar may be by then (its radius grown with the time ahead), a margin
    /// against moving into a place the radars may come to see — and against following a
    /// reference certified on the predicted positions, which can hold the aircraft where it is.
    Cover,
    /// Each radar's predicted position (what the reference is certified on).
    Predicted,
    /// `cover`, except in stall mode (no progress along the reference over the stall window):
    /// there `predicted`, so that a cover that holds the aircraft without progress does not
    /// hold it for ever. The interval flown is certified for every position either way.
    /// Measured (`docs/RESULTS.md` session 27): RMNP seed 2 reaches the goal instead of timing
    /// out, but Big Tujunga 48/50 (two detected) against 50/50 with `cover`.
    PredictedInStall,
}

/// The RCS the MPC's constraint and risk use for its predicted states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MpcRcs {
    /// `σ(α)` from each predicted state's heading (the paper's dynamic RCS).
    Aspect,
    /// `σ_max` at every aspect: the paper's §4.4 ablation (the MPC ignores that a heading
    /// towards or away from a radar shows less RCS; the world and the evaluator do not).
    Max,
}

/// How the MPC treats the AGL ceiling under the strict model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ceiling {
    /// A constraint: a rollout above `h_max − agl_margin_m` is infeasible.
    Hard,
    /// A cost (`weights.ceiling`).
    Soft,
}

/// What the altitude cost term tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AltitudeReference {
    /// `agl` under the clip model (the paper), `path` under strict.
    Auto,
    /// `h_ref_agl_m` above the terrain under the aircraft (the paper).
    Agl,
    /// The reference path's altitude at each step's tracking point (a climb-feasible profile
    /// that starts climbing before ridges beyond the horizon).
    Path,
}

/// Feasible rollouts certified per update at most before the update falls back.
pub const MAX_CERTIFY_ATTEMPTS: usize = 64;

/// MPC parameters (MODEL §7; inferred values marked in `docs/MODEL.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcParams {
    /// Control period `Δt` [s].
    pub dt_s: f64,
    /// Steps of the first segment `N1`.
    pub n1: usize,
    /// Steps of the second segment `N2`.
    pub n2: usize,
    /// Candidate grid per segment in normal mode.
    pub grid: CandidateGrid,
    /// Candidate grid per segment in stall mode.
    pub stall_grid: CandidateGrid,
    /// Largest distance between feasibility checks along a predicted step [m].
    pub max_check_spacing_m: f64,
    /// Prediction model (the plant flies arcs; `euler` is the paper's update).
    pub integration: Integration,
    /// Reference AGL `h_ref` [m].
    pub h_ref_agl_m: f64,
    /// Cost weights.
    pub weights: CostWeights,
    /// `κ = kappa_fraction · η`.
    pub kappa_fraction: f64,
    /// Hard threshold as a fraction of `η` (1.0 = the paper).
    pub hard_fraction: f64,
    /// Terrain must rise this far above a radar ray before the MPC counts the ray as masked [m]
    /// (0 = the model's LOS; > 0 is conservative). See `DetectionModel::with_masking_margin`.
    pub masking_margin_m: f64,
    /// Branch and bound (exact): every rollout's cost is first bounded from below without
    /// radar (the risk term at `M = 0`, every other term exact); groups of rollouts are then
    /// evaluated in order of their lowest bound, and a group whose bound exceeds the cheapest
    /// feasible cost found is not evaluated. The command, cost and status equal the exhaustive
    /// search's; `feasible_count` counts the evaluated rollouts only. `false` = evaluate all.
    pub branch_and_bound: bool,
    /// The check intervals starting within this many seconds of the update are checked and
    /// certified for every position an uncertain radar track may hold (its radius grown with
    /// age, MODEL §7b); later ones (the tail) against `uncertain_tail`. Default `Δt` (3 s): the
    /// path flown before the next update; the whole horizon (`(N1 + N2) Δt`) is selectable
    /// but costly.
    pub uncertain_horizon_s: f64,
    /// What the intervals past `uncertain_horizon_s` are checked and certified against.
    pub uncertain_tail: UncertainTail,
    /// Look-ahead arc length [m]; 0 = `N_p · v · Δt`.
    pub lookahead_m: f64,
    /// Tracking mode.
    pub tracking: TrackingMode,
    /// Stall radius `θ` [m] of the terminal stall term.
    pub stall_radius_m: f64,
    /// Under `strict`, checks must keep this far inside `[h_min, h_max]` [m]: the plant is
    /// sampled more densely than the MPC checks, so terrain between checks needs room.
    pub agl_margin_m: f64,
    /// Stall detection.
    pub stall: StallParams,
    /// Share LOS answers between rollouts that fly the same horizontal track (exact: the
    /// decisions are identical; `false` is the oracle of `tests/mpc_differential.rs`).
    pub share_los: bool,
    /// Vertical candidates.
    pub climb_law: ClimbLaw,
    /// Terrain-following law parameters.
    pub terrain_follow: TerrainFollowParams,
    /// What the altitude cost term tracks.
    pub altitude_reference: AltitudeReference,
    /// Path following (pursuit law) among the horizontal candidates.
    pub path_following: PathFollowing,
    /// Look-ahead of the pursuit law along the reference [m].
    pub pursuit_distance_m: f64,
    /// Strict model: whether leaving the ceiling `h_max − agl_margin_m` rejects a rollout
    /// (`hard`) or costs `weights.ceiling` per m² (`soft`, default: the ceiling is a stay-low
    /// limit, and a hard one makes every rollout infeasible over deep gorges; the floor is
    /// always hard).
    pub ceiling: Ceiling,
    /// Strict model: offer the previous update's chosen rollout, shifted by one step, as a
    /// candidate (when this update comes `Δt` after the last): a plan that was feasible stays
    /// available, so the MPC does not lose a terrain-safe path between updates.
    pub replay_previous: bool,
    /// Strict model: the AGL ceiling is checked at this rate along each predicted step (10 =
    /// the plant's sample instants); the floor is proven over the continuous path [Hz].
    pub band_check_hz: f64,
    /// Detection freedom of the chosen rollout proven between checks too: at most
    /// [`MAX_CERTIFY_ATTEMPTS`] of the cheapest feasible rollouts are certified per update
    /// (in cost order), then the update falls back.
    pub continuous_check: ContinuousCheck,
    /// The RCS of the predicted states (`aspect`: `σ(α)`; `max`: `σ_max`, the §4.4 ablation).
    pub rcs: MpcRcs,
}

impl MpcParams {
    /// The climb law in force under `model` (`auto` resolved).
    pub fn climb_law_for(&self, model: AltitudeModel) -> ClimbLaw {
        match (self.climb_law, model) {
            (ClimbLaw::Auto, AltitudeModel::Clip) => ClimbLaw::Rates,
            (ClimbLaw::Auto, AltitudeModel::Strict) => ClimbLaw::TerrainFollow,
            (l, _) => l,
        }
    }

    /// The altitude reference in force under `model` (`auto` resolved).
    pub fn altitude_reference_for(&self, model: AltitudeModel) -> AltitudeReference {
        match (self.altitude_reference, model) {
            (AltitudeReference::Auto, AltitudeModel::Clip) => AltitudeReference::Agl,
            (AltitudeReference::Auto, AltitudeModel::Strict) => AltitudeReference::Path,
            (r, _) => r,
        }
    }

    /// Whether the chosen rollout is certified between checks under `model`.
    pub fn continuous_check_for(&self, model: AltitudeModel) -> bool {
        self.continuous_check.resolve(model)
    }

    /// Whether the pursuit law is a candidate under `model`.
    pub fn path_following_for(&self, model: AltitudeModel) -> bool {
        match self.path_following {
            PathFollowing::Auto => model == AltitudeModel::Strict,
            PathFollowing::On => true,
            PathFollowing::Off => false,
        }
    }

    /// The horizontal candidates of one segment: `n_omega` rates in `[−ω_max, ω_max]`, then
    /// the pursuit law when `pursuit`.
    pub fn horizontals(&self, n_omega: usize, omega_max: f64, pursuit: bool) -> Vec<Horizontal> {
        let mut v: Vec<Horizontal> = (0..n_omega)
            .map(|i| {
                Horizontal::Rate(if n_omega == 1 {
                    0.0
                } else {
                    -omega_max + 2.0 * omega_max * i as f64 / (n_omega - 1) as f64
                })
            })
            .collect();
        if pursuit {
            v.push(Horizontal::Pursuit);
        }
        v
    }

    /// The vertical candidates of one segment under `law` (resolved), in candidate order.
    pub fn verticals(&self, law: ClimbLaw, n_vz: usize, vz_max: f64) -> Vec<Vertical> {
        let lin = |n: usize, lo: f64, hi: f64, i: usize| {
            if n <= 1 {
                lo
            } else {
                lo + (hi - lo) * i as f64 / (n - 1) as f64
            }
        };
        match law {
            ClimbLaw::TerrainFollow => {
                let tf = &self.terrain_follow;
                (0..n_vz)
                    .map(|k| {
                        if k == 0 {
                            Vertical::Path
                        } else {
                            Vertical::Agl(lin(n_vz - 1, tf.min_agl_m, tf.max_agl_m, k - 1))
                        }
                    })
                    .collect()
            }
            _ => (0..n_vz)
                .map(|k| Vertical::Rate(lin(n_vz, -vz_max, vz_max, k)))
                .collect(),
        }
    }
}

impl Default for MpcParams {
    fn default() -> Self {
        MpcParams {
            dt_s: 3.0,
            n1: 6,
            n2: 6,
            grid: CandidateGrid {
                n_omega: 9,
                n_vz: 5,
            },
            stall_grid: CandidateGrid {
                n_omega: 13,
                n_vz: 5,
            },
            max_check_spacing_m: 100.0,
            integration: Integration::Arc,
            h_ref_agl_m: 80.0,
            weights: CostWeights::default(),
            kappa_fraction: 0.2,
            hard_fraction: 1.0,
            masking_margin_m: 15.0,
            branch_and_bound: true,
            uncertain_horizon_s: 3.0,
            uncertain_tail: UncertainTail::Cover,
            lookahead_m: 0.0,
            tracking: TrackingMode::PerStep,
            stall_radius_m: 1500.0,
            agl_margin_m: 10.0,
            stall: StallParams::default(),
            share_los: true,
            climb_law: ClimbLaw::Auto,
            terrain_follow: TerrainFollowParams::default(),
            altitude_reference: AltitudeReference::Auto,
            path_following: PathFollowing::Auto,
            pursuit_distance_m: 600.0,
            band_check_hz: 10.0,
            replay_previous: true,
            ceiling: Ceiling::Soft,
            continuous_check: ContinuousCheck::Auto,
            rcs: MpcRcs::Aspect,
        }
    }
}

/// What an [`Mpc`] remembers of its last plan ([`Mpc::plan_memory`]).
#[derive(Debug, Clone)]
pub struct PlanMemory {
    plan: Vec<(f64, f64)>,
    t_s: f64,
    replayed: bool,
}

/// Everything an [`Mpc`] carries from one update to the next ([`Mpc::memory`]): its last plan,
/// its position along the reference and its stall history. The rest of an `Mpc` is per-update
/// workspace.
#[derive(Debug, Clone)]
pub struct MpcMemory {
    plan: PlanMemory,
    stall: StallDetector,
    last_s: Option<f64>,
}

/// A command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Control {
    /// Heading rate `ω` [rad/s] (grid convention: positive turns from +column towards +row).
    pub heading_rate_rad_s: f64,
    /// Climb rate `v_z` [m/s].
    pub climb_rate_m_s: f64,
}

/// Which candidate set produced the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MpcMode {
    /// Normal grid.
    Normal,
    /// Stall grid (no progress detected).
    Stall,
    /// No rollout was feasible: the least-detectable rollout was returned, flagged.
    Fallback,
}

/// Outcome of one update (beside the command).
#[derive(Debug, Clone, Serialize)]
pub struct MpcStatus {
    /// Rollouts in the candidate set.
    pub candidates: usize,
    /// Feasible rollouts among those evaluated (branch and bound leaves out the rollouts
    /// whose cost bound exceeds the chosen one's; `MpcParams::branch_and_bound`).
    pub feasible_count: usize,
    /// Cost of the chosen rollout.
    pub best_cost: f64,
    /// Minimum `η − M` over every check of the chosen rollout (control instants and the
    /// sub-step checks between them).
    pub min_margin: f64,
    /// Mode.
    pub mode: MpcMode,
    /// Wall time of the update [s].
    pub solve_time_s: f64,
    /// Why the update is degraded, if it is.
    pub reason: Option<String>,
    /// Arc length of the reference point closest to the UAV [m].
    pub progress_m: f64,
    /// Lower bound of the AGL along the chosen rollout's predicted path [m] (strict model;
    /// `+∞` under clip; at most 0 when the path leaves the map, where the terrain is unknown).
    pub min_agl_bound_m: f64,
    /// The chosen rollout stays on the map and keeps the terrain floor `h_min` along its
    /// whole predicted path (under clip: stays on the map).
    pub terrain_safe: bool,
    /// Rollouts feasible at their checks but not certified detection-free between them
    /// (continuous check; they were not chosen).
    pub uncertified: usize,
    /// The uncertain radars' positions could not all be covered: the rollout flown is
    /// certified for their predicted positions only ([`Mpc::update`]).
    pub uncertainty_uncovered: bool,
}

/// Everything an update returns.
#[derive(Debug, Clone, Serialize)]
pub struct MpcOutput {
    /// The command to apply for the next `Δt`.
    pub control: Control,
    /// True when the command comes from a feasible rollout.
    pub feasible: bool,
    /// Status.
    pub status: MpcStatus,
    /// The chosen rollout's predicted states at the control instants.
    pub predicted: Vec<UavState>,
}

/// Inputs of one update.
pub struct MpcInput<'a> {
    /// Terrain.
    pub terrain: &'a Terrain,
    /// Detection model.
    pub detection: &'a DetectionModel,
    /// UAV limits.
    pub limits: UavLimits,
    /// Altitude model.
    pub altitude_model: AltitudeModel,
    /// Current state.
    pub state: UavState,
    /// Current time [s].
    pub time_s: f64,
    /// Last applied control.
    pub prev_control: Control,
    /// Reference path.
    pub reference: &'a ReferencePath,
    /// Radar prediction.
    pub forecast: &'a dyn Forecast,
}

/// The MPC with its workspace (allocated once) and tracker state.
#[derive(Clone)]
pub struct Mpc {
    params: MpcParams,
    first: Vec<SegOut>,
    /// First segments fully evaluated (fallback only).
    first_full: Vec<SegOut>,
    /// First segments without radar (branch and bound's cost bounds).
    first_geo: Vec<SegOut>,
    /// Lower bounds of every rollout's cost, in group order (branch and bound).
    lower: Vec<f64>,
    evals: Vec<RolloutEval>,
    /// The same evaluations in group order (groups of rollouts flying one horizontal track).
    grouped: Vec<RolloutEval>,
    sites: Vec<Vec<RadarSite>>,
    /// Radar sites at the update's time.
    sites_start: Vec<RadarSite>,
    /// The tail's radar sites where the first interval past `uncertain_horizon_s` starts
    /// (its certificate's first sites).
    sites_far_start: Vec<RadarSite>,
    stall: StallDetector,
    last_s: Option<f64>,
    n_evals: usize,
    last_n_sub: usize,
    refs: Vec<(f64, f64, f64)>,
    controls: Vec<(Horizontal, Vertical)>,
    /// `(ω, v_z)` per step of the last chosen rollout and the update time [s].
    last_plan: Vec<(f64, f64)>,
    last_plan_t: f64,
    /// The shifted last plan offered as a candidate in this update.
    replay: Vec<(f64, f64)>,
    /// Whether the last update flew the shifted previous plan.
    last_replayed: bool,
    /// Evaluate every rollout exactly in a fallback (for reports), not only those that can win.
    exhaustive_fallback: bool,
    /// Each rollout group's LOS memo and terrain track (one group per pair of horizontal laws).
    fallback_ws: GroupWorkspace,
    /// The same for the first segments (one group per horizontal law). Both are reset at the
    /// start of each update and kept through all its passes.
    first_ws: GroupWorkspace,
}

impl Mpc {
    /// An MPC with `params`; the workspace is sized for the larger grid.
    pub fn new(params: MpcParams) -> Self {
        let max_pairs = (params.grid.n_omega + 1).max(params.stall_grid.n_omega + 1)
            * params.grid.n_vz.max(params.stall_grid.n_vz);
        let steps = params.n1 + params.n2;
        Mpc {
            params,
            first: Vec::with_capacity(max_pairs),
            first_full: Vec::with_capacity(max_pairs),
            first_geo: Vec::with_capacity(max_pairs),
            lower: vec![0.0; max_pairs * max_pairs],
            evals: vec![RolloutEval::empty(); max_pairs * max_pairs],
            grouped: vec![RolloutEval::empty(); max_pairs * max_pairs],
            sites: vec![Vec::new(); steps * 64],
            sites_start: Vec::new(),
            sites_far_start: Vec::new(),
            stall: StallDetector::default(),
            last_s: None,
            n_evals: 0,
            last_n_sub: 1,
            refs: Vec::with_capacity(steps),
            controls: Vec::with_capacity(max_pairs),
            last_plan: Vec::with_capacity(steps),
            last_plan_t: f64::NAN,
            replay: Vec::with_capacity(steps),
            last_replayed: false,
            exhaustive_fallback: false,
            fallback_ws: GroupWorkspace::default(),
            first_ws: GroupWorkspace::default(),
        }
    }

    /// Replaces the cost weights (a run-time parameter change); the next update uses them.
    pub fn set_weights(&mut self, w: CostWeights) {
        self.params.weights = w;
    }

    /// Parameters.
    pub fn params(&self) -> &MpcParams {
        &self.params
    }

    /// With `true`, a fallback evaluates every rollout exactly, so that [`Mpc::last_rollouts`]
    /// holds exact peak ratios, margins and costs for all of them (reports such as `mpc-step`).
    /// The default (`false`) evaluates exactly only the rollouts that can still be chosen; the
    /// command and status are the same either way.
    pub fn set_exhaustive_fallback(&mut self, on: bool) {
        self.exhaustive_fallback = on;
    }

    /// Forgets tracker and stall state (call when the reference path changes).
    pub fn reset_tracking(&mut self) {
        self.last_s = None;
        self.stall.reset();
    }

    /// The last update's plan as the next update's replay candidate sees it.
    pub fn plan_memory(&self) -> PlanMemory {
        PlanMemory {
            plan: self.last_plan.clone(),
            t_s: self.last_plan_t,
            replayed: self.last_replayed,
        }
    }

    /// Puts back a [`Mpc::plan_memory`]: an update solved again at the same time (on a new
    /// reference) then has the replay candidate the first solve had — the previous plan,
    /// whose floor was proven — instead of the first solve's own choice.
    pub fn restore_plan(&mut self, m: PlanMemory) {
        self.last_plan = m.plan;
        self.last_plan_t = m.t_s;
        self.last_replayed = m.replayed;
    }

    /// The state carried between updates: [`Mpc::restore`] puts it back, so that an update
    /// tried and discarded (for example on a candidate reference) leaves no trace.
    pub fn memory(&self) -> MpcMemory {
        MpcMemory {
            plan: self.plan_memory(),
            stall: self.stall.clone(),
            last_s: self.last_s,
        }
    }

    /// Puts back a [`Mpc::memory`].
    pub fn restore(&mut self, m: MpcMemory) {
        self.restore_plan(m.plan);
        self.stall = m.stall;
        self.last_s = m.last_s;
    }

    /// Whether the last update flew the previous update's plan shifted by one step (the
    /// replay candidate, offered when this update comes exactly `Δt` after the last one under
    /// `replay_previous`) instead of a grid rollout.
    pub fn last_replayed(&self) -> bool {
        self.last_replayed
    }

    /// `(ω, v_z)` of every step of the last update's chosen rollout.
    pub fn last_plan(&self) -> &[(f64, f64)] {
        &self.last_plan
    }

    /// Checks per control step of the last update (`⌈v Δt / max_check_spacing_m⌉`).
    pub fn last_checks_per_step(&self) -> usize {
        self.last_n_sub
    }

    /// Every candidate of the last update, in candidate order.
    pub fn last_rollouts(&self) -> &[RolloutEval] {
        &self.evals[..self.n_evals]
    }

    /// The candidate controls `(horizontal law, vertical law)` per segment of the last update,
    /// indexed by [`RolloutEval::first`] / [`RolloutEval::second`].
    pub fn last_controls(&self) -> &[(Horizontal, Vertical)] {
        &self.controls
    }

    /// The radar sites used at each control instant of the last update.
    pub fn last_instant_sites(&self) -> Vec<Vec<RadarSite>> {
        let n_sub = self.last_n_sub.max(1);
        (1..=self.params.n1 + self.params.n2)
            .map(|j| self.sites[j * n_sub - 1].clone())
            .collect()
    }

    /// Runs one update.
    ///
    /// With the continuous check, an uncertain radar is the seven sites covering its
    /// uncertainty disc ([`UncertainCover`]: point checks and certification both see them).
    /// When no rollout is certified for every position the uncertain radars may hold, the
    /// update is repeated with the radars at their predicted positions ([`PointForecast`]):
    /// a rollout certified for those is flown before any fallback, and the status says so
    /// ([`MpcStatus::uncertainty_uncovered`]).
    pub fn update(&mut self, inp: &MpcInput) -> MpcOutput {
        // The cover probes the forecast once: only when the continuous check runs.
        if !self.params.continuous_check_for(inp.altitude_model) {
            return self.update_with(inp, inp.forecast, true);
        }
        let cover = UncertainCover::new(inp.forecast, inp.terrain, inp.time_s);
        if !cover.any_covered() {
            return self.update_with(inp, inp.forecast, true);
        }
        let saved = self.memory();
        // Without a certified rollout the covered pass returns at once: its fallback would be
        // discarded (the update below decides), so it is not ranked.
        let covered = self.update_with(inp, &cover, false);
        if covered.feasible {
            return covered;
        }
        self.restore(saved);
        let point = PointForecast(inp.forecast);
        let mut out = self.update_with(inp, &point, true);
        out.status.solve_time_s += covered.status.solve_time_s;
        out.status.uncertified += covered.status.uncertified;
        out.status.uncertainty_uncovered = true;
        let note = "no rollout certified for every position the uncertain radars may hold: \
                    constrained by their predicted positions";
        out.status.reason = Some(match out.status.reason.take() {
            Some(r) => format!("{note}; {r}"),
            None => note.to_string(),
        });
        out
    }

    /// [`Mpc::update`] against `forecast`. With `fallback` false an update without a feasible
    /// rollout returns at once (`feasible` false, no command ranked: `control` zero, no
    /// prediction; the status has the counts, solve time and `uncertified`), its caller
    /// deciding the update otherwise.
    fn update_with(
        &mut self,
        inp: &MpcInput,
        forecast: &dyn Forecast,
        fallback: bool,
    ) -> MpcOutput {
        let t0 = Instant::now();
        let p = self.params;
        let lim = inp.limits;
        let s = inp.terrain.cell_size_m();
        let steps = p.n1 + p.n2;
        let step_m = lim.speed_mps * p.dt_s;
        let n_sub = ((step_m / p.max_check_spacing_m).ceil() as usize).clamp(1, 64);
        self.last_n_sub = n_sub;

        // Reference: closest point (searched in a window ahead of the last one), per-step
        // tracking points and the look-ahead point.
        let path = inp.reference;
        let (lo, hi) = match self.last_s {
            Some(ls) => (ls - 1000.0, ls + 4.0 * step_m),
            None => (0.0, f64::INFINITY),
        };
        let mut s0 = path.closest_s(inp.state.r, inp.state.c, lo, hi);
        let (qr, qc, _) = path.at(s0);
        if ((qr - inp.state.r).powi(2) + (qc - inp.state.c).powi(2)).sqrt() * s > 3000.0 {
            s0 = path.closest_s(inp.state.r, inp.state.c, 0.0, f64::INFINITY);
        }
        self.last_s = Some(s0);
        let stalled = self
            .stall
            .update(s0, &p.stall, step_m, path.length_m() - s0);
        let la_m = if p.lookahead_m > 0.0 {
            p.lookahead_m
        } else {
            steps as f64 * step_m
        };
        let (lr, lc, lh) = path.at(s0 + la_m);
        self.refs.clear();
        self.refs.extend((1..=steps).map(|j| match p.tracking {
            TrackingMode::PerStep => path.at(s0 + j as f64 * step_m),
            TrackingMode::Lookahead => (lr, lc, lh),
        }));

        // Radar sites at the update's time and at every check time: `forecast`'s (the cover
        // of the uncertain radars) for the checks that end an interval starting before
        // `uncertain_horizon_s`; after it the tail's (`uncertain_tail`: the cover's sites, or
        // the predicted positions `inp.forecast`) — the point checks see what the certificate
        // of each interval covers.
        let t_split = inp.time_s + p.uncertain_horizon_s;
        let t_check = |i: usize| inp.time_s + p.dt_s * i as f64 / n_sub as f64;
        let far_check = (0..steps * n_sub)
            .find(|&i| t_check(i) >= t_split - 1e-9)
            .unwrap_or(steps * n_sub);
        let tail_predicted = match p.uncertain_tail {
            UncertainTail::Cover => false,
            UncertainTail::Predicted => true,
            UncertainTail::PredictedInStall => stalled,
        };
        let tail: &dyn Forecast = if tail_predicted {
            inp.forecast
        } else {
            forecast
        };
        forecast.sites_at(inp.time_s, &mut self.sites_start);
        for i in 0..steps * n_sub {
            let by: &dyn Forecast = if i < far_check { forecast } else { tail };
            by.sites_at(t_check(i + 1), &mut self.sites[i]);
        }
        tail.sites_at(t_check(far_check), &mut self.sites_far_start);

        // The previous plan shifted by one step (its last step repeated): with the strict
        // model a rollout that was feasible stays a candidate (recursive feasibility of the
        // terrain floor when the state evolved as predicted).
        self.replay.clear();
        if p.replay_previous
            && inp.altitude_model == AltitudeModel::Strict
            && self.last_plan.len() == steps
            && (inp.time_s - self.last_plan_t - p.dt_s).abs() < 1e-6
        {
            self.replay.extend_from_slice(&self.last_plan[1..]);
            let last = self.last_plan[steps - 1];
            self.replay.push(last);
        }
        let grid = if stalled { p.stall_grid } else { p.grid };
        let law = p.climb_law_for(inp.altitude_model);
        let verticals = p.verticals(law, grid.n_vz, lim.vz_max_mps);
        let horizontals = p.horizontals(
            grid.n_omega,
            lim.omega_max_rad_s,
            p.path_following_for(inp.altitude_model),
        );
        let n_h = horizontals.len();
        self.controls.clear();
        for &h in &horizontals {
            self.controls.extend(verticals.iter().map(|&v| (h, v)));
        }
        let controls = &self.controls;
        let np = controls.len();
        let eta = inp.detection.eta();
        let model = match p.rcs {
            MpcRcs::Aspect => *inp.detection,
            MpcRcs::Max => inp.detection.with_rcs(inp.detection.rcs.fixed_at_max()),
        };
        let det = model.with_masking_margin(p.masking_margin_m);
        let ctx = UpdateCtx {
            terrain: inp.terrain,
            det: &det,
            limits: lim,
            altitude_model: inp.altitude_model,
            integration: p.integration,
            dt: p.dt_s,
            n_sub,
            sites: &self.sites[..steps * n_sub],
            sites_start: &self.sites_start,
            far_check,
            sites_far_start: &self.sites_far_start,
            t0_s: inp.time_s,
            refs: &self.refs,
            lookahead: (lr, lc),
            p0: (inp.state.r, inp.state.c),
            h_ref_agl_m: p.h_ref_agl_m,
            track_path_altitude: p.altitude_reference_for(inp.altitude_model)
                == AltitudeReference::Path,
            weights: p.weights,
            kappa: p.kappa_fraction * eta,
            eta,
            hard: p.hard_fraction * eta,
            stall_radius_m: p.stall_radius_m,
            agl_margin_m: p.agl_margin_m,
            ceiling_hard: p.ceiling == Ceiling::Hard,
            memo_stride: self.sites[..steps * n_sub]
                .iter()
                .map(Vec::len)
                .max()
                .unwrap_or(0),
            pieces_per_step: pieces_per_step(step_m, s, p.dt_s, p.band_check_hz),
            lookahead_pieces: ((p.terrain_follow.lookahead_s / p.dt_s
                * pieces_per_step(step_m, s, p.dt_s, p.band_check_hz) as f64)
                .ceil() as usize)
                .clamp(1, 65_536),
            path,
            s0_m: s0,
            pursuit_distance_m: p.pursuit_distance_m,
            replay: &self.replay,
        };
        let memo_len = steps * n_sub * ctx.memo_stride;
        let replay_on = !ctx.replay.is_empty();
        let u_prev = (
            inp.prev_control.heading_rate_rad_s,
            inp.prev_control.climb_rate_m_s,
        );
        let state = inp.state;

        // First segments (shared by every rollout that starts with them), in groups of one
        // heading rate (the same horizontal track: terrain bounds shared).
        let (n_omega, n_vz) = (n_h, grid.n_vz);
        // Every first segment into `out`: stopping at the first violation, or (`full`) every
        // check evaluated with a LOS memo of `memo_len` entries (the fallback ranking); with
        // `kept`, each group's memo and track from the workspace.
        let segments_of = |out: &mut Vec<SegOut>,
                           depth: Depth,
                           memo_len: usize,
                           need: Option<&[bool]>,
                           kept: Option<&mut GroupWorkspace>| {
            first_segments(
                out,
                &ctx,
                &state,
                controls,
                n_vz,
                (p.n1, u_prev),
                depth,
                (memo_len, p.share_los),
                need,
                kept,
            )
        };
        // Each horizontal track's LOS memo and terrain track, kept through every pass of the
        // update (the first segments' and the rollouts'): what one pass learned of a track
        // answers the next pass's questions there.
        self.first_ws.reset(n_omega, memo_len);
        self.fallback_ws.reset(n_omega * n_omega, memo_len);
        segments_of(
            &mut self.first,
            Depth::FirstViolation,
            memo_len,
            None,
            Some(&mut self.first_ws),
        );
        let first = &self.first;
        let n_evals = np * np;
        // Rollouts with the same two heading rates fly the same horizontal track (the climb
        // laws change only the altitude), so they are evaluated together, sharing what is
        // known of each check's LOS (`LosMemo`: visibility is monotone in altitude) and the
        // terrain bounds of the track. Groups run in parallel; results land in candidate
        // order, so nothing depends on scheduling.
        let group = n_vz * n_vz;
        let member = |gidx: usize, m: usize| {
            let (ia, ib) = (gidx / n_omega, gidx % n_omega);
            (ia * n_vz + m / n_vz, ib * n_vz + m % n_vz)
        };
        // Every rollout `(a, b)` from its evaluated first segment `first[a]`, in groups that fly
        // one horizontal track. Members from the last (highest climb) to the first: a blocked
        // ray at a higher altitude answers every lower one (the order changes no result, only
        // the work). `mask`: only the groups it marks.
        let each_rollout = |grouped: &mut [RolloutEval],
                            first: &[SegOut],
                            mask: Option<&[bool]>,
                            kept: Option<&mut GroupWorkspace>,
                            eval: &RolloutFn<'_>| {
            for_each_member(
                grouped,
                (group, mask),
                memo_len,
                p.share_los,
                kept,
                |gidx, m, ev, memo, track| {
                    let (a, b) = member(gidx, m);
                    eval(a, b, &first[a], ev, memo, track)
                },
            )
        };
        // The normal evaluation of rollout `(a, b)`: to its first violation.
        let normal = |a: usize,
                      b: usize,
                      fa: &SegOut,
                      ev: &mut RolloutEval,
                      memo: &mut [LosMemo],
                      track: &mut TerrainTrack| {
            *ev = RolloutEval {
                first: a,
                second: b,
                first_climb_m_s: fa.first_vz,
                first_heading_rate_rad_s: fa.first_omega,
                min_agl_bound_m: fa.min_agl_bound_m,
                ..RolloutEval::empty()
            };
            if fa.reject.is_some() {
                ev.reject = fa.reject;
                ev.cost = fa.cost;
                return;
            }
            let sb = ctx.propagate_after(
                fa,
                (p.n1, p.n2),
                controls[b],
                Depth::FirstViolation,
                shared(memo, track),
            );
            ev.join(fa, &sb);
            ev.reject = sb.reject;
            ev.feasible = sb.reject.is_none();
        };
        // Groups evaluated (`mask`) from their first segments, results in group order.
        let evaluate_groups =
            |grouped: &mut [RolloutEval], mask: Option<&[bool]>, ws: &mut GroupWorkspace| {
                each_rollout(grouped, first, mask, Some(ws), &normal)
            };
        let n_groups = n_evals / group;
        // Branch and bound: groups not evaluated (in bound order).
        let mut pending: Vec<usize> = Vec::new();
        // Without a feasible first segment no rollout is feasible: nothing to bound.
        if p.branch_and_bound && first.iter().any(|f| f.reject.is_none()) {
            segments_of(
                &mut self.first_geo,
                Depth::Geometry,
                0,
                None,
                Some(&mut self.first_ws),
            );
            let fg = &self.first_geo;
            for_each_member(
                &mut self.lower[..n_evals],
                (group, None),
                0,
                true,
                Some(&mut self.fallback_ws),
                |gidx, m, lb, _memo, track| {
                    let (a, b) = member(gidx, m);
                    let fa = &fg[a];
                    // A rejected first segment (radar or terrain) makes the rollout infeasible.
                    *lb = if fa.reject.is_some() || first[a].reject.is_some() {
                        f64::INFINITY
                    } else {
                        let sb = ctx.propagate_after(
                            fa,
                            (p.n1, p.n2),
                            controls[b],
                            Depth::Geometry,
                            PropagateIo {
                                track: Some(track),
                                ..PropagateIo::default()
                            },
                        );
                        if sb.reject.is_some() {
                            f64::INFINITY
                        } else {
                            fa.cost.add(&sb.cost).total()
                        }
                    };
                },
            );
            let group_lb: Vec<f64> = (0..n_groups)
                .map(|g| {
                    self.lower[g * group..(g + 1) * group]
                        .iter()
                        .fold(f64::INFINITY, |x, &y| x.min(y))
                })
                .collect();
            let mut order: Vec<usize> = (0..n_groups).collect();
            order.sort_by(|&x, &y| group_lb[x].total_cmp(&group_lb[y]).then(x.cmp(&y)));
            for gidx in 0..n_groups {
                for m in 0..group {
                    let (a, b) = member(gidx, m);
                    self.grouped[gidx * group + m] = RolloutEval {
                        first: a,
                        second: b,
                        skipped: true,
                        ..RolloutEval::empty()
                    };
                }
            }
            // Batches of 8 groups, doubling while nothing feasible is found (nothing can be
            // left out then; a fallback update evaluates every group in 4 batches): the same
            // batches at any thread count.
            let mut batch = 8;
            let mut best_cost = f64::INFINITY;
            let mut mask = vec![false; n_groups];
            let mut next = 0;
            while next < order.len() && group_lb[order[next]] <= best_cost {
                mask.fill(false);
                let end = (next + batch).min(order.len());
                let start = next;
                while next < end && group_lb[order[next]] <= best_cost {
                    mask[order[next]] = true;
                    next += 1;
                }
                evaluate_groups(
                    &mut self.grouped[..n_evals],
                    Some(&mask),
                    &mut self.fallback_ws,
                );
                for &g in &order[start..next] {
                    for e in &self.grouped[g * group..(g + 1) * group] {
                        if e.feasible {
                            best_cost = best_cost.min(e.cost.total());
                        }
                    }
                }
                if best_cost.is_infinite() {
                    batch *= 2;
                }
            }
            pending.extend_from_slice(&order[next..]);
        } else {
            evaluate_groups(&mut self.grouped[..n_evals], None, &mut self.fallback_ws);
        }
        for gidx in 0..n_groups {
            for m in 0..group {
                let (a, b) = member(gidx, m);
                self.evals[a * np + b] = self.grouped[gidx * group + m];
            }
        }
        self.n_evals = n_evals;

        // Deterministic argmin: cost, then candidate index.
        let argmin = |evals: &[RolloutEval]| {
            evals
                .iter()
                .enumerate()
                .filter(|(_, e)| e.feasible)
                .min_by(|(i, x), (j, y)| x.cost.total().total_cmp(&y.cost.total()).then(i.cmp(j)))
                .map(|(i, _)| i)
        };
        let mut best = argmin(&self.evals[..n_evals]);

        // The replay candidate (normal evaluation).
        const REPLAY: (Horizontal, Vertical) = (Horizontal::Replay, Vertical::Replay);
        let eval_replay = |depth: Depth| -> RolloutEval {
            let fa = ctx.propagate(
                &state,
                0,
                p.n1,
                REPLAY,
                u_prev,
                false,
                depth,
                PropagateIo::default(),
            );
            let mut ev = RolloutEval {
                first: usize::MAX,
                second: usize::MAX,
                first_climb_m_s: fa.first_vz,
                first_heading_rate_rad_s: fa.first_omega,
                reject: fa.reject,
                cost: fa.cost,
                min_agl_bound_m: fa.min_agl_bound_m,
                min_margin: fa.min_margin,
                peak_ratio: fa.peak_ratio,
                violations: fa.violations,
                terrain_violations: fa.terrain_violations,
                ..RolloutEval::empty()
            };
            if fa.reject.is_some() && depth == Depth::FirstViolation {
                return ev;
            }
            let sb = ctx.propagate_after(&fa, (p.n1, p.n2), REPLAY, depth, PropagateIo::default());
            ev.join(&fa, &sb);
            ev.reject = fa.reject.or(sb.reject);
            ev.feasible = ev.reject.is_none();
            ev
        };
        let mut replay_ev = replay_on.then(|| eval_replay(Depth::FirstViolation));
        let wins = |replay_ev: &Option<RolloutEval>, best: Option<usize>, evals: &[RolloutEval]| {
            replay_ev.is_some_and(|r| {
                r.feasible && best.is_none_or(|i| r.cost.total() < evals[i].cost.total())
            })
        };
        let mut replay_wins = wins(&replay_ev, best, &self.evals);
        // Continuous check: the winner must be certified detection-free between its checks;
        // one that is not is marked infeasible and the next cheapest is tried.
        let mut uncertified = 0usize;
        if p.continuous_check_for(inp.altitude_model) {
            // The certificate is proven for the model's LOS (no masking margin): the margin
            // is the point checks' conservatism, the certificate covers the path between them.
            let model_det = model.with_masking_margin(0.0);
            let cert = Certifier {
                terrain: inp.terrain,
                det: &model_det,
                forecast,
                hard: ctx.hard,
                speed_mps: lim.speed_mps,
                integration: p.integration,
                heading_aware: true,
                min_interval_s: 0.25 / lim.speed_mps.max(1e-3),
            };
            let point_forecast = PointForecast(tail);
            let far = Certifier {
                forecast: &point_forecast,
                ..cert
            };
            let split = Some(&far);
            // Certification of a first segment, kept per first control: the cheapest
            // rollouts often share one, and its pieces' certificates do not depend on the
            // second segment. The answer is the one certifying all pieces at once gives (the
            // first failing piece: a first segment's before the second's), which the oracle
            // (`share_los` false) still does.
            let first_certs: RefCell<HashMap<usize, Option<super::Reject>>> = RefCell::default();
            let certify =
                |first: Option<usize>, ua: (Horizontal, Vertical), ub: (Horizontal, Vertical)| {
                    let mut pieces = Vec::new();
                    let fa = ctx.propagate(
                        &state,
                        0,
                        p.n1,
                        ua,
                        u_prev,
                        false,
                        Depth::FirstViolation,
                        PropagateIo {
                            pieces: Some(&mut pieces),
                            ..PropagateIo::default()
                        },
                    );
                    if fa.reject.is_some() {
                        return fa.reject;
                    }
                    let n_first = pieces.len();
                    let sb = ctx.propagate_after(
                        &fa,
                        (p.n1, p.n2),
                        ub,
                        Depth::FirstViolation,
                        PropagateIo {
                            pieces: Some(&mut pieces),
                            ..PropagateIo::default()
                        },
                    );
                    if sb.reject.is_some() {
                        return sb.reject;
                    }
                    if !p.share_los {
                        // The oracle (`tests/mpc_differential.rs`): every piece at once.
                        return ctx.certify_pieces(&cert, split, &pieces);
                    }
                    let known = first.and_then(|f| first_certs.borrow().get(&f).copied());
                    let head = known.unwrap_or_else(|| {
                        let r = ctx.certify_pieces(&cert, split, &pieces[..n_first]);
                        if let Some(f) = first {
                            first_certs.borrow_mut().insert(f, r);
                        }
                        r
                    });
                    head.or_else(|| ctx.certify_pieces(&cert, split, &pieces[n_first..]))
                };
            const REPLAY_PAIR: (Horizontal, Vertical) = (Horizontal::Replay, Vertical::Replay);
            loop {
                let (first, pair) = if replay_wins {
                    (None, (REPLAY_PAIR, REPLAY_PAIR))
                } else if let Some(i) = best {
                    (
                        Some(self.evals[i].first),
                        (
                            controls[self.evals[i].first],
                            controls[self.evals[i].second],
                        ),
                    )
                } else {
                    break;
                };
                let Some(reject) = certify(first, pair.0, pair.1) else {
                    break;
                };
                uncertified += 1;
                let target = if replay_wins {
                    replay_ev.as_mut().expect("replay evaluated")
                } else {
                    &mut self.evals[best.expect("a candidate")]
                };
                target.feasible = false;
                target.reject = Some(reject);
                if uncertified >= MAX_CERTIFY_ATTEMPTS {
                    for e in &mut self.evals[..n_evals] {
                        e.feasible = false;
                    }
                    if let Some(r) = replay_ev.as_mut() {
                        r.feasible = false;
                    }
                } else if !pending.is_empty() {
                    // Branch and bound: the next cheapest may be in a group not evaluated.
                    let mut mask = vec![false; n_groups];
                    for &g in &pending {
                        mask[g] = true;
                    }
                    evaluate_groups(
                        &mut self.grouped[..n_evals],
                        Some(&mask),
                        &mut self.fallback_ws,
                    );
                    for gidx in pending.drain(..) {
                        for m in 0..group {
                            let (a, b) = member(gidx, m);
                            self.evals[a * np + b] = self.grouped[gidx * group + m];
                        }
                    }
                }
                best = argmin(&self.evals[..n_evals]);
                replay_wins = wins(&replay_ev, best, &self.evals);
            }
        }
        let feasible_count = self.evals[..n_evals].iter().filter(|e| e.feasible).count();
        if !fallback && best.is_none() && !replay_wins {
            return MpcOutput {
                control: Control::default(),
                feasible: false,
                status: MpcStatus {
                    candidates: n_evals,
                    feasible_count,
                    best_cost: f64::INFINITY,
                    min_margin: f64::NEG_INFINITY,
                    mode: MpcMode::Fallback,
                    solve_time_s: t0.elapsed().as_secs_f64(),
                    reason: None,
                    progress_m: s0,
                    min_agl_bound_m: f64::NEG_INFINITY,
                    terrain_safe: false,
                    uncertified,
                    uncertainty_uncovered: false,
                },
                predicted: Vec::new(),
            };
        }
        let h_min = lim.h_min_agl_m;
        let feasible_mode = if stalled {
            MpcMode::Stall
        } else {
            MpcMode::Normal
        };
        let (chosen, mode, reason) = match best {
            _ if replay_wins => (usize::MAX, feasible_mode, None),
            Some(i) => (i, feasible_mode, None),
            None => {
                // Fallback: evaluate every rollout fully and rank them, terrain first: never
                // trade the ground for stealth. A rollout is terrain-safe when the AGL bound of
                // its whole predicted path stays on the map and at or above h_min (off the map
                // the terrain is unknown: the bound is at most 0 m). Terrain-safe rollouts come
                // first, ranked by fewest detection violations, lowest peak M/η, fewest other
                // band violations, cost, index; if none is terrain-safe, the one with the
                // highest clearance bound (the climb-out; between rollouts that leave the map
                // with the same bound, the one that stays on it longest). First segments are evaluated once
                // each (in groups of one heading rate), then every rollout's second segment.
                // Two passes, the same choice as evaluating everything exactly: first every
                // rollout with exact terrain safety and violation counts (`Depth::Count`: the
                // metric only where it reaches the hard limit); then exactly (`Depth::Full`)
                // only those that can still win — the terrain-safe ones with the fewest
                // detection violations, or if none is terrain-safe the ones with the highest
                // clearance bound. Every other rollout ranks below one of these on a key the
                // first pass computed exactly. `exhaustive_fallback` evaluates all exactly.
                // Second segments of the rollouts `keep` marks (every one: None) after the first
                // segments `first_full`, in the fallback's per-group workspace `kept`; in the
                // counting pass (`cutoff`: Some) a rollout stops once its detection violations
                // exceed the cutoff.
                // The group of rollout `i` (candidate order).
                let group_of = |i: usize| (i / np / n_vz) * n_omega + (i % np) / n_vz;
                // `floor`: per group, a lower bound of the second segments' detection
                // violations (empty: none); a rollout whose first segment's count plus it
                // exceeds the cutoff stops at once.
                let second = |grouped: &mut [RolloutEval],
                              first_full: &[SegOut],
                              cutoff: Option<usize>,
                              keep: Option<&[bool]>,
                              floor: &[usize],
                              kept: &mut GroupWorkspace| {
                    each_rollout(
                        grouped,
                        first_full,
                        None,
                        Some(kept),
                        &|a, b, fa, ev, memo, track| {
                            if keep.is_some_and(|k| !k[a * np + b]) {
                                return;
                            }
                            let depth = match cutoff {
                                None => Depth::Full,
                                Some(cut) => {
                                    let first_det = fa.violations - fa.terrain_violations;
                                    let later = floor.get(group_of(a * np + b)).copied();
                                    if first_det + later.unwrap_or(0) > cut {
                                        let stop = SegOut {
                                            pruned: true,
                                            violations: later.unwrap_or(0),
                                            ..SegOut::placeholder(&fa.end)
                                        };
                                        ev.join(fa, &stop);
                                        return;
                                    }
                                    Depth::Count(cut - first_det)
                                }
                            };
                            let sb = ctx.propagate_after(
                                fa,
                                (p.n1, p.n2),
                                controls[b],
                                depth,
                                shared(memo, track),
                            );
                            ev.join(fa, &sb);
                        },
                    );
                };
                let copy_back = |grouped: &[RolloutEval], evals: &mut [RolloutEval]| {
                    for gidx in 0..n_evals / group {
                        for m in 0..group {
                            let (a, b) = member(gidx, m);
                            let g = grouped[gidx * group + m];
                            let ev = &mut evals[a * np + b];
                            ev.cost = g.cost;
                            ev.peak_ratio = g.peak_ratio;
                            ev.violations = g.violations;
                            ev.terrain_violations = g.terrain_violations;
                            ev.min_margin = g.min_margin;
                            ev.min_agl_bound_m = g.min_agl_bound_m;
                            ev.pruned = g.pruned;
                            ev.skipped = g.skipped;
                        }
                    }
                };
                // Position of rollout `i` (candidate order) in group order.
                let slot = |i: usize| {
                    let (a, b) = (i / np, i % np);
                    let (ia, va, ib, vb) = (a / n_vz, a % n_vz, b / n_vz, b % n_vz);
                    (ia * n_omega + ib) * group + va * n_vz + vb
                };
                let safe = |e: &RolloutEval| e.min_agl_bound_m >= h_min;
                // The fallback evaluates every rollout (whatever a normal update's bound left
                // out), unless its own bounds skip it below.
                for g in &mut self.grouped[..n_evals] {
                    g.skipped = false;
                }
                let mut terrain_bounds: Vec<(f64, usize, CostBreakdown)> = Vec::new();
                let det = |e: &RolloutEval| e.violations - e.terrain_violations;
                // Terrain safety first, from radar-free propagation of every check
                // (`Depth::Terrain`: the same path and AGL bound as the full evaluation, no
                // LOS). When one rollout is terrain-safe, no rollout that is not can be
                // chosen: those are left out of both passes (`pruned`, no violation counted).
                let allowed: Option<Vec<bool>> = if self.exhaustive_fallback {
                    None
                } else {
                    segments_of(
                        &mut self.first_geo,
                        Depth::Terrain,
                        0,
                        None,
                        Some(&mut self.first_ws),
                    );
                    let fg = &self.first_geo;
                    // (not terrain-safe, terrain-safe, AGL bound, terrain violations, cost at
                    // M = 0), in group order.
                    let mut verdict =
                        vec![(false, false, f64::INFINITY, 0, CostBreakdown::default()); n_evals];
                    for_each_member(
                        &mut verdict,
                        (group, None),
                        0,
                        true,
                        Some(&mut self.fallback_ws),
                        |gidx, m, v, _memo, track| {
                            let (a, b) = member(gidx, m);
                            let fa = &fg[a];
                            // The bound only falls along the path: a first segment below h_min
                            // decides its rollouts.
                            let (bound, tv, cost) = if fa.min_agl_bound_m < h_min {
                                (fa.min_agl_bound_m, 0, CostBreakdown::default())
                            } else {
                                let sb = ctx.propagate_after(
                                    fa,
                                    (p.n1, p.n2),
                                    controls[b],
                                    Depth::Terrain,
                                    PropagateIo {
                                        track: Some(track),
                                        ..PropagateIo::default()
                                    },
                                );
                                (
                                    fa.min_agl_bound_m.min(sb.min_agl_bound_m),
                                    fa.terrain_violations + sb.terrain_violations,
                                    fa.cost.add(&sb.cost),
                                )
                            };
                            *v = (bound < h_min, bound >= h_min, bound, tv, cost);
                        },
                    );
                    verdict.iter().any(|v| v.1).then(|| {
                        let mut allowed = vec![true; n_evals];
                        terrain_bounds.resize(n_evals, (0.0, 0, CostBreakdown::default()));
                        for gidx in 0..n_evals / group {
                            for m in 0..group {
                                let (a, b) = member(gidx, m);
                                let (not_safe, _, bound, tv, cost) = verdict[gidx * group + m];
                                terrain_bounds[a * np + b] = (bound, tv, cost);
                                if not_safe {
                                    allowed[a * np + b] = false;
                                    self.grouped[gidx * group + m] = RolloutEval {
                                        first: a,
                                        second: b,
                                        pruned: true,
                                        min_agl_bound_m: bound,
                                        ..RolloutEval::empty()
                                    };
                                }
                            }
                        }
                        allowed
                    })
                };
                // Pass 1: every first segment counted exactly.
                segments_of(
                    &mut self.first_full,
                    Depth::Count(usize::MAX),
                    memo_len,
                    None,
                    Some(&mut self.first_ws),
                );
                let ff = &self.first_full;
                let seg_det = |x: &SegOut| x.violations - x.terrain_violations;
                let tb = &terrain_bounds;
                // Rollout `i`'s bounds, with `floor` a lower bound of each group's second
                // segments' detection violations: each terrain-safe rollout's terrain
                // violations, AGL bound and cost at M = 0 are exact or lower bounds from the
                // terrain pass, its first segment's detection count exact and its peak a lower
                // bound of its own.
                let bound = |i: usize, floor: &[usize]| {
                    let a = i / np;
                    let (bound, tv, cost) = tb[i];
                    RolloutEval {
                        first: a,
                        second: i % np,
                        min_agl_bound_m: bound,
                        terrain_violations: tv,
                        violations: tv + seg_det(&ff[a]) + floor.get(group_of(i)).unwrap_or(&0),
                        peak_ratio: ff[a].peak_ratio,
                        cost,
                        skipped: true,
                        ..RolloutEval::empty()
                    }
                };
                // The best allowed rollout by the bounds `lb_of` gives.
                let pilot_of = |ok: &[bool], lb_of: &dyn Fn(usize) -> RolloutEval| {
                    (0..n_evals).filter(|&i| ok[i]).min_by(|&i, &j| {
                        fallback_order(&lb_of(i), &lb_of(j), h_min).then(i.cmp(&j))
                    })
                };
                // Rollout `i` evaluated exactly, with its groups' memos and tracks (the same
                // answers, fewer walks; none for the oracle, which shares nothing between
                // rollouts).
                let exact = |i: usize, first_ws: &mut GroupWorkspace, ws: &mut GroupWorkspace| {
                    let fa = ctx.propagate(
                        &state,
                        0,
                        p.n1,
                        controls[i / np],
                        u_prev,
                        false,
                        Depth::Full,
                        group_io(first_ws, (i / np) / n_vz, p.share_los),
                    );
                    let sb = ctx.propagate_after(
                        &fa,
                        (p.n1, p.n2),
                        controls[i % np],
                        Depth::Full,
                        group_io(ws, group_of(i), p.share_los),
                    );
                    let mut key = RolloutEval::empty();
                    key.join(&fa, &sb);
                    key
                };
                // Before any second segment is counted, the fallback's rank bounded. Pilots,
                // the best rollouts by those bounds, are evaluated exactly: one without the
                // floor bound, then (under `clip`) one with it; the fewest detection violations
                // of a terrain-safe pilot is the counting pass's first cutoff, and a rollout
                // whose bounds rank after the best pilot (`fallback_order`) cannot be chosen
                // and is not counted (`skipped`).
                let pilots_on = allowed.is_some() && p.branch_and_bound;
                let mut cutoff = usize::MAX;
                let mut pilots: Vec<(usize, RolloutEval)> = Vec::new();
                if let Some(i) = allowed
                    .as_deref()
                    .filter(|_| pilots_on)
                    .and_then(|ok| pilot_of(ok, &|i| bound(i, &[])))
                {
                    let key = exact(i, &mut self.first_ws, &mut self.fallback_ws);
                    if safe(&key) {
                        cutoff = det(&key);
                    }
                    pilots.push((i, key));
                }
                // Each group's floor bound of its second segments' detection violations
                // (`UpdateCtx::floor_detections`; under `clip`, 0 under `strict`), its answers
                // left in the group's memo; counted only as far as can matter: a group whose
                // fewest first-segment violations `m` exceed the cutoff is pruned whatever its
                // floor (0 kept), and a floor above `cutoff − m` prunes all of it.
                let floor_det: Vec<usize> =
                    if self.exhaustive_fallback || inp.altitude_model == AltitudeModel::Strict {
                        vec![0; n_groups]
                    } else {
                        self.fallback_ws.per_group(n_groups, |g, memo, track| {
                            let (ia, ib) = (g / n_omega, g % n_omega);
                            let fewest = (0..n_vz)
                                .map(|va| seg_det(&ff[ia * n_vz + va]))
                                .min()
                                .unwrap_or(0);
                            if fewest > cutoff {
                                return 0;
                            }
                            ctx.floor_detections(
                                &ff[ia * n_vz].end,
                                p.n1,
                                p.n2,
                                controls[ib * n_vz].0,
                                memo,
                                track,
                                cutoff - fewest,
                            )
                        })
                    };
                // Detection violations of rollout `i` at least.
                let det_lb = |i: usize| seg_det(&ff[i / np]) + floor_det[group_of(i)];
                // Every rollout's bounds, built once (the sort below compares them often).
                let lbs: Vec<RolloutEval> = if tb.is_empty() {
                    Vec::new()
                } else {
                    (0..n_evals).map(|i| bound(i, &floor_det)).collect()
                };
                let lb = |i: usize| lbs[i];
                if let Some(i) = allowed
                    .as_deref()
                    .filter(|_| pilots_on && floor_det.iter().any(|&f| f > 0))
                    .and_then(|ok| pilot_of(ok, &lb))
                    .filter(|i| pilots.iter().all(|(j, _)| j != i))
                {
                    let key = exact(i, &mut self.first_ws, &mut self.fallback_ws);
                    if safe(&key) {
                        cutoff = cutoff.min(det(&key));
                    }
                    pilots.push((i, key));
                }
                let mut allowed = allowed;
                let best = pilots
                    .iter()
                    .min_by(|(i, x), (j, y)| fallback_order(x, y, h_min).then(i.cmp(j)))
                    .map(|(_, key)| *key);
                if let (Some(ok), Some(key)) = (allowed.as_mut(), best) {
                    for (j, allow) in ok.iter_mut().enumerate() {
                        if *allow
                            && fallback_order(&lb(j), &key, h_min) == std::cmp::Ordering::Greater
                        {
                            *allow = false;
                            self.grouped[slot(j)] = lb(j);
                        }
                    }
                }
                let allowed = allowed.as_deref();
                // The counting pass, in batches (64 rollouts, doubling) in the order of those
                // bounds (without them, of the first segment's detection count), the cutoff the
                // fewest detection violations of a terrain-safe rollout counted so far: no
                // rollout with more can be chosen, and a rollout stops counting once it has
                // more. The cutoff changes only between batches, so the same rollouts are
                // pruned at any thread count. The exhaustive fallback counts every rollout
                // without a cutoff.
                let mut order: Vec<usize> = (0..n_evals)
                    .filter(|&i| allowed.is_none_or(|ok| ok[i]))
                    .collect();
                // The vertical candidates' indices of both segments summed (lowest climb first:
                // lower flight is more often masked).
                let climb = |i: usize| (i / np) % n_vz + (i % np) % n_vz;
                if tb.is_empty() {
                    order.sort_by_key(|&i| (det_lb(i), climb(i), i));
                } else {
                    // Terrain-safe first, then fewest detections, lowest climb, then
                    // `fallback_order` (between unsafe ones the most clearance; else peak,
                    // terrain violations, cost), then the index: as integer keys, each value
                    // mapped so that its order is `f64::total_cmp`'s.
                    let ordered = |x: f64| {
                        let b = x.to_bits() as i64;
                        b ^ ((((b >> 63) as u64) >> 1) as i64)
                    };
                    order.sort_by_cached_key(|&i| {
                        let x = &lbs[i];
                        if safe(x) {
                            let (peak, cost) = (ordered(x.peak_ratio), ordered(x.cost.total()));
                            (false, det(x), climb(i), peak, x.terrain_violations, cost, i)
                        } else {
                            let agl = !ordered(x.min_agl_bound_m);
                            (true, det(x), climb(i), agl, 0, 0, i)
                        }
                    });
                }
                let dynamic = !self.exhaustive_fallback;
                let (mut next, mut batch) = (0, 64);
                let mut mask = vec![false; n_evals];
                while next < order.len() {
                    let end = if dynamic {
                        (next + batch).min(order.len())
                    } else {
                        order.len()
                    };
                    mask.fill(false);
                    for &i in &order[next..end] {
                        mask[i] = true;
                    }
                    second(
                        &mut self.grouped[..n_evals],
                        ff,
                        Some(cutoff),
                        Some(&mask),
                        &floor_det,
                        &mut self.fallback_ws,
                    );
                    for &i in &order[next..end] {
                        let g = &self.grouped[slot(i)];
                        if !g.pruned && safe(g) {
                            cutoff = cutoff.min(det(g));
                        }
                    }
                    next = end;
                    batch *= 2;
                }
                copy_back(&self.grouped[..n_evals], &mut self.evals[..n_evals]);
                let evals = &self.evals[..n_evals];
                let keep: Vec<bool> = if self.exhaustive_fallback {
                    vec![true; n_evals]
                } else if evals.iter().any(|e| safe(e) && !e.pruned && !e.skipped) {
                    let counted = |e: &RolloutEval| safe(e) && !e.pruned && !e.skipped;
                    let fewest = evals.iter().filter(|e| counted(e)).map(det).min();
                    evals
                        .iter()
                        .map(|e| counted(e) && Some(det(e)) == fewest)
                        .collect()
                } else {
                    let best = evals
                        .iter()
                        .map(|e| e.min_agl_bound_m)
                        .fold(f64::NEG_INFINITY, f64::max);
                    evals.iter().map(|e| e.min_agl_bound_m == best).collect()
                };
                // Pass 2: exactly, the rollouts that can still be chosen, from their first
                // segments evaluated exactly (only those that start a kept rollout).
                let mut starts = vec![false; np];
                for (i, &k) in keep.iter().enumerate() {
                    starts[i / np] |= k;
                }
                segments_of(
                    &mut self.first_full,
                    Depth::Full,
                    memo_len,
                    Some(&starts),
                    Some(&mut self.first_ws),
                );
                // Among terrain-safe rollouts with the fewest detection violations, branch and
                // bound over the fallback's rank: pass 1 left each kept rollout's detection
                // and terrain violation counts and AGL bound exact, and its peak M/η and cost
                // lower bounds (its metric is exact where it reaches the hard limit, else a
                // lower value, 0: a lower peak, a wider margin, a lower risk term; every other
                // cost term is exact). Kept rollouts are evaluated exactly in the order of
                // those bounds, in batches of 8 doubling (the best one known only between
                // batches: the same batches at any thread count), until the next one's bounds
                // rank after the best evaluated rollout (`fallback_order`: it and every later
                // one cannot be chosen; `skipped`).
                let ranked = p.branch_and_bound
                    && !self.exhaustive_fallback
                    && self.evals[..n_evals]
                        .iter()
                        .zip(&keep)
                        .any(|(e, &k)| k && safe(e));
                if ranked {
                    let lb = self.evals[..n_evals].to_vec();
                    let mut order: Vec<usize> = (0..n_evals).filter(|&i| keep[i]).collect();
                    order.sort_by(|&i, &j| fallback_order(&lb[i], &lb[j], h_min).then(i.cmp(&j)));
                    let mut best: Option<usize> = None;
                    let (mut next, mut batch) = (0, 8);
                    let mut mask = vec![false; n_evals];
                    let beaten = |i: usize, best: Option<usize>, evals: &[RolloutEval]| {
                        best.is_some_and(|b| {
                            fallback_order(&lb[i], &evals[b], h_min) == std::cmp::Ordering::Greater
                        })
                    };
                    while next < order.len() && !beaten(order[next], best, &self.evals) {
                        mask.fill(false);
                        let (start, end) = (next, (next + batch).min(order.len()));
                        while next < end && !beaten(order[next], best, &self.evals) {
                            mask[order[next]] = true;
                            next += 1;
                        }
                        second(
                            &mut self.grouped[..n_evals],
                            &self.first_full,
                            None,
                            Some(&mask),
                            &[],
                            &mut self.fallback_ws,
                        );
                        copy_back(&self.grouped[..n_evals], &mut self.evals[..n_evals]);
                        let evals = &self.evals[..n_evals];
                        best = order[start..next]
                            .iter()
                            .copied()
                            .chain(best)
                            .min_by(|&i, &j| {
                                fallback_order(&evals[i], &evals[j], h_min).then(i.cmp(&j))
                            });
                        batch *= 2;
                    }
                    for &i in &order[next..] {
                        self.evals[i].skipped = true;
                    }
                } else {
                    second(
                        &mut self.grouped[..n_evals],
                        &self.first_full,
                        None,
                        Some(&keep),
                        &[],
                        &mut self.fallback_ws,
                    );
                    copy_back(&self.grouped[..n_evals], &mut self.evals[..n_evals]);
                }
                let evals = &self.evals[..n_evals];
                let mut i = (0..n_evals)
                    // Kept and evaluated exactly (every `skipped` flag is this fallback's own).
                    .filter(|&i| keep[i] && !evals[i].skipped)
                    .min_by(|&i, &j| fallback_order(&evals[i], &evals[j], h_min).then(i.cmp(&j)))
                    .unwrap_or(0);
                let replay_full = replay_on.then(|| eval_replay(Depth::Full));
                let mut e = &evals[i];
                if let Some(r) = &replay_full
                    && fallback_order(r, e, h_min) == std::cmp::Ordering::Less
                {
                    i = usize::MAX;
                    e = r;
                }
                let first_reject = match e.reject {
                    Some(r) => format!(" (first {:?} at step {})", r.reason, r.step),
                    None => String::new(),
                };
                let why = if e.min_agl_bound_m >= h_min {
                    format!(
                        "no feasible rollout of {n_evals}; flying the least-detectable terrain-safe one: {} violating checks{first_reject}, peak M/eta {:.3}, AGL bound {:.1} m",
                        e.violations, e.peak_ratio, e.min_agl_bound_m
                    )
                } else {
                    format!(
                        "no feasible rollout of {n_evals} and none stays on the map at or above h_min = {h_min} m: climbing out on the rollout with the most terrain clearance (AGL bound {:.1} m, at most 0 where a path leaves the map){first_reject}, peak M/eta {:.3}",
                        e.min_agl_bound_m, e.peak_ratio
                    )
                };
                let why = if i == usize::MAX {
                    format!("{why} (the previous plan, shifted)")
                } else {
                    why
                };
                let why = if uncertified > 0 {
                    format!(
                        "{why}; {uncertified} rollouts feasible at their checks could not be certified detection-free between them"
                    )
                } else {
                    why
                };
                (i, MpcMode::Fallback, Some(why))
            }
        };
        let replayed = chosen == usize::MAX;
        let e = if replayed {
            replay_ev.expect("replay evaluated")
        } else {
            self.evals[chosen]
        };
        let (ua, ub) = if replayed {
            (REPLAY, REPLAY)
        } else {
            (controls[e.first], controls[e.second])
        };
        let mut predicted = Vec::with_capacity(steps);
        let mut plan = Vec::with_capacity(steps);
        let fa = ctx.propagate(
            &state,
            0,
            p.n1,
            ua,
            u_prev,
            false,
            Depth::Full,
            recorded(&mut predicted, &mut plan),
        );
        let sb = ctx.propagate_after(
            &fa,
            (p.n1, p.n2),
            ub,
            Depth::Full,
            recorded(&mut predicted, &mut plan),
        );
        let e = RolloutEval {
            min_margin: fa.min_margin.min(sb.min_margin),
            cost: fa.cost.add(&sb.cost),
            ..e
        };
        self.last_replayed = replayed;
        self.last_plan = plan;
        self.last_plan_t = inp.time_s;
        let min_agl_bound_m = fa.min_agl_bound_m.min(sb.min_agl_bound_m);
        MpcOutput {
            control: Control {
                heading_rate_rad_s: fa.first_omega,
                climb_rate_m_s: fa.first_vz,
            },
            feasible: mode != MpcMode::Fallback,
            status: MpcStatus {
                candidates: n_evals,
                feasible_count,
                best_cost: e.cost.total(),
                min_margin: e.min_margin,
                mode,
                solve_time_s: t0.elapsed().as_secs_f64(),
                reason,
                progress_m: s0,
                min_agl_bound_m,
                terrain_safe: min_agl_bound_m >= h_min,
                uncertified,
                uncertainty_uncovered: false,
            },
            predicted,
        }
    }
}

/// Terrain pieces per control step: at most one DEM cell long (the floor's proof) and at
/// least `hz · Δt` (the ceiling's checks at the plant's sample instants).
fn pieces_per_step(step_m: f64, cell_m: f64, dt_s: f64, hz: f64) -> usize {
    ((step_m / cell_m).ceil().max((dt_s * hz).round()) as usize).clamp(1, 4096)
}

/// The fallback ranking of two fully evaluated rollouts (terrain first; see `Mpc::update`).
fn fallback_order(x: &RolloutEval, y: &RolloutEval, h_min: f64) -> std::cmp::Ordering {
    let (sx, sy) = (x.min_agl_bound_m >= h_min, y.min_agl_bound_m >= h_min);
    sy.cmp(&sx).then_with(|| {
        if !sx {
            // Neither is terrain-safe: the most clearance first (a rollout that leaves the
            // map has at most 0 m), then the fewest terrain checks violated (of two that leave
            // the map, the one that stays on it longer).
            return y
                .min_agl_bound_m
                .total_cmp(&x.min_agl_bound_m)
                .then(x.terrain_violations.cmp(&y.terrain_violations));
        }
        let det = |e: &RolloutEval| e.violations - e.terrain_violations;
        det(x)
            .cmp(&det(y))
            .then(x.peak_ratio.total_cmp(&y.peak_ratio))
            .then(x.terrain_violations.cmp(&y.terrain_violations))
            .then(x.cost.total().total_cmp(&y.cost.total()))
    })
}

/// Evaluates every first segment into `out` (one per control pair), in groups of one horizontal
/// law (`n_vz` pairs that fly the same track and share its LOS memo and terrain bounds), as deep
/// as `depth` says; with `need`, only the segments it marks (the others are placeholders); with
/// `kept`, each group's LOS memo and track from the workspace, as earlier passes left them.
#[allow(clippy::too_many_arguments)]
fn first_segments(
    out: &mut Vec<SegOut>,
    ctx: &UpdateCtx,
    state: &UavState,
    controls: &[(Horizontal, Vertical)],
    n_vz: usize,
    (n1, u_prev): (usize, (f64, f64)),
    depth: Depth,
    (memo_len, share): (usize, bool),
    need: Option<&[bool]>,
    kept: Option<&mut GroupWorkspace>,
) {
    out.clear();
    out.resize(controls.len(), SegOut::placeholder(state));
    for_each_member(
        out,
        (n_vz, None),
        memo_len,
        share,
        kept,
        |ia, m, seg, memo, track| {
            if need.is_some_and(|n| !n[ia * n_vz + m]) {
                return;
            }
            *seg = ctx.propagate(
                state,
                0,
                n1,
                controls[ia * n_vz + m],
                u_prev,
                false,
                depth,
                PropagateIo {
                    memo: (!memo.is_empty()).then_some(memo),
                    track: Some(track),
                    ..PropagateIo::default()
                },
            );
        },
    );
}

/// Per-thread scratch of [`for_each_member`]: a LOS memo and the terrain bounds of a track.
type Scratch = (Vec<LosMemo>, TerrainTrack);

/// Per-group workspaces kept across the calls of one update's fallback (its passes and
/// batches): each group's LOS memo (`memo_len` entries) and the terrain bounds of its
/// horizontal track. What they hold is exact for that group's track whichever pass filled it
/// (LOS answers are monotone in altitude whatever the depth of the call that found them), so
/// keeping them changes no answer, only the work.
#[derive(Debug, Clone, Default)]
struct GroupWorkspace {
    memo: Vec<LosMemo>,
    memo_len: usize,
    tracks: Vec<TerrainTrack>,
    /// Whether group `g`'s memo and track were cleared since the last reset (a group is
    /// cleared when it is first used: groups never evaluated cost nothing).
    ready: Vec<bool>,
}

/// Clears a group's memo and track on its first use since the reset.
fn ready_group(ready: &mut bool, memo: &mut [LosMemo], track: &mut TerrainTrack) {
    if !*ready {
        memo.fill(LosMemo::default());
        track.clear();
        *ready = true;
    }
}

impl GroupWorkspace {
    /// Forgets everything: `n_groups` groups of `memo_len` memo entries each.
    fn reset(&mut self, n_groups: usize, memo_len: usize) {
        if self.memo.len() < n_groups * memo_len {
            self.memo.resize(n_groups * memo_len, LosMemo::default());
        }
        self.memo_len = memo_len;
        self.tracks.resize_with(n_groups, TerrainTrack::default);
        self.ready.clear();
        self.ready.resize(n_groups, false);
    }

    /// The memos (whole: a caller wanting none, `memo_len` 0, uses none of it; each is cleared
    /// on its group's first use), tracks and first-use flags of the first `n_groups`.
    fn slots(
        &mut self,
        n_groups: usize,
        memo_len: usize,
    ) -> (Vec<&mut [LosMemo]>, &mut [TerrainTrack], &mut [bool]) {
        assert!(
            self.tracks.len() >= n_groups && self.memo.len() >= n_groups * memo_len,
            "group workspace smaller than the call"
        );
        assert!(
            memo_len == 0 || self.memo_len == memo_len,
            "group workspace memo length"
        );
        // A call without a memo (`memo_len` 0) still clears the group's memo on first use.
        let m = self.memo_len;
        let memos = if m == 0 {
            (0..n_groups).map(|_| <&mut [LosMemo]>::default()).collect()
        } else {
            self.memo.chunks_mut(m).take(n_groups).collect()
        };
        (
            memos,
            &mut self.tracks[..n_groups],
            &mut self.ready[..n_groups],
        )
    }

    /// Group `g`'s memo and track.
    fn group(&mut self, g: usize) -> (&mut [LosMemo], &mut TerrainTrack) {
        let m = self.memo_len;
        let (memo, track) = (&mut self.memo[g * m..(g + 1) * m], &mut self.tracks[g]);
        ready_group(&mut self.ready[g], memo, track);
        (memo, track)
    }

    /// `f(group, memo, track)` for each of the first `n_groups` groups, in parallel; the
    /// results in group order.
    fn per_group<T: Send>(
        &mut self,
        n_groups: usize,
        f: impl Fn(usize, &mut [LosMemo], &mut TerrainTrack) -> T + Sync,
    ) -> Vec<T> {
        let memo_len = self.memo_len;
        let (mut memos, tracks, ready) = self.slots(n_groups, memo_len);
        memos
            .par_iter_mut()
            .zip(tracks.par_iter_mut())
            .zip(ready.par_iter_mut())
            .enumerate()
            .map(|(g, ((memo, track), ready))| {
                ready_group(ready, memo, track);
                f(g, memo, track)
            })
            .collect()
    }
}

/// Scores rollout `(a, b)` from its first segment into the evaluation, with the group's LOS memo
/// and terrain track.
type RolloutFn<'f> =
    dyn Fn(usize, usize, &SegOut, &mut RolloutEval, &mut [LosMemo], &mut TerrainTrack) + Sync + 'f;

/// The workspaces shared by the rollouts of one horizontal track.
fn shared<'x>(memo: &'x mut [LosMemo], track: &'x mut TerrainTrack) -> PropagateIo<'x> {
    PropagateIo {
        memo: Some(memo),
        track: Some(track),
        ..PropagateIo::default()
    }
}

/// Group `g`'s memo and track from `ws` when `share` (none for the oracle).
fn group_io(ws: &mut GroupWorkspace, g: usize, share: bool) -> PropagateIo<'_> {
    if share {
        let (memo, track) = ws.group(g);
        shared(memo, track)
    } else {
        PropagateIo::default()
    }
}

/// Records the chosen rollout's states and controls.
fn recorded<'x>(
    states: &'x mut Vec<UavState>,
    controls: &'x mut Vec<(f64, f64)>,
) -> PropagateIo<'x> {
    PropagateIo {
        states: Some(states),
        controls: Some(controls),
        ..PropagateIo::default()
    }
}

/// Runs `eval(group, member, item, memo, track)` for every item of `items` in groups of
/// `group` consecutive items (rollouts that fly one horizontal track): groups in parallel, the
/// members of a group from the last to the first, sharing one LOS memo of `memo_len` entries
/// and one terrain track — cleared for each group, or with `kept` the group's own from the
/// workspace, as earlier calls left them (cleared on its first use) — and cleared for each
/// member when `share` is false (the oracle). Groups that `active` does not mark are not
/// visited. Each item is written by exactly one call, so the results do not depend on
/// scheduling.
fn for_each_member<T: Send>(
    items: &mut [T],
    (group, active): (usize, Option<&[bool]>),
    memo_len: usize,
    share: bool,
    kept: Option<&mut GroupWorkspace>,
    eval: impl Fn(usize, usize, &mut T, &mut [LosMemo], &mut TerrainTrack) + Sync,
) {
    let skip = |gidx: usize| active.is_some_and(|a| !a[gidx]);
    let members = |gidx: usize, chunk: &mut [T], memo: &mut [LosMemo], track: &mut TerrainTrack| {
        for (m, item) in chunk.iter_mut().enumerate().rev() {
            if !share {
                memo.fill(LosMemo::default());
                track.clear();
            }
            eval(gidx, m, item, memo, track);
        }
    };
    match kept {
        Some(ws) => {
            let n_groups = items.len().div_ceil(group);
            let (mut memos, tracks, ready) = ws.slots(n_groups, memo_len);
            items
                .par_chunks_mut(group)
                .zip(memos.par_iter_mut())
                .zip(tracks.par_iter_mut())
                .zip(ready.par_iter_mut())
                .enumerate()
                .for_each(|(gidx, (((chunk, memo), track), ready))| {
                    if !skip(gidx) {
                        ready_group(ready, memo, track);
                        // The group's memo as long as this call asks (none: 0).
                        let len = memo_len.min(memo.len());
                        let memo = &mut memo[..len];
                        members(gidx, chunk, memo, track);
                    }
                });
        }
        None => items.par_chunks_mut(group).enumerate().for_each_init(
            || -> Scratch { (vec![LosMemo::default(); memo_len], TerrainTrack::default()) },
            |(memo, track), (gidx, chunk)| {
                if skip(gidx) {
                    return;
                }
                memo.fill(LosMemo::default());
                track.clear();
                members(gidx, chunk, memo, track);
            },
        ),
    }
}

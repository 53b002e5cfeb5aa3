//! Propagating one rollout segment with sub-step checks and cost accumulation.
//!
//! Under the strict altitude model every step is also checked for the AGL band over the
//! *continuous* path: the step is cut into pieces no longer than one DEM cell, the terrain
//! over each piece (the arc's chord box padded by its sagitta) is bounded by
//! [`Terrain::bounds_along`], and the altitude, linear in time within a step, is compared at
//! the piece's ends with those bounds. A rollout that passes is inside
//! `[h_min + m, h_max − m]` at every point of its predicted path, not only at the checks.

use serde::Serialize;

use super::cost::{CostBreakdown, CostWeights};
use crate::certify::{Certifier, PathPiece};
use crate::kinematics::{AltitudeModel, Integration, UavLimits, UavState, advance_horizontal};
use crate::radar::{DetectionModel, LosMemo, RadarSite};
use crate::terrain::{GridPoint3, Terrain, arc_pad_cells};

/// Why a rollout was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// A checked point left the map.
    OutOfMap,
    /// AGL below `h_min` (strict altitude model).
    AglBelowMin,
    /// AGL above `h_max` (strict altitude model).
    AglAboveMax,
    /// `M ≥ η` at a checked point.
    Detected,
    /// Detection between two checks could not be excluded (continuous certification,
    /// [`crate::certify`]): the sub-step ending at the reported check.
    Uncertified,
}

/// The first violation of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reject {
    /// Reason.
    pub reason: RejectReason,
    /// Control step (1-based) in which it happened.
    pub step: usize,
    /// Sub-step (1..=n_sub; n_sub is the control instant).
    pub substep: usize,
}

/// The vertical part of a candidate control (one per segment).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Vertical {
    /// A constant climb rate [m/s] for the whole segment (the paper).
    Rate(f64),
    /// Terrain following: each step climbs (within `±v_z,max`) towards this height [m] above
    /// the highest terrain within the look-ahead along the step's track.
    Agl(f64),
    /// Follows the reference path's altitude profile, never below the band's floor
    /// (`h_min + agl_margin_m + 2 m` above the terrain bound of the step).
    Path,
    /// The previous update's chosen rollout, shifted by one step: each step's climb rate
    /// from it.
    Replay,
}

/// The horizontal part of a candidate control (one per segment).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Horizontal {
    /// A constant heading rate [rad/s] for the whole segment (the paper).
    Rate(f64),
    /// Pure pursuit of the reference path: each step turns (within `±ω_max`) towards the
    /// path point `pursuit_distance_m` ahead of the closest one.
    Pursuit,
    /// The previous update's chosen rollout, shifted by one step (its last step repeated):
    /// the heading rate of each step from it.
    Replay,
}

impl Horizontal {
    /// The constant rate, or `None` for a law.
    pub fn rate(&self) -> Option<f64> {
        match self {
            Horizontal::Rate(w) => Some(*w),
            _ => None,
        }
    }
}

/// Evaluation of one candidate rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RolloutEval {
    /// First-segment control pair index.
    pub first: usize,
    /// Second-segment control pair index.
    pub second: usize,
    /// Feasible (no violation at any check).
    pub feasible: bool,
    /// First violation, if any.
    pub reject: Option<Reject>,
    /// Cost terms (feasible rollouts; partial up to the rejection otherwise).
    pub cost: CostBreakdown,
    /// Minimum `η − M` over the control instants checked (in a full evaluation: over every
    /// check, instants and between them).
    pub min_margin: f64,
    /// Peak `M/η` over every check (only in full evaluation, for the fallback; after the
    /// counting pass only, a lower bound).
    pub peak_ratio: f64,
    /// Number of violating checks (only in full evaluation).
    pub violations: usize,
    /// Of those, terrain (map or AGL) violations.
    pub terrain_violations: usize,
    /// The fallback stopped evaluating it: it had more detection violations than a terrain-safe
    /// rollout already evaluated, or (no violation counted) its AGL bound falls below `h_min`
    /// while another rollout is proven terrain-safe; either way it cannot be chosen (its counts
    /// are partial).
    pub pruned: bool,
    /// Not evaluated (branch and bound, [`crate::mpc::MpcParams::branch_and_bound`]): a lower
    /// bound of its cost exceeds the chosen rollout's cost, so it cannot be chosen. In a
    /// fallback update: not evaluated exactly, because lower bounds of its peak M/η and cost
    /// (with its exact violation counts) rank it after a rollout that was; its counts and AGL
    /// bound are exact, its peak, margin and cost are those lower bounds.
    pub skipped: bool,
    /// Lower bound of the AGL over the evaluated path [m] (strict; `+∞` under clip; at most
    /// 0 when the path leaves the map, where the terrain is unknown).
    pub min_agl_bound_m: f64,
    /// Climb rate of the first step [m/s] (the command when this rollout is chosen).
    pub first_climb_m_s: f64,
    /// Heading rate of the first step [rad/s] (the command when this rollout is chosen).
    pub first_heading_rate_rad_s: f64,
}

impl RolloutEval {
    /// An empty evaluation.
    pub fn empty() -> Self {
        RolloutEval {
            first: 0,
            second: 0,
            feasible: false,
            reject: None,
            cost: CostBreakdown::default(),
            min_margin: f64::INFINITY,
            peak_ratio: 0.0,
            violations: 0,
            terrain_violations: 0,
            min_agl_bound_m: f64::INFINITY,
            first_climb_m_s: 0.0,
            first_heading_rate_rad_s: 0.0,
            pruned: false,
            skipped: false,
        }
    }

    /// Scores the rollout made of segment `fa` followed by `sb`: summed cost and violation
    /// counts, the lower margin and AGL bound, the higher peak `M/η`. Leaves the indices, the
    /// first step and the verdict alone.
    pub(crate) fn join(&mut self, fa: &SegOut, sb: &SegOut) {
        self.cost = fa.cost.add(&sb.cost);
        self.min_margin = fa.min_margin.min(sb.min_margin);
        self.min_agl_bound_m = fa.min_agl_bound_m.min(sb.min_agl_bound_m);
        self.peak_ratio = fa.peak_ratio.max(sb.peak_ratio);
        self.violations = fa.violations + sb.violations;
        self.terrain_violations = fa.terrain_violations + sb.terrain_violations;
        self.pruned = fa.pruned || sb.pruned;
    }
}

/// Terrain-following law parameters (used under the strict model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainFollowParams {
    /// Lowest terrain-following target [m AGL].
    pub min_agl_m: f64,
    /// Highest terrain-following target [m AGL].
    pub max_agl_m: f64,
    /// Look-ahead of the terrain bound along the step's track [s] (the law climbs before
    /// terrain this far ahead).
    pub lookahead_s: f64,
}

impl Default for TerrainFollowParams {
    fn default() -> Self {
        TerrainFollowParams {
            min_agl_m: 60.0,
            max_agl_m: 200.0,
            lookahead_s: 9.0,
        }
    }
}

/// Terrain bounds along one horizontal track (a segment flown from one pose with one heading
/// rate, continued for the look-ahead), shared by the rollouts that fly it.
#[derive(Debug, Clone, Default)]
pub(crate) struct TerrainTrack {
    /// Heading rate of each step [rad/s].
    omega: Vec<f64>,
    /// Upper bound of `Ẑ` over each piece [m] (the floor's proof).
    hi: Vec<f64>,
    /// Terrain `Ẑ` at each piece's end [m] (the ceiling check).
    z_end: Vec<f64>,
    ready: bool,
    /// Every check of the track (per step, its sub-steps in order), as every rollout of the
    /// track computes it: the same horizontal propagation from the same start, so the same
    /// bits whatever the climb law.
    checks: Vec<CheckPos>,
    checks_ready: bool,
}

/// One check's horizontal pose and terrain on a [`TerrainTrack`].
#[derive(Debug, Clone, Copy)]
struct CheckPos {
    r: f64,
    c: f64,
    psi: f64,
    /// `Ẑ(r, c)` [m].
    z: f64,
    inside: bool,
}

impl TerrainTrack {
    /// Forgets the track (a new group).
    pub fn clear(&mut self) {
        self.ready = false;
        self.checks_ready = false;
    }
}

/// Read-only context of one MPC update, shared by all rollouts.
pub(crate) struct UpdateCtx<'a> {
    pub terrain: &'a Terrain,
    pub det: &'a DetectionModel,
    pub limits: UavLimits,
    pub altitude_model: AltitudeModel,
    pub integration: Integration,
    pub dt: f64,
    pub n_sub: usize,
    /// Radar sites per check: index `(step − 1) · n_sub + (substep − 1)`.
    pub sites: &'a [Vec<RadarSite>],
    /// Radar sites at the update's time (the start of the first piece).
    pub sites_start: &'a [RadarSite],
    /// The first check whose interval starts at or after `uncertain_horizon_s`: from there on
    /// `sites` are the tail's (`MpcParams::uncertain_tail`) and pieces are certified by the far
    /// certifier.
    pub far_check: usize,
    /// The tail's sites at the start of that interval.
    pub sites_far_start: &'a [RadarSite],
    /// The update's time [s] (`τ = 0` of step 1).
    pub t0_s: f64,
    /// Tracking reference `(r, c, h_asl)` per step (index `step − 1`).
    pub refs: &'a [(f64, f64, f64)],
    pub lookahead: (f64, f64),
    pub p0: (f64, f64),
    pub h_ref_agl_m: f64,
    /// The altitude term tracks the reference path's altitude (`refs[..].2`) instead of
    /// `h_ref_agl_m` above the terrain.
    pub track_path_altitude: bool,
    pub weights: CostWeights,
    pub kappa: f64,
    pub eta: f64,
    /// Hard threshold (`hard_fraction · η`).
    pub hard: f64,
    pub stall_radius_m: f64,
    /// Margin inside `[h_min, h_max]` required under `strict` [m].
    pub agl_margin_m: f64,
    /// The ceiling `h_max − margin` rejects a rollout (else it is a cost, `weights.ceiling`).
    pub ceiling_hard: bool,
    /// LOS memo entries per check (the most sites at any check).
    pub memo_stride: usize,
    /// Terrain pieces per step (strict band check), each at most one DEM cell long and at
    /// least `band_check_hz · Δt` of them.
    pub pieces_per_step: usize,
    /// Terrain pieces of the look-ahead.
    pub lookahead_pieces: usize,
    /// Terrain-following parameters.
    /// The reference path (pursuit law) and the arc length closest to the UAV [m].
    pub path: &'a crate::planner::ReferencePath,
    pub s0_m: f64,
    /// Pursuit look-ahead distance [m].
    pub pursuit_distance_m: f64,
    /// `(ω, v_z)` per step of the shifted previous plan (empty: no replay candidate).
    pub replay: &'a [(f64, f64)],
}

/// How far [`UpdateCtx::propagate`] evaluates a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Depth {
    /// Stop at the first violation (the normal search for feasible rollouts).
    FirstViolation,
    /// Every check, counting violations exactly (detection: `M ≥ hard`), but the metric's value
    /// only where it reaches `hard`: `peak_ratio`, `min_margin` and the risk cost are not exact.
    /// The fallback's first pass: enough to rank by terrain safety and detection count. Stops
    /// (`pruned`) as soon as the segment has more detection violations than the value given.
    Count(usize),
    /// Every check, every value exact (the fallback ranking of the rollouts that remain).
    Full,
    /// No radar at all (every metric taken as 0), stopping at the first terrain or map
    /// violation: the cost terms other than the risk are exact and the risk term is its
    /// value at `M = 0`, its minimum — a lower bound of the rollout's cost (the MPC's branch
    /// and bound). A violation here is one the full evaluation finds too.
    Geometry,
    /// No radar, every check (not stopping at violations): the AGL bound of the whole path is
    /// exact, as in a full evaluation (the fallback's terrain-safety pass).
    Terrain,
}

/// Optional outputs and shared workspaces of [`UpdateCtx::propagate`]; none changes an answer.
#[derive(Default)]
pub(crate) struct PropagateIo<'x> {
    /// Receives the state at every control instant.
    pub states: Option<&'x mut Vec<UavState>>,
    /// LOS answers shared between calls that fly the same horizontal track (same start
    /// position and heading, same heading rates): `memo_stride` entries per check, indexed like
    /// `sites`.
    pub memo: Option<&'x mut [LosMemo]>,
    /// The terrain bounds of that horizontal track (strict model), shared likewise.
    pub track: Option<&'x mut TerrainTrack>,
    /// Receives `(ω, v_z)` of every step.
    pub controls: Option<&'x mut Vec<(f64, f64)>>,
    /// Receives every piece between consecutive checks that passed its point check, with the
    /// index of the check that ends it (for [`crate::certify`]).
    pub pieces: Option<&'x mut Vec<(PathPiece, usize)>>,
}

/// Result of propagating one segment.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SegOut {
    pub end: UavState,
    pub reject: Option<Reject>,
    pub cost: CostBreakdown,
    pub min_margin: f64,
    pub peak_ratio: f64,
    pub violations: usize,
    pub terrain_violations: usize,
    /// Lower bound of the AGL over the segment's evaluated path [m].
    pub min_agl_bound_m: f64,
    /// Climb rate of the first / last step [m/s].
    pub first_vz: f64,
    pub last_vz: f64,
    /// Heading rate of the first / last step [rad/s].
    pub first_omega: f64,
    pub last_omega: f64,
    /// Stopped by a [`Depth::Count`] cutoff.
    pub pruned: bool,
}

impl SegOut {
    /// A placeholder (workspace initialisation) at `start`.
    pub fn placeholder(start: &UavState) -> SegOut {
        SegOut {
            end: *start,
            reject: None,
            cost: CostBreakdown::default(),
            min_margin: f64::INFINITY,
            peak_ratio: 0.0,
            violations: 0,
            terrain_violations: 0,
            min_agl_bound_m: f64::INFINITY,
            first_vz: 0.0,
            last_vz: 0.0,
            first_omega: 0.0,
            last_omega: 0.0,
            pruned: false,
        }
    }
}

impl UpdateCtx<'_> {
    /// Certifies `pieces` (from [`PropagateIo::pieces`]) in parallel; the first that fails, in
    /// path order, as a [`RejectReason::Uncertified`] rejection. With `far`, the pieces of the
    /// intervals from `far_check` on (starting at or after `uncertain_horizon_s`) are certified
    /// by it, against the tail's sites those intervals hold.
    pub fn certify_pieces(
        &self,
        cert: &Certifier,
        far: Option<&Certifier>,
        pieces: &[(PathPiece, usize)],
    ) -> Option<Reject> {
        use rayon::prelude::*;
        let ok: Vec<bool> = pieces
            .par_iter()
            .map(|(piece, check)| {
                let before = if far.is_some() && *check == self.far_check {
                    self.sites_far_start
                } else if *check == 0 {
                    self.sites_start
                } else {
                    &self.sites[check - 1][..]
                };
                let by = match far {
                    Some(f) if *check >= self.far_check => f,
                    _ => cert,
                };
                by.certify_piece(piece, before, &self.sites[*check]).is_ok()
            })
            .collect();
        let k = ok.iter().position(|&o| !o)?;
        let check = pieces[k].1;
        Some(Reject {
            reason: RejectReason::Uncertified,
            step: check / self.n_sub + 1,
            substep: check % self.n_sub + 1,
        })
    }

    fn strict(&self) -> bool {
        self.altitude_model == AltitudeModel::Strict
    }

    /// The heading rate of the pursuit law at pose `st` in step `step` (1-based, global).
    fn pursuit_rate(&self, st: &UavState, step: usize) -> f64 {
        let step_m = self.limits.speed_mps * self.dt;
        let sq = self.path.closest_s(
            st.r,
            st.c,
            self.s0_m - 1000.0,
            self.s0_m + (step as f64 + 1.0) * step_m,
        );
        let (tr, tc, _) = self.path.at(sq + self.pursuit_distance_m);
        let want = (tr - st.r).atan2(tc - st.c);
        let err = crate::kinematics::wrap_angle(want - st.psi_rad);
        // Turn so that the heading error is taken out within the step.
        (err / self.dt).clamp(-self.limits.omega_max_rad_s, self.limits.omega_max_rad_s)
    }

    /// The pose and terrain of the check `tau` [s] into a step from `st` at heading rate
    /// `omega` (`speed_px` in cells per second).
    #[inline]
    fn check_pos(&self, st: &UavState, omega: f64, speed_px: f64, tau: f64) -> CheckPos {
        let (r, c, psi) = advance_horizontal(st, omega, speed_px, tau, self.integration);
        CheckPos {
            r,
            c,
            psi,
            z: self.terrain.elevation(r, c),
            inside: self.terrain.contains(r, c),
        }
    }

    /// Fills `track.checks` with every check of `n_steps` steps of the horizontal law `h`
    /// from `start` (steps `first_step+1 ..`), as [`UpdateCtx::propagate`] computes them (the
    /// pursuit law's rates from `track`, filled first).
    fn fill_checks(
        &self,
        start: &UavState,
        h: Horizontal,
        first_step: usize,
        n_steps: usize,
        track: &mut TerrainTrack,
    ) {
        let speed_px = self.limits.speed_mps / self.terrain.cell_size_m();
        track.checks.clear();
        let mut st = *start;
        for k in 0..n_steps {
            let step = first_step + k + 1;
            let omega = match h {
                Horizontal::Rate(w) => w,
                Horizontal::Replay => self.replay[step - 1].0,
                Horizontal::Pursuit => track.omega[k],
            };
            for sub in 1..=self.n_sub {
                let tau = self.dt * sub as f64 / self.n_sub as f64;
                let pos = self.check_pos(&st, omega, speed_px, tau);
                track.checks.push(pos);
                if sub == self.n_sub {
                    st = UavState {
                        r: pos.r,
                        c: pos.c,
                        psi_rad: pos.psi,
                        h_asl_m: st.h_asl_m,
                    };
                }
            }
        }
        track.checks_ready = true;
    }

    /// Fills `track` with the heading rate of every step of `n_steps` steps of the horizontal
    /// law `h` from `start` (steps `first_step+1 ..`) and the terrain bounds of every piece,
    /// plus the look-ahead pieces (flown on at the last step's rate).
    fn fill_track(
        &self,
        start: &UavState,
        h: Horizontal,
        first_step: usize,
        n_steps: usize,
        track: &mut TerrainTrack,
    ) {
        let speed_px = self.limits.speed_mps / self.terrain.cell_size_m();
        let n_tp = self.pieces_per_step;
        let dtau = self.dt / n_tp as f64;
        track.hi.clear();
        track.omega.clear();
        track.z_end.clear();
        let mut st = *start;
        let mut omega = 0.0;
        let total = n_steps * n_tp + self.lookahead_pieces;
        let mut q = 0;
        while q < total {
            let k = q / n_tp;
            if q % n_tp == 0 && k < n_steps {
                omega = match h {
                    Horizontal::Rate(w) => w,
                    Horizontal::Pursuit => self.pursuit_rate(&st, first_step + k + 1),
                    Horizontal::Replay => self.replay[first_step + k].0,
                };
                track.omega.push(omega);
            }
            let radius = if omega.abs() < 1e-9 {
                f64::INFINITY
            } else {
                speed_px / omega.abs()
            };
            let pad = arc_pad_cells(speed_px * dtau, radius);
            // The pieces of one step at one rate, from the step's start pose.
            let step_start = st;
            let pieces = (n_tp).min(total - q);
            let mut prev = (st.r, st.c);
            for p in 1..=pieces {
                let (r, c, psi) = advance_horizontal(
                    &step_start,
                    omega,
                    speed_px,
                    dtau * p as f64,
                    self.integration,
                );
                track
                    .hi
                    .push(self.terrain.max_on_segment(prev.0, prev.1, r, c, pad));
                track.z_end.push(self.terrain.elevation(r, c));
                prev = (r, c);
                st = UavState {
                    r,
                    c,
                    psi_rad: psi,
                    h_asl_m: st.h_asl_m,
                };
            }
            q += pieces;
        }
        track.ready = true;
    }

    /// A lower bound of the detection violations of every rollout that flies the horizontal
    /// law `h` for `n_steps` steps from `start` (steps `first_step+1 ..`), whatever its climb
    /// law: under `clip` (0 under `strict`) the checks inside the map where a radar whose
    /// metric reaches the hard limit sees the band's floor `Ẑ + h_min`. Every rollout of the
    /// track is at that check at the same position and heading (the same bits: the horizontal
    /// propagation does not depend on altitude) and at or above the floor (its altitude is
    /// `Ẑ + agl` with `agl ≥ h_min`, and rounding is monotone), the metric does not depend on
    /// altitude and the sampled LOS is monotone in it, so the radar sees it too and the check
    /// counts. The answers go to `memo` (a floor found visible answers every rollout of the
    /// track for that radar); `track` as in [`UpdateCtx::propagate`]. The count stops once it
    /// exceeds `cap` (`usize::MAX`: every check): still a lower bound.
    #[allow(clippy::too_many_arguments)]
    pub fn floor_detections(
        &self,
        start: &UavState,
        first_step: usize,
        n_steps: usize,
        h: Horizontal,
        memo: &mut [LosMemo],
        track: &mut TerrainTrack,
        cap: usize,
    ) -> usize {
        if self.strict() {
            return 0;
        }
        if h == Horizontal::Pursuit && !track.ready {
            self.fill_track(start, h, first_step, n_steps, track);
        }
        if !track.checks_ready {
            self.fill_checks(start, h, first_step, n_steps, track);
        }
        let mut count = 0;
        for (q, pos) in track.checks.iter().enumerate() {
            if !pos.inside {
                // Out of the map: a terrain violation, not a detection.
                continue;
            }
            {
                let check = first_step * self.n_sub + q;
                let (r, c, psi) = (pos.r, pos.c, pos.psi);
                let floor = GridPoint3 {
                    r,
                    c,
                    h_asl_m: pos.z + self.limits.h_min_agl_m,
                };
                let mm = if memo.is_empty() {
                    &mut [][..]
                } else {
                    &mut memo[check * self.memo_stride..(check + 1) * self.memo_stride]
                };
                let m = self.det.max_metric_of_largest(
                    self.terrain,
                    floor,
                    Some(psi),
                    &self.sites[check],
                    mm,
                    self.hard,
                    // The largest radar only: a floor it cannot see is seldom seen by another,
                    // and proving that would cost a LOS walk per radar.
                    1,
                );
                count += (m >= self.hard) as usize;
                if count > cap {
                    break;
                }
            }
        }
        count
    }

    /// The second segment after the first segment `fa`: steps `n1+1 ..= n1+n2` of `u` from
    /// where `fa` ended, with `fa`'s last control as the previous one and the terminal cost.
    pub fn propagate_after(
        &self,
        fa: &SegOut,
        (n1, n2): (usize, usize),
        u: (Horizontal, Vertical),
        depth: Depth,
        io: PropagateIo,
    ) -> SegOut {
        self.propagate(
            &fa.end,
            n1,
            n2,
            u,
            (fa.last_omega, fa.last_vz),
            true,
            depth,
            io,
        )
    }

    /// Propagates `n_steps` steps of control `u` from `start` (steps `first_step+1 ..`),
    /// with `u_prev` the (heading rate, climb rate) before the segment, as deep as `depth` says
    /// ([`Depth`]). `io` holds the optional outputs and shared workspaces ([`PropagateIo`]).
    #[allow(clippy::too_many_arguments)]
    pub fn propagate(
        &self,
        start: &UavState,
        first_step: usize,
        n_steps: usize,
        u: (Horizontal, Vertical),
        u_prev: (f64, f64),
        terminal: bool,
        depth: Depth,
        io: PropagateIo,
    ) -> SegOut {
        let full = !matches!(depth, Depth::FirstViolation | Depth::Geometry);
        let radar = !matches!(depth, Depth::Geometry | Depth::Terrain);
        let PropagateIo {
            mut states,
            mut memo,
            track,
            mut controls,
            mut pieces,
        } = io;
        let s = self.terrain.cell_size_m();
        let speed_px = self.limits.speed_mps / s;
        let w = &self.weights;
        let mut out = SegOut::placeholder(start);
        let strict = self.strict();
        let mut local = TerrainTrack::default();
        let need_track = strict || !matches!(u.1, Vertical::Rate(_)) || u.0 == Horizontal::Pursuit;
        // A shared track also keeps the checks' poses and terrain for the rollouts after
        // this one.
        let shared_track = track.is_some();
        let t = track.unwrap_or(&mut local);
        if need_track && !t.ready {
            self.fill_track(start, u.0, first_step, n_steps, t);
        }
        if shared_track && !t.checks_ready {
            self.fill_checks(start, u.0, first_step, n_steps, t);
        }
        let t = &*t;
        let track: Option<&TerrainTrack> = need_track.then_some(t);
        let cached: Option<&[CheckPos]> = shared_track.then_some(&t.checks[..]);
        let band = if strict { track } else { None };
        let vz_max = self.limits.vz_max_mps;
        let (h_lo, h_hi) = (
            self.limits.h_min_agl_m + self.agl_margin_m,
            self.limits.h_max_agl_m - self.agl_margin_m,
        );
        let mut st = *start;
        // The highest metric of this call so far (its `peak_ratio` times η, exactly).
        let mut peak_m = 0.0_f64;
        for k in 0..n_steps {
            let step = first_step + k + 1;
            let omega = match (u.0, track) {
                (Horizontal::Rate(w), _) => w,
                (Horizontal::Replay, _) => self.replay[step - 1].0,
                (Horizontal::Pursuit, Some(t)) => t.omega[k],
                (Horizontal::Pursuit, None) => unreachable!("pursuit always has a track"),
            };
            // The step's climb rate.
            let vz = match u.1 {
                Vertical::Rate(v) => v,
                Vertical::Replay => self.replay[step - 1].1,
                law => {
                    let t = track.expect("terrain-following laws have a track");
                    let q0 = k * self.pieces_per_step;
                    let highest = |n: usize| {
                        t.hi[q0..q0 + n]
                            .iter()
                            .fold(f64::NEG_INFINITY, |m, &h| m.max(h))
                    };
                    let target = match law {
                        Vertical::Agl(a) => highest(self.lookahead_pieces.max(1)) + a,
                        // The path's altitude, but never below the band's floor (with its
                        // margin and 2 m) over this step.
                        _ => self.refs[step - 1]
                            .2
                            .max(highest(self.pieces_per_step) + h_lo + 2.0),
                    };
                    ((target - st.h_asl_m) / self.dt).clamp(-vz_max, vz_max)
                }
            };
            if k == 0 {
                out.first_vz = vz;
                out.first_omega = omega;
            }
            out.last_omega = omega;
            out.last_vz = vz;
            let violation_at = |out: &mut SegOut, reason: RejectReason, sub: usize| {
                out.violations += 1;
                if !matches!(reason, RejectReason::Detected | RejectReason::Uncertified) {
                    out.terrain_violations += 1;
                }
                if out.reject.is_none() {
                    out.reject = Some(Reject {
                        reason,
                        step,
                        substep: sub,
                    });
                }
            };
            // Strict: the AGL band over the continuous path of this step.
            if let Some(t) = band {
                let n_tp = self.pieces_per_step;
                for q in 0..n_tp {
                    let hi = t.hi[k * n_tp + q];
                    let ha = st.h_asl_m + vz * self.dt * q as f64 / n_tp as f64;
                    let hb = st.h_asl_m + vz * self.dt * (q + 1) as f64 / n_tp as f64;
                    let agl_lo = ha.min(hb) - hi;
                    // The ceiling (a stay-low limit, not a safety one) is checked at the
                    // piece ends, the plant's sample instants when `band_check_hz` matches.
                    let agl_hi = hb - t.z_end[k * n_tp + q];
                    out.min_agl_bound_m = out.min_agl_bound_m.min(agl_lo);
                    let reason = if agl_lo < h_lo {
                        Some(RejectReason::AglBelowMin)
                    } else if agl_hi > h_hi {
                        if self.ceiling_hard {
                            Some(RejectReason::AglAboveMax)
                        } else {
                            out.cost.altitude += w.ceiling * (agl_hi - h_hi).powi(2) / n_tp as f64;
                            None
                        }
                    } else {
                        None
                    };
                    if let Some(reason) = reason {
                        let sub = ((q + 1) * self.n_sub).div_ceil(n_tp).max(1);
                        violation_at(&mut out, reason, sub);
                        if !full {
                            return out;
                        }
                    }
                }
            }
            let mut agl_end = 0.0;
            let mut metric_end = 0.0;
            // Under `clip` the altitude is clipped sub-step by sub-step, as the plant does.
            let mut h_seq = st.h_asl_m;
            let mut h_prev = st.h_asl_m;
            for sub in 1..=self.n_sub {
                let tau = self.dt * sub as f64 / self.n_sub as f64;
                let CheckPos {
                    r,
                    c,
                    psi,
                    z,
                    inside,
                } = match cached {
                    Some(checks) => checks[k * self.n_sub + sub - 1],
                    None => self.check_pos(&st, omega, speed_px, tau),
                };
                let mut violation = None;
                if !inside {
                    violation = Some(RejectReason::OutOfMap);
                    // Off the map the terrain is unknown: it may reach the aircraft, so the
                    // bound is at most 0 m there. A rollout that leaves the map is never
                    // terrain-safe (under either model); the fallback ranks it after every
                    // rollout that stays on the map above the terrain, before any that does
                    // not (leaving the map is as bad as touching the ground, no worse).
                    out.min_agl_bound_m = out.min_agl_bound_m.min(0.0);
                }
                let (h, agl) = match self.altitude_model {
                    AltitudeModel::Clip => {
                        let agl = (h_seq + vz * self.dt / self.n_sub as f64 - z)
                            .clamp(self.limits.h_min_agl_m, self.limits.h_max_agl_m);
                        h_seq = z + agl;
                        (z + agl, agl)
                    }
                    // The band was checked over the pieces above.
                    AltitudeModel::Strict => {
                        let raw = st.h_asl_m + vz * tau;
                        (raw, raw - z)
                    }
                };
                let check = (step - 1) * self.n_sub + (sub - 1);
                let sites = &self.sites[check];
                let p = GridPoint3 { r, c, h_asl_m: h };
                let instant = sub == self.n_sub;
                let stride = self.memo_stride;
                let mut mm = memo.as_deref_mut().filter(|_| radar).map(|m| {
                    if check > 0 {
                        // A radar's ray not yet probed at this check first tests the sample
                        // that blocked its ray at the check before (the masking ridge seldom
                        // moves far between checks; any probe gives the same answer).
                        let (before, here) = m.split_at_mut(check * stride);
                        let prev = &before[(check - 1) * stride..];
                        for (e, q) in here[..stride].iter_mut().zip(prev) {
                            if e.probe == 0 {
                                e.probe = q.probe;
                            }
                        }
                    }
                    &mut m[check * stride..(check + 1) * stride]
                });
                if !radar {
                    // Geometry: no radar check (the metric's minimum, 0).
                } else if full || instant {
                    // Between instants only a metric that is a violation (≥ hard) or a new
                    // peak matters: below both, its exact value is not needed.
                    let floor = match depth {
                        Depth::Count(_) => self.hard,
                        _ if instant => 0.0,
                        _ => self.hard.min(peak_m),
                    };
                    let m = self.det.max_metric_from(
                        self.terrain,
                        p,
                        Some(psi),
                        sites,
                        mm.as_deref_mut().unwrap_or(&mut []),
                        floor,
                    );
                    if m >= floor {
                        peak_m = peak_m.max(m);
                        out.peak_ratio = out.peak_ratio.max(m / self.eta);
                        // Exact here (every value at or above the floor is): the margin
                        // covers every check, not only the control instants.
                        if depth == Depth::Full {
                            out.min_margin = out.min_margin.min(self.eta - m);
                        }
                        if violation.is_none() && m >= self.hard {
                            violation = Some(RejectReason::Detected);
                        }
                    }
                    if instant {
                        metric_end = m;
                    }
                } else if violation.is_none()
                    && match mm {
                        // The hard threshold at every check, not only at the instants.
                        Some(m) => {
                            self.det
                                .reaches_memo(self.terrain, p, Some(psi), sites, m, self.hard)
                        }
                        None => self.det.reaches_memo(
                            self.terrain,
                            p,
                            Some(psi),
                            sites,
                            &mut [],
                            self.hard,
                        ),
                    }
                {
                    violation = Some(RejectReason::Detected);
                }
                if violation.is_none()
                    && let Some(v) = pieces.as_deref_mut()
                {
                    let piece = PathPiece {
                        origin: st,
                        omega_rad_s: omega,
                        tau0_s: self.dt * (sub - 1) as f64 / self.n_sub as f64,
                        tau1_s: tau,
                        h0_asl_m: h_prev,
                        h1_asl_m: h,
                        t_origin_s: self.t0_s + (step - 1) as f64 * self.dt,
                    };
                    v.push((piece, check));
                }
                h_prev = h;
                if let Some(reason) = violation {
                    violation_at(&mut out, reason, sub);
                    if !full {
                        return out;
                    }
                    if let Depth::Count(cut) = depth
                        && out.violations - out.terrain_violations > cut
                    {
                        out.pruned = true;
                        return out;
                    }
                }
                if instant {
                    st = UavState {
                        r,
                        c,
                        psi_rad: psi,
                        h_asl_m: h,
                    };
                    agl_end = agl;
                }
            }
            // Cost at the control instant.
            let (rr, rc, rh) = self.refs[step - 1];
            let d2 = ((st.r - rr).powi(2) + (st.c - rc).powi(2)) * s * s;
            out.cost.tracking += w.tracking * d2;
            out.cost.altitude += if self.track_path_altitude {
                w.altitude * (st.h_asl_m - rh).powi(2)
            } else {
                w.altitude * (agl_end - self.h_ref_agl_m).powi(2)
            };
            out.cost.smoothing += w.omega * omega * omega + w.climb * vz * vz;
            if k == 0 {
                out.cost.smoothing += w.delta_omega * (omega - u_prev.0).powi(2)
                    + w.delta_climb * (vz - u_prev.1).powi(2);
            }
            let margin = self.eta - metric_end;
            out.min_margin = out.min_margin.min(margin);
            out.cost.risk += w.risk * (-(margin.max(0.0)) / self.kappa).exp();
            if let Some(v) = states.as_deref_mut() {
                v.push(st);
            }
            if let Some(v) = controls.as_deref_mut() {
                v.push((omega, vz));
            }
        }
        if terminal {
            let (lr, lc) = self.lookahead;
            out.cost.terminal += w.terminal * ((st.r - lr).powi(2) + (st.c - lc).powi(2)) * s * s;
            let moved = ((st.r - self.p0.0).powi(2) + (st.c - self.p0.1).powi(2)).sqrt() * s;
            if moved < self.stall_radius_m {
                out.cost.terminal += w.stall;
            }
        }
        out.end = st;
        out
    }
}

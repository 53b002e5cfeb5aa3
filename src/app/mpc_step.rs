//! `mpc-step`: one MPC update from a given state, with every rollout's verdict — from a state
//! typed on the command line or a row of a saved trajectory, against a planned or a saved
//! reference, optionally after replaying the updates that preceded it (tracker, stall detector
//! and replay candidate as they were in flight).

use rayon::prelude::*;
use serde::Serialize;

use super::AppError;
use crate::geo::{GridPoint, wrap_angle};
use crate::kinematics::{AltitudeModel, UavState};
use crate::mpc::{
    Control, CostBreakdown, Horizontal, Mpc, MpcMode, MpcParams, RejectReason, Vertical,
};
use crate::planner::ReferencePath;
use crate::radar::{Forecast, RadarTrack, RadarTrajectory, TrackForecast};
use crate::report::TrajectoryRow;
use crate::sim::{Scenario, plan_from, radar_truth, tracks_at};

/// One earlier update to replay before the inspected one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryUpdate {
    /// Its time [s].
    pub time_s: f64,
    /// The state it started from.
    pub state: UavState,
    /// The control applied before it.
    pub prev_control: Control,
}

/// The update to inspect.
#[derive(Debug, Clone)]
pub struct MpcStepRequest {
    /// Time [s].
    pub time_s: f64,
    /// State.
    pub state: UavState,
    /// The control applied before this update.
    pub prev_control: Control,
    /// Radar realization (0 = the nominal patrols).
    pub seed: u64,
    /// The reference to track; `None`: Risk-A* from this state at this time.
    pub reference: Option<ReferencePath>,
    /// Earlier updates replayed first, oldest first (each against the same reference).
    pub history: Vec<HistoryUpdate>,
}

/// Radar tracks at `t_s`: the nominal patrols (seed 0) or the realization `seed`.
pub fn nominal_or_realized_tracks(sc: &Scenario, seed: u64, t_s: f64) -> Vec<RadarTrack> {
    let truth: Vec<RadarTrajectory> = if seed == 0 {
        sc.radars
            .iter()
            .map(|r| RadarTrajectory::nominal(&r.path, r.speed_mps, r.start_offset_m))
            .collect()
    } else {
        radar_truth(sc, seed)
    };
    tracks_at(sc, &truth, t_s)
}

fn state_of(row: &TrajectoryRow) -> UavState {
    UavState {
        r: row.row,
        c: row.col,
        psi_rad: row.heading_rad,
        h_asl_m: row.h_asl_m,
    }
}

fn control_of(row: &TrajectoryRow) -> Control {
    Control {
        heading_rate_rad_s: row.heading_rate_rad_s,
        climb_rate_m_s: row.climb_rate_m_s,
    }
}

/// The update at trajectory row `row` (0-based data row): its time, state and previous control
/// exactly as written, and up to `history` earlier updates (`None`: all since the first row),
/// taken every `Δt · sample_hz` rows back — the instants at which `simulate` ran the MPC when
/// `row` is one of them. Seed 0 and no reference: set them on the result.
pub fn request_from_trajectory(
    sc: &Scenario,
    rows: &[TrajectoryRow],
    row: usize,
    history: Option<usize>,
) -> Result<MpcStepRequest, AppError> {
    let Some(r) = rows.get(row) else {
        return Err(AppError::Argument {
            field: "--row",
            message: format!("{row}: the trajectory has {} data rows", rows.len()),
        });
    };
    let per_update = (sc.mpc.dt_s * sc.sim.sample_hz).round() as usize;
    let available = row / per_update.max(1);
    let n = history.unwrap_or(available);
    if n > available {
        return Err(AppError::Argument {
            field: "--history",
            message: format!(
                "{n}: row {row} has only {available} earlier updates ({per_update} rows per update)"
            ),
        });
    }
    let history = (1..=n)
        .rev()
        .map(|j| {
            let h = &rows[row - j * per_update];
            HistoryUpdate {
                time_s: h.t_s,
                state: state_of(h),
                prev_control: control_of(h),
            }
        })
        .collect();
    Ok(MpcStepRequest {
        time_s: r.t_s,
        state: state_of(r),
        prev_control: control_of(r),
        seed: 0,
        reference: None,
        history,
    })
}

/// A state in the report.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StepState {
    /// Grid row [cells].
    pub row: f64,
    /// Grid column [cells].
    pub col: f64,
    /// Heading [rad, grid convention].
    pub heading_rad: f64,
    /// Altitude [m ASL].
    pub h_asl_m: f64,
}

/// One radar as the MPC predicted it.
#[derive(Debug, Clone, Serialize)]
pub struct PredictedRadar {
    /// Radar id.
    pub id: String,
    /// Grid row.
    pub row: f64,
    /// Grid column.
    pub col: f64,
    /// Map x [m].
    pub x_m: f64,
    /// Map y [m].
    pub y_m: f64,
    /// Antenna altitude [m ASL].
    pub antenna_asl_m: f64,
}

/// The radars predicted at one control instant.
#[derive(Debug, Clone, Serialize)]
pub struct PredictedRadars {
    /// Step (1-based).
    pub step: usize,
    /// Its time [s].
    pub time_s: f64,
    /// Radars.
    pub radars: Vec<PredictedRadar>,
}

/// One segment's control laws.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SegmentLaws {
    /// Horizontal law.
    pub horizontal: Horizontal,
    /// Vertical law.
    pub vertical: Vertical,
}

/// A rollout's first step.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FirstStep {
    /// Heading rate [rad/s].
    pub heading_rate_rad_s: f64,
    /// Climb rate [m/s].
    pub climb_rate_m_s: f64,
}

/// One rollout's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct RolloutReport {
    /// Candidate index.
    pub index: usize,
    /// First segment.
    pub segment1: SegmentLaws,
    /// Second segment.
    pub segment2: SegmentLaws,
    /// The command it would give.
    pub first_step: FirstStep,
    /// Feasible.
    pub feasible: bool,
    /// Why not.
    pub reject_reason: Option<RejectReason>,
    /// Control step of the first violation.
    pub reject_step: Option<usize>,
    /// Sub-step of the first violation.
    pub reject_substep: Option<usize>,
    /// Total cost (feasible only).
    pub cost: Option<f64>,
    /// Cost terms (feasible only).
    pub cost_terms: Option<CostBreakdown>,
    /// Minimum margin over the control instants.
    pub min_margin: Option<f64>,
}

/// `mpc-step`'s JSON.
#[derive(Debug, Clone, Serialize)]
pub struct MpcStepReport {
    /// Scenario name.
    pub scenario: String,
    /// Altitude model.
    pub altitude_model: AltitudeModel,
    /// Time [s].
    pub time_s: f64,
    /// State.
    pub state: StepState,
    /// Threshold η.
    pub eta: f64,
    /// Where the reference came from: `planned` (Risk-A* from this state) or `given`.
    pub reference: &'static str,
    /// Earlier updates replayed before this one.
    pub history_updates: usize,
    /// The command.
    pub control: Control,
    /// From a feasible rollout.
    pub feasible: bool,
    /// MPC mode (normal / stall / fallback).
    pub mode: MpcMode,
    /// Why (fallback).
    pub reason: Option<String>,
    /// Candidates evaluated.
    pub candidate_count: usize,
    /// Feasible candidates.
    pub feasible_count: usize,
    /// Cost of the chosen rollout.
    pub best_cost: f64,
    /// Its minimum margin.
    pub min_margin: f64,
    /// Solve time [ms].
    pub solve_ms: f64,
    /// Whether the chosen rollout's floor is proven.
    pub terrain_safe: bool,
    /// Lower bound of its height above terrain [m].
    pub min_agl_bound_m: f64,
    /// Whether it replays the previous plan.
    pub replayed_previous_plan: bool,
    /// Cheaper rollouts, feasible at their checks, that were not certified detection-free
    /// between them (continuous check) and so not chosen.
    pub uncertified_count: usize,
    /// Predicted states at the control instants.
    pub predicted_states: Vec<UavState>,
    /// Predicted radars at the control instants.
    pub predicted_radars: Vec<PredictedRadars>,
    /// Every rollout.
    pub rollouts: Vec<RolloutReport>,
}

impl MpcStepReport {
    /// One line: the command and the verdict counts.
    pub fn line(&self) -> String {
        format!(
            "command ({:?} altitude model): heading rate {:.4} rad/s, climb {:.2} m/s | feasible {}/{} | min margin {:.1} | {:.1} ms | mode {:?}",
            self.altitude_model,
            self.control.heading_rate_rad_s,
            self.control.climb_rate_m_s,
            self.feasible_count,
            self.candidate_count,
            self.min_margin,
            self.solve_ms,
            self.mode
        )
    }
}

fn check_state(sc: &Scenario, field: &'static str, s: &UavState) -> Result<(), AppError> {
    if ![s.r, s.c, s.psi_rad, s.h_asl_m]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(AppError::Argument {
            field,
            message: format!("state {s:?} must be finite"),
        });
    }
    if !(-1000.0..=30_000.0).contains(&s.h_asl_m) {
        return Err(AppError::Argument {
            field,
            message: format!(
                "altitude {} m ASL is outside [-1000, 30000] m",
                crate::config::show(s.h_asl_m)
            ),
        });
    }
    if !sc.terrain.contains(s.r, s.c) {
        return Err(AppError::Argument {
            field,
            message: format!(
                "position (r={}, c={}) is outside the map ({} x {} cells)",
                s.r,
                s.c,
                sc.terrain.rows(),
                sc.terrain.cols()
            ),
        });
    }
    Ok(())
}

/// Runs the history, then the inspected update, and reports every rollout.
pub fn mpc_step(sc: &Scenario, req: &MpcStepRequest) -> Result<MpcStepReport, AppError> {
    let mut state = req.state;
    state.psi_rad = wrap_angle(state.psi_rad);
    check_state(sc, "--state", &state)?;
    for h in &req.history {
        check_state(sc, "--history", &h.state)?;
    }
    if !req.time_s.is_finite() {
        return Err(AppError::Argument {
            field: "--time",
            message: format!("{} must be finite", req.time_s),
        });
    }
    let tracks = nominal_or_realized_tracks(sc, req.seed, req.time_s);
    let planned;
    let (reference, source) = match &req.reference {
        Some(r) => (r, "given"),
        None => {
            planned = plan_from(sc, &tracks, state, req.time_s)?.path;
            (&planned, "planned")
        }
    };
    // The report lists every rollout's values: evaluate them all (no branch and bound), and
    // exactly in a fallback.
    let mut mpc = Mpc::new(MpcParams {
        branch_and_bound: false,
        ..sc.mpc
    });
    mpc.set_exhaustive_fallback(true);
    let mut run = |t: f64, st: UavState, prev: Control, tracks: &[RadarTrack]| {
        let fc = TrackForecast::new(&sc.terrain, tracks);
        mpc.update(&sc.mpc_input(st, t, prev, reference, &fc))
    };
    for h in &req.history {
        let tr = nominal_or_realized_tracks(sc, req.seed, h.time_s);
        run(h.time_s, h.state, h.prev_control, &tr);
    }
    let out = run(req.time_s, state, req.prev_control, &tracks);
    let g = sc.terrain.geometry();
    // The radars' predicted positions, one per track (the MPC's own sites are seven per
    // uncertain radar: the cover of its uncertainty disc).
    let forecast = TrackForecast::new(&sc.terrain, &tracks);
    let mut sites = Vec::new();
    let predicted_radars = (1..=sc.mpc.n1 + sc.mpc.n2)
        .map(|j| {
            let t = req.time_s + j as f64 * sc.mpc.dt_s;
            forecast.sites_at(t, &mut sites);
            PredictedRadars {
                step: j,
                time_s: t,
                radars: sites
                    .iter()
                    .zip(&sc.radars)
                    .map(|(s, spec)| {
                        let m = g.to_map(GridPoint { r: s.r, c: s.c });
                        PredictedRadar {
                            id: spec.id.clone(),
                            row: s.r,
                            col: s.c,
                            x_m: m.x_m,
                            y_m: m.y_m,
                            antenna_asl_m: s.antenna_asl_m,
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    let controls = mpc.last_controls();
    let laws = |k: usize| SegmentLaws {
        horizontal: controls[k].0,
        vertical: controls[k].1,
    };
    let rollouts = mpc
        .last_rollouts()
        .par_iter()
        .enumerate()
        .map(|(i, e)| RolloutReport {
            index: i,
            segment1: laws(e.first),
            segment2: laws(e.second),
            first_step: FirstStep {
                heading_rate_rad_s: e.first_heading_rate_rad_s,
                climb_rate_m_s: e.first_climb_m_s,
            },
            feasible: e.feasible,
            reject_reason: e.reject.map(|r| r.reason),
            reject_step: e.reject.map(|r| r.step),
            reject_substep: e.reject.map(|r| r.substep),
            cost: e.feasible.then(|| e.cost.total()),
            cost_terms: e.feasible.then_some(e.cost),
            min_margin: e.min_margin.is_finite().then_some(e.min_margin),
        })
        .collect();
    Ok(MpcStepReport {
        scenario: sc.name.clone(),
        altitude_model: sc.sim.altitude_model,
        time_s: req.time_s,
        state: StepState {
            row: state.r,
            col: state.c,
            heading_rad: state.psi_rad,
            h_asl_m: state.h_asl_m,
        },
        eta: sc.detection.eta(),
        reference: source,
        history_updates: req.history.len(),
        control: out.control,
        feasible: out.feasible,
        mode: out.status.mode,
        reason: out.status.reason.clone(),
        candidate_count: out.status.candidates,
        feasible_count: out.status.feasible_count,
        best_cost: out.status.best_cost,
        min_margin: out.status.min_margin,
        solve_ms: out.status.solve_time_s * 1e3,
        terrain_safe: out.status.terrain_safe,
        min_agl_bound_m: out.status.min_agl_bound_m,
        replayed_previous_plan: mpc.last_replayed(),
        uncertified_count: out.status.uncertified,
        predicted_states: out.predicted,
        predicted_radars,
        rollouts,
    })
}

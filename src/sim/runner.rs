//! One closed-loop trial: plan, then MPC every Δt against the plant, then evaluate.

use serde::Serialize;

use super::dstar::{DStarReplanner, baseline_grid};
use super::intel::{IntelConstraint, IntelFeed};
use super::methods::{Method, ReferenceError, pure_pursuit, reference_for};
use super::{EvalSeries, Evaluator, OnInfeasible, Plant, Sample, Scenario, TrialMetrics};
use crate::geo::MapPoint;
use crate::kinematics::AltitudeModel;
use crate::mpc::{Control, Mpc, MpcMode};
use crate::planner::{PlanError, PlanOutcome, ReferencePath, plan_risk_astar};
use crate::radar::{RadarTrack, RadarTrajectory, TrackForecast, TrackUncertainty};

/// Why a trial could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The initial reference could not be generated.
    #[error("initial reference failed")]
    Plan(#[from] ReferenceError),
}

/// Everything a trial produced.
#[derive(Debug, Clone, Serialize)]
pub struct TrialResult {
    /// Trial seed (radar realization).
    pub seed: u64,
    /// Evaluator metrics.
    pub metrics: TrialMetrics,
    /// Plant samples.
    #[serde(skip)]
    pub samples: Vec<Sample>,
    /// Evaluator series per sample.
    #[serde(skip)]
    pub series: EvalSeries,
    /// The first reference path.
    #[serde(skip)]
    pub reference: ReferencePath,
    /// Every reference flown after the first, with the time it was adopted [s].
    #[serde(skip)]
    pub replanned: Vec<(f64, ReferencePath)>,
    /// Planning time of the first plan [s] and its expansions.
    pub plan_time_s: f64,
    /// Expansions of the first plan.
    pub plan_expansions: usize,
    /// Replans during the flight (references flown).
    pub replans: usize,
    /// Replans whose reference was not adopted ([`crate::mpc::adopt_replan`]): longer than
    /// `sim.replan_max_detour` times what was left of the current one without restoring a
    /// cover the current one had lost, so the current one was kept.
    pub replans_discarded: usize,
    /// MPC solve times [ms].
    pub mpc_solve_ms: Vec<f64>,
    /// MPC updates without a feasible rollout.
    pub infeasible_updates: usize,
    /// MPC updates in stall mode.
    pub stall_updates: usize,
    /// MPC updates that could not cover the uncertain radars' positions (flown on their
    /// predicted positions, `MpcStatus::uncertainty_uncovered`).
    pub uncovered_updates: usize,
    /// Stopped because the MPC was infeasible (`on_infeasible: stop`).
    pub stopped_infeasible: bool,
    /// Fingerprint of the radar truth this trial flew against (equal for every method of a trial).
    pub truth_fingerprint: u64,
    /// The aircraft reached the terrain (strict model): the trial ended there.
    pub crashed: bool,
}

/// A fingerprint of a radar truth: its positions sampled every 10 s over an hour.
pub fn truth_fingerprint(truth: &[RadarTrajectory]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for tr in truth {
        for k in 0..360 {
            let (p, _) = tr.state_at(k as f64 * 10.0);
            p.x_m.to_bits().hash(&mut h);
            p.y_m.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// The trial's radar truth: one seeded realization per radar (seed mixed with the index).
pub fn radar_truth(sc: &Scenario, seed: u64) -> Vec<RadarTrajectory> {
    let ext = sc.terrain.geometry().extent_m();
    sc.radars
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let s = seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(i as u64 * 0xD1B5_4A32_D192_ED03 + 1);
            RadarTrajectory::realize(
                &r.route,
                r.mode,
                r.speed_mps,
                r.start_offset_m,
                &sc.randomization,
                s,
                ext,
            )
        })
        .collect()
}

/// What the planners know at `t_s`: each radar observed now, with its nominal route, and
/// under `sim.tracks: aware` its maximum speed (an exact observation whose future is bounded).
pub fn tracks_at(sc: &Scenario, truth: &[RadarTrajectory], t_s: f64) -> Vec<RadarTrack> {
    sc.radars
        .iter()
        .zip(truth)
        .map(|(spec, tr)| {
            let (p, v) = tr.state_at(t_s);
            RadarTrack {
                t_obs_s: t_s,
                position: p,
                velocity_mps: v,
                antenna_agl_m: spec.antenna_agl_m,
                route: Some((spec.path.clone(), spec.speed_mps)),
                r_max_m: None,
                sigma_ref_m2: None,
                uncertainty: match sc.sim.tracks {
                    IntelConstraint::Aware => TrackUncertainty {
                        max_speed_m_s: Some(spec.speed_mps),
                        ..TrackUncertainty::default()
                    },
                    IntelConstraint::Point => TrackUncertainty::default(),
                },
            }
        })
        .collect()
}

/// `n` states evenly spaced along `reference` (`n` ≥ 1 of its interior points, heading along
/// the path, at the path's altitude), each with the point's ETA [s]: the update states of the
/// many-radar benchmark and its probe. Empty for a reference of fewer than 3 points.
pub fn states_along(
    reference: &ReferencePath,
    n: usize,
) -> Vec<(crate::kinematics::UavState, f64)> {
    let m = reference.points.len();
    if m < 3 {
        return Vec::new();
    }
    (1..=n)
        .map(|k| {
            let i = (k * (m - 2) / (n + 1)).min(m - 2);
            let (p, q) = (reference.points[i], reference.points[i + 1]);
            (
                crate::kinematics::UavState {
                    r: p.r,
                    c: p.c,
                    psi_rad: (q.r - p.r).atan2(q.c - p.c),
                    h_asl_m: p.h_asl_m,
                },
                p.eta_s,
            )
        })
        .collect()
}

/// `n` static radars (15 m antennas) observed at `t_s` on a deterministic lattice over the
/// inner 90 % of the map: `x = 5 % + 90 % · (k + ½)/n`, `y = 5 % + 90 % · ((7k) mod n)/n` of
/// the extent. For scaling studies and many-radar tests.
pub fn lattice_tracks(sc: &Scenario, n: usize, t_s: f64) -> Vec<RadarTrack> {
    let (xm, ym) = sc.terrain.geometry().extent_m();
    (0..n)
        .map(|k| RadarTrack {
            t_obs_s: t_s,
            position: crate::geo::MapPoint {
                x_m: 0.05 * xm + 0.9 * xm * (k as f64 + 0.5) / n as f64,
                y_m: 0.05 * ym + 0.9 * ym * ((k * 7) % n) as f64 / n as f64,
            },
            velocity_mps: (0.0, 0.0),
            antenna_agl_m: 15.0,
            route: None,
            r_max_m: None,
            sigma_ref_m2: None,
            uncertainty: Default::default(),
        })
        .collect()
}

/// A replan from `state` at `t` (`why`: the trigger, for the log); `None` (logged) when it
/// fails and the previous reference stays in force.
fn replan_or_keep(
    sc: &Scenario,
    tracks: &[RadarTrack],
    state: crate::kinematics::UavState,
    t: f64,
    why: &str,
) -> Option<ReferencePath> {
    match plan_from(sc, tracks, state, t) {
        Ok(o) => {
            log::debug!(
                "replan at t={t:.1}s ({why}): {:.0} m reference",
                o.path.length_m()
            );
            Some(o.path)
        }
        Err(e) => {
            log::warn!("replan at t={t:.1}s ({why}) failed ({e}); keeping the previous reference");
            None
        }
    }
}

/// Why the MPC loop replans from the current state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Replan {
    /// A radar deviated from what the reference assumed (`sim.replan_deviation_m`).
    Deviation,
    /// The aircraft fell behind the reference's schedule (`sim.replan_lag_s`).
    Lag,
    /// The update had no feasible rollout (`sim.replan_on_fallback_s`).
    NoFeasibleRollout,
    /// The update flew a rollout certified for the radars' predicted positions only
    /// (`sim.replan_on_uncovered_s`).
    CoverLost,
}

impl Replan {
    fn reason(self) -> &'static str {
        match self {
            Replan::Deviation => "a radar deviated",
            Replan::Lag => "behind the reference's schedule",
            Replan::NoFeasibleRollout => "no feasible MPC rollout",
            Replan::CoverLost => "no MPC rollout certified for every position the radars may reach",
        }
    }
}

/// Risk-A* for scenario `sc` from `state` at time `t` [s], with radar knowledge `tracks`.
pub fn plan_from(
    sc: &Scenario,
    tracks: &[RadarTrack],
    state: crate::kinematics::UavState,
    t: f64,
) -> Result<PlanOutcome, PlanError> {
    let fc = TrackForecast::new(&sc.terrain, tracks);
    let req = sc.plan_request(state, t, (sc.goal, sc.goal_agl_m), &fc, &|| false);
    // Batch runs are deterministic: no wall-clock budget (the expansion and radar-test
    // budgets bound the search).
    plan_risk_astar(&req, &sc.planner.deterministic())
}

/// Runs one trial of the paper's method (Risk-A* + MPC) with seed `seed`.
/// `progress(fraction)` is called after every control update.
pub fn run_trial(
    sc: &Scenario,
    seed: u64,
    progress: &dyn Fn(f64),
) -> Result<TrialResult, SimError> {
    run_method_trial(sc, seed, Method::RiskAstarMpc, progress)
}

/// Runs one trial of `method` with seed `seed` (the radar realization is a function of the
/// seed alone, so every method sees the same one).
pub fn run_method_trial(
    sc: &Scenario,
    seed: u64,
    method: Method,
    progress: &dyn Fn(f64),
) -> Result<TrialResult, SimError> {
    let truth = radar_truth(sc, seed);
    let feed = sc.sim.intel.map(|d| IntelFeed::new(sc, &truth, d, seed));
    // What the planners know at `t`: the latest delivered reports, or every radar exactly.
    let known = |t: f64| match &feed {
        Some(f) => f.tracks_at(t),
        None => tracks_at(sc, &truth, t),
    };
    let tracks0 = known(0.0);
    // D* Lite keeps its search for the whole trial (incremental replans).
    let dgrid = (method == Method::DStarLiteMpc).then(|| baseline_grid(sc));
    let mut dstar = dgrid.as_ref().map(|g| DStarReplanner::new(g, sc, sc.start));
    let (first_path, first_effort, first_time) = match dstar.as_mut() {
        Some(d) => {
            let started = std::time::Instant::now();
            let (path, stats) = d
                .plan(sc, &tracks0, sc.start, 0.0)
                .map_err(SimError::Plan)?;
            (path, stats.expansions, started.elapsed().as_secs_f64())
        }
        None => reference_for(method, sc, &tracks0, sc.start, 0.0, seed)?,
    };
    let mut reference = first_path.clone();
    let mut pp_s = 0.0;
    let mut plan_tracks = tracks0;
    let mut mpc = Mpc::new(sc.mpc);
    let mut plant = Plant::new(&sc.terrain, sc.limits, sc.sim.altitude_model, sc.start, 0.0);
    let mut samples = vec![Sample {
        t_s: 0.0,
        state: sc.start,
        h_agl_m: sc.start.h_asl_m - sc.terrain.elevation(sc.start.r, sc.start.c),
        control: Control::default(),
    }];
    let mut prev = Control::default();
    let (mut solve_ms, mut infeasible, mut stalls) = (Vec::new(), 0, 0);
    let mut uncovered = 0;
    let mut replans_discarded = 0;
    let mut replanned = Vec::new();
    let mut last_lag_replan_s = f64::NEG_INFINITY;
    let mut last_fallback_replan_s = f64::NEG_INFINITY;
    let mut last_uncovered_replan_s = f64::NEG_INFINITY;
    let mut reached = false;
    let mut stopped = false;
    let mut crashed = false;
    let strict = sc.sim.altitude_model == AltitudeModel::Strict;
    let t_max = sc.max_time_s();
    let dt_sample = 1.0 / sc.sim.sample_hz;
    while plant.t_s < t_max && !reached {
        let t = plant.t_s;
        let tracks = known(t);
        // A reference replanned from here, tried on this update (MPC methods).
        let mut candidate: Option<(ReferencePath, Replan)> = None;
        // Replan when a radar has drifted from what the current reference assumed.
        if sc.sim.replan_deviation_m > 0.0 && method.radar_aware_reference() {
            let dev = plan_tracks.iter().zip(&tracks).map(|(pt, now)| {
                let p = pt.predict(t);
                ((p.x_m - now.position.x_m).powi(2) + (p.y_m - now.position.y_m).powi(2)).sqrt()
            });
            if dev.fold(0.0f64, f64::max) > sc.sim.replan_deviation_m {
                if let Some(path) = replan_or_keep(sc, &tracks, plant.state, t, "a radar deviated")
                {
                    if method.uses_mpc() {
                        candidate = Some((path, Replan::Deviation));
                    } else {
                        replanned.push((t, path.clone()));
                        (reference, pp_s) = (path, 0.0);
                    }
                }
                plan_tracks = tracks.clone();
            }
        }
        // D* Lite: replan when a radar has moved away from where its zone was computed.
        if let Some(d) = dstar.as_mut()
            && sc.sim.dstar_threat_penalty > 0.0
            && sc.sim.replan_deviation_m > 0.0
            && d.deviation_m(&tracks, t) > sc.sim.replan_deviation_m
        {
            match d.plan(sc, &tracks, plant.state, t) {
                Ok((path, stats)) => {
                    log::debug!(
                        "D* Lite replan at t={t:.1}s: {} nodes changed, {} expansions",
                        stats.changed_nodes,
                        stats.expansions
                    );
                    replanned.push((t, path.clone()));
                    reference = path;
                    mpc.reset_tracking();
                }
                Err(e) => log::warn!(
                    "D* Lite replan at t={t:.1}s failed ({e}); keeping the previous reference"
                ),
            }
        }
        if !method.uses_mpc() {
            let u = pure_pursuit(sc, &reference, &plant.state, &mut pp_s, 1500.0);
            prev = u;
            let (goal, off_map, crash) =
                fly_and_check(sc, &mut plant, u, dt_sample, &mut samples, strict);
            reached = goal;
            crashed = crash;
            if off_map || crash {
                break;
            }
            progress((plant.t_s / t_max).min(1.0));
            continue;
        }
        // Replan when the aircraft has fallen behind the reference's schedule (not again when
        // a radar's deviation has just replanned from the same state).
        if sc.sim.replan_lag_s > 0.0
            && method.radar_aware_reference()
            && candidate.is_none()
            && t - last_lag_replan_s >= sc.sim.replan_lag_s
        {
            let lag = reference.schedule_lag_s(plant.state.r, plant.state.c, t);
            if lag > sc.sim.replan_lag_s {
                last_lag_replan_s = t;
                let why = format!("{lag:.0} s behind the reference's schedule");
                if let Some(path) = replan_or_keep(sc, &tracks, plant.state, t, &why) {
                    candidate = Some((path, Replan::Lag));
                }
            }
        }
        let fc = TrackForecast::new(&sc.terrain, &tracks);
        let (on_fallback, on_uncovered) =
            (sc.sim.replan_on_fallback_s, sc.sim.replan_on_uncovered_s);
        let memory = mpc.plan_memory();
        let mut out = mpc.update(&sc.mpc_input(plant.state, t, prev, &reference, &fc));
        // No feasible rollout, or (not in a fallback) none certified for every position the
        // radars may reach: replan from here (unless this update has replanned already).
        let why = if candidate.is_some() {
            None
        } else if out.status.mode == MpcMode::Fallback
            && on_fallback > 0.0
            && t - last_fallback_replan_s >= on_fallback
        {
            last_fallback_replan_s = t;
            Some(Replan::NoFeasibleRollout)
        } else if out.status.uncertainty_uncovered
            && out.status.mode != MpcMode::Fallback
            && on_uncovered > 0.0
            && t - last_uncovered_replan_s >= on_uncovered
        {
            last_uncovered_replan_s = t;
            Some(Replan::CoverLost)
        } else {
            None
        };
        if let Some(why) = why.filter(|_| method.radar_aware_reference())
            && let Some(path) = replan_or_keep(sc, &tracks, plant.state, t, why.reason())
        {
            candidate = Some((path, why));
        }
        // Solve the update again on the replanned reference (with the previous plan as its
        // replay candidate, as the first solve had) and adopt it or keep the current one.
        if let Some((path, why)) = candidate {
            let remaining_m = reference.length_m() - out.status.progress_m;
            let verdict;
            (out, verdict) = crate::mpc::retry_replan(
                &mut mpc,
                memory,
                out,
                &sc.mpc_input(plant.state, t, prev, &path, &fc),
                remaining_m,
                sc.sim.replan_max_detour,
                why == Replan::NoFeasibleRollout,
            );
            match verdict {
                Ok(()) => {
                    replanned.push((t, path.clone()));
                    (reference, pp_s) = (path, 0.0);
                    plan_tracks = tracks.clone();
                }
                Err(d) => {
                    // The current reference and the first solve's command stay, as if the
                    // replan had not happened.
                    log::debug!("t={t:.1}s: {d} ({})", why.reason());
                    replans_discarded += 1;
                }
            }
        }
        solve_ms.push(out.status.solve_time_s * 1e3);
        log::trace!(
            "t={t:.1}s: MPC update {:?}, {:.2} ms, {} of {} rollouts feasible, {} not certified{}",
            out.status.mode,
            out.status.solve_time_s * 1e3,
            out.status.feasible_count,
            out.status.candidates,
            out.status.uncertified,
            if out.status.uncertainty_uncovered {
                ", uncertainty not covered"
            } else {
                ""
            }
        );
        uncovered += out.status.uncertainty_uncovered as usize;
        match out.status.mode {
            MpcMode::Fallback => {
                infeasible += 1;
                log::debug!(
                    "t={t:.1}s: MPC fallback: {}",
                    out.status.reason.as_deref().unwrap_or("")
                );
            }
            MpcMode::Stall => stalls += 1,
            MpcMode::Normal => {}
        }
        if !out.feasible && sc.sim.on_infeasible == OnInfeasible::Stop {
            stopped = true;
            break;
        }
        prev = out.control;
        let (goal, off_map, crash) =
            fly_and_check(sc, &mut plant, out.control, dt_sample, &mut samples, strict);
        reached = goal;
        crashed = crash;
        if off_map || crash {
            break;
        }
        progress((plant.t_s / t_max).min(1.0));
    }
    let (metrics, series) = evaluate(
        sc,
        &truth,
        &samples,
        reached,
        sc.sim.altitude_model == AltitudeModel::Strict,
    );
    Ok(TrialResult {
        seed,
        metrics,
        samples,
        series,
        reference: first_path,
        plan_time_s: first_time,
        plan_expansions: first_effort,
        replans: replanned.len(),
        replanned,
        replans_discarded,
        mpc_solve_ms: solve_ms,
        infeasible_updates: infeasible,
        stall_updates: stalls,
        uncovered_updates: uncovered,
        stopped_infeasible: stopped,
        truth_fingerprint: truth_fingerprint(&truth),
        crashed,
    })
}

/// Scores the straight line start → goal flown terrain-following at `agl_m` (clip) against the
/// trial's radar truth with the independent evaluator: the "would the direct route be
/// detected?" check used to design scenarios.
pub fn straight_line_metrics(sc: &Scenario, seed: u64, agl_m: f64) -> TrialMetrics {
    let truth = radar_truth(sc, seed);
    let s = sc.terrain.cell_size_m();
    let (dr, dc) = (sc.goal.0 - sc.start.r, sc.goal.1 - sc.start.c);
    let dist = (dr * dr + dc * dc).sqrt() * s;
    let dt = 1.0 / sc.sim.sample_hz;
    let n = (dist / sc.limits.speed_mps / dt).ceil() as usize;
    let psi = dr.atan2(dc);
    let samples: Vec<Sample> = (0..=n)
        .map(|k| {
            let f = k as f64 / n as f64;
            let (r, c) = (sc.start.r + f * dr, sc.start.c + f * dc);
            let z = sc.terrain.elevation(r, c);
            Sample {
                t_s: f * dist / sc.limits.speed_mps,
                state: crate::kinematics::UavState {
                    r,
                    c,
                    psi_rad: psi,
                    h_asl_m: z + agl_m,
                },
                h_agl_m: agl_m,
                control: Control::default(),
            }
        })
        .collect();
    evaluate(sc, &truth, &samples, true, false).0
}

/// Scores `samples` against the radar truth with the independent evaluator.
pub fn evaluate(
    sc: &Scenario,
    truth: &[RadarTrajectory],
    samples: &[Sample],
    reached_goal: bool,
    strict: bool,
) -> (TrialMetrics, EvalSeries) {
    let ev = Evaluator::new(
        sc.terrain.rows(),
        sc.terrain.cols(),
        sc.terrain.cell_size_m(),
        sc.terrain.samples(),
        sc.detection.equation,
        sc.detection.rcs,
        sc.detection.los_clearance_m,
        sc.limits,
    );
    let radars_at = |t: f64| -> Vec<(MapPoint, f64)> {
        truth
            .iter()
            .zip(&sc.radars)
            .map(|(tr, spec)| (tr.state_at(t).0, spec.antenna_agl_m))
            .collect()
    };
    ev.score(samples, &radars_at, reached_goal, strict)
}

/// Flies `u` for one control period; truncates at the first sample inside the goal radius
/// and, when `crash_ends` (strict), at the first sample at or below the terrain.
/// Returns (goal reached, left the map, crashed).
fn fly_and_check(
    sc: &Scenario,
    plant: &mut Plant,
    u: Control,
    dt_sample: f64,
    samples: &mut Vec<Sample>,
    crash_ends: bool,
) -> (bool, bool, bool) {
    let s = sc.terrain.cell_size_m();
    let n0 = samples.len();
    plant.fly(u, sc.mpc.dt_s, dt_sample, samples);
    if crash_ends && let Some(k) = samples[n0..].iter().position(|x| x.h_agl_m <= 0.0) {
        samples.truncate(n0 + k + 1);
        return (false, false, true);
    }
    let reached = samples[n0..].iter().position(|x| {
        ((x.state.r - sc.goal.0).powi(2) + (x.state.c - sc.goal.1).powi(2)).sqrt() * s
            <= sc.goal_radius_m
    });
    if let Some(k) = reached {
        samples.truncate(n0 + k + 1);
    }
    let off_map = samples
        .last()
        .is_some_and(|x| !sc.terrain.contains(x.state.r, x.state.c));
    (reached.is_some(), off_map, false)
}

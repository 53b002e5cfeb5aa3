//! `global_planner_node`: Risk-A* reference routes over ROS 2 (ros2-client, tokio).
//!
//! Subscribes `radar_tracks` (RadarTrackArray), `odom` (nav_msgs/Odometry) and `goal_pose`
//! (geometry_msgs/PoseStamped); publishes `reference_path` (ReferencePath) and `plan`
//! (nav_msgs/Path), both reliable + transient-local + keep-last 1, and `plan_status`
//! (PlanStatus). Planning runs on a blocking worker thread; a newer request cancels a running
//! one. The decisions are `risk_guidance::ros::planner_core`; this file is transport only.

mod node_common;
mod planner_action;

use std::pin::pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Result;
use futures::StreamExt;

use node_common::*;
use risk_guidance::planner::{PlanError, PlanOutcome};
use risk_guidance::ros::convert::{
    TrackGate, goal_from_pose, header, nav_path, reference_to_msg, start_from_pose,
    state_from_odometry, time_s, track_status, tracks_from_msg,
};
use risk_guidance::ros::node_params::ParamTable;
use risk_guidance::ros::planner_core::{PlanJob, PlannerCore, PlannerNodeParams, same_goal};
use risk_guidance::ros::{
    DiagnosticArray, MarkerArray, MpcStatus, NavSatFix, Odometry, Path, PlanStatus, PoseStamped,
    RadarTrackArray, ReferencePath,
};
use risk_guidance::ros::{diagnostics, markers};
use risk_guidance::sim::Scenario;

type Finished = (PlanJob, Result<PlanOutcome, PlanError>, f64);

/// An action goal (without `use_start`) waiting for the plan toward it.
struct ActionWait {
    /// Plans with this sequence number or later are for it.
    seq_min: u64,
    /// The goal before it (put back on cancel).
    prev_goal: Option<(f64, f64)>,
    cancel: Arc<AtomicBool>,
    progress: Arc<std::sync::atomic::AtomicU64>,
    reply: tokio::sync::oneshot::Sender<risk_guidance::ros::ComputeReferencePathResult>,
}

/// The action result of a finished plan.
fn action_result(
    res: &Result<PlanOutcome, PlanError>,
    model: &Scenario,
    job: &PlanJob,
    frame: &str,
    wall_s: f64,
) -> risk_guidance::ros::ComputeReferencePathResult {
    match res {
        Ok(o) => {
            let pts: Vec<(f64, f64, f64)> = o
                .path
                .points
                .iter()
                .map(|q| (q.r, q.c, q.h_asl_m))
                .collect();
            risk_guidance::ros::ComputeReferencePathResult {
                reference: reference_to_msg(&o.path, &model.terrain, job.start_time_s, frame),
                path: nav_path(&pts, &model.terrain, job.start_time_s, frame),
                planning_time: planner_action::duration(o.planning_time_s),
                error_code: PlanStatus::NONE,
                error_msg: format!(
                    "{}: {} waypoints, {:.0} m, {} expansions",
                    plan_name(job),
                    o.path.points.len(),
                    o.path.length_m(),
                    o.expansions
                ),
            }
        }
        Err(e) => planner_action::failure(
            PlanStatus::code_of(e),
            format!("{}: {e}", plan_name(job)),
            wall_s,
        ),
    }
}

/// First sequence number of the paths an action computes from a given start (kept apart
/// from the node's plan numbers).
const SIDE_SEQ0: u64 = u64::MAX / 2;

fn plan_name(job: &PlanJob) -> String {
    if job.seq > SIDE_SEQ0 {
        format!("path #{} from the given start", job.seq - SIDE_SEQ0)
    } else {
        format!("plan #{}", job.seq)
    }
}

fn main() {
    catch_signals().or_exit();
    let (setup, params) = setup("global_planner_node").or_exit();
    let (p, model, table) = PlannerNodeParams::read_declared(params)
        .map_err(params_error)
        .or_exit();
    let refs = if model.planner.flyable_for(model.sim.altitude_model) {
        "flyable references"
    } else {
        "the paper's graph"
    };
    log::info!(
        "{}",
        model_line(&model, refs, &p.common.frame_id, p.common.use_sim_time)
    );
    block_on(run(setup, p, Arc::new(model), table)).or_exit();
}

fn status(now: f64, frame: &str, code: u16, msg: String, t: f64, expansions: u64) -> PlanStatus {
    PlanStatus {
        header: header(now, frame),
        error_code: code,
        error_msg: msg,
        planning_time_s: t,
        expansions,
        tracks: Vec::new(),
    }
}

async fn run(
    setup: NodeSetup,
    p: PlannerNodeParams,
    model: Arc<Scenario>,
    table: ParamTable,
) -> Result<()> {
    let (ctx, mut node) = make_node(&setup)?;
    let frame = p.common.frame_id.clone();
    let (clock, clock_sub) = NodeClock::new(&mut node, &setup, p.common.use_sim_time)?;
    let ref_pub = publisher::<ReferencePath>(&mut node, &setup, "reference_path", latched())?;
    let path_pub = publisher::<Path>(&mut node, &setup, "plan", latched())?;
    let status_pub = publisher::<PlanStatus>(&mut node, &setup, "plan_status", reliable(10))?;
    let tracks_sub =
        subscription::<RadarTrackArray>(&mut node, &setup, "radar_tracks", reliable(10))?;
    let odom_sub = subscription::<Odometry>(&mut node, &setup, "odom", best_effort(5))?;
    // The MPC's outcome: an update without a feasible rollout asks for a replan.
    let mpc_status_sub = subscription::<MpcStatus>(&mut node, &setup, "mpc_status", reliable(10))?;
    // One reader on the goal. Volatile (the default) matches every publisher (RViz,
    // `ros2 topic pub`, a latched one) without a QoS incompatibility; transient-local
    // (`goal_durability`) also recovers a latched goal after a restart but is incompatible
    // with volatile publishers.
    let goal_qos = if p.goal_transient_local {
        latched()
    } else {
        reliable(10)
    };
    let goal_sub = subscription::<PoseStamped>(&mut node, &setup, "goal_pose", goal_qos)?;
    let origin_pub = publisher::<NavSatFix>(&mut node, &setup, "map_origin", latched())?;
    let marker_pub = publisher::<MarkerArray>(&mut node, &setup, "plan_markers", latched())?;
    let diag_pub = publisher::<DiagnosticArray>(&mut node, &setup, "/diagnostics", reliable(10))?;
    let table = Arc::new(std::sync::Mutex::new(table));
    let mut services = start_services(&mut node, &ctx, &setup, table.clone())?;
    let mut action =
        planner_action::spawn(&mut node, topic_name(&setup, "compute_reference_path")?)?;
    let mut action_wait: Option<ActionWait> = None;
    let mut side_seq = SIDE_SEQ0;
    // Where `map` lies on the Earth, for every program that needs WGS84 (latched).
    match risk_guidance::geodesy::GeoConverter::new(model.terrain.georef()).and_then(|g| {
        risk_guidance::ros::convert::map_origin(&g, clock.now().unwrap_or(0.0), &p.common.frame_id)
    }) {
        Ok(o) => {
            log::info!(
                "map origin: {:.7} N, {:.7} E (WGS84)",
                o.latitude,
                o.longitude
            );
            send(&origin_pub, "map_origin", o).await;
        }
        Err(e) => log::info!("map_origin not published: {e}"),
    }

    let mut core = PlannerCore::new(p.clone());
    let mut gate = TrackGate::new(p.tracks);
    let (done_tx, mut done_rx) = tokio::sync::mpsc::unbounded_channel::<Finished>();
    let mut running: Option<(u64, Arc<AtomicBool>)> = None;
    let mut goal: Option<(f64, f64)> = None;
    let mut last_plan: Option<PlanStatus> = None;
    let mut last_ref: Option<ReferencePath> = None;
    let mut last_diag = Instant::now() - Duration::from_secs(10);
    let mut last_blocked: Option<String> = None;
    let mut last_odom_warn = Instant::now() - Duration::from_secs(10);
    let mut clock_stream = clock_sub.as_ref().map(|s| Box::pin(s.async_stream()));
    let mut tracks = pin!(tracks_sub.async_stream());
    let mut odom = pin!(odom_sub.async_stream());
    let mut mpc_status = pin!(mpc_status_sub.async_stream());
    let mut goals = pin!(goal_sub.async_stream());
    let mut shutdown = Shutdown::new()?;
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    let stamp = |clock: &NodeClock| clock.now().unwrap_or(0.0);
    let started = Instant::now();
    let mut blind_allowed = false;
    log::info!("global_planner_node ready");
    loop {
        tokio::select! {
            _ = shutdown.recv() => break,
            Some(c) = next_clock(&mut clock_stream) => { clock.on_clock(&c); }
            Some(req) = services.sets.recv() => node_common::services::answer_set(&table, req, |t, ch| {
                let np = core.params().with_changes(t, ch)?;
                gate.set_params(np.tracks);
                core.set_params(np);
                Ok(())
            }),
            Some(m) = tracks.next() => match m {
                Ok((msg, _)) => match tracks_from_msg(&msg, &model.terrain, &frame).and_then(|v| gate.admit(v, stamp(&clock))) {
                    Ok(v) => core.on_tracks(v),
                    Err(e) => {
                        log::warn!("rejected {e}");
                        send(&status_pub, "plan_status", status(stamp(&clock), &frame, PlanStatus::INVALID_INPUT, format!("rejected {e}"), 0.0, 0)).await;
                    }
                },
                Err(e) => log::warn!("radar_tracks: undecodable message: {e:?}"),
            },
            Some(m) = odom.next() => match m {
                Ok((msg, _)) => match state_from_odometry(&msg, &model.terrain, &frame) {
                    Ok((s, t)) => core.on_state(s, t),
                    Err(e) => {
                        // At odometry rates: report at most once per second.
                        if last_odom_warn.elapsed() > Duration::from_secs(1) {
                            last_odom_warn = Instant::now();
                            log::warn!("rejected {e}");
                            send(&status_pub, "plan_status", status(stamp(&clock), &frame, PlanStatus::INVALID_INPUT, format!("rejected {e}"), 0.0, 0)).await;
                        }
                    }
                },
                Err(e) => log::warn!("odom: undecodable message: {e:?}"),
            },
            Some(m) = mpc_status.next() => match m {
                Ok((msg, _)) => {
                    let stamp_s = time_s(&msg.header.stamp);
                    if core.on_flown_reference(msg.reference_stamp) {
                        log::info!(
                            "the MPC node flies the reference stamped {:.3} s: the schedule lag is read against it",
                            time_s(&msg.reference_stamp)
                        );
                    }
                    core.on_mpc_status(msg.mode, msg.uncertainty_uncovered, stamp_s)
                }
                Err(e) => log::warn!("mpc_status: undecodable message: {e:?}"),
            },
            Some(m) = goals.next() => match m {
                Ok((msg, _)) => match goal_from_pose(&msg, &model.terrain, &frame) {
                    Ok(g) => {
                        let same = goal.is_some_and(|o| same_goal(o, g, model.terrain.cell_size_m()));
                        if !same && let Some(w) = action_wait.take() {
                            let _ = w.reply.send(planner_action::failure(PlanStatus::CANCELED, "superseded by a new goal on goal_pose".into(), 0.0));
                        }
                        if !same {
                            log::info!("new goal ({:.1}, {:.1}) m", msg.pose.position.x, msg.pose.position.y);
                            goal = Some(g);
                            core.on_goal(g);
                        }
                    }
                    Err(e) => {
                        log::warn!("rejected {e}");
                        let code = if e.reason.contains("outside the map") { PlanStatus::GOAL_OUTSIDE_MAP } else { PlanStatus::INVALID_INPUT };
                        send(&status_pub, "plan_status", status(stamp(&clock), &frame, code, format!("rejected {e}"), 0.0, 0)).await;
                    }
                },
                Err(e) => log::warn!("goal_pose: undecodable message: {e:?}"),
            },
            Some(a) = action.goals.recv() => {
                let now = stamp(&clock);
                match goal_from_pose(&a.goal.goal, &model.terrain, &frame) {
                    Err(e) => {
                        let code = if e.reason.contains("outside the map") { PlanStatus::GOAL_OUTSIDE_MAP } else { PlanStatus::INVALID_INPUT };
                        log::warn!("compute_reference_path: rejected {e}");
                        let _ = a.reply.send(planner_action::failure(code, format!("rejected {e}"), 0.0));
                    }
                    Ok(g) if a.goal.use_start => match start_from_pose(&a.goal.start, &model.terrain, &frame) {
                        Err(e) => {
                            let code = if e.reason.contains("outside the map") { PlanStatus::START_OUTSIDE_MAP } else { PlanStatus::INVALID_INPUT };
                            let _ = a.reply.send(planner_action::failure(code, format!("rejected {e}"), 0.0));
                        }
                        Ok(start) => {
                            // Returned only: outside the replan logic, nothing published.
                            side_seq += 1;
                            let job = core.job_from(side_seq, start, now, g);
                            let (model, cancel, progress) = (model.clone(), a.cancel.clone(), a.progress.clone());
                            let frame = frame.clone();
                            tokio::task::spawn_blocking(move || {
                                let t0 = Instant::now();
                                let res = job.run(&model, &|| { progress.fetch_add(1, Ordering::Relaxed); cancel.load(Ordering::Relaxed) });
                                let r = match &res {
                                    Err(PlanError::Cancelled) => planner_action::failure(PlanStatus::CANCELED, "canceled by the client".into(), t0.elapsed().as_secs_f64()),
                                    _ => action_result(&res, &model, &job, &frame, t0.elapsed().as_secs_f64()),
                                };
                                let _ = a.reply.send(r);
                            });
                        }
                    },
                    Ok(g) => {
                        if let Some(w) = action_wait.take() {
                            let _ = w.reply.send(planner_action::failure(PlanStatus::CANCELED, "superseded by a newer compute_reference_path goal".into(), 0.0));
                        }
                        log::info!("new goal ({:.1}, {:.1}) m from compute_reference_path", a.goal.goal.pose.position.x, a.goal.goal.pose.position.y);
                        action_wait = Some(ActionWait { seq_min: core.latest_seq() + 1, prev_goal: goal, cancel: a.cancel, progress: a.progress, reply: a.reply });
                        goal = Some(g);
                        core.on_goal(g);
                    }
                }
            }
            Some((job, res, wall_s)) = done_rx.recv() => {
                let now = stamp(&clock);
                let superseded = job.seq != core.latest_seq();
                if !superseded && action_wait.as_ref().is_some_and(|w| job.seq >= w.seq_min) && !matches!(res, Err(PlanError::Cancelled)) {
                    let w = action_wait.take().expect("checked");
                    let _ = w.reply.send(action_result(&res, &model, &job, &frame, wall_s));
                }
                if running.as_ref().is_some_and(|(s, _)| *s == job.seq) {
                    running = None;
                }
                match res {
                    Ok(o) if !superseded => {
                        log::info!(
                            "plan #{} ({}): {} waypoints, {:.0} m, {} expansions, {} radar tests, {:.2} s wall, min margin {:.0}",
                            job.seq, job.reason, o.path.points.len(), o.path.length_m(), o.expansions, o.radar_tests, wall_s, o.path.min_margin()
                        );
                        let msg = reference_to_msg(&o.path, &model.terrain, job.start_time_s, &frame);
                        last_ref = Some(msg.clone());
                        core.on_plan(job.seq, Some((std::sync::Arc::new(o.path.clone()), msg.header.stamp)));
                        send(&ref_pub, "reference_path", msg).await;
                        let pts: Vec<(f64, f64, f64)> = o.path.points.iter().map(|q| (q.r, q.c, q.h_asl_m)).collect();
                        send(&path_pub, "plan", nav_path(&pts, &model.terrain, job.start_time_s, &frame)).await;
                        let st = PlanStatus { tracks: track_status(&job.tracks, now), ..status(now, &frame, PlanStatus::NONE, format!("plan #{}: {}", job.seq, job.reason), o.planning_time_s, o.expansions as u64) };
                        last_plan = Some(st.clone());
                        send(&status_pub, "plan_status", st).await;
                    }
                    Ok(_) | Err(PlanError::Cancelled) => {
                        core.on_plan(job.seq, None);
                        send(&status_pub, "plan_status", status(now, &frame, PlanStatus::CANCELED, format!("plan #{} superseded by #{}", job.seq, core.latest_seq()), wall_s, 0)).await;
                    }
                    Err(e) => {
                        core.on_plan(job.seq, None);
                        log::warn!("plan #{} ({}) failed: {e}; the previous reference stays in force", job.seq, job.reason);
                        let exp = match &e { PlanError::NoValidPath { expansions, .. } | PlanError::BudgetExhausted { expansions, .. } => *expansions as u64, _ => 0 };
                        let st = PlanStatus { tracks: track_status(&job.tracks, now), ..status(now, &frame, PlanStatus::code_of(&e), format!("plan #{} ({}): {e}", job.seq, job.reason), wall_s, exp) };
                        last_plan = Some(st.clone());
                        send(&status_pub, "plan_status", st).await;
                    }
                }
            }
            _ = tick.tick() => {}
        }
        if action_wait
            .as_ref()
            .is_some_and(|w| w.cancel.load(Ordering::Relaxed))
        {
            let w = action_wait.take().expect("checked");
            if let Some((seq, flag)) = &running
                && *seq >= w.seq_min
            {
                flag.store(true, Ordering::Relaxed);
            }
            log::info!(
                "compute_reference_path canceled: the previous goal and reference stay in force"
            );
            goal = w.prev_goal;
            core.restore_goal(w.prev_goal);
            let _ = w.reply.send(planner_action::failure(
                PlanStatus::CANCELED,
                "canceled by the client".into(),
                0.0,
            ));
        }
        if last_diag.elapsed() >= Duration::from_secs(1) {
            last_diag = Instant::now();
            // RViz: the reference by margin, the radars (gates, uncertainty, forecast) now.
            let failed = last_plan
                .as_ref()
                .filter(|s| s.error_code != PlanStatus::NONE);
            let goal_xy = goal.map(|(r, c)| {
                model
                    .terrain
                    .geometry()
                    .to_map(risk_guidance::geo::GridPoint { r, c })
            });
            let m = markers::planner_markers(
                stamp(&clock),
                &frame,
                &model,
                last_ref.as_ref(),
                core.tracks(),
                failed.zip(goal_xy).map(|(s, g)| (s.error_msg.as_str(), g)),
            );
            send(&marker_pub, "plan_markers", m).await;
            let d = diagnostics::planner(&setup.name, last_plan.as_ref(), goal.is_some());
            send(
                &diag_pub,
                "diagnostics",
                diagnostics::array(stamp(&clock), vec![d]),
            )
            .await;
        }
        let Some(now) = clock.now() else { continue };
        if !blind_allowed && started.elapsed().as_secs_f64() >= p.startup_wait_s {
            blind_allowed = true;
            core.allow_without_tracks();
        }
        match core.poll(now, &model) {
            Some(job) => {
                last_blocked = None;
                if let Some((seq, flag)) = running.take() {
                    log::info!("plan #{seq} superseded by #{}", job.seq);
                    flag.store(true, Ordering::Relaxed);
                }
                let flag = Arc::new(AtomicBool::new(false));
                running = Some((job.seq, flag.clone()));
                if job.tracks.is_empty() {
                    log::warn!(
                        "planning #{} without any radar track (none received within startup_wait_s)",
                        job.seq
                    );
                }
                log::info!("planning #{} ({})", job.seq, job.reason);
                let (model, tx) = (model.clone(), done_tx.clone());
                let progress = action_wait
                    .as_ref()
                    .filter(|w| job.seq >= w.seq_min)
                    .map(|w| w.progress.clone())
                    .unwrap_or_default();
                tokio::task::spawn_blocking(move || {
                    let t0 = Instant::now();
                    let res = job.run(&model, &|| {
                        progress.fetch_add(1, Ordering::Relaxed);
                        flag.load(Ordering::Relaxed)
                    });
                    let _ = tx.send((job, res, t0.elapsed().as_secs_f64()));
                });
            }
            None => {
                let b = core.blocked(now);
                if b.is_some() && b != last_blocked {
                    log::info!("plan pending: {}", b.as_deref().unwrap_or(""));
                    send(
                        &status_pub,
                        "plan_status",
                        status(
                            now,
                            &frame,
                            PlanStatus::UNKNOWN,
                            format!("plan pending: {}", b.as_deref().unwrap_or("")),
                            0.0,
                            0,
                        ),
                    )
                    .await;
                }
                last_blocked = b;
            }
        }
    }
    log::info!("global_planner_node shutting down");
    services.stop().await;
    action.stop().await;
    if let Some((_, flag)) = running {
        flag.store(true, Ordering::Relaxed);
    }
    Ok(())
}

//! `mpc_node`: the radar-aware finite-control-set MPC over ROS 2 (ros2-client, tokio).
//!
//! Subscribes `odom` (nav_msgs/Odometry), `radar_tracks` (RadarTrackArray) and
//! `reference_path` (ReferencePath, transient-local: a restarted node gets the latched path
//! back). Every `control_period_s` on the node clock it publishes `guidance_command`
//! (GuidanceCommand), `predicted_path` (nav_msgs/Path), `mpc_status` (MpcStatus) and, with
//! `publish_twist`, a geometry_msgs/TwistStamped on `twist_topic`. The decisions are
//! `risk_guidance::ros::mpc_core`; this file is transport only.

mod node_common;

use std::pin::pin;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Result;
use futures::StreamExt;

use node_common::*;
use risk_guidance::ros::convert::{
    TrackGate, nav_path, reference_from_msg, state_from_odometry, time_s, tracks_from_msg,
};
use risk_guidance::ros::diagnostics;
use risk_guidance::ros::mpc_core::{MpcCore, MpcNodeParams};
use risk_guidance::ros::node_params::ParamTable;
use risk_guidance::ros::{
    DiagnosticArray, GuidanceCommand, MarkerArray, MpcStatus, Odometry, Path, RadarTrackArray,
    ReferencePath, TwistStamped,
};
use risk_guidance::terrain::Terrain;

fn main() {
    catch_signals().or_exit();
    let (setup, params) = setup("mpc_node").or_exit();
    let (p, model, table) = MpcNodeParams::read_declared(params)
        .map_err(params_error)
        .or_exit();
    let steps = format!(
        "control period {} s, {} + {} steps",
        p.control_period_s, model.mpc.n1, model.mpc.n2
    );
    log::info!(
        "{}",
        model_line(&model, &steps, &p.common.frame_id, p.common.use_sim_time)
    );
    block_on(run(setup, MpcCore::new(p, model), table)).or_exit();
}

fn on_odom(
    core: &mut MpcCore,
    msg: &Odometry,
    terrain: &Terrain,
    frame: &str,
    last_warn: &mut Instant,
) {
    match state_from_odometry(msg, terrain, frame) {
        Ok((s, t)) => core.on_state(s, t),
        Err(e) => {
            // At odometry rates: log at most once per second; every rejection is counted in
            // the next status.
            if last_warn.elapsed() > Duration::from_secs(1) {
                *last_warn = Instant::now();
                log::warn!("rejected {e}");
            }
            core.note_rejection(e.to_string());
        }
    }
}

/// What the first update waits for: the inputs not received yet (with simulated time, `/clock`
/// first), or the start-up wait when all have arrived.
fn waiting_for(core: &MpcCore, clock: &NodeClock) -> String {
    let mut missing = Vec::new();
    if clock.now().is_none() {
        missing.push("/clock (use_sim_time)");
    }
    missing.extend(core.missing_inputs());
    if missing.is_empty() {
        "all inputs received, first update due".into()
    } else {
        format!("waiting for {}", missing.join(", "))
    }
}

async fn run(setup: NodeSetup, mut core: MpcCore, table: ParamTable) -> Result<()> {
    let p = core.params().clone();
    let frame = p.common.frame_id.clone();
    let (ctx, mut node) = make_node(&setup)?;
    let (clock, clock_sub) = NodeClock::new(&mut node, &setup, p.common.use_sim_time)?;
    let cmd_pub =
        publisher::<GuidanceCommand>(&mut node, &setup, "guidance_command", reliable(10))?;
    let pred_pub = publisher::<Path>(&mut node, &setup, "predicted_path", reliable(1))?;
    let marker_pub = publisher::<MarkerArray>(&mut node, &setup, "mpc_markers", reliable(1))?;
    let status_pub = publisher::<MpcStatus>(&mut node, &setup, "mpc_status", reliable(10))?;
    let diag_pub = publisher::<DiagnosticArray>(&mut node, &setup, "/diagnostics", reliable(10))?;
    let twist_pub = if p.publish_twist {
        Some(publisher::<TwistStamped>(
            &mut node,
            &setup,
            &p.twist_topic,
            reliable(10),
        )?)
    } else {
        None
    };
    let odom_sub = subscription::<Odometry>(&mut node, &setup, "odom", best_effort(20))?;
    let tracks_sub =
        subscription::<RadarTrackArray>(&mut node, &setup, "radar_tracks", reliable(10))?;
    let ref_sub = subscription::<ReferencePath>(&mut node, &setup, "reference_path", latched())?;
    let table = Arc::new(Mutex::new(table));
    let mut services = start_services(&mut node, &ctx, &setup, table.clone())?;

    let terrain = core.model().terrain.clone();
    let period = p.control_period_s;
    let mut gate = TrackGate::new(p.tracks);
    let mut next: Option<f64> = None;
    let mut last_odom_warn = Instant::now() - Duration::from_secs(10);
    let mut last_reason = String::new();
    let mut last_status: Option<MpcStatus> = None;
    let mut last_diag = Instant::now() - Duration::from_secs(10);
    let mut clock_stream = clock_sub.as_ref().map(|s| Box::pin(s.async_stream()));
    let mut odom = pin!(odom_sub.async_stream());
    let mut tracks = pin!(tracks_sub.async_stream());
    let mut refs = pin!(ref_sub.async_stream());
    let mut shutdown = Shutdown::new()?;
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    let started = Instant::now();
    let mut next_wait_warn = p.startup_wait_s;
    log::info!("mpc_node ready");
    loop {
        tokio::select! {
            _ = shutdown.recv() => break,
            Some(c) = next_clock(&mut clock_stream) => { clock.on_clock(&c); }
            Some(req) = services.sets.recv() => node_common::services::answer_set(&table, req, |t, ch| {
                core.apply_changes(t, ch)?;
                gate.set_params(core.params().tracks);
                Ok(())
            }),
            Some(m) = odom.next() => match m {
                Ok((msg, _)) => on_odom(&mut core, &msg, &terrain, &frame, &mut last_odom_warn),
                Err(e) => log::warn!("odom: undecodable message: {e:?}"),
            },
            Some(m) = tracks.next() => match m {
                Ok((msg, _)) => match tracks_from_msg(&msg, &terrain, &frame).and_then(|v| gate.admit(v, clock.now().unwrap_or(0.0))) {
                    Ok(v) => core.on_tracks(v),
                    Err(e) => {
                        log::warn!("rejected {e}");
                        core.note_rejection(e.to_string());
                    }
                },
                Err(e) => log::warn!("radar_tracks: undecodable message: {e:?}"),
            },
            Some(m) = refs.next() => match m {
                Ok((msg, _)) => match reference_from_msg(&msg, &terrain, &frame) {
                    Ok(r) => {
                        let (n, len) = (r.points.len(), r.length_m());
                        if core.on_reference(r, time_s(&msg.header.stamp)) {
                            log::info!("reference path: {n} waypoints, {len:.0} m");
                        } else {
                            log::info!("reference path delivered again ({n} waypoints): tracking kept");
                        }
                        // Holding only for want of a path: resume at once, not a period later.
                        if last_reason.contains("no reference path") {
                            next = None;
                        }
                    }
                    Err(e) => {
                        log::warn!("rejected {e}; keeping the previous reference");
                        core.note_rejection(e.to_string());
                    }
                },
                Err(e) => log::warn!("reference_path: undecodable message: {e:?}"),
            },
            _ = tick.tick() => {}
        }
        let waiting = (last_status.is_none()).then(|| waiting_for(&core, &clock));
        if let Some(w) = &waiting {
            // Before the first update: say what is missing (a DDS match that never formed
            // shows here as an input that never arrives), at startup_wait_s and then every 30 s.
            let waited = started.elapsed().as_secs_f64();
            if waited >= next_wait_warn {
                next_wait_warn = waited + 30.0;
                log::warn!("no update after {waited:.0} s (wall): {w}");
            }
        }
        if last_diag.elapsed() >= Duration::from_secs(1) {
            last_diag = Instant::now();
            let t = clock.now().unwrap_or(0.0);
            let d = match (&last_status, &waiting) {
                (Some(st), _) => diagnostics::mpc(&setup.name, st, core.input_ages(t)),
                (None, w) => diagnostics::starting(
                    &setup.name,
                    "guidance",
                    &format!("no update yet: {}", w.as_deref().unwrap_or("")),
                ),
            };
            send(&diag_pub, "diagnostics", diagnostics::array(t, vec![d])).await;
        }
        let Some(now) = clock.now() else { continue };
        if next.is_none() && !core.ready() && started.elapsed().as_secs_f64() < p.startup_wait_s {
            continue;
        }
        let due = match next {
            None => true,
            // A clock that jumped back (a restarted simulation) re-anchors the schedule.
            Some(t) => now >= t || now < t - 2.0 * period,
        };
        if !due {
            continue;
        }
        next = Some(match next {
            Some(t) if now >= t && now < t + period => t + period,
            _ => now + period,
        });
        // Use the freshest state DDS holds, not only what this loop has polled so far (the
        // clock and the odometry are separate streams).
        while let Ok(Some((msg, _))) = odom_sub.take() {
            on_odom(&mut core, &msg, &terrain, &frame, &mut last_odom_warn);
        }
        let out = tokio::task::block_in_place(|| core.step(now));
        if out.status.reason != last_reason {
            if out.status.reason.is_empty() {
                log::info!("normal operation");
            } else {
                log::info!("update at {now:.2}: {}", out.status.reason);
            }
            last_reason = out.status.reason.clone();
        }
        log::debug!(
            "t={now:.2} yaw rate {:.4} rad/s climb {:.2} m/s feasible {} ({}/{}) {:.1} ms",
            out.command.heading_rate_rad_s,
            out.command.climb_rate_m_s,
            out.command.feasible,
            out.status.feasible_count,
            out.status.candidates,
            out.status.solve_time_s * 1e3
        );
        let markers = core.markers(&out);
        send(&cmd_pub, "guidance_command", out.command).await;
        if let Some(tp) = &twist_pub {
            send(tp, "twist", out.twist).await;
        }
        last_status = Some(out.status.clone());
        send(&status_pub, "mpc_status", out.status).await;
        if !out.predicted.is_empty() {
            send(
                &pred_pub,
                "predicted_path",
                nav_path(&out.predicted, &terrain, now, &frame),
            )
            .await;
        }
        send(&marker_pub, "mpc_markers", markers).await;
    }
    log::info!("mpc_node shutting down");
    services.stop().await;
    Ok(())
}

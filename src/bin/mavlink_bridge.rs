//! `mavlink_bridge`: the MPC's GuidanceCommand to an autopilot over MAVLink 2 (UDP), the
//! autopilot's telemetry back as `nav_msgs/Odometry` in the map frame.
//!
//! Subscribes `guidance_command` (GuidanceCommand); publishes `odom` (nav_msgs/Odometry),
//! `bridge_status` (BridgeStatus, 1 Hz and on change) and `map_origin` (sensor_msgs/NavSatFix,
//! latched: the WGS84 position of the map origin). MAVLink: `mavlink_url` (default
//! `udpin:127.0.0.1:14550`, answering the sender). The logic is
//! `risk_guidance::ros::bridge_core`; this file is transport only: one thread reads MAVLink
//! (blocking with a 100 ms timeout), the tokio loop does everything else.

mod node_common;

use std::net::UdpSocket;
use std::pin::pin;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use futures::StreamExt;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavConnection, MavHeader, MavlinkVersion};

use node_common::*;
use risk_guidance::ros::bridge_core::{BridgeCore, BridgeOutput, BridgeParams};
use risk_guidance::ros::diagnostics;
use risk_guidance::ros::node_params::ParamTable;
use risk_guidance::ros::{BridgeStatus, DiagnosticArray, GuidanceCommand, NavSatFix, Odometry};

type Conn = mavlink::Connection<MavMessage>;

fn main() {
    catch_signals().or_exit();
    let (setup, params) = setup("mavlink_bridge").or_exit();
    let (p, model, table) = BridgeParams::read_declared(params)
        .map_err(params_error)
        .or_exit();
    let core = BridgeCore::new(p, model.terrain.georef())
        .context("the map frame has no WGS84 position")
        .or_exit();
    let p = core.params();
    let link = format!(
        "{:?} at {}, look-ahead {} s, link timeout {} s, command timeout {} s, map CRS EPSG:{}",
        p.autopilot,
        p.mavlink_url,
        p.lookahead_s,
        p.link_timeout_s,
        p.command_timeout_s,
        risk_guidance::geodesy::GeoConverter::new(model.terrain.georef())
            .ok()
            .and_then(|g| g.epsg())
            .map_or("?".to_string(), |c| c.to_string()),
    );
    log::info!(
        "{}",
        model_line(&model, &link, &p.common.frame_id, p.common.use_sim_time)
    );
    let conn = open(&p.mavlink_url).or_exit();
    block_on(run(setup, core, conn, table)).or_exit();
}

/// Opens the MAVLink UDP endpoint with a read timeout (so the reader thread can stop).
fn open(url: &str) -> Result<Arc<Conn>> {
    let (mode, addr) = url.split_once(':').with_context(|| {
        format!("mavlink_url {url:?}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    })?;
    let (socket, mode) = match mode {
        "udpin" => (
            UdpSocket::bind(addr).with_context(|| format!("mavlink_url {url:?}: bind"))?,
            mavlink::UdpMode::Udpin,
        ),
        "udpout" => {
            let s = UdpSocket::bind("0.0.0.0:0").context("mavlink_url: bind")?;
            s.connect(addr)
                .with_context(|| format!("mavlink_url {url:?}: connect"))?;
            (s, mavlink::UdpMode::Udpout)
        }
        other => bail!("mavlink_url {url:?}: transport {other:?} not supported (udpin, udpout)"),
    };
    socket.set_read_timeout(Some(Duration::from_millis(100)))?;
    let cfg = mavlink::UdpConfig::from_socket(socket, mode)?;
    let mut conn = mavlink::Connectable::connect::<MavMessage>(&cfg)
        .with_context(|| format!("mavlink_url {url:?}"))?;
    conn.set_protocol_version(MavlinkVersion::V2);
    conn.set_allow_recv_any_version(true);
    Ok(Arc::new(conn))
}

fn spawn_reader(
    conn: Arc<Conn>,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> tokio::sync::mpsc::Receiver<(MavHeader, MavMessage)> {
    let (tx, rx) = tokio::sync::mpsc::channel(256);
    std::thread::spawn(move || {
        let mut last_err = Instant::now() - Duration::from_secs(10);
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            match conn.recv() {
                Ok(m) => {
                    if tx.blocking_send(m).is_err() {
                        return;
                    }
                }
                Err(mavlink::error::MessageReadError::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(e) => {
                    // Undecodable frames (CRC, unknown id): counted by the peer's own stats;
                    // log at most once per second.
                    if last_err.elapsed() > Duration::from_secs(1) {
                        last_err = Instant::now();
                        log::warn!("MAVLink: {e}");
                    }
                }
            }
        }
    });
    rx
}

fn send_mavlink(conn: &Conn, base: &MavHeader, seq: &mut u8, out: &BridgeOutput) {
    for m in &out.mavlink {
        *seq = seq.wrapping_add(1);
        let header = MavHeader {
            sequence: *seq,
            ..*base
        };
        // udpin answers the last sender: nothing to send to before the autopilot spoke.
        if let Err(e) = conn.send(&header, m) {
            log::debug!("MAVLink send: {e}");
        }
    }
}

fn log_out(out: &BridgeOutput) {
    for (warn, line) in &out.log {
        if *warn {
            log::warn!("{line}");
        } else {
            log::info!("{line}");
        }
    }
}

async fn run(
    setup: NodeSetup,
    mut core: BridgeCore,
    conn: Arc<Conn>,
    table: ParamTable,
) -> Result<()> {
    let p = core.params().clone();
    let (ctx, mut node) = make_node(&setup)?;
    let (clock, clock_sub) = NodeClock::new(&mut node, &setup, p.common.use_sim_time)?;
    let odom_pub = publisher::<Odometry>(&mut node, &setup, "odom", reliable(10))?;
    let status_pub = publisher::<BridgeStatus>(&mut node, &setup, "bridge_status", reliable(10))?;
    let origin_pub = publisher::<NavSatFix>(&mut node, &setup, "map_origin", latched())?;
    let diag_pub = publisher::<DiagnosticArray>(&mut node, &setup, "/diagnostics", reliable(10))?;
    let cmd_sub =
        subscription::<GuidanceCommand>(&mut node, &setup, "guidance_command", reliable(10))?;
    let table = Arc::new(std::sync::Mutex::new(table));
    let mut services = start_services(&mut node, &ctx, &setup, table.clone())?;

    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut mav_rx = spawn_reader(Arc::clone(&conn), Arc::clone(&stop));
    let header = MavHeader {
        system_id: u32::from(p.system_id),
        component_id: p.component_id,
        sequence: 0,
    };
    let mut seq: u8 = 0;
    let t0 = Instant::now();
    let wall = move || t0.elapsed().as_secs_f64();
    let stamp = |clock: &NodeClock| clock.now().unwrap_or(0.0);
    send(&origin_pub, "map_origin", core.map_origin(stamp(&clock))?).await;

    let mut clock_stream = clock_sub.as_ref().map(|s| Box::pin(s.async_stream()));
    let mut cmds = pin!(cmd_sub.async_stream());
    let mut shutdown = Shutdown::new()?;
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    let mut last_status = f64::NEG_INFINITY;
    let mut last_diag = f64::NEG_INFINITY;
    log::info!("mavlink_bridge ready");
    loop {
        let out = tokio::select! {
            _ = shutdown.recv() => break,
            Some(c) = next_clock(&mut clock_stream) => { clock.on_clock(&c); continue; }
            Some(req) = services.sets.recv() => {
                node_common::services::answer_set(&table, req, |t, ch| {
                    let np = core.params().with_changes(t, ch)?;
                    core.set_params(np);
                    Ok(())
                });
                continue;
            }
            Some(m) = cmds.next() => match m {
                Ok((msg, _)) => core.on_command(&msg, wall(), stamp(&clock)),
                Err(e) => { log::warn!("guidance_command: undecodable message: {e:?}"); continue; }
            },
            Some((h, m)) = mav_rx.recv() => {
                let from = (u8::try_from(h.system_id).unwrap_or(0), h.component_id);
                core.on_mavlink(from, &m, wall(), stamp(&clock))
            }
            _ = tick.tick() => core.tick(wall(), stamp(&clock)),
        };
        log_out(&out);
        send_mavlink(&conn, &header, &mut seq, &out);
        if let Some(o) = out.odometry {
            send(&odom_pub, "odom", o).await;
        }
        let now = wall();
        if out.status_changed || now - last_status >= 1.0 {
            let st = core.status(now, stamp(&clock));
            if now - last_diag >= 1.0 {
                last_diag = now;
                let d = diagnostics::bridge(&setup.name, &st);
                send(
                    &diag_pub,
                    "diagnostics",
                    diagnostics::array(stamp(&clock), vec![d]),
                )
                .await;
            }
            last_status = now;
            send(&status_pub, "bridge_status", st).await;
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    log::info!("mavlink_bridge shutting down");
    services.stop().await;
    Ok(())
}

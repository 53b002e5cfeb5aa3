//! `mavlink_bridge`'s logic without sockets: what goes out for a command, when nothing may go
//! out, retries, and the parameter checks. (The binary against a real MAVLink peer:
//! `tests/ros/test_mavlink.py`.)

use mavlink::dialects::ardupilotmega::{
    COMMAND_ACK_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavMessage,
    MavModeFlag, MavResult, MavState, MavType,
};
use risk_guidance::geo::MapPoint;
use risk_guidance::geodesy::GeoConverter;
use risk_guidance::ros::bridge_core::{BridgeCore, BridgeParams};
use risk_guidance::ros::params::ParamSet;
use risk_guidance::ros::{BridgeStatus, GuidanceCommand};

const AP: (u8, u8) = (1, 1);

fn params(extra: &[(&str, &str)]) -> Result<(BridgeParams, risk_guidance::sim::Scenario), String> {
    let overrides: Vec<(String, String)> = extra
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let p =
        ParamSet::from_texts("mavlink_bridge", "/", &[], &overrides).map_err(|e| e.to_string())?;
    BridgeParams::read(p).map_err(|e| e.to_string())
}

fn heartbeat(custom_mode: u32) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn report(geo: &GeoConverter, x: f64, y: f64) -> MavMessage {
    let (lat, lon) = geo.to_wgs84(MapPoint { x_m: x, y_m: y }).unwrap();
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: 1,
        lat: (lat * 1e7).round() as i32,
        lon: (lon * 1e7).round() as i32,
        alt: 1_500_000,
        relative_alt: 0,
        vx: 0,
        vy: 22_000,
        vz: 0,
        hdg: 9000,
    })
}

fn command(w: f64) -> GuidanceCommand {
    GuidanceCommand {
        heading_rate_rad_s: w,
        climb_rate_m_s: 1.0,
        ground_speed_m_s: 220.0,
        feasible: true,
        ..Default::default()
    }
}

fn count_commands(msgs: &[MavMessage]) -> usize {
    msgs.iter()
        .filter(|m| matches!(m, MavMessage::COMMAND_INT(_)))
        .count()
}

#[test]
fn commands_go_out_only_with_a_live_guided_link_and_are_retried_until_acknowledged() {
    let (p, model) = params(&[]).unwrap();
    let geo = GeoConverter::new(model.terrain.georef()).unwrap();
    let mut b = BridgeCore::new(p, model.terrain.georef()).unwrap();
    // GIVEN no autopilot yet WHEN a command arrives THEN nothing is sent, and the status says why.
    let out = b.on_command(&command(0.05), 0.0, 0.0);
    assert_eq!(count_commands(&out.mavlink), 0);
    let st = b.status(0.0, 0.0);
    assert_eq!(st.link, BridgeStatus::LINK_WAITING);
    assert!(
        st.reason.contains("waiting for the autopilot"),
        "{}",
        st.reason
    );
    // The bridge's own heartbeat goes out regardless.
    let out = b.tick(0.1, 0.0);
    assert!(matches!(out.mavlink[0], MavMessage::HEARTBEAT(_)));
    // GIVEN a GUIDED autopilot with a fix WHEN a command arrives THEN heading, altitude, speed.
    b.on_mavlink(AP, &heartbeat(15), 0.2, 0.0);
    let odom = b
        .on_mavlink(AP, &report(&geo, 5000.0, 6000.0), 0.3, 0.0)
        .odometry
        .unwrap();
    assert!((odom.pose.pose.position.x - 5000.0).abs() < 0.02);
    let out = b.on_command(&command(0.05), 0.4, 0.0);
    let cmds: Vec<MavCmd> = out
        .mavlink
        .iter()
        .filter_map(|m| match m {
            MavMessage::COMMAND_INT(c) => Some(c.command),
            _ => None,
        })
        .collect();
    assert_eq!(
        cmds,
        [
            MavCmd::MAV_CMD_GUIDED_CHANGE_HEADING,
            MavCmd::MAV_CMD_GUIDED_CHANGE_ALTITUDE,
            MavCmd::MAV_CMD_GUIDED_CHANGE_SPEED
        ]
    );
    // Two acknowledged, the heading not: only the heading is resent, max_retries (2) times.
    for c in [
        MavCmd::MAV_CMD_GUIDED_CHANGE_ALTITUDE,
        MavCmd::MAV_CMD_GUIDED_CHANGE_SPEED,
    ] {
        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: c,
            result: MavResult::MAV_RESULT_ACCEPTED,
        });
        b.on_mavlink(AP, &ack, 0.5, 0.0);
    }
    b.on_mavlink(AP, &heartbeat(15), 1.0, 0.0);
    assert_eq!(count_commands(&b.tick(1.0, 0.0).mavlink), 1);
    b.on_mavlink(AP, &heartbeat(15), 1.6, 0.0);
    assert_eq!(count_commands(&b.tick(1.6, 0.0).mavlink), 1);
    let out = b.tick(2.2, 0.0);
    assert_eq!(count_commands(&out.mavlink), 0);
    assert!(
        b.status(2.2, 0.0).reason.contains("no COMMAND_ACK"),
        "{}",
        b.status(2.2, 0.0).reason
    );
    // A refusal is shown.
    b.on_command(&command(0.0), 2.3, 0.0);
    let nack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_GUIDED_CHANGE_SPEED,
        result: MavResult::MAV_RESULT_DENIED,
    });
    b.on_mavlink(AP, &nack, 2.4, 0.0);
    let st = b.status(2.4, 0.0);
    assert_eq!(st.acks_rejected, 1);
    assert!(st.reason.contains("refused"), "{}", st.reason);
    // GIVEN the heartbeats stop WHEN the timeout (3 s) passes THEN lost, and nothing is sent.
    b.tick(4.0, 0.0);
    assert_eq!(b.status(4.0, 0.0).link, BridgeStatus::LINK_UP);
    let out = b.tick(4.7, 0.0);
    assert!(out.log.iter().any(|(w, l)| *w && l.contains("link lost")));
    assert_eq!(b.status(4.7, 0.0).link, BridgeStatus::LINK_LOST);
    assert_eq!(
        count_commands(&b.on_command(&command(0.02), 4.8, 0.0).mavlink),
        0
    );
    // ... until a heartbeat returns.
    b.on_mavlink(AP, &heartbeat(15), 6.0, 0.0);
    assert_eq!(
        count_commands(&b.on_command(&command(0.02), 6.1, 0.0).mavlink),
        3
    );
    // A heartbeat of another mode (RTL) stops the commands; a GCS heartbeat does not count.
    b.on_mavlink(AP, &heartbeat(11), 6.5, 0.0);
    assert_eq!(
        count_commands(&b.on_command(&command(0.02), 6.6, 0.0).mavlink),
        0
    );
    let gcs = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..match heartbeat(15) {
            MavMessage::HEARTBEAT(h) => h,
            _ => unreachable!(),
        }
    });
    b.on_mavlink((255, 190), &gcs, 6.7, 0.0);
    assert_eq!(
        count_commands(&b.on_command(&command(0.02), 6.8, 0.0).mavlink),
        0
    );
}

#[test]
fn bad_commands_and_reports_are_refused_by_name_and_change_nothing() {
    let (p, model) = params(&[]).unwrap();
    let geo = GeoConverter::new(model.terrain.georef()).unwrap();
    let mut b = BridgeCore::new(p, model.terrain.georef()).unwrap();
    b.on_mavlink(AP, &heartbeat(15), 0.0, 0.0);
    b.on_mavlink(AP, &report(&geo, 5000.0, 6000.0), 0.0, 0.0);
    let out = b.on_command(&command(f64::NAN), 0.1, 0.0);
    assert_eq!(count_commands(&out.mavlink), 0);
    let st = b.status(0.1, 0.0);
    assert!(
        st.reason
            .contains("guidance_command.heading_rate_rad_s = NaN"),
        "{}",
        st.reason
    );
    assert!(
        b.status(0.1, 0.0).command_age_s < 0.0,
        "no command accepted"
    );
    let no_fix = MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA::default());
    let out = b.on_mavlink(AP, &no_fix, 0.2, 0.0);
    assert!(out.odometry.is_none());
    let st = b.status(0.2, 0.0);
    assert_eq!(st.telemetry_rejected, 1);
    assert!(st.reason.contains("no position fix"), "{}", st.reason);
}

#[test]
fn valid_until_bounds_the_targets_and_ends_the_command() {
    use risk_guidance::ros::Time;
    let (p, model) = params(&[]).unwrap();
    let geo = GeoConverter::new(model.terrain.georef()).unwrap();
    let mut b = BridgeCore::new(p, model.terrain.georef()).unwrap();
    b.on_mavlink(AP, &heartbeat(15), 0.0, 100.0);
    b.on_mavlink(AP, &report(&geo, 5000.0, 6000.0), 0.0, 100.0);
    let heading_target = |out: &risk_guidance::ros::bridge_core::BridgeOutput| {
        out.mavlink.iter().find_map(|m| match m {
            MavMessage::COMMAND_INT(c) if c.command == MavCmd::MAV_CMD_GUIDED_CHANGE_HEADING => {
                Some(f64::from(c.param2))
            }
            _ => None,
        })
    };
    // GIVEN a command valid for 2 s more (less than the 4.5 s look-ahead) WHEN sent THEN the
    // heading target turns 0.1 rad/s for 2 s only (course 90 deg east, ENU +ω lowers it).
    let mut c = command(0.1);
    c.valid_until = Time {
        sec: 102,
        nanosec: 0,
    };
    let out = b.on_command(&c, 0.1, 100.0);
    let h = heading_target(&out).unwrap();
    // The map's grid north is within a degree of true north here: compare the turn only.
    let mut c0 = command(0.0);
    c0.valid_until = Time {
        sec: 102,
        nanosec: 0,
    };
    let h0 = heading_target(&b.on_command(&c0, 0.2, 100.0)).unwrap();
    assert!(((h0 - h) - 0.2f64.to_degrees()).abs() < 1e-3, "{h0} - {h}");
    // After valid_until the setpoints stop and the status says why.
    b.on_mavlink(AP, &heartbeat(15), 0.5, 102.5);
    let st = b.status(0.5, 102.5);
    assert!(
        !st.commanding && st.reason.contains("expired"),
        "{}",
        st.reason
    );
    // A command already expired on arrival is refused by name and changes nothing.
    let mut old = command(0.3);
    old.valid_until = Time {
        sec: 101,
        nanosec: 0,
    };
    assert_eq!(count_commands(&b.on_command(&old, 0.6, 102.5).mavlink), 0);
    assert!(
        b.status(0.6, 102.5)
            .reason
            .contains("guidance_command.valid_until")
    );
}

#[test]
fn the_px4_stream_keeps_its_rate_whatever_the_tick() {
    let (p, model) = params(&[("autopilot", "px4")]).unwrap();
    let geo = GeoConverter::new(model.terrain.georef()).unwrap();
    let mut b = BridgeCore::new(p, model.terrain.georef()).unwrap();
    let px4_hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        custom_mode: 6 << 16,
        ..match heartbeat(0) {
            MavMessage::HEARTBEAT(h) => h,
            _ => unreachable!(),
        }
    });
    b.on_mavlink(AP, &px4_hb, 0.0, 0.0);
    b.on_mavlink(AP, &report(&geo, 5000.0, 6000.0), 0.0, 0.0);
    b.on_command(&command(0.05), 0.0, 0.0);
    // GIVEN a 30 ms loop tick (not a divisor of the 0.2 s period) WHEN run for 10 s on one
    // command THEN 50 setpoints (5 Hz), never two within one tick.
    let mut n = 0;
    for k in 1..=333 {
        let t = f64::from(k) * 0.03;
        let setpoints = |o: &risk_guidance::ros::bridge_core::BridgeOutput| {
            o.mavlink
                .iter()
                .filter(|m| matches!(m, MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)))
                .count()
        };
        if k % 30 == 0 {
            b.on_mavlink(AP, &px4_hb, t, 0.0);
        }
        let sent = setpoints(&b.tick(t, 0.0));
        assert!(sent <= 1);
        n += sent;
    }
    // (Spacing each send a period after the previous one would give 10 / 0.21 = 47.)
    assert!((49..=51).contains(&n), "{n} setpoints in 10 s");
}

#[test]
fn parameters_are_checked_by_name() {
    let e = params(&[("autopilot", "inav")]).unwrap_err();
    assert!(e.contains("autopilot") && e.contains("inav"), "{e}");
    let e = params(&[("target_system", "1.5")]).unwrap_err();
    assert!(e.contains("target_system") && e.contains("integer"), "{e}");
    let e = params(&[("stream_period_s", "1.0")]).unwrap_err();
    assert!(e.contains("stream_period_s"), "{e}");
    let e = params(&[("mavlink_url", "")]).unwrap_err();
    assert!(e.contains("mavlink_url"), "{e}");
    let e = params(&[("lookahead_s", ".nan")]).unwrap_err();
    assert!(e.contains("lookahead_s"), "{e}");
}

#[test]
fn synthetic_terrain_without_a_georef_has_no_place_on_earth() {
    use risk_guidance::geo::Georef;
    let (p, _) = params(&[]).unwrap();
    let e = BridgeCore::new(p, &Georef::synthetic()).err().unwrap();
    assert!(e.to_string().contains("terrain.georef"), "{e}");
}

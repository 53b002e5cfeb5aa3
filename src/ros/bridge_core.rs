//! `mavlink_bridge`'s logic as a plain state machine (no sockets, no DDS): GuidanceCommand in
//! -> MAVLink setpoints out, MAVLink telemetry in -> `nav_msgs/Odometry` out, heartbeats both
//! ways, link supervision, acknowledgements and retries. The binary adds only transport.
//!
//! Clocks: `wall_s` (monotonic seconds) for everything about the link — heartbeats, ages,
//! retries, the PX4 stream; `stamp_s` (the node clock: `/clock` under `use_sim_time`) for the
//! odometry stamps.

use mavlink::dialects::ardupilotmega::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavMessage, MavModeFlag,
    MavResult, MavState, MavType,
};

use super::convert::header;
use super::node_params::{ParamTable, ParamValue, reread};
use super::params::{CommonParams, ParamError, ParamSet, read_node_and_model};
use super::{BridgeStatus, GuidanceCommand, NavSatFix, Odometry};
use crate::autopilot::AutopilotKind;
use crate::autopilot::link::{LinkEvent, LinkMonitor, LinkState};
use crate::autopilot::setpoints::{
    RateCommand, ardupilot_messages, guided_targets, px4_message, px4_path_setpoint,
};
use crate::autopilot::telemetry::{PositionReport, to_map_state};
use crate::geodesy::{GeoConverter, GeoError};
use crate::sim::Scenario;

/// The bridge's parameters (section `mavlink_bridge` of the params file).
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeParams {
    /// Keys every node reads (frame, clock, scenario / DEM: the map's georeference).
    pub common: CommonParams,
    /// MAVLink address (`udpin:HOST:PORT` listens and answers the sender; `udpout:HOST:PORT`
    /// sends to a fixed peer).
    pub mavlink_url: String,
    /// `ardupilot` or `px4`.
    pub autopilot: AutopilotKind,
    /// The autopilot's system id (0: learn it from the first autopilot heartbeat).
    pub target_system: u8,
    /// The autopilot's component id (0: learn it).
    pub target_component: u8,
    /// The bridge's own system id (a companion computer shares the vehicle's).
    pub system_id: u8,
    /// The bridge's own component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    pub component_id: u8,
    /// Look-ahead τ over which the commanded rates are integrated into targets [s].
    pub lookahead_s: f64,
    /// The link is lost after this long without an autopilot heartbeat [s, wall].
    pub link_timeout_s: f64,
    /// A command older than this is not sent (and the PX4 stream stops) [s, wall].
    pub command_timeout_s: f64,
    /// Own heartbeat period [s, wall].
    pub heartbeat_period_s: f64,
    /// PX4 setpoint stream period [s, wall] (PX4 needs > 2 Hz).
    pub stream_period_s: f64,
    /// An unacknowledged ArduPilot command is resent after this [s, wall] …
    pub ack_timeout_s: f64,
    /// … at most this many times.
    pub max_retries: u32,
    /// Odometry `child_frame_id`.
    pub child_frame_id: String,
}

impl BridgeParams {
    /// Reads the bridge's parameters and loads the model (for its georeference).
    pub fn read(p: ParamSet) -> Result<(BridgeParams, Scenario), ParamError> {
        Self::read_declared(p).map(|(a, b, _)| (a, b))
    }

    /// As [`BridgeParams::read`], also returning the node's parameter table (every parameter
    /// declared, [`BRIDGE_DYNAMIC`] settable at run time).
    pub fn read_declared(p: ParamSet) -> Result<(BridgeParams, Scenario, ParamTable), ParamError> {
        read_node_and_model(p, Self::read_node, |o| &o.common, BRIDGE_DYNAMIC)
    }

    /// These parameters with run-time `changes` (of [`BRIDGE_DYNAMIC`] keys, already checked
    /// by `table`) re-validated by the start-up rules.
    pub fn with_changes(
        &self,
        table: &ParamTable,
        changes: &[(String, ParamValue)],
    ) -> Result<BridgeParams, String> {
        let n = reread(table, changes, Self::read_node)?;
        Ok(BridgeParams {
            link_timeout_s: n.link_timeout_s,
            command_timeout_s: n.command_timeout_s,
            ack_timeout_s: n.ack_timeout_s,
            max_retries: n.max_retries,
            ..self.clone()
        })
    }

    /// The node-level keys (no model).
    fn read_node(p: &mut ParamSet) -> Result<BridgeParams, ParamError> {
        let common = CommonParams::read(p)?;
        let autopilot_s = p.string("autopilot", "ardupilot")?;
        let autopilot = autopilot_s
            .parse::<AutopilotKind>()
            .map_err(|m| ParamError::Value {
                key: "autopilot".into(),
                value: autopilot_s.clone(),
                message: m,
            })?;
        let id = |p: &mut ParamSet, key: &str, default: i64, lo: i64| -> Result<u8, ParamError> {
            Ok(p.integer(key, default, lo, 255)? as u8)
        };
        let out = BridgeParams {
            mavlink_url: p.string("mavlink_url", "udpin:127.0.0.1:14550")?,
            autopilot,
            target_system: id(p, "target_system", 0, 0)?,
            target_component: id(p, "target_component", 0, 0)?,
            system_id: id(p, "system_id", 1, 1)?,
            component_id: id(p, "component_id", 191, 1)?,
            lookahead_s: p.positive_at_most("lookahead_s", 4.5, 60.0)?,
            link_timeout_s: p.positive_at_most("link_timeout_s", 3.0, 600.0)?,
            command_timeout_s: p.positive_at_most("command_timeout_s", 10.0, 600.0)?,
            heartbeat_period_s: p.positive_at_most("heartbeat_period_s", 1.0, 10.0)?,
            stream_period_s: p.positive_at_most("stream_period_s", 0.2, 0.5)?,
            ack_timeout_s: p.positive_at_most("ack_timeout_s", 0.5, 10.0)?,
            max_retries: p.integer("max_retries", 2, 0, 10)? as u32,
            child_frame_id: p.string("child_frame_id", "base_link")?,
            common,
        };
        if out.mavlink_url.is_empty() {
            return Err(ParamError::Value {
                key: "mavlink_url".into(),
                value: String::new(),
                message: "give udpin:HOST:PORT or udpout:HOST:PORT".into(),
            });
        }
        Ok(out)
    }
}

/// The bridge's parameters settable at run time (its timeouts and retries).
pub const BRIDGE_DYNAMIC: &[&str] = &[
    "link_timeout_s",
    "command_timeout_s",
    "ack_timeout_s",
    "max_retries",
];

/// How long a rejection stays in `BridgeStatus.reason` [s, wall].
pub const REJECTION_SHOW_S: f64 = 5.0;

/// One ArduPilot command waiting for its acknowledgement.
#[derive(Debug, Clone)]
struct Pending {
    message: MavMessage,
    sent_wall_s: f64,
    retries: u32,
}

/// The command in force.
#[derive(Debug, Clone, Copy)]
struct HeldCommand {
    cmd: RateCommand,
    /// Wall time of its arrival [s].
    wall_s: f64,
    /// Its `valid_until` on the node clock [s] (None: not stated).
    valid_until_s: Option<f64>,
}

/// What handling an input produced.
#[derive(Debug, Default)]
pub struct BridgeOutput {
    /// MAVLink messages to send, in order.
    pub mavlink: Vec<MavMessage>,
    /// Odometry to publish.
    pub odometry: Option<Odometry>,
    /// Log lines (`(warn, text)`): link and mode changes, rejections.
    pub log: Vec<(bool, String)>,
    /// The status changed (publish it now, not only at 1 Hz).
    pub status_changed: bool,
}

/// The bridge.
pub struct BridgeCore {
    p: BridgeParams,
    geo: GeoConverter,
    link: LinkMonitor,
    target: Option<(u8, u8)>,
    command: Option<HeldCommand>,
    /// The node clock at the latest input [s] (for `valid_until`).
    node_now_s: f64,
    report: Option<PositionReport>,
    attitude: Option<ATTITUDE_DATA>,
    course_rad: Option<f64>,
    pending: Vec<(MavCmd, Pending)>,
    last_heartbeat_sent_s: Option<f64>,
    last_stream_s: Option<f64>,
    status: BridgeStatus,
    was_commanding: bool,
    last_reject_log_s: f64,
    /// The latest rejection (input, setpoint or acknowledgement) and when [s, wall].
    last_reject: Option<(String, f64)>,
}

impl BridgeCore {
    /// A bridge for a terrain's georeference.
    pub fn new(p: BridgeParams, georef: &crate::geo::Georef) -> Result<Self, GeoError> {
        let geo = GeoConverter::new(georef)?;
        let target = (p.target_system != 0 && p.target_component != 0)
            .then_some((p.target_system, p.target_component));
        Ok(BridgeCore {
            link: LinkMonitor::new(p.autopilot, p.link_timeout_s),
            geo,
            target,
            command: None,
            node_now_s: f64::NEG_INFINITY,
            report: None,
            attitude: None,
            course_rad: None,
            pending: Vec::new(),
            last_heartbeat_sent_s: None,
            last_stream_s: None,
            status: BridgeStatus::default(),
            was_commanding: false,
            last_reject_log_s: f64::NEG_INFINITY,
            last_reject: None,
            p,
        })
    }

    /// Applies validated run-time parameters ([`BridgeParams::with_changes`]).
    pub fn set_params(&mut self, p: BridgeParams) {
        self.link.set_timeout(p.link_timeout_s);
        self.p = p;
    }

    /// The parameters.
    pub fn params(&self) -> &BridgeParams {
        &self.p
    }

    /// The WGS84 position of the map origin, latched on `map_origin`.
    pub fn map_origin(&self, stamp_s: f64) -> Result<NavSatFix, GeoError> {
        super::convert::map_origin(&self.geo, stamp_s, &self.p.common.frame_id)
    }

    /// The bridge's own heartbeat (an onboard controller, no autopilot).
    pub fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn command_fresh(&self, wall_s: f64) -> bool {
        self.command.is_some_and(|c| {
            wall_s - c.wall_s <= self.p.command_timeout_s
                && c.valid_until_s.is_none_or(|v| self.node_now_s <= v)
        })
    }

    /// The look-ahead for the command in force: `lookahead_s`, cut to what is left of its
    /// validity (the targets run out when the command does).
    fn lookahead_s(&self) -> f64 {
        match self.command.and_then(|c| c.valid_until_s) {
            Some(v) => self.p.lookahead_s.min(v - self.node_now_s).max(0.0),
            None => self.p.lookahead_s,
        }
    }

    fn commanding(&self, wall_s: f64) -> bool {
        self.link.may_command()
            && self.target.is_some()
            && self.command_fresh(wall_s)
            && self.report.is_some()
    }

    /// Why setpoints are not going out (empty when they are).
    fn why_not(&self, wall_s: f64) -> String {
        match self.link.state() {
            LinkState::Waiting => return "waiting for the autopilot's heartbeat".into(),
            LinkState::Lost => {
                return format!(
                    "link lost: no heartbeat for {:.1} s (timeout {} s); not commanding",
                    self.link.heartbeat_age_s(wall_s).unwrap_or(0.0),
                    self.p.link_timeout_s
                );
            }
            LinkState::Up => {}
        }
        if !self.link.may_command() {
            let mode = self.link.custom_mode().unwrap_or(0);
            return match self.p.autopilot {
                AutopilotKind::Ardupilot => {
                    format!("autopilot not in GUIDED (custom_mode {mode}); not commanding")
                }
                AutopilotKind::Px4 => format!("autopilot custom_mode {mode}; not commanding"),
            };
        }
        if self.report.is_none() {
            return "no position report (GLOBAL_POSITION_INT) yet".into();
        }
        match self.command {
            None => "no guidance command yet".into(),
            Some(c) if wall_s - c.wall_s > self.p.command_timeout_s => format!(
                "last guidance command {:.1} s old (timeout {} s): setpoints stopped",
                wall_s - c.wall_s,
                self.p.command_timeout_s
            ),
            Some(HeldCommand {
                valid_until_s: Some(v),
                ..
            }) if self.node_now_s > v => format!(
                "guidance command expired (valid_until {v:.2} s, node clock {:.2} s): setpoints stopped",
                self.node_now_s
            ),
            _ => String::new(),
        }
    }

    /// The setpoints of the current command from the latest fix.
    fn setpoints(&mut self, wall_s: f64, out: &mut BridgeOutput) {
        let (Some(HeldCommand { cmd, .. }), Some(r), Some(course), Some(target)) =
            (self.command, self.report, self.course_rad, self.target)
        else {
            return;
        };
        let fix = r.fix(course);
        let tau = self.lookahead_s();
        match self.p.autopilot {
            AutopilotKind::Ardupilot => match guided_targets(&cmd, &fix, &self.geo, tau) {
                Ok(t) => {
                    for m in ardupilot_messages(&t, target) {
                        if let MavMessage::COMMAND_INT(c) = &m {
                            self.pending.retain(|(k, _)| *k != c.command);
                            self.pending.push((
                                c.command,
                                Pending {
                                    message: m.clone(),
                                    sent_wall_s: wall_s,
                                    retries: 0,
                                },
                            ));
                        }
                        out.mavlink.push(m);
                    }
                }
                Err(e) => self.reject(wall_s, format!("setpoint not sent: {e}"), out),
            },
            AutopilotKind::Px4 => match px4_path_setpoint(&cmd, &fix, tau) {
                Ok(t) => {
                    out.mavlink.push(px4_message(&t, r.time_boot_ms, target));
                    self.last_stream_s = Some(wall_s);
                }
                Err(e) => self.reject(wall_s, format!("setpoint not sent: {e}"), out),
            },
        }
    }

    fn reject(&mut self, wall_s: f64, what: String, out: &mut BridgeOutput) {
        // At telemetry rates: one log line per second; the status keeps the latest.
        if wall_s - self.last_reject_log_s >= 1.0 {
            self.last_reject_log_s = wall_s;
            out.log.push((true, what.clone()));
        }
        self.last_reject = Some((what, wall_s));
        out.status_changed = true;
    }

    /// A `GuidanceCommand` from the MPC; `stamp_s` is the node clock.
    pub fn on_command(&mut self, msg: &GuidanceCommand, wall_s: f64, stamp_s: f64) -> BridgeOutput {
        let mut out = BridgeOutput::default();
        self.node_now_s = stamp_s;
        let cmd = RateCommand {
            heading_rate_rad_s: msg.heading_rate_rad_s,
            climb_rate_m_s: msg.climb_rate_m_s,
            ground_speed_m_s: msg.ground_speed_m_s,
        };
        if let Err(e) = cmd.validate() {
            self.reject(
                wall_s,
                format!("rejected guidance_command.{e}; keeping the previous command"),
                &mut out,
            );
            return out;
        }
        let valid_until_s = (msg.valid_until != super::Time::default())
            .then(|| super::convert::time_s(&msg.valid_until));
        if let Some(v) = valid_until_s
            && v <= stamp_s
        {
            self.reject(
                wall_s,
                format!(
                    "rejected guidance_command.valid_until = {v:.3} s: expired at arrival (node clock {stamp_s:.3} s)"
                ),
                &mut out,
            );
            return out;
        }
        self.command = Some(HeldCommand {
            cmd,
            wall_s,
            valid_until_s,
        });
        if self.commanding(wall_s) {
            self.setpoints(wall_s, &mut out);
        }
        self.note_commanding(wall_s, &mut out);
        self.count_setpoints(&out);
        out
    }

    fn note_commanding(&mut self, wall_s: f64, out: &mut BridgeOutput) {
        let now = self.commanding(wall_s);
        if now != self.was_commanding {
            self.was_commanding = now;
            out.status_changed = true;
            if now {
                out.log.push((false, "commanding the autopilot".into()));
            } else {
                out.log.push((true, self.why_not(wall_s)));
            }
        }
    }

    /// A MAVLink message from `(system, component)`; `stamp_s` is the node clock.
    pub fn on_mavlink(
        &mut self,
        from: (u8, u8),
        msg: &MavMessage,
        wall_s: f64,
        stamp_s: f64,
    ) -> BridgeOutput {
        let mut out = BridgeOutput::default();
        self.node_now_s = stamp_s;
        let from_autopilot = self.target.is_none_or(|t| t.0 == from.0);
        match msg {
            MavMessage::HEARTBEAT(h) => {
                // Only an autopilot's heartbeat keeps the link up (not a GCS or a camera).
                if h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID || !from_autopilot {
                    return out;
                }
                if self.target.is_none() {
                    let t = (
                        if self.p.target_system == 0 {
                            from.0
                        } else {
                            self.p.target_system
                        },
                        if self.p.target_component == 0 {
                            from.1
                        } else {
                            self.p.target_component
                        },
                    );
                    self.target = Some(t);
                    out.log.push((
                        false,
                        format!("autopilot is system {} component {}", t.0, t.1),
                    ));
                }
                for e in self.link.on_heartbeat(wall_s, h.custom_mode) {
                    out.status_changed = true;
                    out.log.push(match e {
                        LinkEvent::Up { after_s } if after_s > 0.0 => (
                            false,
                            format!("link up again after {after_s:.1} s without heartbeat"),
                        ),
                        LinkEvent::Up { .. } => (false, "link up: autopilot heartbeat".into()),
                        LinkEvent::Mode {
                            commandable,
                            custom_mode,
                        } => (
                            !commandable,
                            format!(
                                "autopilot custom_mode {custom_mode}: {}",
                                if commandable {
                                    "commandable"
                                } else {
                                    "not the command mode"
                                }
                            ),
                        ),
                        LinkEvent::Lost { silent_s } => {
                            (true, format!("link lost after {silent_s:.1} s"))
                        }
                    });
                }
            }
            MavMessage::GLOBAL_POSITION_INT(g) if from_autopilot => {
                match PositionReport::decode(g).and_then(|r| {
                    let course = r.course_rad(self.course_rad).ok_or(
                        crate::autopilot::telemetry::TelemetryError::Invalid {
                            field: "hdg",
                            value: i64::from(g.hdg),
                            reason: "no course: slower than 1 m/s and no heading",
                        },
                    )?;
                    let s = to_map_state(&r, course, self.attitude.as_ref(), &self.geo)?;
                    Ok((r, course, s))
                }) {
                    Ok((r, course, s)) => {
                        self.report = Some(r);
                        self.course_rad = Some(course);
                        self.status.telemetry_received += 1;
                        out.odometry = Some(super::convert::map_odometry(
                            &header(stamp_s, &self.p.common.frame_id),
                            &self.p.child_frame_id,
                            [s.x_m, s.y_m, s.z_m],
                            s.yaw_rad,
                            [s.speed_m_s, s.climb_m_s, s.yaw_rate_rad_s],
                        ));
                    }
                    Err(e) => {
                        self.status.telemetry_rejected += 1;
                        self.reject(wall_s, format!("rejected telemetry: {e}"), &mut out);
                    }
                }
            }
            MavMessage::ATTITUDE(a) if from_autopilot => self.attitude = Some(a.clone()),
            MavMessage::COMMAND_ACK(a) if from_autopilot => self.on_ack(a, wall_s, &mut out),
            _ => {}
        }
        self.note_commanding(wall_s, &mut out);
        out
    }

    fn on_ack(&mut self, a: &COMMAND_ACK_DATA, wall_s: f64, out: &mut BridgeOutput) {
        let Some(i) = self.pending.iter().position(|(k, _)| *k == a.command) else {
            return;
        };
        if a.result == MavResult::MAV_RESULT_IN_PROGRESS {
            return;
        }
        self.pending.remove(i);
        if a.result == MavResult::MAV_RESULT_ACCEPTED {
            self.status.acks_accepted += 1;
            if self
                .last_reject
                .as_ref()
                .is_some_and(|(r, _)| r.starts_with("autopilot refused"))
            {
                self.last_reject = None;
                out.status_changed = true;
            }
        } else {
            self.status.acks_rejected += 1;
            self.reject(
                wall_s,
                format!("autopilot refused {:?}: {:?}", a.command, a.result),
                out,
            );
        }
    }

    /// Periodic work at `wall_s` (`stamp_s`: the node clock): own heartbeat, link timeout, ArduPilot retries, the PX4
    /// setpoint stream.
    pub fn tick(&mut self, wall_s: f64, stamp_s: f64) -> BridgeOutput {
        let mut out = BridgeOutput::default();
        self.node_now_s = stamp_s;
        if self
            .last_heartbeat_sent_s
            .is_none_or(|t| wall_s - t >= self.p.heartbeat_period_s)
        {
            self.last_heartbeat_sent_s = Some(wall_s);
            out.mavlink.push(Self::heartbeat());
        }
        if let Some(LinkEvent::Lost { silent_s }) = self.link.tick(wall_s) {
            out.status_changed = true;
            out.log.push((
                true,
                format!(
                    "link lost: no autopilot heartbeat for {silent_s:.1} s; setpoints stop until it returns"
                ),
            ));
            self.pending.clear();
        }
        let commanding = self.commanding(wall_s);
        if commanding {
            match self.p.autopilot {
                AutopilotKind::Ardupilot => {
                    let (timeout, max) = (self.p.ack_timeout_s, self.p.max_retries);
                    let mut dropped = Vec::new();
                    for (k, pend) in self.pending.iter_mut() {
                        if wall_s - pend.sent_wall_s < timeout {
                            continue;
                        }
                        if pend.retries < max {
                            pend.retries += 1;
                            pend.sent_wall_s = wall_s;
                            out.mavlink.push(pend.message.clone());
                        } else {
                            dropped.push(*k);
                        }
                    }
                    for k in dropped {
                        self.pending.retain(|(c, _)| *c != k);
                        self.reject(
                            wall_s,
                            format!(
                                "no COMMAND_ACK for {k:?} after {} retries",
                                self.p.max_retries
                            ),
                            &mut out,
                        );
                    }
                }
                AutopilotKind::Px4 => {
                    // On a fixed schedule (a send at the first tick past each due time), so the
                    // rate is 1 / stream_period_s whatever the loop's tick.
                    let period = self.p.stream_period_s;
                    let due = self.last_stream_s.map_or(wall_s, |t| t + period);
                    if wall_s >= due {
                        self.setpoints(wall_s, &mut out);
                        // Keep the schedule unless it fell a whole period behind.
                        self.last_stream_s = Some(if wall_s - due < period { due } else { wall_s });
                    }
                }
            }
        }
        self.note_commanding(wall_s, &mut out);
        self.count_setpoints(&out);
        out
    }

    /// Adds the setpoints of `out` (everything but heartbeats) to the status counter.
    fn count_setpoints(&mut self, out: &BridgeOutput) {
        self.status.setpoints_sent += out
            .mavlink
            .iter()
            .filter(|m| !matches!(m, MavMessage::HEARTBEAT(_)))
            .count() as u32;
    }

    /// The status now.
    pub fn status(&self, wall_s: f64, stamp_s: f64) -> BridgeStatus {
        let mut s = self.status.clone();
        s.header = header(stamp_s, &self.p.common.frame_id);
        s.link = match self.link.state() {
            LinkState::Waiting => BridgeStatus::LINK_WAITING,
            LinkState::Up => BridgeStatus::LINK_UP,
            LinkState::Lost => BridgeStatus::LINK_LOST,
        };
        s.heartbeat_age_s = self.link.heartbeat_age_s(wall_s).unwrap_or(-1.0);
        s.custom_mode = self.link.custom_mode().unwrap_or(0);
        s.commanding = self.commanding(wall_s);
        s.command_age_s = self.command.map(|c| wall_s - c.wall_s).unwrap_or(-1.0);
        s.link_losses = self.link.losses();
        // Why setpoints are not going out, then a rejection of the last REJECTION_SHOW_S.
        let mut parts = vec![self.why_not(wall_s)];
        if let Some((r, t)) = &self.last_reject
            && wall_s - t <= REJECTION_SHOW_S
        {
            parts.push(r.clone());
        }
        s.reason = parts
            .into_iter()
            .filter(|p| !p.is_empty())
            .collect::<Vec<_>>()
            .join("; ");
        s
    }
}

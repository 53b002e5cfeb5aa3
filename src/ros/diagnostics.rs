//! `/diagnostics` (diagnostic_msgs/DiagnosticArray, 1 Hz) of the three nodes, from their
//! status messages: level, one line, and the figures an operator watches (solve time, input
//! ages, feasible ratio, mode, link state). What `rqt_robot_monitor` and `diagnostic_aggregator`
//! read.

use super::convert::header;
use super::{
    BridgeStatus, DiagnosticArray, DiagnosticStatus, GuidanceCommand, KeyValue, MpcStatus,
    PlanStatus,
};

fn kv(key: &str, value: impl std::fmt::Display) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.to_string(),
    }
}

fn fmt_age(age_s: Option<f64>) -> String {
    age_s.map_or("none".into(), |a| format!("{a:.2}"))
}

/// The name of an MPC / command mode.
pub fn mode_name(mode: u8) -> &'static str {
    match mode {
        GuidanceCommand::MODE_NORMAL => "normal",
        GuidanceCommand::MODE_STALL => "stall",
        GuidanceCommand::MODE_FALLBACK => "fallback",
        GuidanceCommand::MODE_GOAL_REACHED => "goal reached",
        GuidanceCommand::MODE_HOLD => "hold",
        _ => "unknown",
    }
}

/// Ages of the MPC's inputs at an update [s] (None: never received).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InputAges {
    /// UAV state.
    pub state_s: Option<f64>,
    /// Oldest radar track.
    pub tracks_s: Option<f64>,
}

/// The MPC's status: OK when following (normal), WARN in stall recovery, a hold or at the
/// goal, ERROR when no rollout was feasible (fallback).
pub fn mpc(node: &str, s: &MpcStatus, ages: InputAges) -> DiagnosticStatus {
    let level = match s.mode {
        GuidanceCommand::MODE_NORMAL => DiagnosticStatus::OK,
        GuidanceCommand::MODE_FALLBACK => DiagnosticStatus::ERROR,
        _ => DiagnosticStatus::WARN,
    };
    let ratio = if s.candidates > 0 {
        f64::from(s.feasible_count) / f64::from(s.candidates)
    } else {
        0.0
    };
    DiagnosticStatus {
        level,
        name: format!("{node}: guidance"),
        message: if s.reason.is_empty() {
            mode_name(s.mode).to_string()
        } else {
            format!("{}: {}", mode_name(s.mode), s.reason)
        },
        hardware_id: "risk_guidance".into(),
        values: vec![
            kv("mode", mode_name(s.mode)),
            kv("solve_time_ms", format!("{:.2}", s.solve_time_s * 1e3)),
            kv("feasible_ratio", format!("{ratio:.4}")),
            kv("candidates", s.candidates),
            kv("min_margin", s.min_margin),
            kv("state_age_s", fmt_age(ages.state_s)),
            kv("oldest_track_age_s", fmt_age(ages.tracks_s)),
            kv("tracks", s.tracks.len()),
        ],
    }
}

/// The planner's status: OK after a successful plan, WARN before any, ERROR when the last
/// request failed (the previous path stays in force).
pub fn planner(node: &str, s: Option<&PlanStatus>, goal_known: bool) -> DiagnosticStatus {
    let (level, message) = match s {
        None => (
            DiagnosticStatus::WARN,
            if goal_known {
                "planning".to_string()
            } else {
                "no goal yet".to_string()
            },
        ),
        Some(p) if p.error_code == PlanStatus::NONE => {
            (DiagnosticStatus::OK, "path planned".into())
        }
        Some(p) => (
            DiagnosticStatus::ERROR,
            format!("error {}: {}", p.error_code, p.error_msg),
        ),
    };
    let mut values = vec![kv("goal_known", goal_known)];
    if let Some(p) = s {
        values.extend([
            kv("error_code", p.error_code),
            kv("planning_time_s", format!("{:.3}", p.planning_time_s)),
            kv("expansions", p.expansions),
            kv("tracks", p.tracks.len()),
        ]);
    }
    DiagnosticStatus {
        level,
        name: format!("{node}: planning"),
        message,
        hardware_id: "risk_guidance".into(),
        values,
    }
}

/// The bridge's status: OK while commanding, ERROR with the link lost, WARN otherwise.
pub fn bridge(node: &str, s: &BridgeStatus) -> DiagnosticStatus {
    let level = if s.link == BridgeStatus::LINK_LOST {
        DiagnosticStatus::ERROR
    } else if s.commanding {
        DiagnosticStatus::OK
    } else {
        DiagnosticStatus::WARN
    };
    let link = match s.link {
        BridgeStatus::LINK_UP => "up",
        BridgeStatus::LINK_LOST => "lost",
        _ => "waiting",
    };
    DiagnosticStatus {
        level,
        name: format!("{node}: autopilot link"),
        message: if s.reason.is_empty() {
            "commanding".into()
        } else {
            s.reason.clone()
        },
        hardware_id: "autopilot".into(),
        values: vec![
            kv("link", link),
            kv("heartbeat_age_s", format!("{:.2}", s.heartbeat_age_s)),
            kv("command_age_s", format!("{:.2}", s.command_age_s)),
            kv("custom_mode", s.custom_mode),
            kv("setpoints_sent", s.setpoints_sent),
            kv("acks_rejected", s.acks_rejected),
            kv("telemetry_received", s.telemetry_received),
            kv("telemetry_rejected", s.telemetry_rejected),
            kv("link_losses", s.link_losses),
        ],
    }
}

/// A WARN status of a component that has not produced anything yet.
pub fn starting(node: &str, component: &str, message: &str) -> DiagnosticStatus {
    DiagnosticStatus {
        level: DiagnosticStatus::WARN,
        name: format!("{node}: {component}"),
        message: message.into(),
        hardware_id: "risk_guidance".into(),
        values: Vec::new(),
    }
}

/// One array of statuses, stamped.
pub fn array(stamp_s: f64, status: Vec<DiagnosticStatus>) -> DiagnosticArray {
    DiagnosticArray {
        header: header(stamp_s, ""),
        status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_follow_the_state() {
        let mut s = MpcStatus {
            candidates: 100,
            feasible_count: 25,
            mode: GuidanceCommand::MODE_NORMAL,
            ..Default::default()
        };
        let d = mpc("mpc_node", &s, InputAges::default());
        assert_eq!(d.level, DiagnosticStatus::OK);
        assert!(
            d.values
                .iter()
                .any(|v| v.key == "feasible_ratio" && v.value == "0.2500")
        );
        s.mode = GuidanceCommand::MODE_FALLBACK;
        assert_eq!(
            mpc("m", &s, InputAges::default()).level,
            DiagnosticStatus::ERROR
        );
        s.mode = GuidanceCommand::MODE_HOLD;
        assert_eq!(
            mpc("m", &s, InputAges::default()).level,
            DiagnosticStatus::WARN
        );
        let b = BridgeStatus {
            link: BridgeStatus::LINK_LOST,
            reason: "link lost".into(),
            ..Default::default()
        };
        assert_eq!(bridge("b", &b).level, DiagnosticStatus::ERROR);
        let p = PlanStatus {
            error_code: PlanStatus::NO_VALID_PATH,
            error_msg: "no path".into(),
            ..Default::default()
        };
        assert_eq!(planner("p", Some(&p), true).level, DiagnosticStatus::ERROR);
        assert_eq!(planner("p", None, false).message, "no goal yet");
    }
}

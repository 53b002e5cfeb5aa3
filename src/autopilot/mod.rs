//! The autopilot link's numerics (no transport): what `mavlink_bridge` sends an autopilot for
//! each `GuidanceCommand` (the MPC's message), how it turns MAVLink telemetry into a
//! map-frame state, and when the link counts as lost.
//!
//! * [`setpoints`]: a command (ENU heading rate, climb rate, ground speed) becomes
//!   - for **ArduPlane** in GUIDED: `COMMAND_INT` `MAV_CMD_GUIDED_CHANGE_HEADING` (course over
//!     ground, target = current course + ω·τ, centripetal-acceleration limit v·|ω|, so the
//!     aircraft turns at the commanded rate for τ and then holds the course),
//!     `MAV_CMD_GUIDED_CHANGE_ALTITUDE` (AMSL target = current altitude + ḣ·τ at rate |ḣ|) and
//!     `MAV_CMD_GUIDED_CHANGE_SPEED` (airspeed = the commanded ground speed; no wind model);
//!   - for **PX4** fixed-wing in Offboard: `SET_POSITION_TARGET_GLOBAL_INT` as a *path*
//!     (position = the aircraft's, horizontal velocity = the tangent, horizontal acceleration =
//!     the arc's centripetal v·ω as its curvature; altitude = current + ḣ·τ;
//!     `MAV_FRAME_GLOBAL_INT`), streamed at 5 Hz (PX4 leaves Offboard below 2 Hz).
//!
//!   τ is the stated look-ahead (`lookahead_s`, default 1.5 control periods): on ArduPlane one
//!   lost command is bridged, after which the aircraft flies straight and level on the last
//!   targets; on PX4 the stream stops with the command (`command_timeout_s`) and PX4's own
//!   offboard-loss failsafe (`COM_OF_LOSS_T`, `COM_OBL_RC_ACT`) takes over.
//! * [`telemetry`]: `GLOBAL_POSITION_INT` (+ `ATTITUDE`) -> map position, ENU course and
//!   rates, through [`crate::geodesy`] (projection, meridian convergence, scale).
//! * [`link`]: heartbeats both ways; the link is lost after `link_timeout_s` without an
//!   autopilot heartbeat, and commands are then not sent.

pub mod link;
pub mod setpoints;
pub mod telemetry;

use serde::{Deserialize, Serialize};

/// Which autopilot the bridge talks to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutopilotKind {
    /// ArduPlane in GUIDED mode (`MAV_CMD_GUIDED_CHANGE_*` as `COMMAND_INT`).
    Ardupilot,
    /// PX4 fixed-wing in Offboard mode (`SET_POSITION_TARGET_GLOBAL_INT` path setpoints).
    Px4,
}

impl std::str::FromStr for AutopilotKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ardupilot" => Ok(AutopilotKind::Ardupilot),
            "px4" => Ok(AutopilotKind::Px4),
            other => Err(format!("{other:?}: expected \"ardupilot\" or \"px4\"")),
        }
    }
}

/// ArduPlane's GUIDED custom mode number (`HEARTBEAT.custom_mode`).
pub const ARDUPLANE_MODE_GUIDED: u32 = 15;
/// PX4's Offboard main mode (`custom_mode` bits 16–23).
pub const PX4_MAIN_MODE_OFFBOARD: u32 = 6;

/// Whether an autopilot heartbeat's `custom_mode` is the mode the bridge commands in.
pub fn in_command_mode(kind: AutopilotKind, custom_mode: u32) -> bool {
    match kind {
        AutopilotKind::Ardupilot => custom_mode == ARDUPLANE_MODE_GUIDED,
        AutopilotKind::Px4 => (custom_mode >> 16) & 0xff == PX4_MAIN_MODE_OFFBOARD,
    }
}

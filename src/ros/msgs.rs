//! Mirrors of `risk_guidance_msgs` and the standard types they use.

use serde::{Deserialize, Serialize};

/// A message mirror: its ROS type name and its `.msg` fields `(type, name)` in order.
pub trait RosMessage {
    /// `package/Type`.
    const TYPE: &'static str;
    /// Fields as written in the `.msg` file (constants excluded).
    const FIELDS: &'static [(&'static str, &'static str)];
}

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame id.
    pub frame_id: String,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// z [m].
    pub z: f64,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `risk_guidance_msgs/RadarTrack`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RadarTrack {
    /// Radar id.
    pub id: String,
    /// Observation time.
    pub stamp: Time,
    /// Ground position [m] (map frame).
    pub position: Point,
    /// Ground velocity [m/s].
    pub velocity: Vector3,
    /// Antenna height above ground [m].
    pub antenna_height_agl_m: f64,
    /// Range gate [m] (0 = configured).
    pub max_range_m: f64,
    /// Calibration RCS [m²] (0 = configured).
    pub sigma_ref_m2: f64,
    /// Row-major 3 × 3 position covariance over (x, y, z) [m²]; all zero = exact.
    pub position_covariance: [f64; 9],
    /// Row-major 3 × 3 velocity covariance [m²/s²]; all zero = exact.
    pub velocity_covariance: [f64; 9],
    /// Maximum ground speed [m/s] (0 = the node's `radar_max_speed_m_s`).
    pub max_speed_m_s: f64,
}

impl RosMessage for RadarTrack {
    const TYPE: &'static str = "risk_guidance_msgs/RadarTrack";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("string", "id"),
        ("builtin_interfaces/Time", "stamp"),
        ("geometry_msgs/Point", "position"),
        ("geometry_msgs/Vector3", "velocity"),
        ("float64", "antenna_height_agl_m"),
        ("float64", "max_range_m"),
        ("float64", "sigma_ref_m2"),
        ("float64[9]", "position_covariance"),
        ("float64[9]", "velocity_covariance"),
        ("float64", "max_speed_m_s"),
    ];
}

/// `risk_guidance_msgs/TrackStatus`: one track as a status assumed it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackStatus {
    /// Track id.
    pub id: String,
    /// Node time minus the observation stamp [s].
    pub age_s: f64,
    /// Uncertainty radius around the prediction [m].
    pub uncertainty_radius_m: f64,
}

impl RosMessage for TrackStatus {
    const TYPE: &'static str = "risk_guidance_msgs/TrackStatus";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("string", "id"),
        ("float64", "age_s"),
        ("float64", "uncertainty_radius_m"),
    ];
}

/// `risk_guidance_msgs/RadarTrackArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RadarTrackArray {
    /// Header.
    pub header: Header,
    /// Tracks.
    pub tracks: Vec<RadarTrack>,
}

impl RosMessage for RadarTrackArray {
    const TYPE: &'static str = "risk_guidance_msgs/RadarTrackArray";
    const FIELDS: &'static [(&'static str, &'static str)] =
        &[("std_msgs/Header", "header"), ("RadarTrack[]", "tracks")];
}

/// `risk_guidance_msgs/GuidanceCommand`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GuidanceCommand {
    /// Stamp.
    pub stamp: Time,
    /// Yaw rate [rad/s], ENU sign.
    pub heading_rate_rad_s: f64,
    /// Climb rate [m/s].
    pub climb_rate_m_s: f64,
    /// Ground speed [m/s].
    pub ground_speed_m_s: f64,
    /// From a feasible rollout.
    pub feasible: bool,
    /// Minimum margin over the horizon.
    pub min_margin: f64,
    /// `MODE_*`.
    pub mode: u8,
    /// Not to be flown after this (zero: no limit stated).
    pub valid_until: Time,
}

impl GuidanceCommand {
    /// Normal mode.
    pub const MODE_NORMAL: u8 = 0;
    /// Stall mode.
    pub const MODE_STALL: u8 = 1;
    /// Fallback (no feasible rollout).
    pub const MODE_FALLBACK: u8 = 2;
    /// At the goal: a terrain-checked holding manoeuvre.
    pub const MODE_GOAL_REACHED: u8 = 3;
    /// No (fresh) state or no path: a terrain-checked hold.
    pub const MODE_HOLD: u8 = 4;
}

impl RosMessage for GuidanceCommand {
    const TYPE: &'static str = "risk_guidance_msgs/GuidanceCommand";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("builtin_interfaces/Time", "stamp"),
        ("float64", "heading_rate_rad_s"),
        ("float64", "climb_rate_m_s"),
        ("float64", "ground_speed_m_s"),
        ("bool", "feasible"),
        ("float64", "min_margin"),
        ("uint8", "mode"),
        ("builtin_interfaces/Time", "valid_until"),
    ];
}

/// `risk_guidance_msgs/ReferenceWaypoint`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReferenceWaypoint {
    /// Position (z = ASL) [m].
    pub position: Point,
    /// Altitude ASL [m].
    pub altitude_asl_m: f64,
    /// ETA [s].
    pub eta_s: f64,
    /// Detection margin.
    pub detection_margin: f64,
}

impl RosMessage for ReferenceWaypoint {
    const TYPE: &'static str = "risk_guidance_msgs/ReferenceWaypoint";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("geometry_msgs/Point", "position"),
        ("float64", "altitude_asl_m"),
        ("float64", "eta_s"),
        ("float64", "detection_margin"),
    ];
}

/// `risk_guidance_msgs/ReferencePath`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReferencePath {
    /// Header.
    pub header: Header,
    /// Waypoints.
    pub waypoints: Vec<ReferenceWaypoint>,
}

impl RosMessage for ReferencePath {
    const TYPE: &'static str = "risk_guidance_msgs/ReferencePath";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("ReferenceWaypoint[]", "waypoints"),
    ];
}

/// `risk_guidance_msgs/PlanStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanStatus {
    /// Header.
    pub header: Header,
    /// Error code (`NONE` on success).
    pub error_code: u16,
    /// Error message.
    pub error_msg: String,
    /// Planning time [s].
    pub planning_time_s: f64,
    /// Expansions.
    pub expansions: u64,
    /// The tracks the plan assumed.
    pub tracks: Vec<TrackStatus>,
}

impl PlanStatus {
    /// Success.
    pub const NONE: u16 = 0;
    /// Unknown error (Nav2 200).
    pub const UNKNOWN: u16 = 200;
    /// Start outside the map (Nav2 203).
    pub const START_OUTSIDE_MAP: u16 = 203;
    /// Goal outside the map (Nav2 204).
    pub const GOAL_OUTSIDE_MAP: u16 = 204;
    /// Start in terrain (Nav2 205).
    pub const START_OCCUPIED: u16 = 205;
    /// Goal in terrain (Nav2 206).
    pub const GOAL_OCCUPIED: u16 = 206;
    /// Budget exhausted (Nav2 207).
    pub const TIMEOUT: u16 = 207;
    /// No valid path (Nav2 208).
    pub const NO_VALID_PATH: u16 = 208;
    /// An input message was rejected (the message names the field and value); own range.
    pub const INVALID_INPUT: u16 = 900;
    /// Superseded by a newer request; own range.
    pub const CANCELED: u16 = 901;

    /// The wire code of a planner error.
    pub fn code_of(e: &crate::planner::PlanError) -> u16 {
        use crate::planner::PlanError as E;
        match e {
            E::StartOutsideMap { .. } => Self::START_OUTSIDE_MAP,
            E::GoalOutsideMap { .. } => Self::GOAL_OUTSIDE_MAP,
            E::StartInTerrain { .. } => Self::START_OCCUPIED,
            E::GoalInTerrain { .. } => Self::GOAL_OCCUPIED,
            E::NoValidPath { .. } | E::Uncertified { .. } => Self::NO_VALID_PATH,
            E::BudgetExhausted { .. } => Self::TIMEOUT,
            E::Cancelled => Self::CANCELED,
        }
    }
}

impl RosMessage for PlanStatus {
    const TYPE: &'static str = "risk_guidance_msgs/PlanStatus";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("uint16", "error_code"),
        ("string", "error_msg"),
        ("float64", "planning_time_s"),
        ("uint64", "expansions"),
        ("TrackStatus[]", "tracks"),
    ];
}

/// `risk_guidance_msgs/MpcStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MpcStatus {
    /// Header.
    pub header: Header,
    /// Rollouts evaluated.
    pub candidates: u32,
    /// Feasible rollouts.
    pub feasible_count: u32,
    /// Best cost.
    pub best_cost: f64,
    /// Minimum margin.
    pub min_margin: f64,
    /// `MODE_*` (as in [`GuidanceCommand`]).
    pub mode: u8,
    /// Solve time [s].
    pub solve_time_s: f64,
    /// Why degraded.
    pub reason: String,
    /// The tracks the update assumed.
    pub tracks: Vec<TrackStatus>,
    /// Stamp of the odometry the update flew from (zero: no state yet, or one stamped zero).
    pub state_stamp: Time,
    /// Header stamp of the reference path the update followed (zero: none yet, or one
    /// stamped zero).
    pub reference_stamp: Time,
    /// No rollout was certified for every position the uncertain radars may reach (the
    /// command holds for their predicted positions only, or is a fallback).
    pub uncertainty_uncovered: bool,
}

impl RosMessage for MpcStatus {
    const TYPE: &'static str = "risk_guidance_msgs/MpcStatus";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("uint32", "candidates"),
        ("uint32", "feasible_count"),
        ("float64", "best_cost"),
        ("float64", "min_margin"),
        ("uint8", "mode"),
        ("float64", "solve_time_s"),
        ("string", "reason"),
        ("TrackStatus[]", "tracks"),
        ("builtin_interfaces/Time", "state_stamp"),
        ("builtin_interfaces/Time", "reference_stamp"),
        ("bool", "uncertainty_uncovered"),
    ];
}

/// `risk_guidance_msgs/BridgeStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BridgeStatus {
    /// Header.
    pub header: Header,
    /// `LINK_*`.
    pub link: u8,
    /// Wall seconds since the autopilot's last heartbeat (−1: none yet).
    pub heartbeat_age_s: f64,
    /// The autopilot's `HEARTBEAT.custom_mode`.
    pub custom_mode: u32,
    /// Setpoints go out.
    pub commanding: bool,
    /// Wall seconds since the last command (−1: none yet).
    pub command_age_s: f64,
    /// Setpoint messages sent.
    pub setpoints_sent: u32,
    /// Accepted acknowledgements.
    pub acks_accepted: u32,
    /// Other acknowledgements.
    pub acks_rejected: u32,
    /// Position reports turned into odometry.
    pub telemetry_received: u32,
    /// Position reports refused.
    pub telemetry_rejected: u32,
    /// Link losses.
    pub link_losses: u32,
    /// Why not commanding, or the last rejection.
    pub reason: String,
}

impl BridgeStatus {
    /// No heartbeat yet.
    pub const LINK_WAITING: u8 = 0;
    /// Heartbeats arrive.
    pub const LINK_UP: u8 = 1;
    /// Heartbeats stopped.
    pub const LINK_LOST: u8 = 2;
}

impl RosMessage for BridgeStatus {
    const TYPE: &'static str = "risk_guidance_msgs/BridgeStatus";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("uint8", "link"),
        ("float64", "heartbeat_age_s"),
        ("uint32", "custom_mode"),
        ("bool", "commanding"),
        ("float64", "command_age_s"),
        ("uint32", "setpoints_sent"),
        ("uint32", "acks_accepted"),
        ("uint32", "acks_rejected"),
        ("uint32", "telemetry_received"),
        ("uint32", "telemetry_rejected"),
        ("uint32", "link_losses"),
        ("string", "reason"),
    ];
}

/// `risk_guidance_msgs/action/ComputeReferencePath` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputeReferencePathGoal {
    /// Goal (x, y in the map frame; z ignored).
    pub goal: super::PoseStamped,
    /// Start (with `use_start`): z = altitude ASL, orientation = heading.
    pub start: super::PoseStamped,
    /// Plan from `start` and only return the path.
    pub use_start: bool,
}

impl RosMessage for ComputeReferencePathGoal {
    const TYPE: &'static str = "risk_guidance_msgs/ComputeReferencePath_Goal";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("geometry_msgs/PoseStamped", "goal"),
        ("geometry_msgs/PoseStamped", "start"),
        ("bool", "use_start"),
    ];
}

/// `risk_guidance_msgs/action/ComputeReferencePath` result.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputeReferencePathResult {
    /// The reference path (empty on failure).
    pub reference: ReferencePath,
    /// The same as `nav_msgs/Path`.
    pub path: super::Path,
    /// Planning time.
    pub planning_time: super::Duration,
    /// [`PlanStatus`]'s codes.
    pub error_code: u16,
    /// What happened.
    pub error_msg: String,
}

impl RosMessage for ComputeReferencePathResult {
    const TYPE: &'static str = "risk_guidance_msgs/ComputeReferencePath_Result";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("ReferencePath", "reference"),
        ("nav_msgs/Path", "path"),
        ("builtin_interfaces/Duration", "planning_time"),
        ("uint16", "error_code"),
        ("string", "error_msg"),
    ];
}

/// `risk_guidance_msgs/action/ComputeReferencePath` feedback.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputeReferencePathFeedback {
    /// Risk-A* expansions so far (counted every 4096).
    pub expansions: u64,
    /// Time since the goal was accepted.
    pub elapsed_time: super::Duration,
}

impl RosMessage for ComputeReferencePathFeedback {
    const TYPE: &'static str = "risk_guidance_msgs/ComputeReferencePath_Feedback";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("uint64", "expansions"),
        ("builtin_interfaces/Duration", "elapsed_time"),
    ];
}

//! A guidance command -> the autopilot's setpoints (see the module docs of
//! [`crate::autopilot`] for the mapping and its look-ahead τ).

use mavlink::dialects::ardupilotmega::{
    COMMAND_INT_DATA, HeadingType, MavCmd, MavFrame, MavMessage, PositionTargetTypemask,
    SET_POSITION_TARGET_GLOBAL_INT_DATA, SpeedType,
};

use crate::geo::wrap_angle;
use crate::geodesy::{GeoConverter, GeoError};

/// The command to execute (the fields of a `GuidanceCommand`, ENU signs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateCommand {
    /// Heading rate [rad/s], > 0 counter-clockwise seen from above.
    pub heading_rate_rad_s: f64,
    /// Climb rate [m/s], up positive.
    pub climb_rate_m_s: f64,
    /// Ground speed [m/s].
    pub ground_speed_m_s: f64,
}

/// Where the aircraft is now (from telemetry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AircraftFix {
    /// WGS84 latitude [deg].
    pub lat_deg: f64,
    /// WGS84 longitude [deg].
    pub lon_deg: f64,
    /// Altitude above mean sea level [m].
    pub alt_amsl_m: f64,
    /// True course over ground [rad], clockwise from true north.
    pub course_rad: f64,
}

/// A setpoint that cannot be formed, naming the field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetpointError {
    /// A command or telemetry value is not usable.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// Field.
        field: &'static str,
        /// Value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// The position could not be converted.
    #[error(transparent)]
    Geo(#[from] GeoError),
}

fn finite(field: &'static str, value: f64) -> Result<f64, SetpointError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(SetpointError::Invalid {
            field,
            value,
            reason: "must be finite",
        })
    }
}

impl RateCommand {
    /// The command if every field is usable (finite rates, positive speed), else the first
    /// bad field.
    pub fn validate(&self) -> Result<RateCommand, SetpointError> {
        let v = finite("ground_speed_m_s", self.ground_speed_m_s)?;
        if v <= 0.0 {
            return Err(SetpointError::Invalid {
                field: "ground_speed_m_s",
                value: v,
                reason: "must be positive",
            });
        }
        Ok(RateCommand {
            heading_rate_rad_s: finite("heading_rate_rad_s", self.heading_rate_rad_s)?,
            climb_rate_m_s: finite("climb_rate_m_s", self.climb_rate_m_s)?,
            ground_speed_m_s: v,
        })
    }
}

/// The look-ahead actually used: `lookahead_s`, shortened so that the heading change stays
/// below 0.9 π (an autopilot turns the shorter way to a heading target).
pub fn effective_lookahead_s(lookahead_s: f64, heading_rate_rad_s: f64) -> f64 {
    let w = heading_rate_rad_s.abs();
    if w * lookahead_s > 0.9 * std::f64::consts::PI {
        0.9 * std::f64::consts::PI / w
    } else {
        lookahead_s
    }
}

/// ArduPlane GUIDED targets of one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidedTargets {
    /// Target true course [deg] in `[0, 360)`.
    pub course_deg: f64,
    /// Centripetal-acceleration limit of the turn [m/s²] (ArduPlane clamps it to ≥ 0.05).
    pub accel_limit_m_s2: f64,
    /// Target altitude AMSL [m].
    pub alt_amsl_m: f64,
    /// Rate towards it [m/s] (≥ 0; 0 means "as fast as possible" to ArduPlane).
    pub alt_rate_m_s: f64,
    /// Target airspeed [m/s].
    pub airspeed_m_s: f64,
    /// Look-ahead used [s].
    pub lookahead_s: f64,
}

/// The ArduPlane GUIDED targets that fly `cmd` from `fix` for the look-ahead.
pub fn guided_targets(
    cmd: &RateCommand,
    fix: &AircraftFix,
    geo: &GeoConverter,
    lookahead_s: f64,
) -> Result<GuidedTargets, SetpointError> {
    let cmd = cmd.validate()?;
    let course = finite("course_rad", fix.course_rad)?;
    let alt = finite("alt_amsl_m", fix.alt_amsl_m)?;
    let tau = effective_lookahead_s(lookahead_s, cmd.heading_rate_rad_s);
    let yaw_now = geo.course_to_map_yaw(fix.lat_deg, fix.lon_deg, course)?;
    let yaw_target = wrap_angle(yaw_now + cmd.heading_rate_rad_s * tau);
    let mut course_deg = geo
        .map_yaw_to_course(fix.lat_deg, fix.lon_deg, yaw_target)?
        .to_degrees();
    // ArduPlane refuses 360 (and f32 rounding can produce it).
    if (course_deg as f32) >= 360.0 {
        course_deg = 0.0;
    }
    let alt_target = alt + cmd.climb_rate_m_s * tau;
    if alt_target.abs() < 0.5 {
        // ArduPlane rejects a target of 0 (and −1) m as a default value.
        return Err(SetpointError::Invalid {
            field: "altitude target [m AMSL]",
            value: alt_target,
            reason: "ArduPlane refuses targets near 0 m AMSL",
        });
    }
    Ok(GuidedTargets {
        course_deg,
        accel_limit_m_s2: cmd.ground_speed_m_s * cmd.heading_rate_rad_s.abs(),
        alt_amsl_m: alt_target,
        alt_rate_m_s: cmd.climb_rate_m_s.abs(),
        airspeed_m_s: cmd.ground_speed_m_s,
        lookahead_s: tau,
    })
}

fn command_int(command: MavCmd, params: [f32; 4], z: f32, target: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        x: 0,
        y: 0,
        z,
        command,
        target_system: target.0,
        target_component: target.1,
        frame: MavFrame::MAV_FRAME_GLOBAL,
        current: 0,
        autocontinue: 0,
    })
}

/// The three `COMMAND_INT` messages of ArduPlane GUIDED targets: heading, altitude, speed (in
/// that order). `target` = (system, component).
pub fn ardupilot_messages(t: &GuidedTargets, target: (u8, u8)) -> [MavMessage; 3] {
    [
        command_int(
            MavCmd::MAV_CMD_GUIDED_CHANGE_HEADING,
            [
                HeadingType::HEADING_TYPE_COURSE_OVER_GROUND as u32 as f32,
                t.course_deg as f32,
                t.accel_limit_m_s2 as f32,
                0.0,
            ],
            0.0,
            target,
        ),
        command_int(
            MavCmd::MAV_CMD_GUIDED_CHANGE_ALTITUDE,
            [0.0, 0.0, t.alt_rate_m_s as f32, 0.0],
            t.alt_amsl_m as f32,
            target,
        ),
        command_int(
            MavCmd::MAV_CMD_GUIDED_CHANGE_SPEED,
            [
                SpeedType::SPEED_TYPE_AIRSPEED as u32 as f32,
                t.airspeed_m_s as f32,
                0.0,
                0.0,
            ],
            0.0,
            target,
        ),
    ]
}

/// A PX4 fixed-wing Offboard path setpoint: the path through `lat/lon` tangent to the
/// horizontal velocity with the curvature of the normal acceleration (PX4's documented
/// position + velocity + acceleration form of `SET_POSITION_TARGET_GLOBAL_INT`), at the altitude
/// the climb rate reaches after the look-ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSetpoint {
    /// Latitude of the path point [deg] (the aircraft's).
    pub lat_deg: f64,
    /// Longitude [deg].
    pub lon_deg: f64,
    /// Altitude target AMSL [m].
    pub alt_amsl_m: f64,
    /// Horizontal velocity (north, east) [m/s]: the path's tangent.
    pub v_ne_m_s: [f64; 2],
    /// Horizontal acceleration (north, east) [m/s²] normal to the velocity: the curvature
    /// `|a| / v²` = `|ω| / v` of the commanded arc, towards its centre.
    pub a_ne_m_s2: [f64; 2],
    /// Look-ahead used for the altitude [s].
    pub lookahead_s: f64,
}

/// The PX4 path setpoint of `cmd` from `fix`: the commanded constant-rate arc, starting at the
/// aircraft. A map-frame heading rate is the same true-course rate (with the opposite sign:
/// courses turn clockwise) since the meridian convergence is constant over the arc.
pub fn px4_path_setpoint(
    cmd: &RateCommand,
    fix: &AircraftFix,
    lookahead_s: f64,
) -> Result<PathSetpoint, SetpointError> {
    let cmd = cmd.validate()?;
    let c = finite("course_rad", fix.course_rad)?;
    let alt = finite("alt_amsl_m", fix.alt_amsl_m)?;
    for (field, v, lim) in [
        ("latitude [deg]", fix.lat_deg, 90.0),
        ("longitude [deg]", fix.lon_deg, 180.0),
    ] {
        if !(v.is_finite() && v.abs() <= lim) {
            return Err(SetpointError::Invalid {
                field,
                value: v,
                reason: "out of range",
            });
        }
    }
    let (v, w) = (cmd.ground_speed_m_s, cmd.heading_rate_rad_s);
    // d(course)/dt = −ω; a = v · d(course)/dt · (−sin c, cos c) in (north, east).
    let a = v * w;
    Ok(PathSetpoint {
        lat_deg: fix.lat_deg,
        lon_deg: fix.lon_deg,
        alt_amsl_m: alt + cmd.climb_rate_m_s * lookahead_s,
        v_ne_m_s: [v * c.cos(), v * c.sin()],
        a_ne_m_s2: [a * c.sin(), -a * c.cos()],
        lookahead_s,
    })
}

/// `SET_POSITION_TARGET_GLOBAL_INT` of a path setpoint: position, horizontal velocity and
/// horizontal acceleration used (vz, az, yaw, yaw rate ignored), `MAV_FRAME_GLOBAL_INT`
/// (altitude AMSL), as PX4 documents for fixed-wing Offboard.
pub fn px4_message(t: &PathSetpoint, time_boot_ms: u32, target: (u8, u8)) -> MavMessage {
    use PositionTargetTypemask as M;
    let mask = M::POSITION_TARGET_TYPEMASK_VZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        time_boot_ms,
        lat_int: (t.lat_deg * 1e7).round() as i32,
        lon_int: (t.lon_deg * 1e7).round() as i32,
        alt: t.alt_amsl_m as f32,
        vx: t.v_ne_m_s[0] as f32,
        vy: t.v_ne_m_s[1] as f32,
        vz: 0.0,
        afx: t.a_ne_m_s2[0] as f32,
        afy: t.a_ne_m_s2[1] as f32,
        afz: 0.0,
        yaw: 0.0,
        yaw_rate: 0.0,
        type_mask: mask,
        target_system: target.0,
        target_component: target.1,
        // PX4 documents GLOBAL_INT (not its MAVLink successor GLOBAL) for this message.
        #[allow(deprecated)]
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_INT,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::{CrsKind, Georef, MapPoint};

    fn utm13() -> GeoConverter {
        GeoConverter::new(&Georef {
            crs: CrsKind::Projected { epsg: Some(32613) },
            origin_easting_m: 396_000.0,
            origin_northing_m: 4_318_000.0,
        })
        .unwrap()
    }

    fn fix(geo: &GeoConverter, x: f64, y: f64, course_deg: f64) -> AircraftFix {
        let (lat, lon) = geo.to_wgs84(MapPoint { x_m: x, y_m: y }).unwrap();
        AircraftFix {
            lat_deg: lat,
            lon_deg: lon,
            alt_amsl_m: 1500.0,
            course_rad: course_deg.to_radians(),
        }
    }

    #[test]
    fn a_left_turn_lowers_the_course_by_rate_times_lookahead() {
        let geo = utm13();
        let f = fix(&geo, 10_000.0, 5_000.0, 90.0);
        let cmd = RateCommand {
            heading_rate_rad_s: 0.1,
            climb_rate_m_s: -4.0,
            ground_speed_m_s: 200.0,
        };
        let t = guided_targets(&cmd, &f, &geo, 4.5).unwrap();
        // ENU +0.1 rad/s is counter-clockwise: the compass course decreases by 0.45 rad.
        let expect = 90.0 - 0.45f64.to_degrees();
        assert!((t.course_deg - expect).abs() < 1e-6, "{t:?}");
        assert!((t.accel_limit_m_s2 - 20.0).abs() < 1e-12);
        assert!((t.alt_amsl_m - (1500.0 - 18.0)).abs() < 1e-12);
        assert_eq!(t.alt_rate_m_s, 4.0);
        let msgs = ardupilot_messages(&t, (1, 1));
        let MavMessage::COMMAND_INT(h) = &msgs[0] else {
            panic!()
        };
        assert_eq!(h.command, MavCmd::MAV_CMD_GUIDED_CHANGE_HEADING);
        assert_eq!(h.param1, 0.0);
        let MavMessage::COMMAND_INT(a) = &msgs[1] else {
            panic!()
        };
        assert_eq!(a.command, MavCmd::MAV_CMD_GUIDED_CHANGE_ALTITUDE);
        assert_eq!(a.z, 1482.0);
        assert_eq!(a.frame, MavFrame::MAV_FRAME_GLOBAL);
    }

    #[test]
    fn the_px4_path_has_the_arc_s_tangent_and_curvature() {
        let geo = utm13();
        // Flying north, turning clockwise (ENU rate < 0) at 0.2 rad/s and 150 m/s.
        let f = fix(&geo, 10_000.0, 5_000.0, 0.0);
        let cmd = RateCommand {
            heading_rate_rad_s: -0.2,
            climb_rate_m_s: 2.0,
            ground_speed_m_s: 150.0,
        };
        let t = px4_path_setpoint(&cmd, &f, 3.0).unwrap();
        assert!((t.v_ne_m_s[0] - 150.0).abs() < 1e-9 && t.v_ne_m_s[1].abs() < 1e-9);
        // Centripetal 30 m/s² towards the centre, east of a clockwise turn from north.
        assert!(
            t.a_ne_m_s2[0].abs() < 1e-9 && (t.a_ne_m_s2[1] - 30.0).abs() < 1e-9,
            "{t:?}"
        );
        assert!((t.alt_amsl_m - 1506.0).abs() < 1e-12);
        let MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m) = px4_message(&t, 7, (1, 1)) else {
            panic!()
        };
        assert_eq!(m.type_mask.bits(), 32 | 256 | 1024 | 2048);
        #[allow(deprecated)]
        let frame = MavFrame::MAV_FRAME_GLOBAL_INT;
        assert_eq!(m.coordinate_frame, frame);
    }

    #[test]
    fn bad_commands_name_the_field() {
        let geo = utm13();
        let f = fix(&geo, 1000.0, 1000.0, 10.0);
        let cmd = RateCommand {
            heading_rate_rad_s: f64::NAN,
            climb_rate_m_s: 0.0,
            ground_speed_m_s: 100.0,
        };
        let e = guided_targets(&cmd, &f, &geo, 4.5).unwrap_err();
        assert!(e.to_string().starts_with("heading_rate_rad_s = NaN"), "{e}");
        assert!(effective_lookahead_s(10.0, 0.5) < 10.0);
    }
}

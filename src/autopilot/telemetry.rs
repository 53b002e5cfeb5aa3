//! MAVLink telemetry -> a map-frame state (what `nav_msgs/Odometry` carries to the MPC).
//!
//! `GLOBAL_POSITION_INT` gives the position (1e-7 deg, mm AMSL), the NED ground velocity
//! (cm/s) and the heading (cdeg); `ATTITUDE` the yaw rate. The MPC's kinematic model is the
//! ground track, so the state's yaw is the **course over ground** (from the velocity) whenever
//! the aircraft moves faster than [`COURSE_MIN_SPEED_M_S`]; the heading otherwise. Directions
//! and velocities go through the projection's local Jacobian (meridian convergence and
//! scale), positions through the projection itself.

use mavlink::dialects::ardupilotmega::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA};
use nalgebra::Vector2;

use crate::geo::wrap_angle;
use crate::geodesy::{GeoConverter, GeoError};

use super::setpoints::AircraftFix;

/// Below this ground speed [m/s] the course is taken from the heading.
pub const COURSE_MIN_SPEED_M_S: f64 = 1.0;

/// One position report, decoded and checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionReport {
    /// Autopilot boot time [ms].
    pub time_boot_ms: u32,
    /// Latitude [deg].
    pub lat_deg: f64,
    /// Longitude [deg].
    pub lon_deg: f64,
    /// Altitude AMSL [m].
    pub alt_amsl_m: f64,
    /// Velocity north [m/s].
    pub v_north_m_s: f64,
    /// Velocity east [m/s].
    pub v_east_m_s: f64,
    /// Velocity down [m/s].
    pub v_down_m_s: f64,
    /// Heading [rad] clockwise from true north, if reported.
    pub heading_rad: Option<f64>,
}

/// A telemetry message that cannot be used, naming the field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TelemetryError {
    /// A field is out of range.
    #[error("GLOBAL_POSITION_INT.{field} = {value}: {reason}")]
    Invalid {
        /// Field.
        field: &'static str,
        /// Raw value.
        value: i64,
        /// Why.
        reason: &'static str,
    },
    /// The position has no map coordinates.
    #[error(transparent)]
    Geo(#[from] GeoError),
}

impl PositionReport {
    /// Decodes and checks a `GLOBAL_POSITION_INT`.
    pub fn decode(m: &GLOBAL_POSITION_INT_DATA) -> Result<Self, TelemetryError> {
        let bad = |field, value: i64, reason| TelemetryError::Invalid {
            field,
            value,
            reason,
        };
        if !(-900_000_000..=900_000_000).contains(&m.lat) {
            return Err(bad("lat", m.lat.into(), "outside ±90° (1e-7 deg)"));
        }
        if !(-1_800_000_000..=1_800_000_000).contains(&m.lon) {
            return Err(bad("lon", m.lon.into(), "outside ±180° (1e-7 deg)"));
        }
        if m.lat == 0 && m.lon == 0 {
            return Err(bad("lat", 0, "lat = lon = 0: no position fix"));
        }
        Ok(PositionReport {
            time_boot_ms: m.time_boot_ms,
            lat_deg: f64::from(m.lat) * 1e-7,
            lon_deg: f64::from(m.lon) * 1e-7,
            alt_amsl_m: f64::from(m.alt) * 1e-3,
            v_north_m_s: f64::from(m.vx) * 1e-2,
            v_east_m_s: f64::from(m.vy) * 1e-2,
            v_down_m_s: f64::from(m.vz) * 1e-2,
            heading_rad: (m.hdg != u16::MAX && m.hdg < 36_000)
                .then(|| (f64::from(m.hdg) * 1e-2).to_radians()),
        })
    }

    /// Ground speed [m/s].
    pub fn ground_speed_m_s(&self) -> f64 {
        self.v_north_m_s.hypot(self.v_east_m_s)
    }

    /// True course over ground [rad] (the heading when slower than [`COURSE_MIN_SPEED_M_S`];
    /// `fallback_heading_rad` when neither is known).
    pub fn course_rad(&self, fallback_heading_rad: Option<f64>) -> Option<f64> {
        if self.ground_speed_m_s() >= COURSE_MIN_SPEED_M_S {
            Some(
                self.v_east_m_s
                    .atan2(self.v_north_m_s)
                    .rem_euclid(std::f64::consts::TAU),
            )
        } else {
            self.heading_rad.or(fallback_heading_rad)
        }
    }

    /// The fix the setpoints start from.
    pub fn fix(&self, course_rad: f64) -> AircraftFix {
        AircraftFix {
            lat_deg: self.lat_deg,
            lon_deg: self.lon_deg,
            alt_amsl_m: self.alt_amsl_m,
            course_rad,
        }
    }
}

/// The aircraft in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapState {
    /// East [m].
    pub x_m: f64,
    /// North [m].
    pub y_m: f64,
    /// Altitude [m] (AMSL = above the DEM's datum).
    pub z_m: f64,
    /// ENU yaw of the ground track [rad] (map frame).
    pub yaw_rad: f64,
    /// Horizontal speed in map metres [m/s].
    pub speed_m_s: f64,
    /// Climb rate [m/s].
    pub climb_m_s: f64,
    /// ENU yaw rate [rad/s] (0 without `ATTITUDE`).
    pub yaw_rate_rad_s: f64,
}

/// Converts a position report (and the latest `ATTITUDE`, if any) into the map frame.
/// `course_rad` is [`PositionReport::course_rad`]'s answer.
pub fn to_map_state(
    r: &PositionReport,
    course_rad: f64,
    attitude: Option<&ATTITUDE_DATA>,
    geo: &GeoConverter,
) -> Result<MapState, TelemetryError> {
    let p = geo.to_map(r.lat_deg, r.lon_deg)?;
    let j = geo.local_jacobian(r.lat_deg, r.lon_deg)?;
    let v = j * Vector2::new(r.v_east_m_s, r.v_north_m_s);
    let dir = j * Vector2::new(course_rad.sin(), course_rad.cos());
    // NED yaw rate (clockwise positive) -> ENU (counter-clockwise positive).
    let yaw_rate = attitude
        .map(|a| -f64::from(a.yawspeed))
        .filter(|w| w.is_finite())
        .unwrap_or(0.0);
    Ok(MapState {
        x_m: p.x_m,
        y_m: p.y_m,
        z_m: r.alt_amsl_m,
        yaw_rad: wrap_angle(dir.y.atan2(dir.x)),
        speed_m_s: v.norm(),
        climb_m_s: -r.v_down_m_s,
        yaw_rate_rad_s: yaw_rate,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::{CrsKind, Georef, MapPoint};

    #[test]
    fn an_eastbound_report_is_an_eastbound_map_state() {
        let geo = GeoConverter::new(&Georef {
            crs: CrsKind::Projected { epsg: Some(32613) },
            origin_easting_m: 396_000.0,
            origin_northing_m: 4_318_000.0,
        })
        .unwrap();
        let (lat, lon) = geo
            .to_wgs84(MapPoint {
                x_m: 2000.0,
                y_m: 3000.0,
            })
            .unwrap();
        let m = GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 1000,
            lat: (lat * 1e7).round() as i32,
            lon: (lon * 1e7).round() as i32,
            alt: 1_234_500,
            relative_alt: 0,
            vx: 0,
            vy: 20_000,
            vz: -300,
            hdg: 9000,
        };
        let r = PositionReport::decode(&m).unwrap();
        let course = r.course_rad(None).unwrap();
        assert!((course - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let s = to_map_state(&r, course, None, &geo).unwrap();
        // 1e-7 deg is about 1 cm.
        assert!(
            (s.x_m - 2000.0).abs() < 0.02 && (s.y_m - 3000.0).abs() < 0.02,
            "{s:?}"
        );
        assert!((s.z_m - 1234.5).abs() < 1e-9);
        assert!((s.climb_m_s - 3.0).abs() < 1e-12);
        // West of UTM 13N's central meridian (105 W) true east is rotated clockwise from grid
        // east by the convergence (~0.76°), and UTM shrinks distances here by ~0.9997.
        assert!(s.yaw_rad < 0.0 && s.yaw_rad > -0.02, "{}", s.yaw_rad);
        assert!((s.speed_m_s - 200.0).abs() < 0.1, "{}", s.speed_m_s);
    }

    #[test]
    fn a_report_without_fix_is_rejected_by_name() {
        let m = GLOBAL_POSITION_INT_DATA::default();
        let e = PositionReport::decode(&m).unwrap_err();
        assert!(e.to_string().contains("no position fix"), "{e}");
        let m = GLOBAL_POSITION_INT_DATA {
            lat: 950_000_000,
            lon: 1,
            ..Default::default()
        };
        let e = PositionReport::decode(&m).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("GLOBAL_POSITION_INT.lat = 950000000"),
            "{e}"
        );
    }
}

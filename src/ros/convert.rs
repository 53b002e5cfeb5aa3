//! Messages <-> library types, with the validation every input gets: finite fields, the
//! expected frame, positions on the map. Errors name the field and the value.

use crate::geo::{MapPoint, enu_yaw_to_grid_heading, grid_heading_to_enu_yaw};
use crate::kinematics::UavState;
use crate::planner::{RefPoint, ReferencePath as RefPath};
use crate::radar::RadarTrack as LibTrack;
use crate::terrain::Terrain;

use super::{
    Header, Odometry, Path, Point, Pose, PoseStamped, Quaternion, RadarTrackArray, ReferencePath,
    ReferenceWaypoint, Time,
};

/// A rejected input message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{topic}: {field} = {value}: {reason}")]
pub struct InputError {
    /// Topic (or message kind).
    pub topic: String,
    /// Field, dotted.
    pub field: String,
    /// Offending value.
    pub value: String,
    /// What is required.
    pub reason: String,
}

fn err(topic: &str, field: &str, value: impl std::fmt::Display, reason: &str) -> InputError {
    InputError {
        topic: topic.into(),
        field: field.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Seconds of a ROS time.
pub fn time_s(t: &Time) -> f64 {
    t.sec as f64 + t.nanosec as f64 * 1e-9
}

/// The ROS time of `t_s` seconds (non-negative; saturating).
pub fn to_time(t_s: f64) -> Time {
    let t = t_s.max(0.0);
    let sec = t.floor().min(i32::MAX as f64);
    let nanosec = (((t - sec) * 1e9).round() as u32).min(999_999_999);
    Time {
        sec: sec as i32,
        nanosec,
    }
}

/// A header.
pub fn header(t_s: f64, frame_id: &str) -> Header {
    Header {
        stamp: to_time(t_s),
        frame_id: frame_id.to_string(),
    }
}

/// The WGS84 position of the map origin as a `sensor_msgs/NavSatFix` (status fix, altitude 0,
/// covariance unknown: the origin is a definition, not a measurement), for the latched
/// `map_origin` topic.
pub fn map_origin(
    geo: &crate::geodesy::GeoConverter,
    stamp_s: f64,
    frame_id: &str,
) -> Result<super::NavSatFix, crate::geodesy::GeoError> {
    let (lat, lon) = geo.to_wgs84(crate::geo::MapPoint { x_m: 0.0, y_m: 0.0 })?;
    Ok(super::NavSatFix {
        header: header(stamp_s, frame_id),
        status: super::NavSatStatus {
            status: 0,
            service: 0,
        },
        latitude: lat,
        longitude: lon,
        altitude: 0.0,
        position_covariance: [0.0; 9],
        position_covariance_type: 0,
    })
}

fn check_frame(topic: &str, field: &str, got: &str, frame: &str) -> Result<(), InputError> {
    if got.is_empty() || got == frame || got.trim_start_matches('/') == frame {
        Ok(())
    } else {
        Err(err(
            topic,
            field,
            format!("\"{got}\""),
            &format!("expected frame \"{frame}\" (or empty)"),
        ))
    }
}

fn finite(topic: &str, field: &str, v: f64) -> Result<f64, InputError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(err(topic, field, v, "must be finite"))
    }
}

fn on_map(
    topic: &str,
    field: &str,
    terrain: &Terrain,
    x: f64,
    y: f64,
) -> Result<(f64, f64), InputError> {
    finite(topic, &format!("{field}.x"), x)?;
    finite(topic, &format!("{field}.y"), y)?;
    let g = terrain.geometry();
    let (xm, ym) = g.extent_m();
    if !(0.0..=xm).contains(&x) || !(0.0..=ym).contains(&y) {
        return Err(err(
            topic,
            field,
            format!("({x:.1}, {y:.1})"),
            &format!("outside the map [0, {xm:.0}] x [0, {ym:.0}] m"),
        ));
    }
    let p = g.to_grid(MapPoint { x_m: x, y_m: y });
    Ok((p.r, p.c))
}

/// The UAV state of an odometry message (pose in `frame`, z = altitude ASL) and its stamp [s].
pub fn state_from_odometry(
    m: &Odometry,
    terrain: &Terrain,
    frame: &str,
) -> Result<(UavState, f64), InputError> {
    const T: &str = "odom";
    check_frame(T, "header.frame_id", &m.header.frame_id, frame)?;
    let p = &m.pose.pose.position;
    let (r, c) = on_map(T, "pose.pose.position", terrain, p.x, p.y)?;
    let h = finite(T, "pose.pose.position.z", p.z)?;
    let yaw = m.pose.pose.orientation.yaw().ok_or_else(|| {
        let q = m.pose.pose.orientation;
        err(
            T,
            "pose.pose.orientation",
            format!("({}, {}, {}, {})", q.x, q.y, q.z, q.w),
            "must be a finite, non-zero quaternion",
        )
    })?;
    Ok((
        UavState {
            r,
            c,
            psi_rad: enu_yaw_to_grid_heading(yaw),
            h_asl_m: h,
        },
        time_s(&m.header.stamp),
    ))
}

/// The start state of a `ComputeReferencePath` goal with `use_start` (`start`: x, y on the
/// map, z altitude ASL, orientation the heading), validated like odometry.
pub fn start_from_pose(
    m: &PoseStamped,
    terrain: &Terrain,
    frame: &str,
) -> Result<UavState, InputError> {
    const T: &str = "compute_reference_path";
    check_frame(T, "start.header.frame_id", &m.header.frame_id, frame)?;
    let p = &m.pose.position;
    let (r, c) = on_map(T, "start.pose.position", terrain, p.x, p.y)?;
    let h = finite(T, "start.pose.position.z", p.z)?;
    let yaw = m.pose.orientation.yaw().ok_or_else(|| {
        let q = m.pose.orientation;
        err(
            T,
            "start.pose.orientation",
            format!("({}, {}, {}, {})", q.x, q.y, q.z, q.w),
            "must be a finite, non-zero quaternion",
        )
    })?;
    Ok(UavState {
        r,
        c,
        psi_rad: enu_yaw_to_grid_heading(yaw),
        h_asl_m: h,
    })
}

/// An odometry message of a state (twist: forward speed and climb rate in the body frame).
pub fn odometry_of(
    s: &UavState,
    t_s: f64,
    terrain: &Terrain,
    frame: &str,
    speed_mps: f64,
    climb_mps: f64,
    yaw_rate: f64,
) -> Odometry {
    let p = terrain
        .geometry()
        .to_map(crate::geo::GridPoint { r: s.r, c: s.c });
    map_odometry(
        &header(t_s, frame),
        "base_link",
        [p.x_m, p.y_m, s.h_asl_m],
        grid_heading_to_enu_yaw(s.psi_rad),
        [speed_mps, climb_mps, yaw_rate],
    )
}

/// An odometry message in the map frame: position `[x, y, z]` [m], ENU `yaw` [rad], and the
/// body twist `[forward speed, climb rate, yaw rate]` (m/s, m/s, rad/s).
pub fn map_odometry(
    header: &Header,
    child_frame_id: &str,
    xyz_m: [f64; 3],
    yaw_rad: f64,
    twist: [f64; 3],
) -> Odometry {
    let mut o = Odometry {
        header: header.clone(),
        child_frame_id: child_frame_id.into(),
        ..Default::default()
    };
    o.pose.pose = Pose {
        position: Point {
            x: xyz_m[0],
            y: xyz_m[1],
            z: xyz_m[2],
        },
        orientation: Quaternion::from_yaw(yaw_rad),
    };
    o.twist.twist.linear.x = twist[0];
    o.twist.twist.linear.z = twist[1];
    o.twist.twist.angular.z = twist[2];
    o
}

/// A goal `(r, c)` from a pose (x, y on the map; z and orientation ignored).
pub fn goal_from_pose(
    m: &PoseStamped,
    terrain: &Terrain,
    frame: &str,
) -> Result<(f64, f64), InputError> {
    const T: &str = "goal_pose";
    check_frame(T, "header.frame_id", &m.header.frame_id, frame)?;
    on_map(
        T,
        "pose.position",
        terrain,
        m.pose.position.x,
        m.pose.position.y,
    )
}

/// A validated track with its id.
#[derive(Debug, Clone, PartialEq)]
pub struct IdTrack {
    /// Radar id.
    pub id: String,
    /// The track (constant-velocity prediction, no route).
    pub track: LibTrack,
}

/// The 1-σ horizontal error of a row-major 3 × 3 covariance: √ of the largest eigenvalue of its
/// (x, y) block. Every entry finite, the block symmetric and positive semi-definite.
fn covariance_sigma(topic: &str, field: &str, c: &[f64; 9]) -> Result<f64, InputError> {
    for (k, v) in c.iter().enumerate() {
        finite(topic, &format!("{field}[{k}]"), *v)?;
    }
    let (a, b, b2, d) = (c[0], c[1], c[3], c[4]);
    let scale = a.abs().max(d.abs()).max(1.0);
    if (b - b2).abs() > 1e-6 * scale {
        return Err(err(
            topic,
            &format!("{field}[1]"),
            format!("{b} vs [3] = {b2}"),
            "the covariance must be symmetric",
        ));
    }
    let mean = 0.5 * (a + d);
    let dev = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    if a < 0.0 || d < 0.0 || mean - dev < -1e-9 * scale {
        return Err(err(
            topic,
            field,
            format!("[{a}, {b}; {b2}, {d}]"),
            "the horizontal covariance must be positive semi-definite",
        ));
    }
    Ok((mean + dev).max(0.0).sqrt())
}

/// Validates a track array: ids non-empty and unique, finite fields, positions on the map,
/// antenna height ≥ 0, overrides ≥ 0 (0 = the configured value). Velocities are per axis.
pub fn tracks_from_msg(
    m: &RadarTrackArray,
    terrain: &Terrain,
    frame: &str,
) -> Result<Vec<IdTrack>, InputError> {
    const T: &str = "radar_tracks";
    check_frame(T, "header.frame_id", &m.header.frame_id, frame)?;
    let mut out: Vec<IdTrack> = Vec::with_capacity(m.tracks.len());
    for (i, t) in m.tracks.iter().enumerate() {
        let f = |k: &str| format!("tracks[{i}].{k}");
        if t.id.trim().is_empty() {
            return Err(err(T, &f("id"), "\"\"", "must be a non-empty identifier"));
        }
        if out.iter().any(|o| o.id == t.id) {
            return Err(err(
                T,
                &f("id"),
                format!("\"{}\"", t.id),
                "duplicate id in one array",
            ));
        }
        on_map(T, &f("position"), terrain, t.position.x, t.position.y)?;
        let vx = finite(T, &f("velocity.x"), t.velocity.x)?;
        let vy = finite(T, &f("velocity.y"), t.velocity.y)?;
        if vx.hypot(vy) > 150.0 {
            return Err(err(
                T,
                &f("velocity"),
                format!("{:.1} m/s", vx.hypot(vy)),
                "ground radar faster than 150 m/s",
            ));
        }
        let h = finite(T, &f("antenna_height_agl_m"), t.antenna_height_agl_m)?;
        if h < 0.0 {
            return Err(err(T, &f("antenna_height_agl_m"), h, "must be >= 0"));
        }
        let opt = |k: &str, v: f64| -> Result<Option<f64>, InputError> {
            let v = finite(T, &f(k), v)?;
            if v < 0.0 {
                Err(err(T, &f(k), v, "must be >= 0 (0 = configured value)"))
            } else {
                Ok((v > 0.0).then_some(v))
            }
        };
        let position_sigma_m =
            covariance_sigma(T, &f("position_covariance"), &t.position_covariance)?;
        let velocity_sigma_m_s =
            covariance_sigma(T, &f("velocity_covariance"), &t.velocity_covariance)?;
        let vmax = finite(T, &f("max_speed_m_s"), t.max_speed_m_s)?;
        if !(0.0..=150.0).contains(&vmax) {
            return Err(err(
                T,
                &f("max_speed_m_s"),
                vmax,
                "must be in [0, 150] m/s (0 = the node's radar_max_speed_m_s)",
            ));
        }
        out.push(IdTrack {
            id: t.id.clone(),
            track: LibTrack {
                t_obs_s: time_s(&t.stamp),
                position: MapPoint {
                    x_m: t.position.x,
                    y_m: t.position.y,
                },
                velocity_mps: (vx, vy),
                antenna_agl_m: h,
                route: None,
                r_max_m: opt("max_range_m", t.max_range_m)?,
                sigma_ref_m2: opt("sigma_ref_m2", t.sigma_ref_m2)?,
                uncertainty: crate::radar::TrackUncertainty {
                    position_sigma_m,
                    velocity_sigma_m_s,
                    max_speed_m_s: (vmax > 0.0).then_some(vmax),
                    drop_after_s: None,
                },
            },
        });
    }
    Ok(out)
}

/// The wire form of a reference path.
pub fn reference_to_msg(
    p: &RefPath,
    terrain: &Terrain,
    stamp_s: f64,
    frame: &str,
) -> ReferencePath {
    let g = terrain.geometry();
    ReferencePath {
        header: header(stamp_s, frame),
        waypoints: p
            .points
            .iter()
            .map(|q| {
                let m = g.to_map(crate::geo::GridPoint { r: q.r, c: q.c });
                ReferenceWaypoint {
                    position: Point {
                        x: m.x_m,
                        y: m.y_m,
                        z: q.h_asl_m,
                    },
                    altitude_asl_m: q.h_asl_m,
                    eta_s: q.eta_s,
                    detection_margin: q.margin,
                }
            })
            .collect(),
    }
}

/// A reference path from the wire (≥ 2 waypoints, finite, on the map); arc length recomputed.
pub fn reference_from_msg(
    m: &ReferencePath,
    terrain: &Terrain,
    frame: &str,
) -> Result<RefPath, InputError> {
    const T: &str = "reference_path";
    check_frame(T, "header.frame_id", &m.header.frame_id, frame)?;
    if m.waypoints.len() < 2 {
        return Err(err(
            T,
            "waypoints",
            format!("{} waypoints", m.waypoints.len()),
            "need at least 2",
        ));
    }
    let s = terrain.cell_size_m();
    let mut points: Vec<RefPoint> = Vec::with_capacity(m.waypoints.len());
    for (i, w) in m.waypoints.iter().enumerate() {
        let f = |k: &str| format!("waypoints[{i}].{k}");
        let (r, c) = on_map(T, &f("position"), terrain, w.position.x, w.position.y)?;
        let h = finite(T, &f("altitude_asl_m"), w.altitude_asl_m)?;
        let eta = finite(T, &f("eta_s"), w.eta_s)?;
        let margin = finite(T, &f("detection_margin"), w.detection_margin)?;
        let s_m = match points.last() {
            None => 0.0,
            Some(p) => p.s_m + ((r - p.r).powi(2) + (c - p.c).powi(2)).sqrt() * s,
        };
        points.push(RefPoint {
            r,
            c,
            h_asl_m: h,
            s_m,
            eta_s: eta,
            margin,
        });
    }
    Ok(RefPath {
        points,
        cell_size_m: s,
    })
}

/// A `nav_msgs/Path` through `(r, c, h_asl, yaw)` points (z = ASL; orientation along the path).
pub fn nav_path(points: &[(f64, f64, f64)], terrain: &Terrain, stamp_s: f64, frame: &str) -> Path {
    let g = terrain.geometry();
    let xy: Vec<MapPoint> = points
        .iter()
        .map(|p| g.to_map(crate::geo::GridPoint { r: p.0, c: p.1 }))
        .collect();
    let poses = (0..points.len())
        .map(|i| {
            let (a, b) = if i + 1 < xy.len() {
                (i, i + 1)
            } else {
                (i.saturating_sub(1), i)
            };
            let yaw = (xy[b].y_m - xy[a].y_m).atan2(xy[b].x_m - xy[a].x_m);
            PoseStamped {
                header: header(stamp_s, frame),
                pose: Pose {
                    position: Point {
                        x: xy[i].x_m,
                        y: xy[i].y_m,
                        z: points[i].2,
                    },
                    orientation: Quaternion::from_yaw(if yaw.is_finite() { yaw } else { 0.0 }),
                },
            }
        })
        .collect();
    Path {
        header: header(stamp_s, frame),
        poses,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Georef;
    use crate::ros::RadarTrack;

    fn terrain() -> Terrain {
        Terrain::new(100, 200, 30.0, vec![100.0; 20000], Georef::synthetic()).unwrap()
    }

    #[test]
    fn time_round_trip() {
        for t in [0.0, 1.5, 12345.000000001, 1.7e9 + 0.25] {
            assert!((time_s(&to_time(t)) - t).abs() < 1e-6, "{t}");
        }
        assert_eq!(to_time(-3.0), Time { sec: 0, nanosec: 0 });
    }

    #[test]
    fn odometry_round_trip_and_rejections() {
        let t = terrain();
        let s = UavState {
            r: 40.0,
            c: 60.0,
            psi_rad: 0.3,
            h_asl_m: 180.0,
        };
        let o = odometry_of(&s, 12.5, &t, "map", 166.7, 0.0, 0.0);
        let (back, ts) = state_from_odometry(&o, &t, "map").unwrap();
        assert!((back.r - s.r).abs() < 1e-9 && (back.c - s.c).abs() < 1e-9);
        assert!((back.psi_rad - s.psi_rad).abs() < 1e-9 && ts == 12.5);
        let mut bad = o.clone();
        bad.pose.pose.position.x = f64::NAN;
        let e = state_from_odometry(&bad, &t, "map").unwrap_err();
        assert_eq!(e.field, "pose.pose.position.x");
        let mut bad = o.clone();
        bad.pose.pose.position.y = 1e7;
        let e = state_from_odometry(&bad, &t, "map").unwrap_err();
        assert!(e.reason.contains("outside the map"), "{e}");
        let mut bad = o.clone();
        bad.header.frame_id = "odom".into();
        assert_eq!(
            state_from_odometry(&bad, &t, "map").unwrap_err().field,
            "header.frame_id"
        );
        let mut bad = o;
        bad.pose.pose.orientation = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert_eq!(
            state_from_odometry(&bad, &t, "map").unwrap_err().field,
            "pose.pose.orientation"
        );
    }

    #[test]
    fn track_validation_names_the_track() {
        let t = terrain();
        let good = RadarTrack {
            id: "a".into(),
            antenna_height_agl_m: 15.0,
            position: Point {
                x: 100.0,
                y: 100.0,
                z: 0.0,
            },
            ..Default::default()
        };
        let mut m = RadarTrackArray {
            tracks: vec![good.clone()],
            ..Default::default()
        };
        assert_eq!(tracks_from_msg(&m, &t, "map").unwrap().len(), 1);
        m.tracks.push(good.clone());
        assert_eq!(
            tracks_from_msg(&m, &t, "map").unwrap_err().field,
            "tracks[1].id"
        );
        m.tracks[1].id = "b".into();
        m.tracks[1].velocity.y = f64::INFINITY;
        assert_eq!(
            tracks_from_msg(&m, &t, "map").unwrap_err().field,
            "tracks[1].velocity.y"
        );
        m.tracks[1].velocity.y = 0.0;
        m.tracks[1].max_range_m = -1.0;
        assert_eq!(
            tracks_from_msg(&m, &t, "map").unwrap_err().field,
            "tracks[1].max_range_m"
        );
        m.tracks[1].max_range_m = 20_000.0;
        let v = tracks_from_msg(&m, &t, "map").unwrap();
        assert_eq!(v[1].track.r_max_m, Some(20_000.0));
        assert_eq!(v[0].track.r_max_m, None);
        // An empty array is valid: no radar known.
        assert!(
            tracks_from_msg(&RadarTrackArray::default(), &t, "map")
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn covariances_and_max_speed_become_the_track_uncertainty() {
        let t = terrain();
        let mut tr = RadarTrack {
            id: "a".into(),
            antenna_height_agl_m: 15.0,
            position: Point {
                x: 100.0,
                y: 100.0,
                z: 0.0,
            },
            ..Default::default()
        };
        // σ² = 100 and 400 m² on the axes, a correlation: σ = √(largest eigenvalue).
        tr.position_covariance = [100.0, 0.0, 0.0, 0.0, 400.0, 0.0, 0.0, 0.0, 9.0];
        tr.velocity_covariance = [4.0, 3.0, 0.0, 3.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        tr.max_speed_m_s = 25.0;
        let one = |tr: &RadarTrack| RadarTrackArray {
            tracks: vec![tr.clone()],
            ..Default::default()
        };
        let v = tracks_from_msg(&one(&tr), &t, "map").unwrap();
        let u = v[0].track.uncertainty;
        assert!((u.position_sigma_m - 20.0).abs() < 1e-12, "{u:?}");
        assert!((u.velocity_sigma_m_s - 7f64.sqrt()).abs() < 1e-12, "{u:?}");
        assert_eq!(u.max_speed_m_s, Some(25.0));
        // The track's own maximum speed wins over the node's.
        let mut gate = TrackGate::new(TrackGateParams {
            radar_max_speed_m_s: 10.0,
            ..TrackGateParams::default()
        });
        let admitted = gate.admit(v, 5.0).unwrap();
        assert_eq!(admitted[0].track.uncertainty.max_speed_m_s, Some(25.0));
        assert_eq!(track_status(&admitted, 15.0)[0].age_s, 10.0);
        // Bad covariances and speeds name the field.
        let mut bad = tr.clone();
        bad.position_covariance[3] = 50.0;
        assert_eq!(
            tracks_from_msg(&one(&bad), &t, "map").unwrap_err().field,
            "tracks[0].position_covariance[1]"
        );
        let mut bad = tr.clone();
        bad.velocity_covariance[0] = -1.0;
        assert_eq!(
            tracks_from_msg(&one(&bad), &t, "map").unwrap_err().field,
            "tracks[0].velocity_covariance"
        );
        let mut bad = tr.clone();
        bad.position_covariance[8] = f64::NAN;
        assert_eq!(
            tracks_from_msg(&one(&bad), &t, "map").unwrap_err().field,
            "tracks[0].position_covariance[8]"
        );
        let mut bad = tr;
        bad.max_speed_m_s = 400.0;
        assert_eq!(
            tracks_from_msg(&one(&bad), &t, "map").unwrap_err().field,
            "tracks[0].max_speed_m_s"
        );
    }

    #[test]
    fn reference_round_trip() {
        let t = terrain();
        let poly = [
            (50.0, 10.0, 200.0),
            (50.0, 100.0, 210.0),
            (20.0, 150.0, 220.0),
        ];
        let p = RefPath::from_polyline(&poly, 30.0, 100.0, 5.0, 100.0, |_, _, _, _| 7.0);
        let m = reference_to_msg(&p, &t, 5.0, "map");
        let back = reference_from_msg(&m, &t, "map").unwrap();
        assert_eq!(back.points.len(), p.points.len());
        for (a, b) in back.points.iter().zip(&p.points) {
            assert!((a.r - b.r).abs() < 1e-9 && (a.c - b.c).abs() < 1e-9 && a.eta_s == b.eta_s);
            // Arc length is re-measured along the chords between waypoints: never longer.
            assert!(a.s_m <= b.s_m + 1e-6);
        }
        assert!(back.length_m() > 0.99 * p.length_m());
        let mut short = m.clone();
        short.waypoints.truncate(1);
        assert_eq!(
            reference_from_msg(&short, &t, "map").unwrap_err().field,
            "waypoints"
        );
    }
}

/// Each track's age and uncertainty radius at `now_s`, for a status message.
pub fn track_status(tracks: &[IdTrack], now_s: f64) -> Vec<crate::ros::TrackStatus> {
    tracks
        .iter()
        .map(|t| crate::ros::TrackStatus {
            id: t.id.clone(),
            age_s: now_s - t.track.t_obs_s,
            uncertainty_radius_m: t.track.uncertainty_m(now_s),
        })
        .collect()
}

/// Policy on the radar-track stream beyond per-message validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackGateParams {
    /// Accept an empty array as "no radar known" (default false: rejected, since losing every
    /// radar at once is likelier a fault upstream than intelligence).
    pub accept_empty: bool,
    /// A change of the set of radar ids sooner than this after the previous accepted change is
    /// rejected as id churn [s, node clock]; the previous set stays in force (tracks are
    /// republished, so a real change is taken at the next message after the dwell). 0 = off.
    pub id_churn_dwell_s: f64,
    /// A track stamped later than this after the node's clock is rejected [s] (a zero stamp
    /// means "now": `ros2 topic pub` leaves it unset).
    pub future_tolerance_s: f64,
    /// Every radar's maximum ground speed [m/s]: predictions are capped at it and each track's
    /// uncertainty grows with its age at `v_max + |v̂|` (`RadarTrack::uncertainty_m`), which
    /// the continuous check then covers. 0: unknown (point tracks).
    pub radar_max_speed_m_s: f64,
    /// Tracks older than this are no longer extrapolated (held where predicted at that age,
    /// their uncertainty still growing) [s]; 0: never.
    pub track_drop_s: f64,
}

impl Default for TrackGateParams {
    fn default() -> Self {
        TrackGateParams {
            accept_empty: false,
            id_churn_dwell_s: 5.0,
            future_tolerance_s: 1.0,
            radar_max_speed_m_s: 0.0,
            track_drop_s: 0.0,
        }
    }
}

/// Applies [`TrackGateParams`] to validated track arrays.
#[derive(Debug, Clone, Default)]
pub struct TrackGate {
    params: TrackGateParams,
    ids: Option<Vec<String>>,
    last_change_s: Option<f64>,
    zero_stamp_noted: bool,
}

impl TrackGate {
    /// A gate with `params`.
    pub fn new(params: TrackGateParams) -> Self {
        TrackGate {
            params,
            ids: None,
            last_change_s: None,
            zero_stamp_noted: false,
        }
    }

    /// Replaces the policy (a validated run-time change); the id history is kept.
    pub fn set_params(&mut self, params: TrackGateParams) {
        self.params = params;
    }

    /// Accepts (returns the tracks) or rejects (returns why) an array received at `now_s`.
    /// Stamps: a zero stamp (unset) is taken as `now_s` (logged once); one more than
    /// `future_tolerance_s` ahead of `now_s` rejects the array.
    pub fn admit(
        &mut self,
        mut tracks: Vec<IdTrack>,
        now_s: f64,
    ) -> Result<Vec<IdTrack>, InputError> {
        for (i, t) in tracks.iter_mut().enumerate() {
            let u = &mut t.track.uncertainty;
            // The track's own maximum speed, else the node's.
            if u.max_speed_m_s.is_none() && self.params.radar_max_speed_m_s > 0.0 {
                u.max_speed_m_s = Some(self.params.radar_max_speed_m_s);
            }
            u.drop_after_s = (self.params.track_drop_s > 0.0).then_some(self.params.track_drop_s);
            if t.track.t_obs_s == 0.0 {
                if !self.zero_stamp_noted && now_s != 0.0 {
                    log::info!(
                        "radar_tracks: tracks[{i}] ('{}') has a zero stamp: taken as observed now (t = {now_s:.3} s); logged once",
                        t.id
                    );
                    self.zero_stamp_noted = true;
                }
                t.track.t_obs_s = now_s;
            } else if t.track.t_obs_s > now_s + self.params.future_tolerance_s {
                return Err(err(
                    "radar_tracks",
                    &format!("tracks[{i}].stamp"),
                    format!("{:.3} s", t.track.t_obs_s),
                    &format!(
                        "{:.3} s after the node's clock ({now_s:.3} s; track_future_tolerance_s = {}); previous tracks kept",
                        t.track.t_obs_s - now_s,
                        self.params.future_tolerance_s
                    ),
                ));
            }
        }
        if tracks.is_empty() && !self.params.accept_empty {
            return Err(err(
                "radar_tracks",
                "tracks",
                "[]",
                "empty track array rejected (set accept_empty_track_array to treat it as 'no radar known'); previous tracks kept",
            ));
        }
        let mut ids: Vec<String> = tracks.iter().map(|t| t.id.clone()).collect();
        ids.sort();
        let changed = self.ids.as_ref().is_some_and(|old| *old != ids);
        if changed {
            if let Some(t) = self.last_change_s
                && self.params.id_churn_dwell_s > 0.0
                && (0.0..self.params.id_churn_dwell_s).contains(&(now_s - t))
            {
                return Err(err(
                    "radar_tracks",
                    "tracks[].id",
                    format!("{ids:?}"),
                    &format!(
                        "radar id churn: the id set changed {:.1} s after the previous change (id_churn_dwell_s = {}); previous tracks kept",
                        now_s - t,
                        self.params.id_churn_dwell_s
                    ),
                ));
            }
            self.last_change_s = Some(now_s);
        }
        self.ids = Some(ids);
        Ok(tracks)
    }
}

#[cfg(test)]
mod gate_tests {
    use super::*;
    use crate::geo::MapPoint;

    fn t(id: &str) -> IdTrack {
        IdTrack {
            id: id.into(),
            track: LibTrack {
                t_obs_s: 0.0,
                position: MapPoint { x_m: 0.0, y_m: 0.0 },
                velocity_mps: (0.0, 0.0),
                antenna_agl_m: 15.0,
                route: None,
                r_max_m: None,
                sigma_ref_m2: None,
                uncertainty: Default::default(),
            },
        }
    }

    #[test]
    fn empty_and_churn_are_rejected_real_changes_pass() {
        let mut g = TrackGate::new(TrackGateParams::default());
        assert!(g.admit(vec![], 0.0).unwrap_err().reason.contains("empty"));
        assert_eq!(g.admit(vec![t("a")], 0.0).unwrap().len(), 1);
        // A new radar: accepted (first change).
        assert_eq!(g.admit(vec![t("a"), t("b")], 1.0).unwrap().len(), 2);
        // Churn: another change 1 s later is rejected, the same set is fine.
        assert!(
            g.admit(vec![t("a"), t("x1")], 2.0)
                .unwrap_err()
                .reason
                .contains("churn")
        );
        assert!(g.admit(vec![t("b"), t("a")], 2.5).is_ok());
        // After the dwell the change is taken.
        assert!(g.admit(vec![t("a"), t("x1")], 6.5).is_ok());
        let mut g = TrackGate::new(TrackGateParams {
            accept_empty: true,
            id_churn_dwell_s: 0.0,
            ..TrackGateParams::default()
        });
        assert!(g.admit(vec![], 0.0).is_ok());
        assert!(g.admit(vec![t("a")], 0.1).is_ok());
        assert!(g.admit(vec![t("b")], 0.2).is_ok());
    }

    #[test]
    fn a_zero_stamp_is_now_and_a_future_one_is_rejected() {
        let mut g = TrackGate::new(TrackGateParams::default());
        // `ros2 topic pub` leaves the stamp at 0: observed now, not 1.7e9 s ago.
        let now = 1_797_400_000.25;
        let v = g.admit(vec![t("a")], now).unwrap();
        assert_eq!(v[0].track.t_obs_s, now);
        let at = |id: &str, s: f64| IdTrack {
            track: LibTrack {
                t_obs_s: s,
                ..t(id).track
            },
            ..t(id)
        };
        // A past stamp and one within the tolerance are kept as they are.
        assert_eq!(
            g.admit(vec![at("a", now - 30.0)], now).unwrap()[0]
                .track
                .t_obs_s,
            now - 30.0
        );
        assert!(g.admit(vec![at("a", now + 0.9)], now).is_ok());
        // Beyond it: rejected, naming the track's stamp and the offset.
        let e = g.admit(vec![at("a", now + 5.0)], now).unwrap_err();
        assert_eq!(e.field, "tracks[0].stamp");
        assert!(e.reason.contains("5.000 s after the node's clock"), "{e}");
    }
}

//! Mirrors of the standard ROS 2 messages the nodes exchange (`geometry_msgs`, `nav_msgs`,
//! `rosgraph_msgs`), field order = the upstream `.msg` order (CDR needs it).

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{Header, Point, RosMessage, Time, Vector3};

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion::from_yaw(0.0)
    }
}

impl Quaternion {
    /// A rotation about +z (ENU yaw, counter-clockwise from east) [rad].
    pub fn from_yaw(yaw_rad: f64) -> Self {
        let q = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw_rad);
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }

    /// The yaw (rotation about +z, the Z angle of the Z-Y-X Euler decomposition) of this
    /// orientation [rad], in `(-π, π]`; roll and pitch are ignored. The quaternion is
    /// normalised first. `None` for a zero-length or non-finite quaternion.
    pub fn yaw(&self) -> Option<f64> {
        let q = nalgebra::Quaternion::new(self.w, self.x, self.y, self.z);
        let n = q.norm();
        if !n.is_finite() || n < 1e-6 {
            return None;
        }
        Some(
            nalgebra::UnitQuaternion::from_quaternion(q)
                .euler_angles()
                .2,
        )
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

/// A 6×6 row-major covariance (`float64[36]`, a fixed-size array: no length on the wire).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// Covariance.
    pub covariance: Covariance,
}

/// `geometry_msgs/Twist`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity [m/s].
    pub linear: Vector3,
    /// Angular velocity [rad/s].
    pub angular: Vector3,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// Covariance.
    pub covariance: Covariance,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// Twist.
    pub twist: Twist,
}

/// `nav_msgs/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Header.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Pose.
    pub pose: PoseWithCovariance,
    /// Twist.
    pub twist: TwistWithCovariance,
}

/// `nav_msgs/Path`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Header.
    pub header: Header,
    /// Poses.
    pub poses: Vec<PoseStamped>,
}

/// `rosgraph_msgs/Clock`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// Time.
    pub clock: Time,
}

/// `sensor_msgs/NavSatStatus`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatStatus {
    /// `STATUS_*` (−1 no fix, 0 fix).
    pub status: i8,
    /// `SERVICE_*` bit mask.
    pub service: u16,
}

/// `sensor_msgs/NavSatFix` (here: the WGS84 position of the map origin, latched on
/// `map_origin`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatFix {
    /// Header.
    pub header: Header,
    /// Fix status.
    pub status: NavSatStatus,
    /// Latitude [deg].
    pub latitude: f64,
    /// Longitude [deg].
    pub longitude: f64,
    /// Altitude [m].
    pub altitude: f64,
    /// Position covariance [m²], ENU, row-major.
    pub position_covariance: [f64; 9],
    /// `COVARIANCE_TYPE_*`.
    pub position_covariance_type: u8,
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value (text).
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// `OK` 0, `WARN` 1, `ERROR` 2, `STALE` 3.
    pub level: u8,
    /// `node: component`.
    pub name: String,
    /// One line: the state.
    pub message: String,
    /// What the status is about.
    pub hardware_id: String,
    /// Figures.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// Level OK.
    pub const OK: u8 = 0;
    /// Level WARN.
    pub const WARN: u8 = 1;
    /// Level ERROR.
    pub const ERROR: u8 = 2;
    /// Level STALE.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/DiagnosticArray` (published on `/diagnostics`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Header.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}

/// `std_msgs/ColorRGBA` (components in [0, 1]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// `sensor_msgs/CompressedImage` (only as `Marker.texture`, left empty).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// Format.
    pub format: String,
    /// Bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/UVCoordinate`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

/// `visualization_msgs/MeshFile` (unused, empty).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// File name.
    pub filename: String,
    /// Bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/Marker` (the Iron-and-later layout, with texture and mesh fields).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Header (frame and stamp).
    pub header: Header,
    /// Namespace: with `id` the marker's identity.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// `ARROW` … `ARROW_STRIP`.
    pub r#type: i32,
    /// `ADD`, `DELETE`, `DELETEALL`.
    pub action: i32,
    /// Pose of the marker.
    pub pose: Pose,
    /// Size [m] (meaning per type).
    pub scale: Vector3,
    /// Colour (when `colors` is empty).
    pub color: ColorRGBA,
    /// How long the marker lives (0 = until replaced).
    pub lifetime: Duration,
    /// Re-transform every frame.
    pub frame_locked: bool,
    /// Points (line strips, lists, points).
    pub points: Vec<Point>,
    /// One colour per point (or empty).
    pub colors: Vec<ColorRGBA>,
    /// Unused.
    pub texture_resource: String,
    /// Unused.
    pub texture: CompressedImage,
    /// Unused.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text (`TEXT_VIEW_FACING`).
    pub text: String,
    /// Unused.
    pub mesh_resource: String,
    /// Unused.
    pub mesh_file: MeshFile,
    /// Unused.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// Type `CYLINDER`.
    pub const CYLINDER: i32 = 3;
    /// Type `SPHERE`.
    pub const SPHERE: i32 = 2;
    /// Type `LINE_STRIP`.
    pub const LINE_STRIP: i32 = 4;
    /// Type `SPHERE_LIST`.
    pub const SPHERE_LIST: i32 = 7;
    /// Type `POINTS`.
    pub const POINTS: i32 = 8;
    /// Type `TEXT_VIEW_FACING`.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// Action `ADD` (= `MODIFY`).
    pub const ADD: i32 = 0;
    /// Action `DELETEALL` (of the namespace; every namespace with an empty `ns`).
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/MarkerArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// Markers, applied in order.
    pub markers: Vec<Marker>,
}

/// `rcl_interfaces/msg/Log` (a `/rosout` line).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RosoutLog {
    /// Stamp.
    pub stamp: Time,
    /// Level (10 debug … 50 fatal).
    pub level: u8,
    /// Logger name.
    pub name: String,
    /// Text.
    pub msg: String,
    /// Source file.
    pub file: String,
    /// Function.
    pub function: String,
    /// Line.
    pub line: u32,
}

macro_rules! ros_type {
    ($t:ty, $name:literal, [$(($ft:literal, $fnm:literal)),* $(,)?]) => {
        impl RosMessage for $t {
            const TYPE: &'static str = $name;
            const FIELDS: &'static [(&'static str, &'static str)] = &[$(($ft, $fnm)),*];
        }
    };
}

ros_type!(
    Quaternion,
    "geometry_msgs/Quaternion",
    [
        ("float64", "x"),
        ("float64", "y"),
        ("float64", "z"),
        ("float64", "w")
    ]
);
ros_type!(
    Pose,
    "geometry_msgs/Pose",
    [("Point", "position"), ("Quaternion", "orientation")]
);
ros_type!(
    PoseStamped,
    "geometry_msgs/PoseStamped",
    [("std_msgs/Header", "header"), ("Pose", "pose")]
);
ros_type!(
    Twist,
    "geometry_msgs/Twist",
    [("Vector3", "linear"), ("Vector3", "angular")]
);
ros_type!(
    TwistStamped,
    "geometry_msgs/TwistStamped",
    [("std_msgs/Header", "header"), ("Twist", "twist")]
);
ros_type!(
    Odometry,
    "nav_msgs/Odometry",
    [
        ("std_msgs/Header", "header"),
        ("string", "child_frame_id"),
        ("geometry_msgs/PoseWithCovariance", "pose"),
        ("geometry_msgs/TwistWithCovariance", "twist"),
    ]
);
ros_type!(
    Path,
    "nav_msgs/Path",
    [
        ("std_msgs/Header", "header"),
        ("geometry_msgs/PoseStamped[]", "poses")
    ]
);
ros_type!(
    NavSatStatus,
    "sensor_msgs/NavSatStatus",
    [("int8", "status"), ("uint16", "service")]
);
ros_type!(
    NavSatFix,
    "sensor_msgs/NavSatFix",
    [
        ("std_msgs/Header", "header"),
        ("NavSatStatus", "status"),
        ("float64", "latitude"),
        ("float64", "longitude"),
        ("float64", "altitude"),
        ("float64[9]", "position_covariance"),
        ("uint8", "position_covariance_type"),
    ]
);
ros_type!(
    KeyValue,
    "diagnostic_msgs/KeyValue",
    [("string", "key"), ("string", "value")]
);
ros_type!(
    DiagnosticStatus,
    "diagnostic_msgs/DiagnosticStatus",
    [
        ("byte", "level"),
        ("string", "name"),
        ("string", "message"),
        ("string", "hardware_id"),
        ("KeyValue[]", "values"),
    ]
);
ros_type!(
    DiagnosticArray,
    "diagnostic_msgs/DiagnosticArray",
    [
        ("std_msgs/Header", "header"),
        ("DiagnosticStatus[]", "status")
    ]
);
ros_type!(
    ColorRGBA,
    "std_msgs/ColorRGBA",
    [
        ("float32", "r"),
        ("float32", "g"),
        ("float32", "b"),
        ("float32", "a")
    ]
);
ros_type!(
    Marker,
    "visualization_msgs/Marker",
    [
        ("std_msgs/Header", "header"),
        ("string", "ns"),
        ("int32", "id"),
        ("int32", "type"),
        ("int32", "action"),
        ("geometry_msgs/Pose", "pose"),
        ("geometry_msgs/Vector3", "scale"),
        ("std_msgs/ColorRGBA", "color"),
        ("builtin_interfaces/Duration", "lifetime"),
        ("bool", "frame_locked"),
        ("geometry_msgs/Point[]", "points"),
        ("std_msgs/ColorRGBA[]", "colors"),
        ("string", "texture_resource"),
        ("sensor_msgs/CompressedImage", "texture"),
        ("UVCoordinate[]", "uv_coordinates"),
        ("string", "text"),
        ("string", "mesh_resource"),
        ("MeshFile", "mesh_file"),
        ("bool", "mesh_use_embedded_materials"),
    ]
);
ros_type!(
    MarkerArray,
    "visualization_msgs/MarkerArray",
    [("Marker[]", "markers")]
);
ros_type!(
    RosoutLog,
    "rcl_interfaces/Log",
    [
        ("builtin_interfaces/Time", "stamp"),
        ("uint8", "level"),
        ("string", "name"),
        ("string", "msg"),
        ("string", "file"),
        ("string", "function"),
        ("uint32", "line"),
    ]
);
ros_type!(
    Clock,
    "rosgraph_msgs/Clock",
    [("builtin_interfaces/Time", "clock")]
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_round_trip_and_degenerate() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 1.5, 3.1] {
            let q = Quaternion::from_yaw(yaw);
            assert!((q.yaw().unwrap() - yaw).abs() < 1e-12, "{yaw}");
        }
        let q = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert_eq!(q.yaw(), None);
        let q = Quaternion {
            x: 0.0,
            y: 0.0,
            z: f64::NAN,
            w: 1.0,
        };
        assert_eq!(q.yaw(), None);
        // A non-normalized quaternion gives the same yaw.
        let q = Quaternion::from_yaw(1.0);
        let q2 = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 3.0 * q.z,
            w: 3.0 * q.w,
        };
        assert!((q2.yaw().unwrap() - 1.0).abs() < 1e-12);
        // Roll and pitch do not leak into the yaw (Z-Y-X: q = q_z(yaw) q_y(pitch) q_x(roll)).
        let (roll, pitch, yaw) = (0.3f64, -0.2f64, 2.4f64);
        let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
        let q = Quaternion {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        };
        assert!((q.yaw().unwrap() - yaw).abs() < 1e-12, "{:?}", q.yaw());
    }
}

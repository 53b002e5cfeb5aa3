//! rosbag2 bags in MCAP storage: a directory `NAME/` with `NAME_0.mcap` (profile `ros2`,
//! `ros2msg` schemas with their dependencies, CDR little-endian messages) and the rosbag2
//! `metadata.yaml` (version 9), readable by `ros2 bag` and `rosbags`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::ros::RosMessage;

/// A bag could not be written.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// File system.
    #[error("bag {path}: {source}")]
    Io {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// MCAP writer.
    #[error("bag {path}: mcap: {message}")]
    Mcap {
        /// Path.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// A message type without a known definition.
    #[error("bag: no message definition for {0}")]
    UnknownType(String),
    /// `metadata.yaml` serialization.
    #[error("bag {path}: metadata.yaml: {message}")]
    Metadata {
        /// Path.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// CDR serialization.
    #[error("bag: CDR serialization of {ty}: {message}")]
    Cdr {
        /// Type.
        ty: String,
        /// Cause.
        message: String,
    },
}

/// `(type, definition, dependencies)` of every type a bag may hold.
const DEFINITIONS: &[(&str, &str, &[&str])] = &[
    (
        "builtin_interfaces/Time",
        "int32 sec\nuint32 nanosec\n",
        &[],
    ),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
        &["builtin_interfaces/Time"],
    ),
    (
        "geometry_msgs/Point",
        "float64 x\nfloat64 y\nfloat64 z\n",
        &[],
    ),
    (
        "geometry_msgs/Vector3",
        "float64 x\nfloat64 y\nfloat64 z\n",
        &[],
    ),
    (
        "geometry_msgs/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
        &[],
    ),
    (
        "geometry_msgs/Pose",
        "Point position\nQuaternion orientation\n",
        &["geometry_msgs/Point", "geometry_msgs/Quaternion"],
    ),
    (
        "geometry_msgs/PoseStamped",
        "std_msgs/Header header\nPose pose\n",
        &["std_msgs/Header", "geometry_msgs/Pose"],
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        "Pose pose\nfloat64[36] covariance\n",
        &["geometry_msgs/Pose"],
    ),
    (
        "geometry_msgs/Twist",
        "Vector3 linear\nVector3 angular\n",
        &["geometry_msgs/Vector3"],
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        "Twist twist\nfloat64[36] covariance\n",
        &["geometry_msgs/Twist"],
    ),
    (
        "geometry_msgs/TwistStamped",
        "std_msgs/Header header\nTwist twist\n",
        &["std_msgs/Header", "geometry_msgs/Twist"],
    ),
    (
        "nav_msgs/Odometry",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        &[
            "std_msgs/Header",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/TwistWithCovariance",
        ],
    ),
    (
        "nav_msgs/Path",
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
        &["std_msgs/Header", "geometry_msgs/PoseStamped"],
    ),
    (
        "rosgraph_msgs/Clock",
        "builtin_interfaces/Time clock\n",
        &["builtin_interfaces/Time"],
    ),
    (
        "risk_guidance_msgs/RadarTrack",
        include_str!("../../msg/msg/RadarTrack.msg"),
        &[
            "builtin_interfaces/Time",
            "geometry_msgs/Point",
            "geometry_msgs/Vector3",
        ],
    ),
    (
        "risk_guidance_msgs/RadarTrackArray",
        include_str!("../../msg/msg/RadarTrackArray.msg"),
        &["std_msgs/Header", "risk_guidance_msgs/RadarTrack"],
    ),
    (
        "risk_guidance_msgs/GuidanceCommand",
        include_str!("../../msg/msg/GuidanceCommand.msg"),
        &["builtin_interfaces/Time"],
    ),
    (
        "risk_guidance_msgs/ReferenceWaypoint",
        include_str!("../../msg/msg/ReferenceWaypoint.msg"),
        &["geometry_msgs/Point"],
    ),
    (
        "risk_guidance_msgs/ReferencePath",
        include_str!("../../msg/msg/ReferencePath.msg"),
        &["std_msgs/Header", "risk_guidance_msgs/ReferenceWaypoint"],
    ),
    (
        "risk_guidance_msgs/TrackStatus",
        include_str!("../../msg/msg/TrackStatus.msg"),
        &[],
    ),
    (
        "risk_guidance_msgs/PlanStatus",
        include_str!("../../msg/msg/PlanStatus.msg"),
        &["std_msgs/Header", "risk_guidance_msgs/TrackStatus"],
    ),
    (
        "risk_guidance_msgs/MpcStatus",
        include_str!("../../msg/msg/MpcStatus.msg"),
        &["std_msgs/Header", "risk_guidance_msgs/TrackStatus"],
    ),
];

/// The `ros2msg` schema text of `ty` (`pkg/Type`): its definition, then each dependency
/// (transitively, once) after a separator line and `MSG: pkg/Type`.
pub fn ros2msg_schema(ty: &str) -> Result<String, BagError> {
    let find = |t: &str| {
        DEFINITIONS
            .iter()
            .find(|d| d.0 == t)
            .ok_or_else(|| BagError::UnknownType(t.to_string()))
    };
    let (_, text, deps) = find(ty)?;
    let mut out = text.to_string();
    let mut seen: Vec<&str> = Vec::new();
    let mut stack: Vec<&str> = deps.iter().rev().copied().collect();
    while let Some(d) = stack.pop() {
        if seen.contains(&d) {
            continue;
        }
        seen.push(d);
        let (_, t, dd) = find(d)?;
        out.push_str(&format!("{}\nMSG: {d}\n{t}", "=".repeat(80)));
        stack.extend(dd.iter().rev().copied());
    }
    Ok(out)
}

/// CDR (little endian, with the 4-byte encapsulation header) of a message.
pub fn cdr<M: Serialize + RosMessage>(m: &M) -> Result<Vec<u8>, BagError> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    cdr_encoding::to_writer::<M, byteorder::LittleEndian, _>(&mut out, m).map_err(|e| {
        BagError::Cdr {
            ty: M::TYPE.to_string(),
            message: e.to_string(),
        }
    })?;
    Ok(out)
}

struct Topic {
    channel: u16,
    ty: &'static str,
    count: u64,
    qos: &'static str,
}

/// Writes one rosbag2 MCAP bag.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: mcap::Writer<BufWriter<File>>,
    topics: BTreeMap<String, Topic>,
    schemas: BTreeMap<&'static str, u16>,
    start_ns: Option<u64>,
    end_ns: u64,
    count: u64,
}

/// QoS of a latched topic, in rosbag2's `offered_qos_profiles` form.
pub const QOS_LATCHED: &str = "- history: keep_last\n  depth: 1\n  reliability: reliable\n  durability: transient_local\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";
/// QoS of a reliable volatile topic.
pub const QOS_RELIABLE: &str = "- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";

impl BagWriter {
    /// Creates the bag directory `dir` (it must not exist, as with `ros2 bag record -o`).
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        let io = |source| BagError::Io {
            path: dir.to_path_buf(),
            source,
        };
        if dir.exists() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "already exists",
            )));
        }
        std::fs::create_dir_all(dir).map_err(io)?;
        let base = dir
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "bag".into());
        let file_name = format!("{base}_0.mcap");
        let f = File::create(dir.join(&file_name)).map_err(io)?;
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("risk_guidance ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(f))
            .map_err(|e| BagError::Mcap {
                path: dir.to_path_buf(),
                message: e.to_string(),
            })?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            mcap,
            topics: BTreeMap::new(),
            schemas: BTreeMap::new(),
            start_ns: None,
            end_ns: 0,
            count: 0,
        })
    }

    fn mcap_err(&self, e: mcap::McapError) -> BagError {
        BagError::Mcap {
            path: self.dir.clone(),
            message: e.to_string(),
        }
    }

    /// Declares `topic` carrying `M` with the `offered_qos_profiles` text `qos`.
    pub fn add_topic<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: &'static str,
    ) -> Result<(), BagError> {
        if self.topics.contains_key(topic) {
            return Ok(());
        }
        let ros_ty = M::TYPE;
        let schema = match self.schemas.get(ros_ty) {
            Some(&id) => id,
            None => {
                let (pkg, ty) = ros_ty.split_once('/').unwrap();
                let text = ros2msg_schema(ros_ty)?;
                let id = self
                    .mcap
                    .add_schema(&format!("{pkg}/msg/{ty}"), "ros2msg", text.as_bytes())
                    .map_err(|e| self.mcap_err(e))?;
                self.schemas.insert(ros_ty, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), qos.to_string());
        let channel = self
            .mcap
            .add_channel(schema, topic, "cdr", &meta)
            .map_err(|e| self.mcap_err(e))?;
        self.topics.insert(
            topic.to_string(),
            Topic {
                channel,
                ty: ros_ty,
                count: 0,
                qos,
            },
        );
        Ok(())
    }

    /// Writes `m` on `topic` (declared with [`BagWriter::add_topic`]) at `t_ns`.
    pub fn write<M: Serialize + RosMessage>(
        &mut self,
        topic: &str,
        t_ns: u64,
        m: &M,
    ) -> Result<(), BagError> {
        let data = cdr(m)?;
        let t = self
            .topics
            .get_mut(topic)
            .ok_or_else(|| BagError::UnknownType(format!("topic {topic} not declared")))?;
        t.count += 1;
        let header = mcap::records::MessageHeader {
            channel_id: t.channel,
            sequence: t.count as u32,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.mcap
            .write_to_known_channel(&header, &data)
            .map_err(|e| BagError::Mcap {
                path: self.dir.clone(),
                message: e.to_string(),
            })?;
        self.start_ns = Some(self.start_ns.map_or(t_ns, |s| s.min(t_ns)));
        self.end_ns = self.end_ns.max(t_ns);
        self.count += 1;
        Ok(())
    }

    /// Finishes the MCAP file and writes `metadata.yaml`; returns the messages per topic.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, BagError> {
        self.mcap.finish().map_err(|e| BagError::Mcap {
            path: self.dir.clone(),
            message: e.to_string(),
        })?;
        let start = self.start_ns.unwrap_or(0);
        let duration = Nanoseconds {
            nanoseconds: self.end_ns.saturating_sub(start),
        };
        let starting_time = SinceEpoch {
            nanoseconds_since_epoch: start,
        };
        let meta = Metadata {
            rosbag2_bagfile_information: BagInfo {
                version: 9,
                storage_identifier: "mcap",
                duration,
                starting_time,
                message_count: self.count,
                topics_with_message_count: self
                    .topics
                    .iter()
                    .map(|(name, t)| TopicCount {
                        topic_metadata: TopicMetadata {
                            name,
                            r#type: msg_type_name(t.ty),
                            serialization_format: "cdr",
                            offered_qos_profiles: t.qos,
                            type_description_hash: "",
                        },
                        message_count: t.count,
                    })
                    .collect(),
                compression_format: "",
                compression_mode: "",
                relative_file_paths: vec![&self.file_name],
                files: vec![BagFile {
                    path: &self.file_name,
                    starting_time,
                    duration,
                    message_count: self.count,
                }],
                custom_data: None,
                ros_distro: "kilted",
            },
        };
        let y = serde_norway::to_string(&meta).map_err(|e| BagError::Metadata {
            path: self.dir.clone(),
            message: e.to_string(),
        })?;
        std::fs::write(self.dir.join("metadata.yaml"), y).map_err(|source| BagError::Io {
            path: self.dir.clone(),
            source,
        })?;
        Ok(self.topics.into_iter().map(|(k, t)| (k, t.count)).collect())
    }
}

/// `pkg/Name` -> `pkg/msg/Name`.
fn msg_type_name(ty: &str) -> String {
    match ty.split_once('/') {
        Some((pkg, name)) => format!("{pkg}/msg/{name}"),
        None => ty.to_string(),
    }
}

/// rosbag2 `metadata.yaml` (version 9); field order is the file's.
#[derive(Serialize)]
struct Metadata<'a> {
    rosbag2_bagfile_information: BagInfo<'a>,
}

#[derive(Serialize)]
struct BagInfo<'a> {
    version: u32,
    storage_identifier: &'a str,
    duration: Nanoseconds,
    starting_time: SinceEpoch,
    message_count: u64,
    topics_with_message_count: Vec<TopicCount<'a>>,
    compression_format: &'a str,
    compression_mode: &'a str,
    relative_file_paths: Vec<&'a str>,
    files: Vec<BagFile<'a>>,
    custom_data: Option<BTreeMap<String, String>>,
    ros_distro: &'a str,
}

#[derive(Serialize, Clone, Copy)]
struct Nanoseconds {
    nanoseconds: u64,
}

#[derive(Serialize, Clone, Copy)]
struct SinceEpoch {
    nanoseconds_since_epoch: u64,
}

#[derive(Serialize)]
struct TopicCount<'a> {
    topic_metadata: TopicMetadata<'a>,
    message_count: u64,
}

#[derive(Serialize)]
struct TopicMetadata<'a> {
    name: &'a str,
    r#type: String,
    serialization_format: &'a str,
    offered_qos_profiles: &'a str,
    type_description_hash: &'a str,
}

#[derive(Serialize)]
struct BagFile<'a> {
    path: &'a str,
    starting_time: SinceEpoch,
    duration: Nanoseconds,
    message_count: u64,
}

/// Writes a simulated trial as a bag: `/odom` (every plant sample), `/guidance_command` (every
/// control update), `/reference_path` and `/plan` (the first reference, at t = 0) and
/// `/radar_tracks` (the radar truth, 1 Hz). Times are simulation seconds from 0.
pub fn write_trial_bag(
    sc: &crate::sim::Scenario,
    r: &crate::sim::TrialResult,
    dir: &Path,
) -> Result<BTreeMap<String, u64>, BagError> {
    use crate::ros::convert::{nav_path, odometry_of, reference_to_msg, to_time};
    use crate::ros::{
        GuidanceCommand, Odometry, Path as NavPath, RadarTrack, RadarTrackArray, ReferencePath,
    };
    let mut bag = BagWriter::create(dir)?;
    bag.add_topic::<Odometry>("/odom", QOS_RELIABLE)?;
    bag.add_topic::<GuidanceCommand>("/guidance_command", QOS_RELIABLE)?;
    bag.add_topic::<ReferencePath>("/reference_path", QOS_LATCHED)?;
    bag.add_topic::<NavPath>("/plan", QOS_LATCHED)?;
    bag.add_topic::<RadarTrackArray>("/radar_tracks", QOS_RELIABLE)?;
    let ns = |t: f64| (t.max(0.0) * 1e9).round() as u64;
    let t0 = r.samples.first().map(|s| s.t_s).unwrap_or(0.0);
    bag.write(
        "/reference_path",
        ns(t0),
        &reference_to_msg(&r.reference, &sc.terrain, t0, "map"),
    )?;
    let pts: Vec<(f64, f64, f64)> = r
        .reference
        .points
        .iter()
        .map(|q| (q.r, q.c, q.h_asl_m))
        .collect();
    bag.write("/plan", ns(t0), &nav_path(&pts, &sc.terrain, t0, "map"))?;
    let dt = sc.mpc.dt_s;
    let mut next_cmd = t0;
    let mut next_tracks = t0;
    let truth = crate::sim::radar_truth(sc, r.seed);
    for (k, s) in r.samples.iter().enumerate() {
        // The control in force from this sample on (samples carry the control applied since
        // the previous one).
        let u = r.samples.get(k + 1).map(|n| n.control).unwrap_or(s.control);
        let yaw_rate = -u.heading_rate_rad_s;
        let odom = odometry_of(
            &s.state,
            s.t_s,
            &sc.terrain,
            "map",
            sc.limits.speed_mps,
            u.climb_rate_m_s,
            yaw_rate,
        );
        bag.write("/odom", ns(s.t_s), &odom)?;
        if s.t_s + 1e-6 >= next_cmd && k + 1 < r.samples.len() {
            next_cmd += dt;
            let cmd = GuidanceCommand {
                stamp: to_time(s.t_s),
                heading_rate_rad_s: yaw_rate,
                climb_rate_m_s: u.climb_rate_m_s,
                ground_speed_m_s: sc.limits.speed_mps,
                feasible: true,
                min_margin: f64::NAN,
                mode: GuidanceCommand::MODE_NORMAL,
                valid_until: to_time(s.t_s + 1.5 * dt),
            };
            bag.write("/guidance_command", ns(s.t_s), &cmd)?;
        }
        if s.t_s + 1e-6 >= next_tracks {
            next_tracks += 1.0;
            let tracks = crate::sim::tracks_at(sc, &truth, s.t_s);
            let msg = RadarTrackArray {
                header: crate::ros::convert::header(s.t_s, "map"),
                tracks: sc
                    .radars
                    .iter()
                    .zip(&tracks)
                    .map(|(spec, t)| RadarTrack {
                        id: spec.id.clone(),
                        stamp: to_time(s.t_s),
                        position: crate::ros::Point {
                            x: t.position.x_m,
                            y: t.position.y_m,
                            z: 0.0,
                        },
                        velocity: crate::ros::Vector3 {
                            x: t.velocity_mps.0,
                            y: t.velocity_mps.1,
                            z: 0.0,
                        },
                        antenna_height_agl_m: t.antenna_agl_m,
                        max_range_m: 0.0,
                        sigma_ref_m2: 0.0,
                        ..RadarTrack::default()
                    })
                    .collect(),
            };
            bag.write("/radar_tracks", ns(s.t_s), &msg)?;
        }
    }
    bag.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::{Odometry, RadarTrackArray};

    #[test]
    fn schema_lists_each_dependency_once() {
        let s = ros2msg_schema(<Odometry as RosMessage>::TYPE).unwrap();
        assert!(s.starts_with("std_msgs/Header header\n"));
        assert_eq!(s.matches("MSG: builtin_interfaces/Time").count(), 1);
        assert_eq!(s.matches("MSG: geometry_msgs/Pose\n").count(), 1);
        let s = ros2msg_schema(<RadarTrackArray as RosMessage>::TYPE).unwrap();
        assert!(s.contains("MSG: risk_guidance_msgs/RadarTrack\n"));
    }

    #[test]
    fn every_message_type_has_a_definition() {
        for d in DEFINITIONS {
            assert!(ros2msg_schema(d.0).is_ok(), "{}", d.0);
        }
    }

    #[test]
    fn cdr_of_a_time_is_little_endian_with_header() {
        let t = crate::ros::Time { sec: 1, nanosec: 2 };
        // Time has no RosMessage impl: use Clock.
        let c = crate::ros::Clock { clock: t };
        assert_eq!(cdr(&c).unwrap(), vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    }
}

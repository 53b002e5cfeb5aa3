//! ROS 2 interface of the node pair, without a ROS client library: message mirrors (serde
//! structs, field order = `.msg` order), conversions with input validation, the ROS params
//! file and command line, and the two nodes' logic as plain state machines. The binaries
//! `global_planner_node` and `mpc_node` add only transport (ros2-client, tokio).
//!
//! `msg/` is the source of truth for the custom types; `tests/ros_mirrors.rs` parses
//! `msg/msg/*.msg` and checks every mirror against it.

pub mod args;
pub mod bridge_core;
pub mod convert;
pub mod diagnostics;
pub mod markers;
pub mod mpc_core;
mod msgs;
pub mod node_params;
pub mod params;
pub mod planner_core;
pub mod replay;
mod std_types;

pub use msgs::*;
pub use std_types::*;

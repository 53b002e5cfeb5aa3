//! ROS 2 message mirrors (serde structs, field order = `.msg` order) for the node pair.
//!
//! Plain data: nothing here depends on a ROS client library. `msg/` is the source of truth;
//! `tests/ros_mirrors.rs` parses `msg/msg/*.msg` and checks every mirror against it.

mod msgs;

pub use msgs::*;
